"""Small mesh builders for the default avatar: grids, ellipsoids, capsules, curved bands."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mp4fba.compositor.model import Mesh


def smoothstep(edge0: float | np.ndarray, edge1: float | np.ndarray, x: np.ndarray) -> np.ndarray:
    """0 below edge0, 1 above edge1 (either order), cubic in between."""
    t = np.clip((np.asarray(x, float) - edge0) / (edge1 - edge0), 0.0, 1.0)
    return np.asarray(t * t * (3.0 - 2.0 * t))


def bump(x: np.ndarray, center: float, width: float) -> np.ndarray:
    """A Gaussian bump of height 1 at `center`."""
    return np.exp(-(((np.asarray(x, float) - center) / width) ** 2))


def grid_triangles(rows: int, cols: int, wrap: bool) -> np.ndarray:
    """Two triangles per quad of a rows x cols vertex grid (row-major), columns may wrap."""
    last = cols if wrap else cols - 1
    j, i = np.meshgrid(np.arange(rows - 1), np.arange(last), indexing="ij")
    a = j * cols + i
    b = j * cols + (i + 1) % cols
    c = a + cols
    d = b + cols
    return np.concatenate(
        [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    )


def closed_tube_triangles(n_rings: int, around: int, *, first_reversed: bool) -> np.ndarray:
    """Triangles of `n_rings` rings of `around` points (indices 1..) closed by a fan to a pole
    point at index 0 and one to a pole after the last ring; `first_reversed` winds the first
    fan the other way."""
    ring = np.arange(around) + 1
    following = (np.arange(around) + 1) % around + 1
    first = np.stack(
        [np.zeros(around, int), *((following, ring) if first_reversed else (ring, following))], -1
    )
    last_start = 1 + (n_rings - 1) * around
    last = np.stack(
        [
            np.full(around, 1 + n_rings * around),
            last_start + np.arange(around),
            last_start + (np.arange(around) + 1) % around,
        ],
        -1,
    )
    return np.concatenate([first, grid_triangles(n_rings, around, True) + 1, last])


def ellipsoid(
    center: np.ndarray, radii: np.ndarray, lon: int = 24, lat: int = 16
) -> tuple[np.ndarray, np.ndarray]:
    """An ellipsoid as a closed mesh (poles on the y axis): points and outward triangles."""
    phi = np.linspace(-np.pi / 2, np.pi / 2, lat + 1)[1:-1]
    theta = np.linspace(0, 2 * np.pi, lon, endpoint=False)
    p, t = np.meshgrid(phi, theta, indexing="ij")
    ring = np.stack([np.cos(p) * np.sin(t), np.sin(p), np.cos(p) * np.cos(t)], -1).reshape(-1, 3)
    points = np.concatenate([[[0, -1, 0]], ring, [[0, 1, 0]]]) * radii + center
    tris = grid_triangles(lat - 1, lon, True) + 1
    bottom = np.stack([np.zeros(lon, int), (np.arange(lon) + 1) % lon + 1, np.arange(lon) + 1], -1)
    top_start = 1 + (lat - 2) * lon
    top = np.stack(
        [
            np.full(lon, len(points) - 1),
            top_start + np.arange(lon),
            top_start + (np.arange(lon) + 1) % lon,
        ],
        -1,
    )
    return points, orient_outward(
        points, np.concatenate([bottom, tris, top]), np.asarray(center, float)
    )


def orient_outward(points: np.ndarray, tris: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Flip triangles whose normal points towards `inside`."""
    a, b, c = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    normal = np.cross(b - a, c - a)
    flip = np.einsum("ij,ij->i", normal, (a + b + c) / 3 - inside) < 0
    result = tris.copy()
    result[flip] = result[flip][:, [0, 2, 1]]
    return result


