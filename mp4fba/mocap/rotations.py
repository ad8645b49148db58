"""Rotation helpers on stacks of 3x3 matrices: quaternions, slerp, rotation vectors, alignment."""

from __future__ import annotations

import math

import numpy as np

TURN = 2 * math.pi


def matrix_to_quaternion(matrices: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) as (w, x, y, z), w >= 0, of rotation matrices (..., 3, 3)."""
    m = np.asarray(matrices, float)
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    candidates = np.stack(
        [
            np.stack(
                [
                    1 + trace,
                    m[..., 2, 1] - m[..., 1, 2],
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] - m[..., 0, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 2, 1] - m[..., 1, 2],
                    1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
                    m[..., 0, 1] + m[..., 1, 0],
                    m[..., 0, 2] + m[..., 2, 0],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 0, 1] + m[..., 1, 0],
                    1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2],
                    m[..., 1, 2] + m[..., 2, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 1, 2] + m[..., 2, 1],
                    1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2],
                ],
                -1,
            ),
        ],
        -2,
    )
    # the candidate with the largest diagonal term is numerically the best
    diagonal = np.stack(
        [
            1 + trace,
            1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
            1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2],
            1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2],
        ],
        -1,
    )
    best = np.argmax(diagonal, axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None].repeat(4, -1), -2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.asarray(np.where(q[..., :1] < 0, -q, q))


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) given as (w, x, y, z)."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation between quaternions (..., 4) at fractions t (...)."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[..., None] < 0, -q1, q1)
    dot = np.abs(dot)
    t = np.asarray(t, float)[..., None]
    angle = np.arccos(np.clip(dot, -1.0, 1.0))[..., None]
    sin = np.sin(angle)
    small = sin < 1e-9
    safe = np.where(small, 1.0, sin)
    a = np.where(small, 1 - t, np.sin((1 - t) * angle) / safe)
    b = np.where(small, t, np.sin(t * angle) / safe)
    result = a * q0 + b * q1
    return np.asarray(result / np.linalg.norm(result, axis=-1, keepdims=True))


def rotation_vector(matrices: np.ndarray) -> np.ndarray:
    """Axis * angle (..., 3) of rotation matrices (..., 3, 3)."""
    q = matrix_to_quaternion(matrices)
    sin_half = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2 * np.arctan2(sin_half, q[..., 0])
    scale = np.where(sin_half > 1e-12, angle / np.where(sin_half > 1e-12, sin_half, 1.0), 2.0)
    return q[..., 1:] * scale[..., None]


def rotation_from_vector(vectors: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of axis * angle vectors (..., 3)."""
    v = np.asarray(vectors, float)
    angle = np.linalg.norm(v, axis=-1)
    half = angle / 2
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return quaternion_to_matrix(np.concatenate([np.cos(half)[..., None], v * scale[..., None]], -1))


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) that turns direction `a` onto direction `b`."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis)
    cos = float(a @ b)
    if sin < 1e-12:
        if cos > 0:
            return np.eye(3)
        other = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
        axis = np.cross(a, other)
        return rotation_from_vector(axis / np.linalg.norm(axis) * np.pi)
    return rotation_from_vector(axis / sin * np.arctan2(sin, cos))


def frame_between(
    a: np.ndarray, a_side: np.ndarray, b: np.ndarray, b_side: np.ndarray
) -> np.ndarray:
    """The rotation (3, 3) that turns direction `a` onto `b` and, about it, `a_side` (its part
    across `a`) onto `b_side` (its part across `b`)."""
    return np.asarray(_frame(b, b_side) @ _frame(a, a_side).T)


def _frame(direction: np.ndarray, side: np.ndarray) -> np.ndarray:
    first = direction / np.linalg.norm(direction)
    second = side - (side @ first) * first
    second = second / np.linalg.norm(second)
    return np.stack([first, second, np.cross(first, second)], axis=1)


