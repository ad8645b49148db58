"""FAP and BAP tables (ISO/IEC 14496-2 Annex C), FAPU, visemes.

The tables are TSV files in this package, made by ``generate.py`` from the spec folder and
loaded once on import. Look-ups:

- ``fap(key)`` / ``bap(key)`` take a number, or a name: the 14496-2 (research table) name is
  tried first, then the BIFS node field name. Six FAP node fields differ from the 14496-2 names
  and one of them collides: ``stretch_l_cornerlip`` is FAP 6's 14496-2 name but FAP 53's field
  in the BIFS FAP node. ``fap("stretch_l_cornerlip")`` therefore gives FAP 6; use
  ``fap_by_node_field`` when the name comes from a BIFS scene and ``fap_by_name`` when it must be
  a 14496-2 name.
"""

from __future__ import annotations

import csv
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import TYPE_CHECKING, TypeVar

from mp4fba.errors import Mp4fbaError

if TYPE_CHECKING:  # numpy is imported by the functions that return arrays: the tables need none
    import numpy as np

NUM_FAPS = 68
NUM_BAPS = 296
NUM_PREDEFINED_BAPS = 186
NUM_VISEMES = 15
NUM_EXPRESSIONS = 7
BAP_STEP_TABLES = ("std", "visage")


@dataclass(frozen=True)
class FapInfo:
    """One FAP: number, names, unit, direction, quantiser step QP and default I/P ranges.

    ``unit``, ``direction`` and ``fdp_subgroup`` are "" for FAPs 1 and 2 (not applicable);
    their ``i_range``/``p_range`` hold the blend/intensity limit 63.
    """

    number: int
    name: str
    node_field: str
    description: str
    group: int
    unit: str
    bidirectional: bool
    direction: str
    step: int
    i_range: int
    p_range: int
    fdp_subgroup: str

    @property
    def feature_point(self) -> str:
        """The FDP feature point the FAP moves, e.g. "2.1" (group.subgroup); "" for FAP 1/2."""
        return f"{self.group}.{self.fdp_subgroup}" if self.fdp_subgroup else ""


@dataclass(frozen=True)
class BapInfo:
    """One BAP: number, names, group, H-Anim joint, unit and the two quantiser step tables.

    ``joint`` and ``unit`` are "" where the spec has NOT FOUND (extension BAPs 187..296);
    ``unit`` is "translation" for BAPs 181..183, whose length unit is not confirmed.
    """

    number: int
    name: str
    node_field: str
    description: str
    group: int
    joint: str
    unit: str
    step_std: int
    step_visage: int


@dataclass(frozen=True)
class Viseme:
    """One viseme (FAP 1 viseme_select value): name, phonemes and example words."""

    number: int
    name: str
    phonemes: tuple[str, ...]
    examples: tuple[str, ...]


@dataclass(frozen=True)
class Expression:
    """One facial expression (FAP 2 expression_select value)."""

    number: int
    name: str
    description: str


def _rows(file_name: str) -> list[dict[str, str]]:
    text = resources.files(__package__).joinpath(file_name).read_text(encoding="utf-8")
    return list(csv.DictReader(text.splitlines(), delimiter="\t"))


def _load_faps() -> tuple[FapInfo, ...]:
    return tuple(
        FapInfo(
            number=int(r["number"]),
            name=r["name"],
            node_field=r["node_field"],
            description=r["description"],
            group=int(r["group"]),
            unit=r["unit"],
            bidirectional=r["bidirectional"] == "1",
            direction=r["direction"],
            step=int(r["step"]),
            i_range=int(r["i_range"]),
            p_range=int(r["p_range"]),
            fdp_subgroup=r["fdp_subgroup"],
        )
        for r in _rows("faps.tsv")
    )


def _load_baps() -> tuple[BapInfo, ...]:
    return tuple(
        BapInfo(
            number=int(r["number"]),
            name=r["name"],
            node_field=r["node_field"],
            description=r["description"],
            group=int(r["group"]),
            joint=r["joint"],
            unit=r["unit"],
            step_std=int(r["step_std"]),
            step_visage=int(r["step_visage"]),
        )
        for r in _rows("baps.tsv")
    )


def _fap_groups(faps: Sequence[FapInfo]) -> tuple[tuple[int, ...], ...]:
    # FAP groups are contiguous runs of FAP numbers; coding order is FAP-number order.
    groups: dict[int, list[int]] = {}
    for info in faps:
        groups.setdefault(info.group, []).append(info.number)
    return tuple(tuple(groups[g]) for g in sorted(groups))