def capsule(
    start: np.ndarray,
    end: np.ndarray,
    radius: float,
    end_radius: float | None = None,
    around: int = 16,
    rings: int = 6,
    shaft: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """A capsule from `start` to `end` (radius tapering to `end_radius`), caps included, with
    `shaft` rings between the caps (where a skinned limb bends)."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    r1 = radius if end_radius is None else end_radius
    axis = end - start
    length = float(np.linalg.norm(axis))
    w = axis / length
    helper = np.array([1.0, 0, 0]) if abs(w[0]) < 0.9 else np.array([0, 0, 1.0])
    u = np.cross(w, helper)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    # profile: (position along the axis, radius), from the start pole to the end pole
    caps = np.linspace(0, np.pi / 2, rings + 1)
    profile = [(-radius * np.cos(a), radius * np.sin(a)) for a in caps[1:]]
    steps = np.linspace(0.0, 1.0, shaft + 2)[1:-1]
    profile += [(length * s, radius + (r1 - radius) * s) for s in steps]
    profile += [(length + r1 * np.sin(a), r1 * np.cos(a)) for a in caps[:-1]]
    angles = np.linspace(0, 2 * np.pi, around, endpoint=False)
    circle = np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v
    body = np.concatenate([start + s * w + r * circle for s, r in profile])
    points = np.concatenate([[start - radius * w], body, [end + r1 * w]])
    n_rings = len(profile)
    tris = closed_tube_triangles(n_rings, around, first_reversed=True)
    return points, orient_outward(points, tris, (start + end) / 2)


def curved_band(
    radius: float,
    center_z: float,
    angle: float,
    y_low: float,
    y_high: float,
    depth: float,
    segments: int = 24,
) -> tuple[np.ndarray, np.ndarray]:
    """A closed band bent round a vertical axis (a row of teeth): front faces point to +z."""
    a = np.linspace(-angle, angle, segments + 1)
    outer = np.stack([radius * np.sin(a), np.zeros_like(a), center_z + radius * np.cos(a)], -1)
    inner = np.stack(
        [(radius - depth) * np.sin(a), np.zeros_like(a), center_z + (radius - depth) * np.cos(a)],
        -1,
    )
    loops = [
        outer + [0, y_high, 0],
        outer + [0, y_low, 0],
        inner + [0, y_low, 0],
        inner + [0, y_high, 0],
    ]
    points = np.concatenate(loops)
    n = segments + 1
    tris = []
    for k in range(4):
        r0, r1 = k * n, ((k + 1) % 4) * n
        for i in range(segments):
            tris.append([r0 + i, r1 + i, r1 + i + 1])
            tris.append([r0 + i, r1 + i + 1, r0 + i + 1])
    for end in (0, segments):  # close both ends
        q = [k * n + end for k in range(4)]
        tris.append([q[0], q[1], q[2]])
        tris.append([q[0], q[2], q[3]])
    tris_a = np.array(tris)
    return points, orient_outward(points, tris_a, np.array([0, (y_low + y_high) / 2, center_z]))


def loft(
    rings: list[tuple[float, float, float, float]], around: int = 28
) -> tuple[np.ndarray, np.ndarray]:
    """A closed solid of horizontal elliptic rings (y, x radius, z radius, z centre), from below."""
    angles = np.linspace(0, 2 * np.pi, around, endpoint=False)
    ring_points = [
        np.stack([rx * np.sin(angles), np.full(around, y), zc + rz * np.cos(angles)], -1)
        for y, rx, rz, zc in rings
    ]
    bottom = np.array([[0.0, rings[0][0], rings[0][3]]])
    top = np.array([[0.0, rings[-1][0], rings[-1][3]]])
    points = np.concatenate([bottom, *ring_points, top])
    n = len(rings)
    tris = closed_tube_triangles(n, around, first_reversed=False)
    centre = np.array([0.0, (rings[0][0] + rings[-1][0]) / 2, rings[0][3]])
    a, b, c = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    normal = np.cross(b - a, c - a)
    radial = (a + b + c) / 3 - centre
    radial[:, 1] *= 0.2
    flip = np.einsum("ij,ij->i", normal, radial) < 0
    tris[flip] = tris[flip][:, [0, 2, 1]]
    return points, tris


def solid_mesh(
    name: str,
    points: np.ndarray,
    tris: np.ndarray,
    color: Sequence[float] | np.ndarray,
    parent: str,
) -> Mesh:
    """A mesh of one colour (every vertex the same RGB), attached to `parent`."""
    colors = np.tile(np.asarray(color, np.float32), (len(points), 1))
    return Mesh(name, points, tris, colors, parent)
