"""The scene's own animation: FAP/BAP values its FAP and BAP nodes set and the FieldReplace
commands that change them over time, played when no FBA stream drives the avatar."""

from __future__ import annotations

import numpy as np

from mp4fba.animation import Track
from mp4fba.compositor.presentation import Presentation
from mp4fba.errors import Mp4fbaError


def animated_parts(presentation: Presentation) -> tuple[bool, bool]:
    """Whether the presentation's animation has a face part and a body part."""
    track = presentation.track
    return (
        track is not None and track.face is not None,
        track is not None and track.body is not None,
    )


def animate_from_scene(doc: object, root: object, presentation: Presentation) -> str:
    """Let the scene's own FAP/BAP values and commands animate the avatar when no stream does.

    Returns "used", "ignored" (a stream already drives the avatar) or "none" (the scene has
    no animation of its own)."""
    animated = scene_track(doc, root)
    if animated is None:
        return "none"
    if presentation.track is not None:
        return "ignored"
    presentation.track, presentation.times = animated
    presentation.notes.append("the scene's own FAP/BAP values and commands animate the avatar")
    return "used"


def scene_track(doc: object, root: object, fps: float = 30.0) -> tuple[Track, np.ndarray] | None:
    """FAP/BAP values the scene itself sets: the FAP and BAP nodes' fields, and FieldReplace
    commands on them at later times (14496-11 leaves open how a Face finds its stream: a scene
    may animate without an FBA stream)."""
    from bifs.nodes import Node, Use
    from bifs.scene import FieldReplace
    from mp4fba.animation import BodyTrack, FaceTrack
    from mp4fba.compositor.scene import find_nodes
    from mp4fba.params import bap_by_node_field, fap_by_node_field

    def node_of(owner: list[Node], slot: str) -> Node | None:
        if not owner:
            return None
        value = owner[0].get(slot)
        return value.node if isinstance(value, Use) else value if isinstance(value, Node) else None

    fap_node = node_of(find_nodes(root, "Face"), "fap")  # type: ignore[arg-type]
    bap_node = node_of(find_nodes(root, "Body"), "bap")  # type: ignore[arg-type]
    events: dict[float, list[tuple[str, int, int]]] = {}

    def add(time: float, kind: str, number: int, value: object) -> None:
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**31:
            events.setdefault(round(time, 6), []).append((kind, number, value))

    def fields_of(node: Node | None, kind: str, time: float) -> None:
        if node is None:
            return
        for name, value in node.fields.items():
            number = _parameter_number(kind, name, fap_by_node_field, bap_by_node_field)
            if number is not None:
                add(time, kind, number, value)

    fields_of(fap_node, "fap", 0.0)
    fields_of(bap_node, "bap", 0.0)
    names = {n.def_name: n for n in (fap_node, bap_node) if n is not None and n.def_name}
    for au in doc.stream_units("bifs"):  # type: ignore[attr-defined]
        for command in au.commands:
            if isinstance(command, FieldReplace) and command.target in names:
                kind = "fap" if names[command.target] is fap_node else "bap"
                number = _parameter_number(
                    kind, command.field, fap_by_node_field, bap_by_node_field
                )
                if number is not None:
                    add(au.time, kind, number, command.value)
    if not events:
        return None
    times = np.array(sorted(events))
    face = (
        FaceTrack.empty(len(times))
        if any(k == "fap" for e in events.values() for k, _, _ in e)
        else None
    )
    body = (
        BodyTrack.empty(len(times))
        if any(k == "bap" for e in events.values() for k, _, _ in e)
        else None
    )
    for row, time in enumerate(times):
        for kind, number, value in events[float(time)]:
            part = face if kind == "fap" else body
            assert part is not None
            part.mask[row, number - 1] = True
            part.values[row, number - 1] = value
    return Track(fps=fps, face=face, body=body, name="scene"), times


def _parameter_number(
    kind: str, name: str, fap_by_node_field: object, bap_by_node_field: object
) -> int | None:
    lookup = fap_by_node_field if kind == "fap" else bap_by_node_field
    try:
        number = int(lookup(name).number)  # type: ignore[operator]
    except Mp4fbaError:
        return None
    return number if (kind == "bap" or number >= 3) else None
