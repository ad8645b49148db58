"""The default face's meshes (skin, brows, eyeballs, ears, teeth, tongue, mouth cavity,
neck) and where its MPEG-4 feature points lie on them."""

from __future__ import annotations

import numpy as np

from mp4fba.compositor.avatar_proportions import (
    AX,
    AZ,
    BROW,
    EYE_HALF_WIDTH,
    EYE_R,
    HAIR,
    IRIS,
    IRIS_R,
    LIPS,
    MOUTH,
    NOSE_BOTTOM,
    NOSE_TIP,
    PUPIL,
    SCLERA,
    SKIN,
    SPINE_TOP,
    TEETH,
    TONGUE,
    X_EYE,
    X_MOUTH,
    Y_EYE,
    Y_MOUTH,
)
from mp4fba.compositor.face_skin import SkinGrid, eye_center, front_z, lid_weights, wrap_eyes
from mp4fba.compositor.model import Mesh
from mp4fba.compositor.shapes import (
    capsule,
    curved_band,
    ellipsoid,
    grid_triangles,
    orient_outward,
    smoothstep,
    solid_mesh,
)


class FaceBuilder:
    """Builds the meshes, feature points and FaceDefTables of the default face."""

    def __init__(self) -> None:
        self.skin = SkinGrid()
        self.corners: dict[str, float] = {}
        self._cut_features()
        self.skin_points = self.skin.with_poles()
        self.skin_tris = self.skin.triangles()
        self.skin_lower = np.append(self.skin.lower_side, [True, False])
        self.skin_grid_y = np.append(self.skin.grid_y, [-1.0, 1.0])
        self.hair = np.append(self.skin.hair, [0.0, 1.0])
        self.meshes: dict[str, Mesh] = {}
        self.bindings: dict[str, tuple[str, int]] = {}
        self.points: dict[str, np.ndarray] = {}

    # -- geometry ---------------------------------------------------------------------------
    def _cut_features(self) -> None:
        skin = self.skin
        row = skin.row_eye
        for side, name in ((1.0, "l"), (-1.0, "r")):
            inner = skin.column_near(row, side * (X_EYE - EYE_HALF_WIDTH))
            outer = skin.column_near(row, side * (X_EYE + EYE_HALF_WIDTH))
            first, last = sorted((inner, outer))
            skin.cut(row, first, last)
            self.corners[f"{name}_inner"] = float(skin.points[skin.index(row, inner), 0])
            self.corners[f"{name}_outer"] = float(skin.points[skin.index(row, outer), 0])
        row = skin.row_mouth
        left = skin.column_near(row, X_MOUTH)
        right = skin.column_near(row, -X_MOUTH)
        first, last = sorted((left, right))
        skin.cut(row, first, last)
        self.corners["mouth_l"] = float(skin.points[skin.index(row, left), 0])
        self.corners["mouth_r"] = float(skin.points[skin.index(row, right), 0])
        self.mouth_cols = (left, right)
        # open the eyes: lids move off the cut line by the almond profile
        p = skin.points
        for sign, name in ((1.0, "l"), (-1.0, "r")):
            x_in, x_out = self.corners[f"{name}_inner"], self.corners[f"{name}_outer"]
            up = lid_weights(p, skin.grid_y, skin.lower_side, sign, x_in, x_out, True)
            low = lid_weights(p, skin.grid_y, skin.lower_side, sign, x_in, x_out, False)
            p[:, 1] += IRIS_R * (up - low)
        front = p[:, 2] > 0
        p[:, 2] = np.where(front, wrap_eyes(p[:, 0], p[:, 1], p[:, 2]), p[:, 2])

    def _brow_ribbon(self, side: float, samples: int = 26) -> tuple[np.ndarray, np.ndarray]:
        """An arched strip lying just on the skin above one eye."""
        ax = np.linspace(0.0145, 0.0555, samples)
        arch = np.clip(1.0 - ((ax - 0.033) / 0.022) ** 2, 0.0, None)
        centre = Y_EYE + 0.0195 + 0.0045 * arch
        thick = (
            0.0034
            * (1.0 - 0.6 * smoothstep(0.034, 0.0555, ax))
            * (0.75 + 0.25 * np.sqrt(arch + 0.2))
        )
        rows = [centre - thick, centre - 0.2 * thick, centre + thick]
        xy = np.array([(side * x, y) for row in rows for x, y in zip(ax, row)])
        skin = self.skin_points
        front = np.nonzero(skin[:, 2] > 0.03)[0]
        z = np.empty(len(xy))
        for i, (x, y) in enumerate(xy):
            d = (skin[front, 0] - x) ** 2 + (skin[front, 1] - y) ** 2
            near = front[np.argsort(d)[:3]]
            z[i] = skin[near, 2].mean() + 0.0007
        points = np.column_stack([xy, z])
        tris = grid_triangles(len(rows), samples, False)
        inside = points.mean(axis=0) - [0.0, 0.0, 0.05]
        return points, orient_outward(points, tris, inside)

    def _skin_colors(self) -> np.ndarray:
        p = self.skin_points
        x, y = p[:, 0], p[:, 1]
        ax = np.abs(x)
        colors = np.tile(np.array(SKIN, np.float32), (len(p), 1))
        front = p[:, 2] > 0.02
        # lips: red between the vermilion borders
        half = np.clip(1.0 - (x / (X_MOUTH + 0.002)) ** 2, 0.0, None) ** 0.45
        t_up = 0.0088 * half * (1.0 - 0.18 * np.exp(-((x / 0.0035) ** 2)))
        t_low = 0.0105 * half
        dy = self.skin_grid_y - Y_MOUTH
        lip = (
            front
            & (((dy >= 0) & (dy <= t_up)) | ((dy <= 0) & (-dy <= t_low)))
            & (ax < X_MOUTH + 0.003)
        )
        colors[lip] = LIPS
        # brows: a dark arched band
        arch = np.clip(1.0 - ((ax - 0.033) / 0.022) ** 2, 0.0, None)
        centre = Y_EYE + 0.0195 + 0.0045 * arch
        thick = 0.0030 * (1.0 - 0.5 * smoothstep(0.035, 0.054, ax))
        brow = front & (ax > 0.014) & (ax < 0.055) & (np.abs(y - centre) < thick)
        colors[brow] = np.array(SKIN) * 0.82 + np.array(BROW) * 0.18  # shade under the ribbon
        # the upper lid edges: a dark line that outlines the eyes
        for row, first, last in self.skin.cuts:
            if row == self.skin.row_eye:
                edge = [self.skin.index(row, c) for c in range(first + 1, last)]
                colors[edge] = (0.30, 0.19, 0.15)
        # nostrils
        nostril = (
            front
            & (
                np.exp(
                    -(((ax - 0.0065) / 0.0032) ** 2) - ((y - NOSE_BOTTOM - 0.0015) / 0.0018) ** 2
                )
                > 0.5
            )
            & (p[:, 2] > 0.09)
        )
        colors[nostril] = (0.45, 0.25, 0.22)
        # soft blush on the cheeks
        blush = np.exp(-(((ax - 0.042) / 0.014) ** 2) - ((y + 0.014) / 0.012) ** 2) * front
        colors = colors * (1 - 0.18 * blush[:, None]) + 0.18 * blush[:, None] * np.array(
            [0.92, 0.55, 0.5]
        )
        hair = self.hair[:, None]
        return np.asarray((colors * (1 - hair) + hair * np.array(HAIR)).astype(np.float32))

    def build_meshes(self) -> None:
        self.meshes["Skin"] = Mesh(
            "Skin", self.skin_points, self.skin_tris, self._skin_colors(), "Head"
        )
        for side, name in ((1.0, "LBrow"), (-1.0, "RBrow")):
            points, tris = self._brow_ribbon(side)
            self.meshes[name] = solid_mesh(name, points, tris, BROW, "Head")
        for side, name in ((1.0, "L"), (-1.0, "R")):
            points, tris, colors = _eyeball(eye_center(side))
            self.meshes[f"{name}Eyeball"] = Mesh(
                f"{name}Eyeball", points, tris, colors, f"{name}Eye"
            )
            ear_points, ear_tris = ellipsoid(
                np.array([side * (AX + 0.003), 0.0, -0.010]),
                np.array([0.0065, 0.029, 0.016]),
                18,
                12,
            )
            self.meshes[f"{name}Ear"] = solid_mesh(
                f"{name}Ear", ear_points, ear_tris, (0.90, 0.68, 0.58), "Head"
            )
        teeth_z = front_z(np.array(0.0), np.array(Y_MOUTH)) - 0.0075
        for name, low, high in (
            ("UpperTeeth", Y_MOUTH - 0.0004, Y_MOUTH + 0.0075),
            ("LowerTeeth", Y_MOUTH - 0.0075, Y_MOUTH - 0.0004),
        ):
            points, tris = curved_band(0.027, float(teeth_z) - 0.027, 1.05, low, high, 0.004, 28)
            self.meshes[name] = solid_mesh(name, points, tris, TEETH, "Head")
        tongue_points, tongue_tris = ellipsoid(
            np.array([0.0, Y_MOUTH - 0.0078, float(teeth_z) - 0.027]),
            np.array([0.0155, 0.0042, 0.023]),
            20,
            12,
        )
        self.meshes["Tongue"] = solid_mesh("Tongue", tongue_points, tongue_tris, TONGUE, "Head")
        cavity_points, cavity_tris = ellipsoid(
            np.array([0.0, Y_MOUTH - 0.007, float(teeth_z) - 0.045]),
            np.array([0.032, 0.024, 0.036]),
            20,
            14,
        )
        self.meshes["MouthCavity"] = solid_mesh(
            "MouthCavity", cavity_points, cavity_tris, MOUTH, "Head"
        )
        neck_points, neck_tris = capsule(
            SPINE_TOP + [0, 0.035, -0.004], SPINE_TOP + [0, -0.075, -0.004], 0.050, 0.054, 24, 4
        )
        self.meshes["Neck"] = solid_mesh(
            "Neck", neck_points, neck_tris, np.array(SKIN, np.float32) * 0.97, ""
        )

    # -- feature points -----------------------------------------------------------------------
    def bind(self, name: str, mesh: str, index: int) -> None:
        self.bindings[name] = (mesh, int(index))
        self.points[name] = self.meshes[mesh].points[index].copy()

    def skin_near(self, x: float, y: float, lower: bool | None = None) -> int:
        p = self.skin_points
        score = (p[:, 0] - x) ** 2 + (p[:, 1] - y) ** 2 + (p[:, 2] < 0.02) * 1.0
        if lower is not None:
            score = score + (self.skin_lower != lower) * 1.0
        return int(np.argmin(score))

    def feature_points(self) -> None:
        skin = self.skin
        row_m, row_e = skin.row_mouth, skin.row_eye
        c0 = skin.column_near(row_m, 0.0)
        mouth_mid_up = skin.index(row_m, c0)
        left, right = self.mouth_cols
        half_l = skin.column_near(row_m, self.corners["mouth_l"] / 2)
        half_r = skin.column_near(row_m, self.corners["mouth_r"] / 2)
        bind = self.bind
        bind("2.2", "Skin", mouth_mid_up)
        bind("2.3", "Skin", skin.copy_of[mouth_mid_up])
        bind("2.4", "Skin", skin.index(row_m, left))
        bind("2.5", "Skin", skin.index(row_m, right))
        bind("2.6", "Skin", skin.index(row_m, half_l))
        bind("2.7", "Skin", skin.index(row_m, half_r))
        bind("2.8", "Skin", skin.copy_of[skin.index(row_m, half_l)])
        bind("2.9", "Skin", skin.copy_of[skin.index(row_m, half_r)])
        for name, x, y in (
            ("2.1", 0.0, -0.093),
            ("2.10", 0.0, -0.079),
            ("2.11", 0.018, -0.084),
            ("2.12", -0.018, -0.084),
            ("2.13", 0.058, -0.058),
            ("2.14", -0.058, -0.058),
        ):
            bind(name, "Skin", self.skin_near(x, y))
        for side, eye, corner_in, corner_out in (
            (1.0, "l", "3.11", "3.7"),
            (-1.0, "r", "3.8", "3.12"),
        ):
            c = skin.column_near(row_e, side * X_EYE)
            top = skin.index(row_e, c)
            n = 1 if side > 0 else 2
            bind(f"3.{n}", "Skin", top)
            bind(f"3.{n + 2}", "Skin", skin.copy_of[top])
            inner = skin.column_near(row_e, self.corners[f"{eye}_inner"])
            outer = skin.column_near(row_e, self.corners[f"{eye}_outer"])
            bind(corner_in, "Skin", skin.index(row_e, inner))
            bind(corner_out, "Skin", skin.index(row_e, outer))
            bind(f"3.{n + 8}", "Skin", self.skin_near(side * X_EYE, Y_EYE - IRIS_R - 0.0045))
            bind(f"3.{n + 12}", "Skin", self.skin_near(side * X_EYE, Y_EYE + IRIS_R + 0.0055))
            bind(f"3.{n + 4}", f"{'L' if side > 0 else 'R'}Eyeball", 0)
        for name, x, y in (
            ("4.1", 0.016, 0.0385),
            ("4.2", -0.016, 0.0385),
            ("4.3", 0.033, 0.040),
            ("4.4", -0.033, 0.040),
            ("4.5", 0.052, 0.0365),
            ("4.6", -0.052, 0.0365),
            ("5.1", 0.045, -0.026),
            ("5.2", -0.045, -0.026),
            ("5.3", 0.050, 0.0),
            ("5.4", -0.050, 0.0),
            ("9.1", 0.0135, -0.021),
            ("9.2", -0.0135, -0.021),
            ("9.3", 0.0, NOSE_TIP),
            ("9.4", -0.009, -0.0255),
            ("9.5", 0.009, -0.0255),
            ("9.6", -0.0065, 0.012),
            ("9.7", 0.0065, 0.012),
            ("9.12", 0.0, -0.001),
            ("9.13", 0.0085, -0.004),
            ("9.14", -0.0085, -0.004),
            ("9.15", 0.0, NOSE_BOTTOM),
            ("11.1", 0.0, 0.061),
            ("11.2", -0.045, 0.052),
            ("11.3", 0.045, 0.052),
        ):
            bind(name, "Skin", self.skin_near(x, y))
        # outer lip contour: the vermilion border
        for name, x, up in (
            ("8.1", 0.0, True),
            ("8.2", 0.0, False),
            ("8.5", self.corners["mouth_l"] / 2, True),
            ("8.6", self.corners["mouth_r"] / 2, True),
            ("8.7", self.corners["mouth_l"] / 2, False),
            ("8.8", self.corners["mouth_r"] / 2, False),
            ("8.9", -0.0055, True),
            ("8.10", 0.0055, True),
        ):
            half = max(1.0 - (x / (X_MOUTH + 0.002)) ** 2, 0.0) ** 0.45
            t = (
                (0.0088 * half * (1.0 - 0.18 * np.exp(-((x / 0.0035) ** 2))))
                if up
                else -0.0105 * half
            )
            bind(name, "Skin", self.skin_near(x, Y_MOUTH + t))
        bind(
            "8.3",
            "Skin",
            skin.index(row_m, skin.column_near(row_m, self.corners["mouth_l"] + 0.002)),
        )
        bind(
            "8.4",
            "Skin",
            skin.index(row_m, skin.column_near(row_m, self.corners["mouth_r"] - 0.002)),
        )
        p = self.skin_points
        bind("11.5", "Skin", len(p) - 1)
        bind("11.6", "Skin", int(np.argmin(np.sum((p - [0.0, 0.0, -AZ]) ** 2, axis=1))))
        self.points["11.4"] = p[-1] - [0.0, 0.007, 0.0]
        # teeth and tongue
        for name, mesh, pick in (
            ("9.8", "UpperTeeth", "top"),
            ("9.10", "UpperTeeth", "bottom"),
            ("9.11", "LowerTeeth", "top"),
            ("9.9", "LowerTeeth", "bottom"),
        ):
            q = self.meshes[mesh].points
            score = -q[:, 2] * 10 + (q[:, 1] if pick == "top" else -q[:, 1]) * -1
            bind(name, mesh, int(np.argmin(score)))
        q = self.meshes["Tongue"].points
        bind("6.1", "Tongue", int(np.argmax(q[:, 2])))
        bind("6.2", "Tongue", int(np.argmax(q[:, 1])))
        bind("6.3", "Tongue", int(np.argmax(q[:, 0])))
        bind("6.4", "Tongue", int(np.argmin(q[:, 0])))
        for name, n in (("LEar", 0), ("REar", 1)):
            q = self.meshes[name].points
            bind(f"10.{1 + n}", name, int(np.argmax(q[:, 1])))
            bind(f"10.{3 + n}", name, int(np.argmin(q[:, 2])))
            bind(f"10.{5 + n}", name, int(np.argmin(q[:, 1])))
            near = np.abs(q[:, 0]) < np.abs(q[:, 0]).min() + 0.002
            bind(f"10.{7 + n}", name, int(np.argmin(np.where(near, q[:, 1], 9))))
            bind(f"10.{9 + n}", name, int(np.argmax(np.where(near, q[:, 1], -9))))
        self.points["7.1"] = SPINE_TOP.copy()


