"""Test helpers: example field values and hypothesis strategies for scenes from the node tables.

`scenes()` draws whole SceneDocuments (a SceneReplace with nodes, DEF/USE, ROUTEs, then
timed field replacements) that `bifs.check` accepts; values are exact 32-bit floats so a
binary round trip can compare them exactly. Needs hypothesis (a test dependency).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import strategies as st

from bifs.fields import INT32_MAX, INT32_MIN, VECTOR_SIZES, SFImageValue, is_mf, sf_type
from bifs.nodes import NODE_TYPES, FieldDef, Node, NodeType, Use, coding_rank, ndt
from bifs.scene import AccessUnit, FieldReplace, Route, SceneDocument, SceneReplace, assign_node_ids

DEFAULT_EXCLUDED_NODES = ("Script", "QuantizationParameter")
"""Script has its own coding (tests/test_bifs_gpac_forms.py draws Scripts); a
QuantizationParameter makes later values lossy."""
EXCLUDED_FIELD_TYPES = ("MFScript", "MFAttrRef", "SFCommandBuffer")
FBA_NODES = (
    "Face",
    "FAP",
    "FDP",
    "FIT",
    "Viseme",
    "Expression",
    "FaceDefTables",
    "FaceDefMesh",
    "FaceDefTransform",
    "Body",
    "BAP",
    "BDP",
    "BodyDefTable",
    "Group",
    "OrderedGroup",
    "Transform",
    "Shape",
    "Appearance",
    "Material",
    "ImageTexture",
    "IndexedFaceSet",
    "Coordinate",
    "TextureCoordinate",
    "Normal",
    "AudioSource",
    "WorldInfo",
    "Viewpoint",
    "TimeSensor",
    "Valuator",
)
"""The nodes a face/body scene uses: `scenes(only_nodes=FBA_NODES)` draws such scenes."""

_STRING_ALPHABET = st.characters(codec="utf-8", exclude_categories=("Cs", "Cc", "Cn", "Co"))


# ---------------------------------------------------------------- one field value


def _float32_bounds(fdef: FieldDef, low: float = -1e6, high: float = 1e6) -> tuple[float, float]:
    if fdef.bounds is not None:
        low = max(low, fdef.bounds.min)
        high = min(high, fdef.bounds.max)
    low32 = np.float32(low)
    if float(low32) < low:
        low32 = np.nextafter(low32, np.float32(np.inf))
    high32 = np.float32(high)
    if float(high32) > high:
        high32 = np.nextafter(high32, np.float32(-np.inf))
    return float(low32), float(high32)


def _int_bounds(fdef: FieldDef) -> tuple[int, int]:
    low, high = INT32_MIN + 1, INT32_MAX
    if fdef.bounds is not None:
        if math.isfinite(fdef.bounds.min):
            low = max(low, math.ceil(fdef.bounds.min))
        if math.isfinite(fdef.bounds.max):
            high = min(high, math.floor(fdef.bounds.max))
    return low, high


def sf_values(fdef: FieldDef, field_type: str | None = None) -> st.SearchStrategy[Any]:
    """Valid single values of a non-node field (inside its bounds, exact float32)."""
    kind = field_type or sf_type(fdef.type)
    if kind == "SFBool":
        return st.booleans()
    if kind == "SFInt32":
        return st.integers(*_int_bounds(fdef))
    if kind == "SFTime":
        low, high = -1e9, 1e9
        if fdef.bounds is not None:
            low, high = max(low, fdef.bounds.min), min(high, fdef.bounds.max)
        return st.floats(low, high, allow_nan=False, allow_infinity=False)
    if kind == "SFFloat" or kind in VECTOR_SIZES:
        low, high = _float32_bounds(fdef)
        number = st.floats(low, high, width=32, allow_nan=False, allow_infinity=False)
        if kind == "SFFloat":
            return number.map(float)
        return st.tuples(*[number.map(float)] * VECTOR_SIZES[kind])
    if kind in ("SFString", "SFScript", "SFAttrRef"):
        return st.text(_STRING_ALPHABET, max_size=8)
    if kind == "SFURL":
        return st.text(_STRING_ALPHABET, max_size=8).filter(
            lambda s: not s.strip().startswith("od:") and s[:1] not in "\"'" and s == s.strip()
        )
    if kind == "SFImage":
        return st.tuples(st.integers(0, 2), st.integers(0, 2), st.integers(1, 4)).flatmap(
            _sf_images
        )
    raise ValueError(f"no strategy for {kind}")


def _sf_images(whc: tuple[int, int, int]) -> st.SearchStrategy[SFImageValue]:
    """SFImage values of `width` x `height` pixels of `components` bytes each."""
    width, height, components = whc
    pixel = st.integers(0, (1 << (8 * components)) - 1)
    return st.tuples(*[pixel] * (width * height)).map(
        lambda pixels: SFImageValue(width, height, components, tuple(pixels))
    )


def field_values(fdef: FieldDef) -> st.SearchStrategy[Any]:
    """Valid values of a non-node field (MF fields: short lists)."""
    if is_mf(fdef.type):
        return st.lists(sf_values(fdef), max_size=4)
    return sf_values(fdef)


def node_field_values(node_name: str, fdef: FieldDef) -> st.SearchStrategy[Any]:
    """Valid values of a field of a given node, also keeping FAP/BAP/viseme/expression
    numbers inside what `bifs.check` accepts."""
    from bifs.check import FIT_FAPS_RANGE, PARAMETER_NUMBERS

    numbers: st.SearchStrategy[int] | None = None
    if (node_name, fdef.name) in PARAMETER_NUMBERS:
        low, high, _ = PARAMETER_NUMBERS[(node_name, fdef.name)]
        numbers = st.integers(low, high)
    elif (node_name, fdef.name) == ("FIT", "FAPs"):
        numbers = st.just(-1) | st.integers(*FIT_FAPS_RANGE)
    if numbers is None:
        return field_values(fdef)
    return st.lists(numbers, max_size=4) if is_mf(fdef.type) else numbers


def example_value(fdef: FieldDef) -> Any:
    """A fixed valid value of a non-node field, different from its defaults where possible."""
    kind = sf_type(fdef.type)
    if kind == "SFBool":
        single: Any = not bool(fdef.default)
    elif kind == "SFInt32":
        int_low, int_high = _int_bounds(fdef)
        single = min(max(3, int_low), int_high)
        if single in (fdef.default, fdef.gpac_default) and single + 1 <= int_high:
            single += 1
    elif kind in ("SFFloat", "SFTime") or kind in VECTOR_SIZES:
        low, high = _float32_bounds(fdef)
        number = min(max(0.5, low), high)
        single = number if kind in ("SFFloat", "SFTime") else (number,) * VECTOR_SIZES[kind]
        if kind == "SFRotation":
            single = (0.0, 1.0, 0.0, number)
    elif kind in ("SFString", "SFScript", "SFAttrRef"):
        single = 'a "b" c'
    elif kind == "SFURL":
        single = "http://example.invalid/x"
    elif kind == "SFImage":
        single = SFImageValue(2, 1, 1, (0, 255))
    else:
        raise ValueError(f"no example value for {kind}")
    if is_mf(fdef.type):
        return [single, single]
    return single


def value_fields(node: NodeType) -> list[FieldDef]:
    """The fields of a node that hold a plain (non-node) value in a node body."""
    return [
        f
        for f in node.fields
        if not f.is_event and not f.is_node and f.type not in EXCLUDED_FIELD_TYPES
    ]


# ---------------------------------------------------------------- scenes


def _members(ndt_name: str, allowed: frozenset[str]) -> list[str]:
    return sorted({m for v in range(1, 11) for m in ndt(ndt_name, v).members} & allowed)


class _Builder:
    """State of one drawn scene: the DEF'd nodes so far and the counter for names."""

    def __init__(
        self,
        draw: Any,
        allowed: frozenset[str],
        max_depth: int,
        max_children: int,
        max_fields: int,
        any_def_order: bool = False,
    ) -> None:
        self.any_def_order = any_def_order
        self.draw = draw
        self.allowed = allowed
        self.max_depth = max_depth
        self.max_children = max_children
        self.max_fields = max_fields
        self.defined: list[Node] = []
        self.names = 0

    def node(self, type_name: str, depth: int, ancestors: tuple[int, ...]) -> Node:
        ntype = NODE_TYPES[type_name]
        node = Node(ntype)
        if self.draw(st.booleans()):
            self.names += 1
            node.def_name = f"D{self.names}"
        plain = value_fields(ntype)
        if plain:
            chosen = self.draw(
                st.lists(
                    st.sampled_from(plain), max_size=self.max_fields, unique_by=lambda f: f.name
                )
            )
            for fdef in chosen:
                node.fields[fdef.name] = self.draw(node_field_values(type_name, fdef))
        if depth < self.max_depth:
            slots = [
                f
                for f in ntype.fields
                if f.is_node and not f.is_event and _members(f.ndt or "", self.allowed)
            ]
            fill = (
                st.lists(
                    st.sampled_from(slots),
                    min_size=1 if depth < 2 else 0,
                    max_size=3,
                    unique_by=lambda f: f.name,
                )
                if slots
                else st.just([])
            )
            chosen_slots = self.draw(fill)
            if not self.any_def_order:
                # built in coding order, so every USE follows its DEF in the stream too
                chosen_slots.sort(key=lambda f: coding_rank(ntype, f))
            for fdef in chosen_slots:
                count = 1 if fdef.type == "SFNode" else self.draw(st.integers(1, self.max_children))
                children = [self.child(fdef, depth, ancestors + (id(node),)) for _ in range(count)]
                node.fields[fdef.name] = children[0] if fdef.type == "SFNode" else children
        if node.def_name is not None:
            self.defined.append(node)
        return node

    def child(self, fdef: FieldDef, depth: int, ancestors: tuple[int, ...]) -> Node | Use:
        usable = [
            n for n in self.defined if n.type.in_ndt(fdef.ndt or "") and id(n) not in ancestors
        ]
        if usable and self.draw(st.integers(0, 3)) == 0:
            target = self.draw(st.sampled_from(usable))
            assert target.def_name is not None
            return Use(target.def_name, node=target, type_name=target.type.name)
        type_name = self.draw(st.sampled_from(_members(fdef.ndt or "", self.allowed)))
        return self.node(type_name, depth + 1, ancestors)

    def routes(self) -> list[Route]:
        pairs = []
        for source in self.defined:
            for out_field in source.type.fields_in("out"):
                for target in self.defined:
                    for in_field in target.type.fields_in("in"):
                        if (
                            in_field.type == out_field.type
                            and not in_field.is_node
                            and in_field.type not in EXCLUDED_FIELD_TYPES
                        ):
                            pairs.append((source, out_field, target, in_field))
        if not pairs:
            return []
        chosen = self.draw(st.lists(st.sampled_from(pairs), max_size=2))
        return [Route(s.def_name or "", o.name, t.def_name or "", i.name) for s, o, t, i in chosen]

    def replacements(self) -> list[FieldReplace]:
        options = [
            (n, f)
            for n in self.defined
            for f in n.type.fields_in("in")
            if not f.is_node and f.type not in EXCLUDED_FIELD_TYPES
        ]
        if not options:
            return []
        chosen = self.draw(st.lists(st.sampled_from(options), max_size=3))
        return [
            FieldReplace(n.def_name or "", f.name, self.draw(node_field_values(n.type.name, f)))
            for n, f in chosen
        ]