FAPS: tuple[FapInfo, ...] = _load_faps()
BAPS: tuple[BapInfo, ...] = _load_baps()
FAP_GROUPS: tuple[tuple[int, ...], ...] = _fap_groups(FAPS)
BAP_GROUPS: tuple[tuple[int, ...], ...] = tuple(
    tuple(int(b) for b in r["baps"].split()) for r in _rows("bap_groups.tsv")
)
BAP_GROUP_NAMES: tuple[str, ...] = tuple(r["name"] for r in _rows("bap_groups.tsv"))
BAP_PRED_SCALE: tuple[int, ...] = tuple(int(r["scale"]) for r in _rows("bap_pred_scale.tsv"))
VISEMES: tuple[Viseme, ...] = tuple(
    Viseme(int(r["number"]), r["name"], tuple(r["phonemes"].split()), tuple(r["examples"].split()))
    for r in _rows("visemes.tsv")
)
EXPRESSIONS: tuple[Expression, ...] = tuple(
    Expression(int(r["number"]), r["name"], r["description"]) for r in _rows("expressions.tsv")
)

_FAP_BY_NAME = {info.name: info for info in FAPS}
_FAP_BY_NODE_FIELD = {info.node_field: info for info in FAPS}
_BAP_BY_NAME = {info.name: info for info in BAPS}
_BAP_BY_NODE_FIELD = {info.node_field: info for info in BAPS}
FAP_STEPS: tuple[int, ...] = tuple(info.step for info in FAPS)  # QP, index = FAP number - 1
BAP_STEPS: dict[str, tuple[int, ...]] = {  # BQP of each table, index = BAP number - 1
    "std": tuple(info.step_std for info in BAPS),
    "visage": tuple(info.step_visage for info in BAPS),
}


Info = TypeVar("Info", "FapInfo", "BapInfo")


def _check_number(number: int, count: int, what: str) -> int:
    if not 1 <= number <= count:
        raise Mp4fbaError(f"there is no {what} {number}: {what}s are numbered 1 to {count}")
    return number - 1


def _number_key(key: object, what: str) -> int | None:
    if isinstance(key, bool):
        raise Mp4fbaError(f"a {what} is named by a number or a name, not by {key!r}")
    if isinstance(key, numbers.Integral):  # numpy's integers too
        return int(key)
    if isinstance(key, str) and key.strip().isdigit():
        return int(key)
    if not isinstance(key, str):
        raise Mp4fbaError(f"a {what} is named by a number or a name, not by {key!r}")
    return None


def _named(table: Mapping[str, Info], name: str, missing: str) -> Info:
    try:
        return table[name]
    except KeyError:
        raise Mp4fbaError(missing) from None


def _parameter(
    key: int | str,
    what: str,
    numbered: Sequence[Info],
    by_name: Mapping[str, Info],
    by_node_field: Mapping[str, Info],
) -> Info:
    """A FAP or BAP by number, by 14496-2 name, or else by BIFS node field name."""
    number = _number_key(key, what)
    if number is not None:
        return numbered[_check_number(number, len(numbered), what)]
    assert isinstance(key, str)
    info = by_name.get(key) or by_node_field.get(key)
    if info is None:
        raise Mp4fbaError(f"no {what} is called {key!r} (neither a 14496-2 name nor a BIFS field)")
    return info


def fap_by_name(name: str) -> FapInfo:
    """The FAP with this 14496-2 name (e.g. "stretch_l_cornerlip" = FAP 6)."""
    return _named(_FAP_BY_NAME, name, f"no FAP has the 14496-2 name {name!r}")


def fap_by_node_field(name: str) -> FapInfo:
    """The FAP with this field name in the BIFS FAP node (e.g. "stretch_l_cornerlip" = FAP 53)."""
    return _named(_FAP_BY_NODE_FIELD, name, f"no field of the BIFS FAP node is called {name!r}")


def fap(key: int | str) -> FapInfo:
    """A FAP by number (1..68), by 14496-2 name, or else by BIFS node field name."""
    return _parameter(key, "FAP", FAPS, _FAP_BY_NAME, _FAP_BY_NODE_FIELD)


def bap_by_name(name: str) -> BapInfo:
    """The BAP with this 14496-2 name (e.g. "vc1_roll")."""
    return _named(_BAP_BY_NAME, name, f"no BAP has the 14496-2 name {name!r}")


def bap_by_node_field(name: str) -> BapInfo:
    """The BAP with this field name in the BIFS BAP node (e.g. "vc1roll")."""
    return _named(_BAP_BY_NODE_FIELD, name, f"no field of the BIFS BAP node is called {name!r}")


