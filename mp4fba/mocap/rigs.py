"""Rig maps: which H-Anim joints each joint of a BVH rig drives.

A map is a TSV file (``bvh_joint<TAB>hanim joints``): the H-Anim joints a BVH joint drives, parent
first and separated by spaces, or ``-`` for a known joint that drives none (its rotation is folded
into its children). Built-in maps for the CMU, Mixamo and MocapBank rigs live in ``rigs/``. BVH
joint names are compared without case and without a namespace prefix (``mixamorig:Hips``).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from itertools import pairwise
from pathlib import Path

from mp4fba.body.skeleton import SKELETON
from mp4fba.errors import Mp4fbaError
from mp4fba.formats.bvh import Bvh

RIG_NAMES = ("cmu", "mixamo", "mocapbank")
# A rig published under several namings: each a map file; the one knowing most joints is used.
# CMU: the cgspeed conversion (cmu.tsv), the Daz-friendly one, and the ASF bone names.
RIG_VARIANTS = {"cmu": ("cmu", "cmu_daz", "cmu_asf")}
MIN_DETECTED_SHARE = 0.6  # auto detection needs this share of the BVH's joints to be known to a map


def bare_name(name: str) -> str:
    """A joint name without namespace prefix, in lower case: 'mixamorig:LeftArm' -> 'leftarm'."""
    return name.rsplit(":", 1)[-1].strip().lower()


@dataclass
class RigMap:
    """BVH joint (bare name) -> the H-Anim joints it drives (empty: drives none)."""

    name: str
    joints: dict[str, tuple[str, ...]]

    def hanim_joints(self, bvh_name: str) -> tuple[str, ...] | None:
        """The H-Anim joints `bvh_name` drives; () if it drives none; None if the map lacks it."""
        return self.joints.get(bare_name(bvh_name))

    def share_known(self, bvh: Bvh) -> float:
        """The share of the BVH's joints that this map names."""
        known = sum(1 for joint in bvh.joints if bare_name(joint.name) in self.joints)
        return known / len(bvh.joints)


def parse_rig_map(text: str, name: str = "") -> RigMap:
    """Parse a rig map TSV; every H-Anim joint must exist and be driven by one BVH joint only."""
    joints: dict[str, tuple[str, ...]] = {}
    driven: dict[str, str] = {}
    header_seen = False
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split("\t") if "\t" in line else line.split(None, 1)
        if not header_seen and fields[0].strip().lower() == "bvh_joint":
            header_seen = True
            continue
        if len(fields) != 2 or not fields[0].strip() or not fields[1].strip():
            raise Mp4fbaError(
                "a rig map line is '<bvh joint><TAB><H-Anim joints or ->'",
                file=name or None,
                line=number,
            )
        bvh_joint = bare_name(fields[0])
        targets = () if fields[1].strip() == "-" else tuple(fields[1].split())
        for target in targets:
            if target not in SKELETON:
                tabless = (
                    ""
                    if "\t" in line
                    else (
                        f"this line has no tab, so it reads as BVH joint {fields[0].strip()!r} "
                        "driving what follows; a rig map line is "
                        "'<bvh joint><TAB><H-Anim joints or "
                        "->', and "
                    )
                )
                raise Mp4fbaError(
                    f"{tabless}{target!r} is not an H-Anim joint of the BAP skeleton",
                    file=name or None,
                    line=number,
                )
            if target in driven:
                raise Mp4fbaError(
                    f"H-Anim joint {target} is already driven by {driven[target]}",
                    file=name or None,
                    line=number,
                )
            driven[target] = fields[0].strip()
        _check_chain(targets, name, number)
        if bvh_joint in joints:
            raise Mp4fbaError(
                f"BVH joint {fields[0].strip()} is listed twice", file=name or None, line=number
            )
        joints[bvh_joint] = targets
    if not joints:
        raise Mp4fbaError("the rig map names no joints", file=name or None)
    return RigMap(Path(name).stem if name else "custom", joints)


def _check_chain(targets: tuple[str, ...], name: str, number: int) -> None:
    for parent, child in pairwise(targets):
        if SKELETON.joint(child).parent != parent:
            raise Mp4fbaError(
                f"{child} is not a child of {parent}: the H-Anim joints of one BVH joint "
                "must form a chain, parent first",
                file=name or None,
                line=number,
            )


def load_rig(name: str, bvh: Bvh | None = None) -> RigMap:
    """One of the built-in rig maps: 'cmu', 'mixamo' or 'mocapbank' (for a rig with several
    namings, the one that knows most of `bvh`'s joints; without a BVH, the first)."""
    if name not in RIG_NAMES:
        raise Mp4fbaError(f"unknown rig {name!r}; the built-in rigs are {', '.join(RIG_NAMES)}")
    variants = [_load_map_file(variant, name) for variant in RIG_VARIANTS.get(name, (name,))]
    if bvh is None or len(variants) == 1:
        return variants[0]
    return max(variants, key=lambda variant: variant.share_known(bvh))


def _load_map_file(file_stem: str, rig_name: str) -> RigMap:
    text = (
        resources.files("mp4fba.mocap")
        .joinpath("rigs", f"{file_stem}.tsv")
        .read_text(encoding="utf-8")
    )
    rig = parse_rig_map(text, f"{file_stem}.tsv")
    rig.name = rig_name
    return rig


def read_rig_map(path: str | Path) -> RigMap:
    """A user's rig map file."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise Mp4fbaError(f"cannot read the rig map: {error.strerror}", file=str(path)) from None
    return parse_rig_map(text, str(path))


def detect_rig(bvh: Bvh) -> RigMap:
    """The built-in rig that knows most of the BVH's joints (ties go to the rig listed first)."""
    scored = [(load_rig(name, bvh).share_known(bvh), name) for name in RIG_NAMES]
    best_share, best = max(scored, key=lambda item: item[0])
    if best_share < MIN_DETECTED_SHARE:
        shares = ", ".join(f"{name} {share:.0%}" for share, name in scored)
        raise Mp4fbaError(
            f"the BVH's joints match no built-in rig ({shares} of its joints known); "
            "give a rig map with --map",
            file=bvh.name or None,
        )
    return load_rig(best, bvh)


def resolve_rig(bvh: Bvh, rig: str | RigMap = "auto", map_file: str | Path | None = None) -> RigMap:
    """The rig map to use: a user map file, a named built-in rig, or auto detection."""
    if map_file is not None:
        return read_rig_map(map_file)
    if isinstance(rig, RigMap):
        return rig
    return detect_rig(bvh) if rig == "auto" else load_rig(rig, bvh)