@st.composite
def scenes(
    draw: Any,
    *,
    max_depth: int = 3,
    max_children: int = 2,
    max_fields: int = 3,
    versions: tuple[int, ...] = tuple(range(1, 11)),
    exclude_nodes: tuple[str, ...] = DEFAULT_EXCLUDED_NODES,
    only_nodes: tuple[str, ...] | None = None,
    commands: bool = True,
    any_def_order: bool = False,
) -> SceneDocument:
    """A random valid scene: SceneReplace of an SFTopNode tree (nodes of `versions`, or only
    `only_nodes`; DEF/USE; ROUTEs between matching fields), then, with `commands`, timed
    FieldReplaces.

    Node fields are filled in BIFS coding order (DEF order, FDP swap), so a DEF always comes
    before its USEs in the stream as well as in the document. With `any_def_order`, fields
    come in any document order: a DEF may then follow its USE in coding order, which an
    encoder must handle as GPAC does (code the node where it is first met in coding order).
    """
    allowed = frozenset(
        name
        for name, t in NODE_TYPES.items()
        if t.version in versions
        and name not in exclude_nodes
        and (only_nodes is None or name in only_nodes)
    )
    builder = _Builder(draw, allowed, max_depth, max_children, max_fields, any_def_order)
    top = draw(st.sampled_from(_members("SFTopNode", allowed)))
    root = builder.node(top, 0, ())
    scene = SceneReplace(root, builder.routes())
    units = [AccessUnit(0.0, [scene], "bifs")]
    if commands:
        for time in sorted(set(draw(st.lists(st.integers(1, 20), max_size=2)))):
            replaced = builder.replacements()
            if replaced:
                units.append(AccessUnit(time / 4, list(replaced), "bifs"))
    doc = SceneDocument(None, units)
    assign_node_ids(doc)
    return doc


def single_node_scene(node: Node) -> SceneDocument:
    """A document whose scene is a Group holding `node` in its children (no NDT check)."""
    group = Node(NODE_TYPES["Group"], {"children": [node]})
    doc = SceneDocument(None, [AccessUnit(0.0, [SceneReplace(group, [])], "bifs")])
    assign_node_ids(doc)
    return doc