def _eyeball(centre: np.ndarray, around: int = 36) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A UV sphere around +z (vertex 0 = the pupil centre), with crisp pupil and iris rings."""
    pupil = np.arcsin(0.0021 / EYE_R)
    iris = np.arcsin(IRIS_R / EYE_R)
    alphas = np.concatenate(
        [
            [pupil * 0.5, pupil, pupil, (pupil + iris) / 2, iris, iris],
            np.linspace(iris + 0.12, np.pi - 0.15, 12),
        ]
    )
    colors_ring = [PUPIL, PUPIL, IRIS, IRIS, IRIS, SCLERA] + [SCLERA] * 12
    angles = np.linspace(0, 2 * np.pi, around, endpoint=False)
    rings = [
        np.stack(
            [np.sin(a) * np.cos(angles), np.sin(a) * np.sin(angles), np.full(around, np.cos(a))], -1
        )
        for a in alphas
    ]
    points = np.concatenate([[[0, 0, 1.0]], *rings, [[0, 0, -1.0]]]) * EYE_R + centre
    colors = np.concatenate([[PUPIL], *[np.tile(c, (around, 1)) for c in colors_ring], [SCLERA]])
    tris = grid_triangles(len(alphas), around, True) + 1
    first = np.stack(
        [np.zeros(around, int), np.arange(around) + 1, (np.arange(around) + 1) % around + 1], -1
    )
    last_start = 1 + (len(alphas) - 1) * around
    last = np.stack(
        [
            np.full(around, len(points) - 1),
            (np.arange(around) + 1) % around + last_start,
            last_start + np.arange(around),
        ],
        -1,
    )
    tris = orient_outward(points, np.concatenate([first, tris, last]), centre)
    return points, tris, colors.astype(np.float32)
