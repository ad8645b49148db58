"""The H-Anim body skeleton that BAPs animate, and its forward kinematics.

Joints, parents and default centres come from H-Anim 1.1 (``hanim_joints.tsv``); the joint and
signed axis of each BAP from ``bap_dofs.tsv``. In the default pose every joint frame is aligned
with the body frame: x to the humanoid's left, y up, z forward (the humanoid faces +z).

A joint's rotation is the product ``R = R_x R_z R_y`` of its degrees of freedom grouped by the
axis letter they turn about (x outermost, y innermost: flexion, then abduction, then twisting
along the bone), each a right-hand rotation of ``value * 1e-5`` rad about its signed axis.
HumanoidRoot translations (BAPs 181-183) are in millimetres. See docs/decisions.md.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.params import NUM_BAPS, NUM_PREDEFINED_BAPS

ANGLE_UNIT = 1e-5  # radians per BAP rotation unit
TRANSLATION_UNIT = 1e-3  # metres per BAP translation unit (HumanoidRoot 181-183: mm)
AXIS_ORDER = "xzy"  # outermost first: R = R_x @ R_z @ R_y
_AXES = {
    "x": np.array([1.0, 0.0, 0.0]),
    "y": np.array([0.0, 1.0, 0.0]),
    "z": np.array([0.0, 0.0, 1.0]),
}


@dataclass(frozen=True)
class Dof:
    """One BAP degree of freedom: its joint, name, signed axis and kind."""

    bap: int
    name: str
    joint: str
    role: str
    axis: np.ndarray
    kind: str  # "rotation" or "translation"

    @property
    def axis_letter(self) -> str:
        """The body axis this DOF turns about or moves along ("x", "y" or "z")."""
        return "xyz"[int(np.argmax(np.abs(self.axis)))]

    @property
    def axis_sign(self) -> float:
        """+1 or -1: the sign of the axis relative to the body axis."""
        return float(self.axis[int(np.argmax(np.abs(self.axis)))])


@dataclass
class Joint:
    """A skeleton joint: name, parent, default centre (m) and its BAPs by degree of freedom."""

    name: str
    parent: str | None
    center: np.ndarray
    baps: dict[str, int] = field(default_factory=dict)


def _data_rows(filename: str) -> list[list[str]]:
    text = resources.files("mp4fba.body").joinpath(filename).read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    return [row for row in csv.reader(lines[1:], delimiter="\t")]


def _signed_axis(text: str) -> np.ndarray:
    return (-1.0 if text[0] == "-" else 1.0) * _AXES[text[1]]


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """3x3 right-hand rotation by `angle` radians about the unit vector `axis`."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    t = 1.0 - c
    return np.array(
        [
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ]
    )


