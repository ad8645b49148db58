"""Retargeting BVH motion capture onto the H-Anim skeleton as BAPs.

Each mapped BVH joint gives the world orientation of the H-Anim segment it drives: the BVH
rotation, turned into the H-Anim body frame (x left, y up, z forward), times an alignment that
takes the H-Anim default bone direction onto the BVH rest bone direction (so a T-pose rig gives
arms raised 90 degrees). The local rotation of each H-Anim joint, relative to what its parent
actually reached, is split into the joint's BAP degrees of freedom in 1e-5 rad. A BVH joint that
spans several vertebrae spreads its rotation evenly over them; one that drives several other
joints (clavicle, foot) gives each what it can take, in chain order. The BVH is scaled to the
H-Anim figure's height and stood on the floor; HumanoidRoot moves in millimetres.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mp4fba.animation import BodyTrack, Track
from mp4fba.body.skeleton import (
    ANGLE_UNIT,
    AXIS_ORDER,
    SKELETON,
    TRANSLATION_UNIT,
    Dof,
    Skeleton,
)
from mp4fba.errors import Mp4fbaError
from mp4fba.fba.syntax import RANGE_DELTA, RANGE_MAX
from mp4fba.formats.bvh import Bvh, euler_angles
from mp4fba.mocap.rigs import RigMap, bare_name, resolve_rig
from mp4fba.mocap.rotations import (
    continuous_euler,
    frame_between,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_between,
    rotation_from_vector,
    rotation_vector,
    slerp,
    steady_near_gimbal,
    unwrap_within,
)
from mp4fba.params import BAP_STEP_TABLES, NUM_BAPS, bap_steps

HANIM_HEIGHT = 1.7504  # skull_tip height of the H-Anim default figure, metres
MAX_BAP_VALUE = (1 << 31) - 1
# The largest |value| of each BAP a stream can code (the widest range, with the larger step of
# the two tables), in radians for the rotations: an angle is kept within it when a turn allows.
CODABLE_LIMIT = (
    RANGE_MAX * RANGE_DELTA * np.max([bap_steps(t) for t in BAP_STEP_TABLES], axis=0) * ANGLE_UNIT
)
# Where a BVH End Site of a joint's last H-Anim joint lands on the H-Anim figure.
END_SITE_TARGETS = {
    "skullbase": "skull_tip",
    "l_wrist": "l_middle_distal_tip",
    "r_wrist": "r_middle_distal_tip",
    "l_metatarsal": "l_forefoot_tip",
    "r_metatarsal": "r_forefoot_tip",
    "l_midtarsal": "l_forefoot_tip",
    "r_midtarsal": "r_forefoot_tip",
    "l_ankle": "l_forefoot_tip",
    "r_ankle": "r_forefoot_tip",
}
END_EFFECTORS = ("l_wrist", "r_wrist", "l_ankle", "r_ankle", "skullbase")
# The H-Anim figure's palms face forward: its finger flexion axis (-x) turns the fingers (-y)
# towards +z. A BVH hand is aligned so that its own palm normal lands there.
HANIM_PALM = np.array([0.0, 0.0, 1.0])
HAND_PARTS = ("wrist", "thumb", "index", "middle", "ring", "pinky")
# A 3-DOF joint near its Euler lock (a T-pose shoulder) may miss its rotation by this much
# (radians; 1 cm at the end of an arm) to keep its angles from swinging between frames.
GIMBAL_TOLERANCE = 0.02
MIN_PALM_SPREAD = 0.2  # the knuckle line (or thumb) must be this far across the hand, as a share


@dataclass
class Retargeted:
    """BAP frames from a BVH, with the H-Anim skeleton fitted to the BVH's proportions."""

    track: Track
    skeleton: Skeleton
    rig: str
    drives: dict[str, tuple[str, ...]]
    unmapped: list[str]
    ignored: list[str]
    scale: float
    world: np.ndarray
    floor_shift: np.ndarray
    frame_times: np.ndarray
    end_sites: dict[str, int] = field(default_factory=dict)
    absent: list[str] = field(default_factory=list)  # joints of a user's map the BVH lacks

    def bvh_points(self, bvh: Bvh) -> dict[str, np.ndarray]:
        """The BVH's own FK in the fitted H-Anim world: (frames, 3) per joint and end site."""
        rotations, translations = resample(bvh, self.frame_times)
        world_r, world_p = bvh.forward_kinematics(rotations, translations)
        points = {}
        for b, joint in enumerate(bvh.joints):
            targets = self.drives.get(joint.name)
            if targets:
                points[targets[0]] = self._to_hanim(world_p[:, b])
        for site, b in self.end_sites.items():
            offset = bvh.joints[b].end_sites[0]
            points[site] = self._to_hanim(world_p[:, b] + world_r[:, b] @ offset)
        return points

    def _to_hanim(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(self.scale * points @ self.world.T + self.floor_shift)


def resample(bvh: Bvh, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations and translations of the BVH at `times` (s): slerp, linear interpolation."""
    rotations = bvh.local_rotations()
    translations = bvh.local_translations()
    if bvh.n_frames == 0:
        return rotations, translations
    position = np.clip(np.asarray(times) / bvh.frame_time, 0, bvh.n_frames - 1)
    low = np.floor(position).astype(int)
    high = np.minimum(low + 1, bvh.n_frames - 1)
    fraction = position - low
    if np.allclose(fraction, 0) and np.array_equal(low, np.arange(bvh.n_frames)):
        return rotations, translations
    q = matrix_to_quaternion(rotations)
    qi = slerp(q[low], q[high], fraction[:, None].repeat(q.shape[1], 1))
    ti = translations[low] + (translations[high] - translations[low]) * fraction[:, None, None]
    return quaternion_to_matrix(qi), ti


def _frame_times(bvh: Bvh, fps: float | None) -> tuple[np.ndarray, float]:
    if fps is None or abs(fps - bvh.fps) < 1e-6 * bvh.fps:
        return np.arange(bvh.n_frames) * bvh.frame_time, bvh.fps
    if not (fps > 0 and np.isfinite(fps)):
        raise Mp4fbaError(f"the target frame rate must be a positive number, not {fps}")
    duration = (bvh.n_frames - 1) * bvh.frame_time
    count = int(np.floor(duration * fps + 1e-9)) + 1 if bvh.n_frames else 0
    return np.arange(count) / fps, float(fps)


def _side(name: str) -> str:
    return name[:2] if name[:2] in ("l_", "r_") else ""


class _Plan:
    """Which BVH joint drives which H-Anim joints, and the geometry that links the two rigs."""

    def __init__(self, bvh: Bvh, rig: RigMap):
        self.bvh = bvh
        self.drives: dict[int, tuple[str, ...]] = {}
        self.unmapped: list[str] = []
        self.ignored: list[str] = []
        for b, joint in enumerate(bvh.joints):
            targets = rig.hanim_joints(joint.name)
            if targets is None:
                self.unmapped.append(joint.name)
            elif not targets:
                self.ignored.append(joint.name)
            else:
                self.drives[b] = targets
        roots = [b for b, joint in enumerate(bvh.joints) if joint.parent is None]
        if len(roots) != 1 or self.drives.get(roots[0], ())[:1] != ("HumanoidRoot",):
            raise Mp4fbaError(
                f"the rig map must map the BVH root ({bvh.joints[roots[0]].name}) to HumanoidRoot",
                file=bvh.name or None,
            )
        self.root = roots[0]
        self.driver_of = {h: b for b, targets in self.drives.items() for h in targets}
        self.mapped_parent = {b: self._mapped_ancestor(b) for b in self.drives if b != self.root}
        for b, parent in self.mapped_parent.items():
            first, last = self.drives[b][0], self.drives[parent][-1]
            if not _is_ancestor(last, first):
                raise Mp4fbaError(
                    f"the rig map sends {bvh.joints[b].name} to {first}, which is not below {last} "
                    f"(driven by its BVH parent {bvh.joints[parent].name})",
                    file=bvh.name or None,
                )

    def _mapped_ancestor(self, b: int) -> int:
        parent = self.bvh.joints[b].parent
        while parent is not None and parent not in self.drives:
            parent = self.bvh.joints[parent].parent
        if parent is None:
            raise Mp4fbaError(f"BVH joint {self.bvh.joints[b].name} has no mapped ancestor")
        return parent

    def mapped_children(self, b: int) -> list[int]:
        """Mapped BVH joints whose nearest mapped ancestor is `b`."""
        return [c for c, parent in self.mapped_parent.items() if parent == b]

    def primary_child(self, b: int) -> int | None:
        """The mapped child that continues b's chain (same side, not a thumb)."""
        last = self.drives[b][-1]
        children = self.mapped_children(b)
        ranked = sorted(
            children,
            key=lambda c: (
                _side(self.drives[c][0]) != _side(last),
                "thumb" in self.drives[c][0],
                c,
            ),
        )
        return ranked[0] if ranked else None

    def end_site_joint(self, b: int) -> int | None:
        """`b` or the unmapped descendant of b (first-child chain) that carries an End Site."""
        current: int | None = b
        while current is not None:
            if self.bvh.joints[current].end_sites:
                return current
            children = [c for c in self.bvh.children(current) if c not in self.drives]
            current = children[0] if len(children) == 1 else None
        return None


def _is_ancestor(ancestor: str, joint: str) -> bool:
    name: str | None = joint
    while name is not None:
        if name == ancestor:
            return True
        name = SKELETON.joint(name).parent
    return False


def _world_frame(plan: _Plan, rest: np.ndarray) -> np.ndarray:
    """3x3 taking BVH vectors to the H-Anim body frame, from the rest pose's up and left."""

    def point(*names: str) -> np.ndarray | None:
        for name in names:
            if name in plan.driver_of:
                return np.asarray(rest[plan.driver_of[name]])
        return None

    root = rest[plan.root]
    top = point("skullbase", "vc1", "vc4", "vc7", "vt1", "vt6", "vl1", "vl5")
    left, right = point("l_hip", "l_shoulder"), point("r_hip", "r_shoulder")
    if top is None or left is None or right is None:
        return np.eye(3)
    up = top - root
    lateral = left - right
    if np.linalg.norm(up) < 1e-9 or np.linalg.norm(lateral) < 1e-9:
        return np.eye(3)
    y = up / np.linalg.norm(up)
    x = lateral - (lateral @ y) * y
    x /= np.linalg.norm(x)
    return np.stack([x, y, np.cross(x, y)])


def _rotation_dofs(joint: str) -> list[Dof]:
    """The rotation DOFs of `joint` in composition order (x, z, y)."""
    dofs = [
        SKELETON.dofs[bap]
        for bap in SKELETON.joint(joint).baps.values()
        if SKELETON.dofs[bap].kind == "rotation"
    ]
    return sorted(dofs, key=lambda d: AXIS_ORDER.index(d.axis_letter))


def _fit_angles(target: np.ndarray, joint: str, bone: np.ndarray) -> dict[str, np.ndarray]:
    """Angles (rad, per DOF role, per frame) of `joint` that best give `target` (frames, 3, 3)."""
    dofs = _rotation_dofs(joint)
    letters = {d.axis_letter for d in dofs}
    used = (("x" in letters), ("z" in letters), ("y" in letters))
    full = continuous_euler(np.radians(euler_angles(target, "XZY")), used)  # R = Rx Rz Ry
    if all(used):
        full = steady_near_gimbal(target, full, _turn_per_frame(target), GIMBAL_TOLERANCE)
    by_letter = {letter: full[:, k] for k, letter in enumerate("xzy")}
    angles = {d.role: by_letter[d.axis_letter] * d.axis_sign for d in dofs}
    if len(dofs) == 3 or not dofs:
        return angles
    return _refine(target, dofs, angles, bone)


def _turn_per_frame(rotations: np.ndarray) -> np.ndarray:
    """The angle (rad) each rotation (frames, 3, 3) turns from the frame before (the first: 0)."""
    between = np.swapaxes(rotations[:-1], 1, 2) @ rotations[1:]
    cos = (np.trace(between, axis1=1, axis2=2) - 1) / 2
    return np.concatenate([[0.0], np.arccos(np.clip(cos, -1.0, 1.0))])


def _rotation_of(dofs: list[Dof], params: np.ndarray) -> np.ndarray:
    result = np.broadcast_to(np.eye(3), params.shape[:1] + (3, 3)).copy()
    for k, dof in enumerate(dofs):
        result = result @ _batched_axis_rotation(dof.axis, params[:, k])
    return result


def _batched_axis_rotation(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    return rotation_from_vector(angles[:, None] * axis[None, :])


def _refine(
    target: np.ndarray,
    dofs: list[Dof],
    start: dict[str, np.ndarray],
    bone: np.ndarray,
    iterations: int = 8,
) -> dict[str, np.ndarray]:
    """Gauss-Newton on the available DOFs: match the rotation, and the bone direction strongly."""
    params = np.stack([start[d.role] for d in dofs], axis=1)
    norm = np.linalg.norm(bone)
    direction = bone / norm if norm > 1e-9 else np.zeros(3)
    weight = 100.0

    def residual(p: np.ndarray) -> np.ndarray:
        r = _rotation_of(dofs, p)
        return np.concatenate(
            [(r - target).reshape(len(p), 9), weight * ((r - target) @ direction)], axis=1
        )

    eps = 1e-6
    for _ in range(iterations):
        base = residual(params)
        jac = np.stack(
            [
                (residual(params + eps * np.eye(len(dofs))[k]) - base) / eps
                for k in range(len(dofs))
            ],
            axis=2,
        )
        lhs = np.einsum("fri,frj->fij", jac, jac) + 1e-9 * np.eye(len(dofs))
        rhs = -np.einsum("fri,fr->fi", jac, base)
        step = np.linalg.solve(lhs, rhs[..., None])[..., 0]
        params = params + step
        if np.max(np.abs(step), initial=0.0) < 1e-10:
            break
    return {d.role: params[:, k] for k, d in enumerate(dofs)}


def _joint_matrix(joint: str, angles: dict[str, np.ndarray], frames: int) -> np.ndarray:
    result = np.broadcast_to(np.eye(3), (frames, 3, 3)).copy()
    j = SKELETON.joint(joint)
    for letter in AXIS_ORDER:
        for role, bap in j.baps.items():
            dof = SKELETON.dofs[bap]
            if dof.kind == "rotation" and dof.axis_letter == letter and role in angles:
                result = result @ _batched_axis_rotation(dof.axis, angles[role])
    return result


def _has_three_rotations(joint: str) -> bool:
    return (
        sum(SKELETON.dofs[b].kind == "rotation" for b in SKELETON.joint(joint).baps.values()) == 3
    )


def bvh_to_track(
    bvh: Bvh,
    rig: str | RigMap = "auto",
    map_file: str | Path | None = None,
    fps: float | None = None,
    scale: str | float = "height",
    spread: bool = True,
) -> Retargeted:
    """Retarget a BVH onto the H-Anim skeleton: BAP frames at `fps` (default: the BVH's rate).

    `spread=False` gives a spine joint's whole rotation to the first vertebra it spans (fewer
    coded errors add up along the spine; the figure bends at fewer places).
    """
    rig_map = resolve_rig(bvh, rig, map_file)
    plan = _Plan(bvh, rig_map)
    times, out_fps = _frame_times(bvh, fps)
    if len(times) == 0:
        raise Mp4fbaError("the BVH has no frames to turn into BAPs", file=bvh.name or None)
    local_r, local_t = resample(bvh, times)
    world_r, world_p = bvh.forward_kinematics(local_r, local_t)
    frames = len(times)
    rest = bvh.rest_positions()
    conversion = _world_frame(plan, rest)
    rest_h = rest @ conversion.T
    rest_sites = [rest_h[b] + conversion @ s for b, j in enumerate(bvh.joints) for s in j.end_sites]
    all_rest = np.vstack([rest_h] + ([np.stack(rest_sites)] if rest_sites else []))
    height = float(all_rest[:, 1].max() - all_rest[:, 1].min())
    if scale == "height":
        if height <= 0:
            raise Mp4fbaError("the BVH rest pose has no height to scale by", file=bvh.name or None)
        metres = HANIM_HEIGHT / height
    else:
        metres = float(scale)
    ends = [
        world_p[:, j] + world_r[:, j] @ site
        for j, joint in enumerate(bvh.joints)
        for site in joint.end_sites
    ]
    everything = np.concatenate([world_p] + ([np.stack(ends, axis=1)] if ends else []), axis=1)
    lowest = float((everything @ conversion.T)[:, :, 1].min()) * metres  # the floor
    floor_shift = np.array([0.0, -lowest, 0.0])
    rest_m = rest_h * metres  # rest pose in metres, H-Anim axes
    root_height = (rest_h[plan.root, 1] - all_rest[:, 1].min()) * metres

    alignment, bones, centers, sites = _fit_geometry(plan, rest_m, conversion, metres, root_height)
    skeleton = SKELETON.with_centers(centers)
    skeleton.sites = dict(skeleton.sites)
    skeleton.sites.update(sites)

    values = np.zeros((frames, NUM_BAPS))
    mask = np.zeros((frames, NUM_BAPS), bool)
    achieved: dict[str, np.ndarray] = {}
    identity = np.broadcast_to(np.eye(3), (frames, 3, 3))
    targets = {
        b: np.einsum("ij,fjk,kl->fil", conversion, world_r[:, b], conversion.T) @ alignment[b]
        for b in plan.drives
    }
    for joint in SKELETON.joints:
        if joint.name in achieved:
            continue
        parent_world = achieved[joint.parent] if joint.parent is not None else identity
        b = plan.driver_of.get(joint.name)
        if b is None or plan.drives[b][0] != joint.name:
            achieved[joint.name] = parent_world  # not driven: no rotation
            continue
        group = plan.drives[b]
        wanted = np.swapaxes(parent_world, 1, 2) @ targets[b]
        hinge = _hinge_child(plan, b)
        if hinge is not None:
            wanted = _twist_for_hinge(wanted, parent_world, targets[hinge], bones[b], bones[hinge])
        for name, angles in _split_group(group, wanted, bones[b], spread):
            local = _joint_matrix(name, angles, frames)
            parent_name = SKELETON.joint(name).parent
            achieved[name] = (
                achieved[parent_name] if parent_name is not None else identity
            ) @ local
            for role, angle in angles.items():
                bap = SKELETON.joint(name).baps[role]
                values[:, bap - 1] = angle / ANGLE_UNIT
                mask[:, bap - 1] = True
    # each angle the equivalent nearest the frame before (a turn past +-180 degrees continues
    # instead of jumping by a full turn: P frames code changes), within what a stream codes
    rotations = [d.bap - 1 for d in SKELETON.dofs.values() if d.kind == "rotation"]
    values[:, rotations] = (
        unwrap_within(values[:, rotations] * ANGLE_UNIT, CODABLE_LIMIT[rotations]) / ANGLE_UNIT
    )
    root_center = skeleton.joint("HumanoidRoot").center
    translation = metres * world_p[:, plan.root] @ conversion.T + floor_shift - root_center
    for role, column in (("tr_lateral", 0), ("tr_vertical", 1), ("tr_frontal", 2)):
        bap = SKELETON.joint("HumanoidRoot").baps[role]
        values[:, bap - 1] = (
            translation[:, column] * SKELETON.dofs[bap].axis[column] / TRANSLATION_UNIT
        )
        mask[:, bap - 1] = True
    if np.any(np.abs(values) > MAX_BAP_VALUE):
        raise Mp4fbaError("a BAP value is too large for the file formats", file=bvh.name or None)
    body = BodyTrack(mask=mask, values=np.rint(values).astype(np.int64))
    track = Track(fps=out_fps, body=body, name=Path(bvh.name).stem if bvh.name else "bvh")
    end_sites = {name: b for name, (b, _) in _end_site_map(plan).items()}
    present = {bare_name(joint.name) for joint in bvh.joints}
    absent = [name for name in rig_map.joints if name not in present] if map_file else []
    return Retargeted(
        track,
        skeleton,
        rig_map.name,
        {bvh.joints[b].name: targets for b, targets in plan.drives.items()},
        plan.unmapped,
        plan.ignored,
        metres,
        conversion,
        floor_shift,
        times,
        end_sites,
        absent,
    )


def _split_group(
    group: tuple[str, ...], wanted: np.ndarray, bone: np.ndarray, spread: bool = True
) -> Iterator[tuple[str, dict[str, np.ndarray]]]:
    """(joint, angles) for each H-Anim joint of one BVH joint's group, parent first."""
    if len(group) > 1 and all(_has_three_rotations(name) for name in group):
        if not spread:
            yield group[0], _fit_angles(wanted, group[0], bone)
            for name in group[1:]:
                yield name, {dof.role: np.zeros(len(wanted)) for dof in _rotation_dofs(name)}
            return
        share = rotation_from_vector(rotation_vector(wanted) / len(group))
        for name in group:
            yield name, _fit_angles(share, name, bone)
        return
    dofs: list[tuple[str, Dof]] = []
    for count, name in enumerate(group, start=1):
        dofs += [(name, dof) for dof in _rotation_dofs(name)]
        letters = "".join(dof.axis_letter for _, dof in dofs).upper()
        if len(set(letters)) < len(letters):
            break
        if count > 1 and sorted(letters) == ["X", "Y", "Z"]:
            # these joints together turn about three different axes: one Euler split is exact;
            # the joints after them in the chain get nothing left to do
            full = continuous_euler(np.radians(euler_angles(wanted, letters)))
            for k, owner in enumerate(group):
                yield (
                    owner,
                    {
                        dof.role: full[:, i] * dof.axis_sign
                        for i, (o, dof) in enumerate(dofs)
                        if o == owner
                    }
                    if k < count
                    else {dof.role: np.zeros(len(wanted)) for dof in _rotation_dofs(owner)},
                )
            return
    remaining = wanted
    for name in group:
        angles = _fit_angles(remaining, name, bone)
        reached = _joint_matrix(name, angles, len(wanted))
        remaining = np.swapaxes(reached, 1, 2) @ remaining
        yield name, angles


def _end_site_map(plan: _Plan) -> dict[str, tuple[int, str]]:
    """End-site name -> (BVH joint carrying it, H-Anim joint it moves with)."""
    result = {}
    for b, targets in plan.drives.items():
        if plan.mapped_children(b):
            continue
        carrier = plan.end_site_joint(b)
        if carrier is not None:
            result[f"end:{plan.bvh.joints[b].name}"] = (carrier, targets[-1])
    return result


def _fit_geometry(
    plan: _Plan, rest_m: np.ndarray, conversion: np.ndarray, metres: float, root_height: float
) -> tuple[
    dict[int, np.ndarray],
    dict[int, np.ndarray],
    dict[str, np.ndarray],
    dict[str, tuple[str, np.ndarray]],
]:
    """Alignment rotations per BVH joint, bone directions, fitted H-Anim centres and end sites."""
    bvh = plan.bvh
    default = {j.name: j.center for j in SKELETON.joints}
    alignment: dict[int, np.ndarray] = {plan.root: np.eye(3)}
    bones: dict[int, np.ndarray] = {}
    end_sites = _end_site_map(plan)
    site_offsets: dict[int, np.ndarray] = {}
    for name, (carrier, _) in end_sites.items():
        b = next(k for k, targets in plan.drives.items() if f"end:{bvh.joints[k].name}" == name)
        site_world = rest_m[carrier] + metres * conversion @ bvh.joints[carrier].end_sites[0]
        site_offsets[b] = site_world - rest_m[b]
    palms = _palm_normals(plan, rest_m, conversion, metres)
    for b, targets in plan.drives.items():  # BVH order: parents first
        first, last = targets[0], targets[-1]
        child = plan.primary_child(b)
        if child is not None:
            hanim_vector = default[plan.drives[child][0]] - default[first]
            bvh_vector = rest_m[child] - rest_m[b]
        elif b in site_offsets and last in END_SITE_TARGETS:
            _, site_point = SKELETON.sites[END_SITE_TARGETS[last]]
            hanim_vector = site_point - default[first]
            bvh_vector = site_offsets[b]
        else:
            hanim_vector = bvh_vector = np.zeros(3)
        if b != plan.root:
            # a group that cannot take any rotation (elbow, knee, toe, finger tips) keeps its
            # parent's alignment, so the BVH rest pose is its zero and needs nothing it lacks
            usable = (
                np.linalg.norm(hanim_vector) > 1e-6
                and np.linalg.norm(bvh_vector) > 1e-9
                and _takes_any_rotation(targets)
            )
            palm = palms.get(_side(first)) if _in_hand(first) else None
            if not usable:
                alignment[b] = alignment[plan.mapped_parent[b]]
            elif palm is not None and abs(_unit(bvh_vector) @ palm) < 0.9:
                alignment[b] = frame_between(hanim_vector, HANIM_PALM, bvh_vector, palm)
            else:
                alignment[b] = rotation_between(hanim_vector, bvh_vector)
        bones[b] = alignment[b].T @ bvh_vector
    centers: dict[str, np.ndarray] = {"HumanoidRoot": np.array([0.0, root_height, 0.0])}
    first_of = {targets[0]: b for b, targets in plan.drives.items()}
    anchor: dict[str, str] = {
        "HumanoidRoot": "HumanoidRoot"
    }  # the group-first joint a joint is collapsed onto
    for joint in SKELETON.joints[1:]:
        parent = joint.parent
        assert parent is not None
        if joint.name in first_of:
            b = first_of[joint.name]
            pb = plan.mapped_parent[b]
            base = plan.drives[pb][0]
            centers[joint.name] = centers[base] + alignment[pb].T @ (rest_m[b] - rest_m[pb])
            anchor[joint.name] = joint.name
        elif joint.name in plan.driver_of or _has_driven_descendant(joint.name, plan):
            centers[joint.name] = centers[anchor[parent]]
            anchor[joint.name] = anchor[parent]
        else:
            centers[joint.name] = centers[parent] + (default[joint.name] - default[parent])
            anchor[joint.name] = joint.name
    sites: dict[str, tuple[str, np.ndarray]] = {}
    for name, (_, hanim_joint) in end_sites.items():
        b = plan.driver_of[hanim_joint]
        sites[name] = (hanim_joint, centers[plan.drives[b][0]] + alignment[b].T @ site_offsets[b])
    return alignment, bones, centers, sites


def _unit(vector: np.ndarray) -> np.ndarray:
    return np.asarray(vector / np.linalg.norm(vector))


def _in_hand(joint: str) -> bool:
    return joint[2:].startswith(HAND_PARTS)


def _palm_normals(
    plan: _Plan, rest_m: np.ndarray, conversion: np.ndarray, metres: float
) -> dict[str, np.ndarray]:
    """Side ("l_", "r_") -> the direction the BVH rest hand's palm faces (H-Anim axes).

    From the knuckle line (index to pinky finger bases) or, when the rig has fewer fingers, the
    thumb (on the index side), across the hand's direction (wrist to finger bases): the palm is
    on the side a finger bends to, and left and right hands are mirror images.
    """

    def point(name: str) -> np.ndarray | None:
        b = plan.driver_of.get(name)
        if b is None or plan.drives[b][0] != name:
            return None
        return np.asarray(rest_m[b])

    def tip(name: str) -> np.ndarray | None:
        b = plan.driver_of.get(name)
        carrier = plan.end_site_joint(b) if b is not None else None
        if b is None or carrier is None:
            return None
        site = plan.bvh.joints[carrier].end_sites[0]
        return np.asarray(rest_m[carrier] + metres * conversion @ site)

    palms = {}
    for side, mirror in (("l_", -1.0), ("r_", 1.0)):
        wrist = point(f"{side}wrist")
        fingers = ("index", "middle", "ring", "pinky")  # from the index side to the pinky side
        present = [p for p in (point(f"{side}{finger}1") for finger in fingers) if p is not None]
        if wrist is None or not present:
            continue
        along = np.mean(present, axis=0) - wrist
        length = float(np.linalg.norm(along))
        if length < 1e-9:
            continue
        across = present[-1] - present[0] if len(present) > 1 else None
        if across is None or np.linalg.norm(np.cross(along, across)) < MIN_PALM_SPREAD * length**2:
            thumb = point(f"{side}thumb1")
            if thumb is None or np.linalg.norm(thumb - wrist) < 1e-3 * length:
                thumb = tip(f"{side}thumb1")  # a thumb joint on the wrist: its End Site
            if thumb is None:
                continue
            across = wrist - thumb  # the thumb is on the index side
        normal = mirror * np.cross(along, across)
        if np.linalg.norm(normal) < MIN_PALM_SPREAD * length * np.linalg.norm(across):
            continue
        palms[side] = _unit(normal)
    return palms


def _has_driven_descendant(name: str, plan: _Plan) -> bool:
    return any(_is_ancestor(name, driven) for driven in plan.driver_of if driven != name)


def _hinge_child(plan: _Plan, b: int) -> int | None:
    """The mapped child of `b` that is a hinge (flexion and twisting only) below a 3-DOF joint."""
    group = plan.drives[b]
    if len(group) != 1 or not _has_three_rotations(group[0]):
        return None
    for child in plan.mapped_children(b):
        first = plan.drives[child][0]
        letters = {
            SKELETON.dofs[bap].axis_letter
            for bap in SKELETON.joint(first).baps.values()
            if SKELETON.dofs[bap].kind == "rotation"
        }
        if letters == {"x", "y"} and SKELETON.joint(first).parent == group[0]:
            return child
    return None


def _twist_for_hinge(
    wanted: np.ndarray,
    parent_world: np.ndarray,
    hinge_world: np.ndarray,
    bone: np.ndarray,
    hinge_bone: np.ndarray,
) -> np.ndarray:
    """Twist a 3-DOF joint about its own bone so that its hinge child can reach its bone direction.

    A hinge (elbow, knee) turns about x only (its twist hardly moves its bone), so its bone can
    only stay in the plane whose x component is the rest one. Twisting the joint above about its
    bone keeps that bone's end in place and turns the plane; pick the smallest such twist.
    """
    if np.linalg.norm(bone) < 1e-9 or np.linalg.norm(hinge_bone) < 1e-9:
        return wanted
    k = bone / np.linalg.norm(bone)
    v = hinge_bone / np.linalg.norm(hinge_bone)
    joint_world = parent_world @ wanted
    hinge_local = np.swapaxes(joint_world, 1, 2) @ hinge_world
    t = hinge_local @ v  # hinge bone target, in the joint's frame
    alpha = k[0] * (t @ k)
    beta = t[:, 0] - alpha
    gamma = np.cross(k, t)[:, 0]
    radius = np.hypot(beta, gamma)
    phi = np.arctan2(gamma, beta)
    twist = np.zeros(len(t))  # the hinge's own twist about y, which moves its bone's x a little
    theta = np.zeros(len(t))
    for _ in range(6):
        reach_x = v[0] * np.cos(twist) + v[2] * np.sin(twist)
        ratio = np.clip((reach_x - alpha) / np.where(radius > 1e-12, radius, 1.0), -1.0, 1.0)
        spread = np.arccos(ratio)
        options = np.stack([phi + spread, phi - spread], axis=1)
        options = (options + np.pi) % (2 * np.pi) - np.pi
        theta = np.where(
            np.abs(options[:, 0]) <= np.abs(options[:, 1]), options[:, 0], options[:, 1]
        )
        theta = np.where(radius > 1e-12, theta, 0.0)
        turned = rotation_from_vector(theta[:, None] * k[None, :]) @ hinge_local
        twist = np.radians(euler_angles(turned, "XZY")[:, 2])
    return np.asarray(wanted @ rotation_from_vector(-theta[:, None] * k[None, :]))


def _takes_any_rotation(group: tuple[str, ...]) -> bool:
    """True when the joints of a group can together reproduce any rotation."""
    letters = ""
    for name in group:
        letters += "".join(dof.axis_letter for dof in _rotation_dofs(name))
        if len(set(letters)) == 3:
            return True
    return False