def continuous_euler(
    angles: np.ndarray, used: tuple[bool, bool, bool] = (True, True, True)
) -> np.ndarray:
    """Euler angles (frames, 3) in radians, each frame's set chosen nearest the frame before.

    A rotation has two sets of three-axis angles, (a, b, c) and (a + pi, pi - b, c + pi), and
    each angle may add whole turns. Where a joint lacks some of the axes (`used` False), the set
    whose missing angles are nearest zero comes first, as only they can be left out; otherwise
    the first frame takes the set nearest zero and every later one the set (and turns) nearest
    its predecessor, so a pose passing gimbal lock does not flip.
    """
    chosen = np.array(angles, float)
    missing = [k for k in range(3) if not used[k]]
    previous: list[float] | None = None
    for k, (a, b, c) in enumerate(chosen.tolist()):
        options = [[a, b, c], [a + math.pi, math.pi - b, c + math.pi]]
        if previous is None:
            options = [[_wrapped(x) for x in option] for option in options]
        else:
            options = [
                [_nearest(x, p) for x, p in zip(option, previous, strict=True)]
                for option in options
            ]
        reference = previous if previous is not None else [0.0, 0.0, 0.0]
        best = min(options, key=lambda option: _branch_cost(option, reference, missing))
        chosen[k] = best
        previous = best
    return chosen


def _branch_cost(
    option: list[float], reference: list[float], missing: list[int]
) -> tuple[float, float]:
    """Order of preference of an angle set: missing angles nearest zero, then the least move."""
    left_out = sum(_wrapped(option[i]) ** 2 for i in missing)
    moved = sum((x - p) ** 2 for x, p in zip(option, reference, strict=True))
    return (round(left_out, 6), moved)


def _wrapped(angle: float) -> float:
    """`angle` plus whole turns, in [-pi, pi)."""
    return (angle + math.pi) % TURN - math.pi


def _nearest(angle: float, reference: float) -> float:
    """`angle` plus the whole turns that bring it nearest `reference`."""
    return angle + TURN * round((reference - angle) / TURN)


