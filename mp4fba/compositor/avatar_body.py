"""The default body: simple segments on the H-Anim default joint centres (mp4fba.body.skeleton),
with a palm on each wrist and a segment on every finger joint."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from mp4fba.body.skeleton import SKELETON
from mp4fba.compositor.avatar_proportions import (
    SHIRT,
    SHOES,
    SKIN,
    TROUSERS,
)
from mp4fba.compositor.model import BodyModel, Segment
from mp4fba.compositor.shapes import (
    capsule,
    ellipsoid,
    loft,
    solid_mesh,
)


def _segment(
    joint: str, name: str, points: np.ndarray, tris: np.ndarray, color: tuple[float, float, float]
) -> Segment:
    return Segment(joint, solid_mesh(name, points, tris, color, joint))


@lru_cache(maxsize=1)
def default_body() -> BodyModel:
    """The default body: simple rigid segments on the H-Anim default joint centres, with a
    segment on every finger joint."""
    c = {j.name: j.center for j in SKELETON.joints}
    parts: list[Segment] = []
    parts.append(
        _segment(
            "sacroiliac",
            "Pelvis",
            *ellipsoid(c["sacroiliac"] + [0, 0.0, -0.01], np.array([0.165, 0.11, 0.11])),
            TROUSERS,
        )
    )
    torso = [
        (0.98, 0.140, 0.095, -0.02),
        (1.06, 0.132, 0.092, -0.02),
        (1.14, 0.134, 0.095, -0.025),
        (1.24, 0.150, 0.105, -0.03),
        (1.34, 0.165, 0.110, -0.035),
        (1.42, 0.172, 0.100, -0.04),
        (1.47, 0.155, 0.088, -0.04),
        (1.50, 0.125, 0.075, -0.035),
        (1.525, 0.080, 0.060, -0.028),
        (1.545, 0.056, 0.052, -0.02),
        (1.555, 0.045, 0.045, -0.02),
    ]
    parts.append(_segment("vl1", "Torso", *loft(torso, 32), SHIRT))
    for s in ("l", "r"):
        parts.append(
            _segment(
                f"{s}_sternoclavicular",
                f"{s}Shoulder",
                *capsule(
                    c[f"{s}_sternoclavicular"] + [0, 0.01, -0.015],
                    c[f"{s}_shoulder"],
                    0.05,
                    0.052,
                    20,
                    5,
                    0,
                ),
                SHIRT,
            )
        )
        parts.append(
            _segment(
                f"{s}_shoulder",
                f"{s}UpperArm",
                *capsule(c[f"{s}_shoulder"], c[f"{s}_elbow"], 0.047, 0.038, 16, 3, LIMB_RINGS),
                SHIRT,
            )
        )
        parts.append(
            _segment(
                f"{s}_elbow",
                f"{s}Forearm",
                *capsule(c[f"{s}_elbow"], c[f"{s}_wrist"], 0.038, 0.028, 16, 3, LIMB_RINGS),
                SHIRT,
            )
        )
        parts.extend(_hand(s, c))
        parts.append(
            _segment(
                f"{s}_hip",
                f"{s}Thigh",
                *capsule(c[f"{s}_hip"], c[f"{s}_knee"], 0.075, 0.054, 16, 3, LIMB_RINGS),
                TROUSERS,
            )
        )
        parts.append(
            _segment(
                f"{s}_knee",
                f"{s}Shin",
                *capsule(c[f"{s}_knee"], c[f"{s}_ankle"], 0.054, 0.04, 16, 3, LIMB_RINGS),
                TROUSERS,
            )
        )
        toe = c[f"{s}_metatarsal"] + [0.0, 0.02, 0.06]
        foot_points, foot_tris = capsule(
            c[f"{s}_ankle"] + [0.0, -0.02, -0.05], toe, 0.04, 0.035, 16, 4, 1
        )
        parts.append(_segment(f"{s}_ankle", f"{s}Foot", foot_points, foot_tris, SHOES))
    return BodyModel(parts, {name: center.copy() for name, center in c.items()})


FINGERS = ("index", "middle", "ring", "pinky")
# rings along each limb and finger segment between its caps: where the skin bends
LIMB_RINGS = 5
FINGER_RINGS = 0
# segment radii (m): metacarpal, proximal, middle, distal phalanx; thumb1, thumb2, thumb3
FINGER_RADII: tuple[float, ...] = (0.0105, 0.0098, 0.009, 0.0082)
THUMB_RADII: tuple[float, ...] = (0.0125, 0.0112, 0.0100)


def _hand(s: str, c: dict[str, np.ndarray]) -> list[Segment]:
    """A palm on the wrist and every H-Anim finger joint's segment, from each joint centre to
    the next (the last to the fingertip site): each finger BAP turns what it names."""
    tips = {name: point for name, (_, point) in SKELETON.sites.items()}
    wrist = c[f"{s}_wrist"]
    knuckles = np.mean([c[f"{s}_{f}1"] for f in FINGERS], axis=0)
    centre = (wrist + knuckles) / 2 + [0.0, -0.004, 0.0]
    span = abs(c[f"{s}_index1"][2] - c[f"{s}_pinky1"][2]) / 2 + 0.008
    palm = ellipsoid(centre, np.array([0.016, (wrist[1] - knuckles[1]) / 2 + 0.012, span]), 8, 5)
    parts = [_segment(f"{s}_wrist", f"{s}Palm", *palm, SKIN)]
    chains = [(f, [f"{s}_{f}{k}" for k in range(4)], FINGER_RADII) for f in FINGERS]
    chains.append(("thumb", [f"{s}_thumb{k}" for k in range(1, 4)], THUMB_RADII))
    for finger, joints, radii in chains:
        ends = [c[j] for j in joints[1:]] + [tips[f"{s}_{finger}_distal_tip"]]
        for joint, start, end, radius in zip(joints, [c[j] for j in joints], ends, radii):
            tip_radius = radius * (0.8 if joint == joints[-1] else 0.95)
            name = f"{s}{joint[2:].capitalize()}"
            # few sides and rings: the avatar scene stays within 1 MB (tests/test_avatar_scene_size)
            mesh = capsule(start, end, radius, tip_radius, 5, 1, FINGER_RINGS)
            parts.append(_segment(joint, name, *mesh, SKIN))
    return parts