def bap(key: int | str) -> BapInfo:
    """A BAP by number (1..296), by 14496-2 name, or else by BIFS node field name."""
    return _parameter(key, "BAP", BAPS, _BAP_BY_NAME, _BAP_BY_NODE_FIELD)


def fap_steps() -> np.ndarray:
    """QP of every FAP as int64 (68,); column i = FAP i+1 (FAP 1 and 2 have 1)."""
    import numpy as np

    return np.array(FAP_STEPS, np.int64)


def bap_steps(table: str = "std") -> np.ndarray:
    """BQP of every BAP as int64 (296,): the standard table ("std") or visage's ("visage")."""
    import numpy as np

    try:
        return np.array(BAP_STEPS[table], np.int64)
    except (KeyError, TypeError):
        raise Mp4fbaError(
            f"unknown BAP step table {table!r}: use one of {', '.join(BAP_STEP_TABLES)}"
        ) from None


def bap_group_of(number: int) -> int:
    """The BAP group (1..24) that BAP `number` belongs to."""
    return bap(number).group


# FAPU from the neutral face (14496-2 Annex C, points as used by vAcademia's calculate_FAPU).
FAPU_POINTS: Mapping[str, tuple[str, str]] = {
    "irisd": ("3.1", "3.3"),
    "es": ("3.1", "3.2"),
    "ens": ("3.11", "9.15"),
    "mns": ("9.15", "2.2"),
    "mw": ("8.3", "8.4"),
}
ANGLE_UNIT_RAD = 1e-5  # AU


@dataclass(frozen=True)
class Fapu:
    """Facial animation parameter units: each is the neutral-face distance / 1024
    (AU = 1e-5 rad)."""

    irisd: float
    es: float
    ens: float
    mns: float
    mw: float

    @property
    def au(self) -> float:
        """The angle unit in radians."""
        return ANGLE_UNIT_RAD

    def unit(self, name: str) -> float:
        """The size of a FAP unit given by its table name ("MNS", "AU", ...)."""
        key = name.lower()
        if key == "au":
            return ANGLE_UNIT_RAD
        if key not in FAPU_POINTS:
            raise Mp4fbaError(f"{name!r} is not a FAP unit: use IRISD, ES, ENS, MNS, MW or AU")
        return float(getattr(self, key))


def _point(points: Mapping[str, Sequence[float]], name: str, unit: str) -> np.ndarray:
    import numpy as np

    if name not in points:
        raise Mp4fbaError(
            f"feature point {name} is needed for the FAPU {unit.upper()}, "
            "and the face does not give it"
        )
    try:
        coords = np.asarray(points[name], dtype=float)
    except (TypeError, ValueError):
        raise Mp4fbaError(f"feature point {name} is not a list of coordinates") from None
    if coords.ndim != 1 or len(coords) not in (2, 3) or not np.all(np.isfinite(coords)):
        raise Mp4fbaError(f"feature point {name} must have 2 or 3 finite coordinates")
    return coords


def fapu_from_feature_points(points: Mapping[str, Sequence[float]]) -> Fapu:
    """FAPU of a neutral face from its FDP feature points ("3.1": (x, y, z), ...).

    Each unit is the Euclidean distance between the two points of FAPU_POINTS, / 1024.
    """
    units: dict[str, float] = {}
    for unit, (first, second) in FAPU_POINTS.items():
        a, b = _point(points, first, unit), _point(points, second, unit)
        if a.shape != b.shape:
            raise Mp4fbaError(f"feature points {first} and {second} have different dimensions")
        distance = float(math.dist(a, b))
        if distance == 0.0:
            raise Mp4fbaError(
                f"feature points {first} and {second} coincide, so the FAPU "
                f"{unit.upper()} would be 0"
            )
        units[unit] = distance / 1024.0
    return Fapu(**units)


__all__ = [
    "BAPS",
    "BAP_GROUPS",
    "BAP_GROUP_NAMES",
    "BAP_PRED_SCALE",
    "BAP_STEP_TABLES",
    "EXPRESSIONS",
    "FAPS",
    "FAPU_POINTS",
    "FAP_GROUPS",
    "NUM_BAPS",
    "NUM_EXPRESSIONS",
    "NUM_FAPS",
    "NUM_PREDEFINED_BAPS",
    "NUM_VISEMES",
    "VISEMES",
    "BapInfo",
    "Expression",
    "FapInfo",
    "Fapu",
    "Viseme",
    "bap",
    "bap_by_name",
    "bap_by_node_field",
    "bap_group_of",
    "bap_steps",
    "fap",
    "fap_by_name",
    "fap_by_node_field",
    "fap_steps",
    "fapu_from_feature_points",
]