def unwrap_within(angles: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Angle columns (frames, n) in radians, each value the equivalent (whole turns apart)
    nearest the frame before, unless that lies beyond +-limit (per column) and one nearer zero
    does not: then the one nearest the frame before among those within the limit."""
    values = np.array(angles, float)
    if len(values) == 0:
        return values
    values[0] = np.where(np.abs(values[0]) > limit, _wrapped_array(values[0]), values[0])
    for k in range(1, len(values)):
        near = values[k] + TURN * np.round((values[k - 1] - values[k]) / TURN)
        outside = np.abs(near) > limit
        if outside.any():
            toward_zero = near - TURN * np.sign(near)
            near = np.where(outside & (np.abs(toward_zero) <= limit), toward_zero, near)
        values[k] = near
    return values


def _wrapped_array(angles: np.ndarray) -> np.ndarray:
    return np.asarray((angles + math.pi) % TURN - math.pi)


def steady_near_gimbal(
    rotations: np.ndarray, angles: np.ndarray, steps: np.ndarray, tolerance: float
) -> np.ndarray:
    """Euler angles (frames, 3) of rotations R = Rx(a) Rz(b) Ry(c) (frames, 3, 3), radians,
    each within `tolerance` of its rotation, whose first angle a moves as little per frame as
    that allows where b nears +-90 degrees (a shoulder raised sideways to the horizontal).

    `angles` are exact sets of the rotations (continuous), `steps` how far each rotation turns
    from the frame before. a is the longitude about x of u = R e_y, and the lock is where u
    meets +-x: the rotations within `tolerance` of R take every a with
    |sin(a - longitude)| <= sin(tolerance) / sin(d), d the angular distance of u from +-x (any
    a when d <= tolerance). Through those intervals a follows its exact value at most as fast
    as the rotation turns (so a hold stays calm), faster only by the least amount that some
    path through every interval needs (`least_forced_step`); b and c then come from the
    nearest rotation having that a.
    """
    exact = np.array(angles, float)
    if len(exact) < 2:
        return exact
    matrices = np.asarray(rotations, float)
    centre, half_width = first_angle_intervals(matrices, exact[:, 0], tolerance)
    own = np.asarray(steps, float)
    forced = least_forced_step(centre - half_width, centre + half_width, own)
    allowed = np.maximum(own, forced)
    reachable = _still_reachable(centre - half_width, centre + half_width, allowed)
    assert reachable is not None  # `forced` is the least step that reaches every interval
    chosen = _follow(centre, *reachable, own, allowed)
    return _sets_with_first_angle(matrices, chosen, exact[0])


def first_angle_intervals(
    rotations: np.ndarray, first: np.ndarray, tolerance: float
) -> tuple[np.ndarray, np.ndarray]:
    """(centre, half width) per frame of the a that rotations within `tolerance` of each
    R = Rx(a) Rz(b) Ry(c) can take: centre the exact `first` angles continued modulo half a
    turn (the other angle set adds pi), half width inf where the lock itself is that near.

    Through such frames a is free, so the frames after them may continue from any branch
    (centre + n pi): the centre continues from the last frame before them, as the least move.
    """
    u = np.asarray(rotations, float)[:, :, 1]
    sin_d = np.hypot(u[:, 1], u[:, 2])
    ratio = math.sin(tolerance) / np.maximum(sin_d, 1e-300)
    half_width = np.where(ratio >= 1.0, np.inf, np.arcsin(np.minimum(ratio, 1.0)))
    centre = np.unwrap(np.asarray(first, float), period=math.pi)
    bound = np.flatnonzero(np.isfinite(half_width))
    if 0 < len(bound) < len(centre):
        continued = np.unwrap(centre[bound], period=math.pi)  # across the free frames
        centre = np.interp(np.arange(len(centre)), bound, continued)
    return centre, half_width


def least_forced_step(lower: np.ndarray, upper: np.ndarray, own: np.ndarray) -> float:
    """The least s such that a path through the intervals [lower, upper] (per frame) moves
    at most max(own, s) per frame (0 when `own` suffices), to 1e-9 rad."""
    if _still_reachable(lower, upper, own) is not None:
        return 0.0
    low, high = 0.0, math.pi
    while high - low > 1e-9:
        middle = (low + high) / 2
        if _still_reachable(lower, upper, np.maximum(own, middle)) is None:
            low = middle
        else:
            high = middle
    return high


def _still_reachable(
    lower: np.ndarray, upper: np.ndarray, allowed: np.ndarray
) -> tuple[list[float], list[float]] | None:
    """Per frame, the values from which every later interval stays reachable with steps of at
    most `allowed` (each frame's step from the one before); None if some frame has none."""
    low, high = np.asarray(lower, float).tolist(), np.asarray(upper, float).tolist()
    step = np.asarray(allowed, float).tolist()
    for k in range(len(low) - 2, -1, -1):
        low[k] = max(low[k], low[k + 1] - step[k + 1])
        high[k] = min(high[k], high[k + 1] + step[k + 1])
        if low[k] > high[k]:
            return None
    return low, high


def _follow(
    centre: np.ndarray,
    lower: list[float],
    upper: list[float],
    own: np.ndarray,
    allowed: np.ndarray,
) -> np.ndarray:
    """a per frame: towards `centre` by at most `own`, by more (up to `allowed`) only where
    staying within [lower, upper] asks it."""
    wanted, calm, most = (np.asarray(x, float).tolist() for x in (centre, own, allowed))
    chosen = [min(max(wanted[0], lower[0]), upper[0])]
    for k in range(1, len(wanted)):
        previous = chosen[-1]
        followed = previous + min(max(wanted[k] - previous, -calm[k]), calm[k])
        low = max(lower[k], previous - most[k])
        high = min(upper[k], previous + most[k])
        chosen.append(min(max(followed, low), high))
    return np.array(chosen)


def _sets_with_first_angle(
    rotations: np.ndarray, first: np.ndarray, start: np.ndarray
) -> np.ndarray:
    """(a, b, c) per frame of the rotation nearest each R whose a is `first`: R turned by the
    least rotation that takes u = R e_y into the plane through x at angle a, where
    Rz(b) Ry(c) = Rx(-a) Q R; b and c continued from frame to frame, from `start`'s turns."""
    u = rotations[:, :, 1]
    normal = np.stack([np.zeros_like(first), -np.sin(first), np.cos(first)], axis=1)
    into = u - np.sum(u * normal, axis=1, keepdims=True) * normal
    into /= np.linalg.norm(into, axis=1, keepdims=True)
    axis = np.cross(u, into)
    sin = np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.arctan2(sin, np.sum(u * into, axis=1, keepdims=True))
    turn = rotation_from_vector(axis * np.where(sin > 1e-15, angle / np.maximum(sin, 1e-300), 0.0))
    back = rotation_from_vector(-first[:, None] * np.array([1.0, 0.0, 0.0]))
    rest = back @ turn @ rotations  # Rz(b) Ry(c)
    middle = np.unwrap(np.arctan2(-rest[:, 0, 1], rest[:, 1, 1]))
    last = np.unwrap(np.arctan2(-rest[:, 2, 0], rest[:, 2, 2]))
    middle += TURN * np.round((start[1] - middle[0]) / TURN)
    last += TURN * np.round((start[2] - last[0]) / TURN)
    return np.stack([first, middle, last], axis=1)
