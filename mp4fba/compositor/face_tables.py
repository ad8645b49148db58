"""FaceDefTable authoring for the default face: every low-level FAP has a table.

FaceDefMesh tables are made by sampling a motion of the vertices at the interval borders (so the
motion is exact there and piecewise linear between); FaceDefTransform tables turn the head
(48-50) and eyeballs (23-26) and thrust the eyeballs (27-28)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mp4fba.body.skeleton import axis_rotation
from mp4fba.compositor.avatar_proportions import (
    AY,
    EYE_R,
    JAW_PIVOT,
    NOSE_TIP,
    Y_EYE,
    Y_MOUTH,
)
from mp4fba.compositor.face_build import FaceBuilder
from mp4fba.compositor.face_skin import front_z, lid_weights, wrap_eyes
from mp4fba.compositor.model import (
    TRANSFORM_ROTATION,
    TRANSFORM_TRANSLATION,
    FaceDefMesh,
    FaceDefTable,
    FaceDefTransform,
)
from mp4fba.compositor.shapes import (
    smoothstep,
)
from mp4fba.params import fap, fapu_from_feature_points

Motion = Callable[[float], np.ndarray]


def _sampled(
    mesh: str,
    rest: np.ndarray,
    index: np.ndarray,
    borders: list[int],
    unit: float,
    motion: Motion,
    keep: float = 0.01,
) -> FaceDefMesh | None:
    """A FaceDefMesh whose displacements are the slopes of `motion` between the borders.

    `motion(0)` must be `rest`: a table moves nothing at amplitude 0.
    """
    if not np.allclose(motion(0.0), rest, atol=1e-12):
        raise ValueError(f"a motion of {mesh} does not start at the rest pose")
    samples = [motion(float(b)) for b in borders]
    slopes = [
        (samples[k + 1] - samples[k]) / ((borders[k + 1] - borders[k]) * unit)
        for k in range(len(borders) - 1)
    ]
    displacements = np.stack(slopes, axis=1)  # (n, intervals, 3)
    moving = np.abs(displacements).max(axis=(1, 2)) > keep
    if not moving.any():
        return None
    return FaceDefMesh(mesh, np.asarray(borders), index[moving], np.round(displacements[moving], 5))


def _linear(
    mesh: str,
    points: np.ndarray,
    weights: np.ndarray,
    direction: np.ndarray,
    unit: float,
    borders: list[int],
) -> FaceDefMesh | None:
    """A table moving each vertex by weight x amplitude x FAPU along `direction`."""
    index = np.nonzero(weights > 0.004)[0]
    w = weights[index][:, None] * np.asarray(direction, float)
    return _sampled(
        mesh, points[index], index, borders, unit, lambda a: points[index] + a * unit * w
    )


def _pupil_motion(rest: np.ndarray, direction: np.ndarray, unit: float) -> Motion:
    """Pupil rim vertices slide outwards along the eyeball by amplitude x IRISD."""
    return lambda a: rest + a * unit * direction


def _brow_weights(
    x: np.ndarray,
    y: np.ndarray,
    gy: np.ndarray,
    lower: np.ndarray,
    front: np.ndarray,
    side_sign: float,
) -> list[np.ndarray]:
    """Weights of FAPs raise inner/middle/outer eyebrow and squeeze eyebrow, per vertex."""
    bx = x * side_sign
    arch = Y_EYE + 0.0195 + 0.0045 * np.clip(1.0 - ((bx - 0.033) / 0.022) ** 2, 0.0, None)
    above_lid = np.where(gy > Y_EYE, 1.0, 0.0) * (1.0 - (gy == Y_EYE) * lower)
    below = np.exp(-(((y - arch) / 0.012) ** 2)) * above_lid
    vertical = np.where(y > arch, np.clip(1.0 - (y - arch) / 0.03, 0.0, 1.0), below)
    zone = front & (bx > 0.0) & (bx < 0.068)
    ub = (bx - 0.016) / 0.018  # 0 inner, 1 middle, 2 outer
    weights = []
    for k in range(3):
        hat = np.clip(1.0 - np.abs(ub - k), 0.0, 1.0)
        if k == 0:
            hat = np.where(ub < 0, np.clip(1.0 + ub / 0.8, 0.0, 1.0), hat)
        if k == 2:
            hat = np.where(ub > 2, np.clip(1.0 - (ub - 2) / 0.8, 0.0, 1.0), hat)
        weights.append(hat * vertical * zone)
    weights.append(np.clip(1.0 - np.abs(ub) / 2.2, 0.0, 1.0) * vertical * zone)
    return weights


def _hat(u: np.ndarray, centre: float, half: float = 0.5) -> np.ndarray:
    return np.clip(1.0 - np.abs(u - centre) / half, 0.0, 1.0)


def _eye_surface(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return wrap_eyes(x, y, front_z(x, y))


def _lid_motion(rest: np.ndarray, weights: np.ndarray, sign: float, irisd: float) -> Motion:
    """Lid vertices slide by weight x amplitude x IRISD vertically and stay on the eye's surface."""

    def move(a: float) -> np.ndarray:
        moved = rest.copy()
        moved[:, 1] += sign * a * irisd * weights
        moved[:, 2] += _eye_surface(moved[:, 0], moved[:, 1]) - _eye_surface(rest[:, 0], rest[:, 1])
        return moved

    return move


