"""The default face's skin: one closed lon/lat surface shaped by a height field over the
face, cut open along the mouth line and the two eye lines (the cut edges are the inner lip
and eyelid contours), and the eyelid weights that open the eyes."""

from __future__ import annotations

import numpy as np

from mp4fba.compositor.avatar_proportions import (
    AX,
    AY,
    AZ,
    EYE_R,
    IRIS_R,
    LID,
    NOSE_BOTTOM,
    NOSE_TIP,
    X_EYE,
    Y_EYE,
    Y_MOUTH,
)
from mp4fba.compositor.shapes import (
    bump,
    grid_triangles,
    orient_outward,
    smoothstep,
)


def _x_scale(y: np.ndarray) -> np.ndarray:
    """The jaw is narrower than the cranium."""
    return 1.0 - 0.2 * smoothstep(-0.01, -0.10, y)


def _chin_forward(y: np.ndarray) -> np.ndarray:
    """The lower face comes forward of the cranium's ellipsoid."""
    return 1.0 + 0.30 * smoothstep(-0.02, -0.095, y)


def _nose(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    top = 0.022
    s_up = np.clip((top - y) / (top - NOSE_TIP), 0.0, 1.0)
    s_down = np.clip((NOSE_TIP - y) / (NOSE_TIP - (NOSE_BOTTOM - 0.003)), 0.0, 1.0)
    height = np.where(y >= NOSE_TIP, 0.0025 + 0.0175 * s_up**1.8, 0.020 * (1.0 - s_down**2))
    height = np.where(y > top, 0.0025 * np.exp(-(((y - top) / 0.006) ** 2)), height)
    width = np.where(y >= NOSE_TIP, 0.0062 + 0.0035 * s_up, 0.0097 + 0.002 * s_down)
    ridge = height * np.exp(-(np.abs(x / width) ** 2.4))
    wings = 0.0075 * np.exp(-(((np.abs(x) - 0.0125) / 0.0055) ** 2) - ((y + 0.0215) / 0.0058) ** 2)
    return np.asarray(np.maximum(ridge, wings))


def _relief(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Offsets along z that shape the face on the ellipsoid."""
    ax = np.abs(x)
    socket = -0.0075 * np.exp(-(((ax - X_EYE) / 0.017) ** 2) - ((y - Y_EYE) / 0.013) ** 2)
    brow_ridge = 0.0042 * bump(y, Y_EYE + 0.019, 0.008) * np.exp(-((x / 0.055) ** 6))
    cheek = 0.0070 * np.exp(-(((ax - 0.040) / 0.017) ** 2) - ((y + 0.012) / 0.016) ** 2)
    philtrum = 0.0030 * np.exp(-((x / 0.015) ** 2)) * bump(y, -0.037, 0.008)
    upper_lip = 0.0055 * np.exp(-((x / 0.021) ** 4)) * bump(y, Y_MOUTH + 0.004, 0.0045)
    lower_lip = 0.0065 * np.exp(-((x / 0.019) ** 4)) * bump(y, Y_MOUTH - 0.0055, 0.005)
    sulcus = -0.0022 * np.exp(-((x / 0.02) ** 2)) * bump(y, -0.064, 0.005)
    chin = 0.0060 * np.exp(-((x / 0.018) ** 2)) * bump(y, -0.079, 0.009)
    relief = socket + brow_ridge + cheek + philtrum + upper_lip + lower_lip + sulcus + chin
    return np.asarray(relief + _nose(x, y))


def front_z(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """z of the front of the skin at (x, y) (a height field over the face)."""
    base = np.sqrt(np.clip(1.0 - (x / (AX * _x_scale(y))) ** 2 - (y / AY) ** 2, 0.0, None))
    return np.asarray(AZ * base * _chin_forward(y) + _relief(x, y))


def eye_center(side: float) -> np.ndarray:
    front = float(
        front_z(np.array(side * X_EYE), np.array(Y_EYE))
        - _relief(np.array(side * X_EYE), np.array(Y_EYE))
    )
    return np.array([side * X_EYE, Y_EYE, front - 0.0035 - EYE_R])


def wrap_eyes(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Push skin out over the eyeballs: lids lie on a sphere a little larger than the eye."""
    for side in (1.0, -1.0):
        centre = eye_center(side)
        r2 = (x - centre[0]) ** 2 + (y - centre[1]) ** 2
        cover = centre[2] + np.sqrt(np.clip((EYE_R + LID) ** 2 - r2, 0.0, None))
        z = np.where(r2 < (EYE_R + LID) ** 2, np.maximum(z, cover), z)
    return z


def _angles_with(values: np.ndarray, exact: list[float]) -> np.ndarray:
    """`values` (sorted) with the nearest entry replaced by each exact value."""
    result = values.copy()
    for value in exact:
        result[np.argmin(np.abs(result - value))] = value
    return np.sort(result)


class SkinGrid:
    """The skin grid: positions, cut bookkeeping and the neutral eye opening."""

    def __init__(self, cols: int = 144) -> None:
        phi_eye, phi_mouth = np.arcsin(Y_EYE / AY), np.arcsin(Y_MOUTH / AY)
        lat = np.concatenate(
            [
                np.linspace(-np.pi / 2 + 0.07, -1.16, 8, endpoint=False),
                np.arange(-1.16, 0.56, 0.0165),
                np.linspace(0.56, np.pi / 2 - 0.05, 15),
            ]
        )
        self.lat = _angles_with(lat, [phi_eye, phi_mouth])
        s = np.linspace(-1.0, 1.0, cols, endpoint=False)
        lon = np.pi * (0.5 * s + 0.5 * s**3)
        theta_eye = float(np.arcsin(X_EYE / (AX * np.cos(phi_eye))))
        self.lon = _angles_with(lon, [0.0, theta_eye, -theta_eye])
        self.rows, self.cols = len(self.lat), cols
        phi, theta = np.meshgrid(self.lat, self.lon, indexing="ij")
        y = AY * np.sin(phi)
        x = AX * _x_scale(y) * np.cos(phi) * np.sin(theta)
        dz = np.cos(phi) * np.cos(theta)
        front = np.clip(dz, 0.0, 1.0) ** 3
        z = AZ * dz * np.where(dz > 0, _chin_forward(y), 1.0) + front * _relief(x, y)
        self.grid_y = y.reshape(-1).copy()
        self.points = np.stack([x, y, z], -1).reshape(-1, 3)
        self.row_eye = int(np.argmin(np.abs(self.lat - phi_eye)))
        self.row_mouth = int(np.argmin(np.abs(self.lat - phi_mouth)))
        self._hair()
        self.cuts: list[
            tuple[int, int, int]
        ] = []  # (row, first column, last column) exclusive ends
        self.copy_of: dict[int, int] = {}
        self.lower_side = np.zeros(len(self.points), bool)

    def index(self, row: int, col: int) -> int:
        return row * self.cols + col % self.cols

    def column_near(self, row: int, x: float) -> int:
        xs = self.points[row * self.cols : (row + 1) * self.cols, 0]
        zs = self.points[row * self.cols : (row + 1) * self.cols, 2]
        return int(np.argmin(np.abs(xs - x) + (zs < 0) * 10.0))

    def _hair(self) -> None:
        p = self.points
        theta = np.arctan2(p[:, 0], p[:, 2])
        a = np.abs(theta)
        hairline = 0.060 - 0.032 * smoothstep(0.45, 1.45, a) - 0.07 * smoothstep(1.75, 2.8, a)
        self.hair = smoothstep(hairline - 0.002, hairline + 0.004, p[:, 1])
        radius = np.linalg.norm(p, axis=1)
        self.points = p * (1.0 + 0.007 * self.hair / radius)[:, None]

    def cut(self, row: int, first: int, last: int) -> None:
        """Split row `row` between corner columns `first` and `last`: new vertices below the cut."""
        self.cuts.append((row, first, last))
        for col in range(first + 1, last):
            original = self.index(row, col)
            self.copy_of[original] = len(self.points)
            self.points = np.vstack([self.points, self.points[original]])
            self.grid_y = np.append(self.grid_y, self.grid_y[original])
            self.hair = np.append(self.hair, self.hair[original])
        self.lower_side = np.zeros(len(self.points), bool)
        self.lower_side[list(self.copy_of.values())] = True

    def triangles(self) -> np.ndarray:
        tris = grid_triangles(self.rows, self.cols, True)
        cut_rows = {}
        for row, first, last in self.cuts:
            for col in range(first + 1, last):
                cut_rows[self.index(row, col)] = self.copy_of[self.index(row, col)]
        # a quad between rows j and j+1 sees row j+1 from below: use the copies there
        upper = tris // self.cols
        quad_bottom = upper.min(axis=1, keepdims=True)
        from_below = upper > quad_bottom
        remap = np.vectorize(lambda v: cut_rows.get(v, v))
        tris = np.where(from_below, remap(tris), tris)
        bottom_pole = len(self.points)
        top_pole = bottom_pole + 1
        c = np.arange(self.cols)
        bottom = np.stack([np.full(self.cols, bottom_pole), (c + 1) % self.cols, c], -1)
        t0 = (self.rows - 1) * self.cols
        top = np.stack([np.full(self.cols, top_pole), t0 + c, t0 + (c + 1) % self.cols], -1)
        fans = orient_outward(self.with_poles(), np.concatenate([bottom, top]), np.zeros(3))
        return np.concatenate([fans[: self.cols], tris, fans[self.cols :]])

    def with_poles(self) -> np.ndarray:
        bottom = np.array([[0.0, AY * np.sin(self.lat[0]) - 0.002, 0.0]])
        top = np.array([[0.0, AY + 0.007, 0.0]])
        return np.vstack([self.points, bottom, top])


def _eye_profile(x: np.ndarray, side: float, inner: float, outer: float) -> np.ndarray:
    """Half-height of the neutral eye opening at x: IRIS_R at the pupil, 0 at the corners."""
    centre = side * X_EYE
    span = np.where((x - centre) * side >= 0, outer - centre, inner - centre)
    u = np.clip((x - centre) / span, 0.0, 1.0)
    return IRIS_R * (1.0 - u**2) ** 0.5


L_UP, L_LOW = 0.014, 0.011


def lid_weights(
    points: np.ndarray,
    grid_y: np.ndarray,
    lower_side: np.ndarray,
    side: float,
    inner: float,
    outer: float,
    upper: bool,
) -> np.ndarray:
    """How much each skin vertex follows the lid edge (1 at the edge, falling off away from it)."""
    p = points
    lo, hi = sorted((inner, outer))
    in_span = (p[:, 0] > lo) & (p[:, 0] < hi) & (p[:, 2] > 0)
    d = grid_y - Y_EYE
    if upper:
        w = np.clip(1.0 - d / L_UP, 0.0, 1.0) * ((d > 0) | ((d == 0) & ~lower_side))
    else:
        w = np.clip(1.0 + d / L_LOW, 0.0, 1.0) * ((d < 0) | ((d == 0) & lower_side))
    return np.asarray(w * in_span * _eye_profile(p[:, 0], side, inner, outer) / IRIS_R)