def _axis_rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(n, 3, 3) right-hand rotations by `angles` (n,) radians about the unit vector `axis`."""
    x, y, z = axis
    c, s = np.cos(angles), np.sin(angles)
    t = 1.0 - c
    return np.stack(
        [
            np.stack([t * x * x + c, t * x * y - s * z, t * x * z + s * y], -1),
            np.stack([t * x * y + s * z, t * y * y + c, t * y * z - s * x], -1),
            np.stack([t * x * z - s * y, t * y * z + s * x, t * z * z + c], -1),
        ],
        -2,
    )


class Skeleton:
    """The joint hierarchy (parents before children) with its BAP degrees of freedom."""

    def __init__(
        self, joints: list[Joint], dofs: dict[int, Dof], sites: dict[str, tuple[str, np.ndarray]]
    ):
        self.joints = joints
        self.dofs = dofs
        self.sites = sites
        self._by_name = {joint.name: joint for joint in joints}
        for joint in joints:
            if joint.parent is not None and joint.parent not in self._by_name:
                raise Mp4fbaError(f"joint {joint.name} names an unknown parent {joint.parent}")

    def joint(self, name: str) -> Joint:
        """The joint called `name`."""
        try:
            return self._by_name[name]
        except KeyError:
            raise Mp4fbaError(f"the skeleton has no joint called {name!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def bap_joint(self, bap: int) -> tuple[str, np.ndarray]:
        """The joint that BAP `bap` (1..186) moves, and its signed axis in the joint's frame."""
        if bap not in self.dofs:
            raise Mp4fbaError(
                f"BAP {bap} moves no joint of the skeleton (predefined BAPs are 1..186)"
            )
        dof = self.dofs[bap]
        return dof.joint, dof.axis.copy()

    @cached_property
    def children(self) -> dict[str, list[str]]:
        """Child joint names of each joint."""
        result: dict[str, list[str]] = {joint.name: [] for joint in self.joints}
        for joint in self.joints:
            if joint.parent is not None:
                result[joint.parent].append(joint.name)
        return result

    def with_centers(self, centers: dict[str, np.ndarray]) -> Skeleton:
        """The same hierarchy and BAPs with some joint centres replaced (e.g. fitted to a rig)."""
        joints = [
            Joint(j.name, j.parent, np.asarray(centers.get(j.name, j.center), float), dict(j.baps))
            for j in self.joints
        ]
        return Skeleton(joints, self.dofs, self.sites)

    def joint_rotation(self, name: str, angles: dict[str, float]) -> np.ndarray:
        """3x3 rotation of joint `name` from its DOF angles in radians, keyed by DOF role."""
        rotation = np.eye(3)
        joint = self.joint(name)
        for letter in AXIS_ORDER:
            for role, bap in joint.baps.items():
                dof = self.dofs[bap]
                if dof.kind == "rotation" and dof.axis_letter == letter and role in angles:
                    rotation = rotation @ axis_rotation(dof.axis, angles[role])
        return rotation

    def pose(self, bap_values: np.ndarray, mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """World 4x4 transform of every joint.

        It maps a point of the joint's segment, given in the default pose, to its posed place.
        """
        values = _bap_vector(bap_values, mask)
        transforms: dict[str, np.ndarray] = {}
        for joint, rotations, translations in self._pose_order:
            if not any(values[index] for index, _ in rotations + translations):
                # at rest, the joint's local matrix is the identity: its parent's frame
                at_rest = transforms[joint.parent] if joint.parent is not None else np.eye(4)
                transforms[joint.name] = at_rest.copy()
                continue
            rotation = np.eye(3)
            translation = np.zeros(3)
            for index, axis in rotations:
                if values[index]:
                    rotation = rotation @ axis_rotation(axis, values[index] * ANGLE_UNIT)
            for index, axis in translations:
                translation += axis * values[index] * TRANSLATION_UNIT
            local = np.eye(4)
            local[:3, :3] = rotation
            local[:3, 3] = joint.center - rotation @ joint.center + translation
            parent = transforms[joint.parent] if joint.parent is not None else np.eye(4)
            transforms[joint.name] = parent @ local
        return transforms

    @cached_property
    def _pose_order(
        self,
    ) -> list[tuple[Joint, list[tuple[int, np.ndarray]], list[tuple[int, np.ndarray]]]]:
        """Each joint with its rotation DOFs in ``AXIS_ORDER`` and its translation DOFs, as
        (BAP index, axis) pairs: what `pose` multiplies, worked out once."""
        order = []
        for joint in self.joints:
            dofs = [self.dofs[bap] for bap in joint.baps.values()]
            rotations = [
                (dof.bap - 1, dof.axis)
                for letter in AXIS_ORDER
                for dof in dofs
                if dof.kind == "rotation" and dof.axis_letter == letter
            ]
            translations = [(dof.bap - 1, dof.axis) for dof in dofs if dof.kind == "translation"]
            order.append((joint, rotations, translations))
        return order

    def local_poses(
        self, bap_frames: np.ndarray, masks: np.ndarray | None = None
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each joint's own rotation (frames, 3, 3) and translation (frames, 3, m) for many BAP
        frames (frames, 296): the DOF rotations multiplied in ``AXIS_ORDER``, and the
        HumanoidRoot translations. A joint turns about its centre."""
        values = np.asarray(bap_frames, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] not in (NUM_BAPS, NUM_PREDEFINED_BAPS):
            raise Mp4fbaError(
                f"BAP frames must be an array of frames x {NUM_BAPS}, not {values.shape}"
            )
        if masks is not None:
            masks = np.asarray(masks, bool)
            if masks.shape != values.shape:
                raise Mp4fbaError(f"the BAP masks are {masks.shape} for values {values.shape}")
            values = np.where(masks, values, 0.0)
        frames = len(values)
        result: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for joint in self.joints:
            rotation = np.broadcast_to(np.eye(3), (frames, 3, 3))
            translation = np.zeros((frames, 3))
            for letter in AXIS_ORDER:
                for bap in joint.baps.values():
                    dof = self.dofs[bap]
                    if (
                        dof.kind == "rotation"
                        and dof.axis_letter == letter
                        and bap <= values.shape[1]
                        and np.any(values[:, bap - 1])  # a turn by 0 is the identity
                    ):
                        rotation = rotation @ _axis_rotations(
                            dof.axis, values[:, bap - 1] * ANGLE_UNIT
                        )
            for bap in joint.baps.values():
                dof = self.dofs[bap]
                if dof.kind == "translation" and bap <= values.shape[1]:
                    translation = (
                        translation + dof.axis * values[:, bap - 1, None] * TRANSLATION_UNIT
                    )
            result[joint.name] = (rotation, translation)
        return result

    def poses(
        self, bap_frames: np.ndarray, masks: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """`pose` for many frames at once: (frames, 296) values -> per joint (frames, 4, 4)."""
        local_poses = self.local_poses(bap_frames, masks)
        transforms: dict[str, np.ndarray] = {}
        for joint in self.joints:
            rotation, translation = local_poses[joint.name]
            local = np.broadcast_to(np.eye(4), (len(rotation), 4, 4)).copy()
            local[:, :3, :3] = rotation
            local[:, :3, 3] = joint.center - rotation @ joint.center + translation
            transforms[joint.name] = (
                local if joint.parent is None else transforms[joint.parent] @ local
            )
        return transforms

    def positions(
        self, bap_frames: np.ndarray, masks: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """World positions (frames, 3) of every joint centre and site for many frames at once."""
        transforms = self.poses(bap_frames, masks)
        result = {
            joint.name: transforms[joint.name][:, :3, :3] @ joint.center
            + transforms[joint.name][:, :3, 3]
            for joint in self.joints
        }
        for name, (joint, point) in self.sites.items():
            if joint in transforms:
                result[name] = transforms[joint][:, :3, :3] @ point + transforms[joint][:, :3, 3]
        return result

    def joint_positions(
        self, bap_values: np.ndarray, mask: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """World position (m) of every joint centre in the pose the BAPs give."""
        transforms = self.pose(bap_values, mask)
        return {
            joint.name: transforms[joint.name][:3, :3] @ joint.center
            + transforms[joint.name][:3, 3]
            for joint in self.joints
        }

    def site_positions(
        self, bap_values: np.ndarray, mask: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """World position (m) of every end-effector site (skull tip, finger and toe tips)."""
        transforms = self.pose(bap_values, mask)
        return {
            name: transforms[joint][:3, :3] @ point + transforms[joint][:3, 3]
            for name, (joint, point) in self.sites.items()
        }


def _bap_vector(bap_values: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    values = np.asarray(bap_values, dtype=np.float64).reshape(-1)
    if values.shape[0] not in (NUM_BAPS, 186):
        raise Mp4fbaError(f"a BAP frame has {NUM_BAPS} values (or 186), not {values.shape[0]}")
    if mask is not None:
        mask = np.asarray(mask, bool).reshape(-1)
        if mask.shape != values.shape:
            raise Mp4fbaError(
                f"the BAP mask has {mask.shape[0]} entries for {values.shape[0]} values"
            )
        values = np.where(mask, values, 0.0)
    return np.concatenate([values, np.zeros(NUM_BAPS - values.shape[0])])


def _load_skeleton() -> Skeleton:
    dofs: dict[int, Dof] = {}
    for bap, name, joint, role, axis, kind in _data_rows("bap_dofs.tsv"):
        dofs[int(bap)] = Dof(int(bap), name, joint, role, _signed_axis(axis), kind)
    joints = [
        Joint(name, None if parent == "-" else parent, np.array([float(x), float(y), float(z)]))
        for name, parent, x, y, z in _data_rows("hanim_joints.tsv")
    ]
    by_name = {joint.name: joint for joint in joints}
    for dof in dofs.values():
        by_name[dof.joint].baps[dof.role] = dof.bap
    sites = {
        name: (joint, np.array([float(x), float(y), float(z)]))
        for name, joint, x, y, z in _data_rows("hanim_sites.tsv")
    }
    return Skeleton(joints, dofs, sites)


SKELETON = _load_skeleton()


def pose(bap_values: np.ndarray, mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """World 4x4 transform of every joint of the default H-Anim skeleton for one BAP frame."""
    return SKELETON.pose(bap_values, mask)


def joint_positions(
    bap_values: np.ndarray, mask: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """World position (m) of every joint of the default H-Anim skeleton for one BAP frame."""
    return SKELETON.joint_positions(bap_values, mask)
