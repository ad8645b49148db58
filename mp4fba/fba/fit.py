"""FIT rules of the efficient policy as a FIT node (FAP Interpolation Table, 14496-1) in XMT-A.

Fields as the compositor reads them (docs/decisions.md): ``FAPs`` lists FAP numbers, ``Graph``
pairs (parent, child) of indices into ``FAPs``, and ``numeratorCoefs`` holds one coefficient per
child, children in ascending FAP number; a child not sent is its coefficient x the sum of its
parents. `encode --fit OUT.xmt` writes the rules as a scene with one Face holding the FIT, to be
merged into the scene that carries the stream.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.fill import FitRule

XMT_NAMESPACE = "urn:mpeg:mpeg4:xmta:schema:2002"


def fit_fields(rules: Sequence[FitRule]) -> tuple[list[int], list[int], list[float]]:
    """FAPs, Graph and numeratorCoefs of a FIT node for `rules` (one rule per child)."""
    children = sorted(rules, key=lambda rule: rule[0])
    if len({child for child, _, _ in children}) != len(children):
        raise Mp4fbaError("a FIT node holds one rule per FAP: two rules give the same FAP")
    faps: list[int] = []
    for child, parents, _ in children:
        for number in (*parents, child):
            if number not in faps:
                faps.append(number)
    graph: list[int] = []
    for child, parents, _ in children:
        for parent in parents:
            graph += [faps.index(parent), faps.index(child)]
    return faps, graph, [float(coefficient) for _, _, coefficient in children]


def fit_document(rules: Sequence[FitRule]) -> str:
    """An XMT-A scene whose one Face carries a FIT node with `rules`."""
    faps, graph, coefs = fit_fields(rules)

    def numbers(values: Sequence[float]) -> str:
        return " ".join(f"{v:g}" for v in values)

    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        "<!-- FAP Interpolation Table made by mp4fba encode (option fit): each FAP the stream\n"
        "     leaves out is the coefficient times the sum of its parents (FAPs/Graph pairs). -->\n"
        f'<XMT-A xmlns="{XMT_NAMESPACE}">\n'
        " <Body>\n"
        "  <Replace>\n"
        "   <Scene>\n"
        "    <Group>\n"
        "     <children>\n"
        '      <Face DEF="FACE">\n'
        "       <fit>\n"
        f'        <FIT DEF="FIT" FAPs="{numbers(faps)}" Graph="{numbers(graph)}" '
        f'numeratorCoefs="{numbers(coefs)}"/>\n'
        "       </fit>\n"
        "      </Face>\n"
        "     </children>\n"
        "    </Group>\n"
        "   </Scene>\n"
        "  </Replace>\n"
        " </Body>\n"
        "</XMT-A>\n"
    )


def read_fit_rules(path: str | Path) -> tuple[FitRule, ...]:
    """The rules of the first FIT node in an XMT-A scene (none: an error)."""
    from bifs.nodes import Node
    from bifs.xmt import read_xmt_file

    doc = read_xmt_file(str(path))
    for unit in doc.stream_units("bifs"):
        for command in unit.commands:
            root = getattr(command, "root", None)
            found = _find_fit(root, Node) if root is not None else None
            if found is not None:
                return _rules_of(found)
    raise Mp4fbaError("the scene has no FIT node", file=str(path))


def _find_fit(node: object, node_class: type) -> object | None:
    if not isinstance(node, node_class):
        return None
    if getattr(node, "name", None) == "FIT":
        return node
    for value in getattr(node, "fields", {}).values():
        for item in value if isinstance(value, list) else [value]:
            found = _find_fit(item, node_class)
            if found is not None:
                return found
    return None


def _rules_of(fit: object) -> tuple[FitRule, ...]:
    get = fit.get  # type: ignore[attr-defined]
    return rules_from_fields(list(get("FAPs")), list(get("Graph")), list(get("numeratorCoefs")))


def rules_from_fields(
    faps: Sequence[int], graph: Sequence[int], coefs: Sequence[float]
) -> tuple[FitRule, ...]:
    """FIT rules from a FIT node's FAPs, Graph (parent, child) pairs and numeratorCoefs."""
    parents: dict[int, list[int]] = {}
    for k in range(0, len(graph) - 1, 2):
        p, c = int(graph[k]), int(graph[k + 1])
        if 0 <= p < len(faps) and 0 <= c < len(faps):
            parents.setdefault(int(faps[c]), []).append(int(faps[p]))
    rules = []
    for k, (child, sources) in enumerate(sorted(parents.items())):
        valid = tuple(s for s in sources if 3 <= s <= 68)
        if 3 <= child <= 68 and valid:
            rules.append((child, valid, float(coefs[k]) if k < len(coefs) else 1.0))
    return tuple(rules)


def fit_node(rules: Sequence[FitRule]) -> object:
    """A BIFS FIT node (bifs.nodes.Node) holding `rules`, without a DEF name."""
    from bifs.nodes import Node
    from bifs.xmt import read_xmt

    doc = read_xmt(fit_document(rules).encode("utf-8"), "<fit>")
    for unit in doc.stream_units("bifs"):
        for command in unit.commands:
            root = getattr(command, "root", None)
            found = _find_fit(root, Node) if root is not None else None
            if found is not None:
                found.def_name = None  # type: ignore[attr-defined]
                found.node_id = None  # type: ignore[attr-defined]
                return found
    raise AssertionError("fit_document always holds a FIT node")


def put_fit_into_scene(doc: object, rules: Sequence[FitRule]) -> int:
    """Give every Face node of a scene document (bifs.xmt) a FIT node with `rules` (replacing
    one it had), so that the decoder computes the FAPs the stream leaves out; returns how many
    Faces there were."""
    from bifs.nodes import Node

    faces: list[object] = []

    def walk(node: object) -> None:
        if not isinstance(node, Node):
            return
        if node.name == "Face":
            faces.append(node)
        for value in node.fields.values():
            for item in value if isinstance(value, list) else [value]:
                walk(item)

    for unit in doc.stream_units("bifs"):  # type: ignore[attr-defined]
        for command in unit.commands:
            for value in vars(command).values():
                for item in value if isinstance(value, list) else [value]:
                    walk(item)
    for face in faces:
        face.fields["fit"] = fit_node(rules)  # type: ignore[attr-defined]
    return len(faces)