def face_tables(b: FaceBuilder) -> dict[int, FaceDefTable]:
    fapu = fapu_from_feature_points({k: tuple(map(float, v)) for k, v in b.points.items()})
    skin = b.meshes["Skin"].points
    x, y, z = skin[:, 0], skin[:, 1], skin[:, 2]
    gy = b.skin_grid_y
    lower = b.skin_lower
    front = z > 0.015
    tables: dict[int, FaceDefTable] = {}

    def unit(n: int) -> float:
        return fapu.unit(fap(n).unit)

    def add(n: int, *meshes: FaceDefMesh | None) -> None:
        table = tables.setdefault(n, FaceDefTable(n))
        table.meshes.extend(m for m in meshes if m is not None)

    def linear(
        n: int,
        weights: np.ndarray,
        direction: tuple[float, float, float],
        mesh: str = "Skin",
        points: np.ndarray | None = None,
        borders: list[int] | None = None,
    ) -> FaceDefMesh | None:
        pts = skin if points is None else points
        return _linear(mesh, pts, weights, np.array(direction), unit(n), borders or [-1024, 1024])

    # --- jaw (3, 14, 15): the lower face turns about the jaw pivot / slides ---
    side = np.where((gy < Y_MOUTH) | ((gy == Y_MOUTH) & lower), -1.0, 1.0)
    w_y = smoothstep(Y_MOUTH + 0.02, Y_MOUTH - 0.012, gy)
    u = np.clip(np.abs(x) / abs(b.corners["mouth_l"]), 0.0, 1.0) ** 4
    inside_mouth = np.abs(x) < abs(b.corners["mouth_l"])
    w_jaw = np.where(inside_mouth, np.where(side < 0, 1.0 - (1.0 - w_y) * u, w_y * u), w_y)
    w_jaw = w_jaw * (1.0 - smoothstep(0.0, -0.07, z)) * (gy > -AY * 0.999)
    chin = b.points["2.1"]
    rel = chin - JAW_PIVOT
    radius, beta = np.hypot(rel[1], rel[2]), np.arctan2(rel[2], rel[1])

    max_angle = 0.40  # beyond ~23 degrees the jaw slides down instead of turning further

    def jaw_turn(a: float) -> tuple[float, float]:
        """Rotation angle and extra downward slide that lower the chin by a x MNS exactly."""
        drop = abs(a) * fapu.mns
        angle = min(
            float(np.arccos(np.clip((rel[1] - drop) / radius, -1.0, 1.0)) - beta), max_angle
        )
        turned = rel[1] * np.cos(angle) - rel[2] * np.sin(angle)
        slide = drop - (rel[1] - turned)
        return (angle, slide) if a >= 0 else (-angle, -slide)

    def jaw_motion(points: np.ndarray, weights: np.ndarray) -> Motion:
        def move(a: float) -> np.ndarray:
            angle, slide = jaw_turn(a)
            rotation = axis_rotation(np.array([1.0, 0.0, 0.0]), angle)
            turned = (points - JAW_PIVOT) @ rotation.T + JAW_PIVOT - [0.0, slide, 0.0]
            return np.asarray(points + weights[:, None] * (turned - points))

        return move

    jaw_borders = [0, 256, 512, 1024, 1536]
    jaw_index = np.nonzero(w_jaw > 0.004)[0]
    add(
        3,
        _sampled(
            "Skin",
            skin[jaw_index],
            jaw_index,
            jaw_borders,
            fapu.mns,
            jaw_motion(skin[jaw_index], w_jaw[jaw_index]),
        ),
    )
    for mesh in ("LowerTeeth", "Tongue"):
        pts = b.meshes[mesh].points
        idx = np.arange(len(pts))
        add(3, _sampled(mesh, pts, idx, jaw_borders, fapu.mns, jaw_motion(pts, np.ones(len(pts)))))
    add(
        14,
        linear(14, w_jaw, (0, 0, 1), borders=[0, 1024]),
        linear(
            14,
            np.ones(len(b.meshes["LowerTeeth"].points)),
            (0, 0, 1),
            "LowerTeeth",
            b.meshes["LowerTeeth"].points,
            [0, 1024],
        ),
        linear(
            14,
            np.ones(len(b.meshes["Tongue"].points)),
            (0, 0, 1),
            "Tongue",
            b.meshes["Tongue"].points,
            [0, 1024],
        ),
    )
    add(
        15,
        linear(15, w_jaw, (-1, 0, 0)),
        linear(
            15,
            np.ones(len(b.meshes["LowerTeeth"].points)),
            (-1, 0, 0),
            "LowerTeeth",
            b.meshes["LowerTeeth"].points,
        ),
        linear(
            15,
            np.ones(len(b.meshes["Tongue"].points)),
            (-1, 0, 0),
            "Tongue",
            b.meshes["Tongue"].points,
        ),
    )

    # --- lips: inner (4-13) and outer (51-60) contours, hats along the mouth width ---
    corner = abs(b.corners["mouth_l"])
    um = x / corner
    dy = gy - Y_MOUTH
    t_up, t_low = 0.0088, 0.0105
    up_side = side > 0
    depth = np.where(up_side, dy / t_up, -dy / t_low)
    reach = np.where(up_side, 0.016, 0.018)
    beyond = np.clip(1.0 - (np.abs(dy) - np.where(up_side, t_up, t_low)) / reach, 0.0, 1.0)
    g_in = np.where(depth <= 1.0, np.clip(1.0 - depth, 0.0, 1.0), 0.0)
    g_out = np.where(depth <= 1.0, np.clip(depth, 0.0, 1.0), beyond)
    across = np.clip(1.0 - (np.abs(um) - 1.0) / 0.7, 0.0, 1.0)
    mouth_zone = front & (np.abs(um) < 1.7)

    def lip_weight(centre: float, upper: bool, outer: bool) -> np.ndarray:
        if abs(centre) == 1.0:  # a corner: hat on the side, both lips
            hat = np.clip(1.0 - np.abs(um - centre) / 0.5, 0.0, 1.0) * np.where(
                np.abs(um) > 1.0, across, 1.0
            )
            sel = np.ones_like(um, bool)
        else:
            hat = _hat(um, centre)
            sel = up_side if upper else ~up_side
        g = g_out if outer else g_in
        return np.asarray(hat * g * sel * mouth_zone)

    inner = {
        4: (0.0, True, (0, -1, 0)),
        5: (0.0, False, (0, 1, 0)),
        8: (0.5, True, (0, -1, 0)),
        9: (-0.5, True, (0, -1, 0)),
        10: (0.5, False, (0, 1, 0)),
        11: (-0.5, False, (0, 1, 0)),
        12: (1.0, True, (0, 1, 0)),
        13: (-1.0, True, (0, 1, 0)),
        6: (1.0, True, (1, 0, 0)),
        7: (-1.0, True, (-1, 0, 0)),
    }
    for n, (centre, upper, direction) in inner.items():
        add(n, linear(n, lip_weight(centre, upper, False), direction))
        add(n + 47, linear(n + 47, lip_weight(centre, upper, True), direction))
    lip_mass_up = (g_in + g_out) * np.clip(1.0 - np.abs(um) / 1.3, 0.0, 1.0) * mouth_zone
    add(16, linear(16, lip_mass_up * ~up_side, (0, 0, 1)))
    add(17, linear(17, lip_mass_up * up_side, (0, 0, 1)))
    chin_boss = np.exp(-((x / 0.022) ** 2) - ((y + 0.079) / 0.012) ** 2) * front
    add(18, linear(18, chin_boss, (0, 1, 0)))

    # --- eyelids (19-22): follow the eyeball as they close ---
    for side_sign, eye in ((1.0, "l"), (-1.0, "r")):
        inner_x, outer_x = b.corners[f"{eye}_inner"], b.corners[f"{eye}_outer"]
        for upper, n in ((True, 19 if eye == "l" else 20), (False, 21 if eye == "l" else 22)):
            w = lid_weights(skin, gy, lower, side_sign, inner_x, outer_x, upper)
            index = np.nonzero(w > 0.004)[0]
            add(
                n,
                _sampled(
                    "Skin",
                    skin[index],
                    index,
                    [-512, 0, 256, 512, 768, 1024],
                    fapu.irisd,
                    _lid_motion(skin[index], w[index], -1.0 if upper else 1.0, fapu.irisd),
                ),
            )

    # --- eyeballs: rotation (23-26) and thrust (27-28) by FaceDefTransform, pupils (29-30) ---
    for n, (eye, axis) in {
        23: ("LEye", (0, 1, 0)),
        24: ("REye", (0, 1, 0)),
        25: ("LEye", (1, 0, 0)),
        26: ("REye", (1, 0, 0)),
    }.items():
        tables.setdefault(n, FaceDefTable(n)).transforms.append(
            FaceDefTransform(eye, TRANSFORM_ROTATION, rotation_def=np.array([*axis, 1.0]))
        )
    for n, eye in ((27, "LEye"), (28, "REye")):
        tables.setdefault(n, FaceDefTable(n)).transforms.append(
            FaceDefTransform(eye, TRANSFORM_TRANSLATION, translation_def=np.array([0.0, 0.0, 1.0]))
        )
    for n, mesh in ((29, "LEyeball"), (30, "REyeball")):
        pts = b.meshes[mesh].points
        centre = pts[0] - [0, 0, EYE_R]
        polar = np.arccos(np.clip((pts[:, 2] - centre[2]) / EYE_R, -1, 1))
        pupil = np.arcsin(0.0021 / EYE_R)
        ring = (polar > 1e-6) & (polar < pupil * 1.01 + 1e-9) | (np.abs(polar - pupil) < 1e-6)
        radial = pts - centre
        tangent = radial * 0
        tangent[:, :2] = radial[:, :2] / np.maximum(
            np.linalg.norm(radial[:, :2], axis=1, keepdims=True), 1e-9
        )
        weights = np.where(ring, polar / pupil, 0.0)
        index = np.nonzero(weights > 0)[0]
        direction = tangent[index] * 0.5
        add(
            n,
            _sampled(
                mesh,
                pts[index],
                index,
                [-1024, 0, 1024],
                fapu.irisd,
                _pupil_motion(pts[index], direction * weights[index][:, None], fapu.irisd),
            ),
        )

    # --- eyebrows (31-38): the skin above the eye and the brow ribbons ---
    for side_sign, first, ribbon in ((1.0, 31, "LBrow"), (-1.0, 32, "RBrow")):
        brow = b.meshes[ribbon].points
        on_skin = _brow_weights(x, y, gy, lower, front, side_sign)
        flags = np.zeros(len(brow), bool)
        on_brow = _brow_weights(brow[:, 0], brow[:, 1], brow[:, 1], flags, ~flags, side_sign)
        for k, n in enumerate((first, first + 2, first + 4, first + 6)):
            way = (-side_sign, 0.0, 0.0) if k == 3 else (0.0, 1.0, 0.0)
            add(n, linear(n, on_skin[k], way), linear(n, on_brow[k], way, ribbon, brow))

    # --- cheeks (39-42) ---
    for side_sign, puff, lift in ((1.0, 39, 41), (-1.0, 40, 42)):
        w = (
            np.exp(-(((x * side_sign - 0.045) / 0.016) ** 2) - ((y + 0.026) / 0.018) ** 2)
            * front
            * (x * side_sign > 0)
        )
        add(puff, linear(puff, w, (side_sign, 0, 0.3)))
        wl = (
            np.exp(-(((x * side_sign - 0.046) / 0.017) ** 2) - ((y + 0.004) / 0.016) ** 2)
            * front
            * (x * side_sign > 0)
        )
        add(lift, linear(lift, wl, (0, 1, 0), borders=[0, 1024]))

    # --- tongue (43-47) ---
    tongue = b.meshes["Tongue"].points
    tip = b.points["6.1"]
    along = np.clip((tongue[:, 2] - (tip[2] - 0.048)) / 0.048, 0.0, 1.0)
    tip_w = along**2
    add(43, linear(43, tip_w, (-1, 0, 0), "Tongue", tongue))
    add(44, linear(44, tip_w, (0, 1, 0), "Tongue", tongue))
    add(45, linear(45, tip_w, (0, 0, 1), "Tongue", tongue))
    body_w = np.exp(-(((tongue[:, 2] - (tip[2] - 0.022)) / 0.014) ** 2))
    add(46, linear(46, body_w, (0, 1, 0), "Tongue", tongue))
    centre_x = tongue[:, 0]
    roll_index = np.arange(len(tongue))
    add(
        47,
        _sampled(
            "Tongue",
            tongue,
            roll_index,
            [0, 100000, 200000],
            1e-5,
            lambda a: (
                tongue
                + np.stack(
                    [
                        np.zeros(len(tongue)),
                        np.abs(centre_x) * np.sin(a * 1e-5),
                        np.zeros(len(tongue)),
                    ],
                    -1,
                )
            ),
        ),
    )

    # --- head rotation (48-50) about 7.1 ---
    for n, axis in ((48, (1, 0, 0)), (49, (0, 1, 0)), (50, (0, 0, 1))):
        tables.setdefault(n, FaceDefTable(n)).transforms.append(
            FaceDefTransform("Head", TRANSFORM_ROTATION, rotation_def=np.array([*axis, 1.0]))
        )

    # --- nose (61-64) ---
    for side_sign, n in ((1.0, 61), (-1.0, 62)):
        w = (
            np.exp(-(((x * side_sign - 0.0125) / 0.006) ** 2) - ((y + 0.021) / 0.008) ** 2)
            * front
            * (x * side_sign > 0)
        )
        add(n, linear(n, w, (side_sign, 0, 0)))
    tip_w = np.exp(-((x / 0.011) ** 2) - ((y - NOSE_TIP) / 0.010) ** 2) * front * (z > 0.07)
    add(63, linear(63, tip_w, (0, 1, 0)))
    add(64, linear(64, tip_w, (-1, 0, 0)))

    # --- ears (65-68) ---
    for side_sign, mesh, raise_n, pull_n in ((1.0, "LEar", 65, 67), (-1.0, "REar", 66, 68)):
        pts = b.meshes[mesh].points
        ones = np.ones(len(pts))
        add(raise_n, linear(raise_n, ones, (0, 1, 0), mesh, pts))
        add(pull_n, linear(pull_n, ones, (side_sign, 0, 0), mesh, pts))
    return {n: t for n, t in sorted(tables.items()) if t.meshes or t.transforms}
