"""Regenerate the package's parameter tables from the project's spec folder (../shared/spec).

Run ``python -m mp4fba.params.generate [SPEC_DIR]``; the written TSV files are committed, and
``tests/test_params.py`` checks that they still equal what this script makes from the spec.
"""

from __future__ import annotations

import csv
import re
import sys
from collections.abc import Iterable
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_SPEC = HERE.parents[2] / "shared" / "spec"

FAP_COLUMNS = (
    "number",
    "name",
    "node_field",
    "description",
    "group",
    "unit",
    "bidirectional",
    "direction",
    "step",
    "i_range",
    "p_range",
    "fdp_subgroup",
)
BAP_COLUMNS = (
    "number",
    "name",
    "node_field",
    "description",
    "group",
    "joint",
    "unit",
    "step_std",
    "step_visage",
)
# FAP 1/2 have no low-level range in fap_table.tsv; their I/P columns hold the blend/intensity
# limit 63 (the select limits are the viseme/expression counts).
HIGH_LEVEL_RANGE = 63
NOT_APPLICABLE = {"na", "NOT FOUND"}


def _read_tsv(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle, delimiter="\t"))


def _blank_if_missing(text: str) -> str:
    return "" if text.strip() in NOT_APPLICABLE else text.strip()


def _node_fields(path: Path, key: str) -> dict[int, str]:
    return {int(row[key]): row["gpac_bifs_field_name"].strip() for row in _read_tsv(path)}


def fap_rows(spec: Path) -> list[dict[str, str]]:
    """The rows of faps.tsv, made from fap_table.tsv and FAP_node_fields.tsv."""
    node_fields = _node_fields(spec / "node_field_names" / "FAP_node_fields.tsv", "fap")
    rows = []
    for row in _read_tsv(spec / "fap_table.tsv"):
        number = int(row["fap"])
        high_level = number <= 2
        rows.append(
            {
                "number": str(number),
                "name": row["name"].strip(),
                "node_field": node_fields[number],
                "description": row["description"].strip(),
                "group": row["group"].strip(),
                "unit": _blank_if_missing(row["units"]),
                "bidirectional": "1" if row["uni_bi"].strip() == "B" else "0",
                "direction": _blank_if_missing(row["pos_motion"]),
                "step": row["quant_step_QP"].strip(),
                "i_range": str(HIGH_LEVEL_RANGE)
                if high_level
                else row["I_range_default(+-)"].strip(),
                "p_range": str(HIGH_LEVEL_RANGE)
                if high_level
                else row["P_range_default(+-)"].strip(),
                "fdp_subgroup": _blank_if_missing(row["fdp_subgroup"]),
            }
        )
    return rows


def _bap_name(text: str) -> str:
    # Extension BAPs have no public name; the spec writes
    # "extension_bap_187 (no public name found)".
    return text.split(" (", 1)[0].strip()


def _bap_unit(text: str) -> str:
    text = text.strip()
    if text.startswith("translation"):
        return "translation"
    return _blank_if_missing(text)


def bap_rows(spec: Path) -> list[dict[str, str]]:
    """The rows of baps.tsv, made from bap_table.tsv and BAP_node_fields.tsv."""
    node_fields = _node_fields(spec / "node_field_names" / "BAP_node_fields.tsv", "bap")
    rows = []
    for row in _read_tsv(spec / "bap_table.tsv"):
        number = int(row["bap"])
        rows.append(
            {
                "number": str(number),
                "name": _bap_name(row["name"]),
                "node_field": node_fields[number],
                "description": row["description"].strip(),
                "group": row["group"].strip(),
                "joint": _blank_if_missing(row["joint(H-Anim)"]),
                "unit": _bap_unit(row["unit"]),
                "step_std": row["quant_step_QP_std"].strip(),
                "step_visage": row["quant_step_QP_visage_experimental"].strip(),
            }
        )
    return rows


def bap_group_rows(spec: Path) -> list[dict[str, str]]:
    """One row per BAP group: number, inferred name and its BAPs in coding order."""
    members: dict[int, list[int]] = {}
    names: dict[int, str] = {}
    for row in _read_tsv(spec / "bap_table.tsv"):
        group = int(row["group"])
        members.setdefault(group, []).append(int(row["bap"]))
        names[group] = row["group_name(inferred)"].strip()
    # 14496-2 Annex C (the notes' BAP groups): within a group the coding order is the
    # listed order, which is ascending BAP number in every group.
    return [
        {"group": str(g), "name": names[g], "baps": " ".join(map(str, sorted(members[g])))}
        for g in sorted(members)
    ]


def _markdown_table_after(text: str, heading: str) -> list[list[str]]:
    start = text.index(heading)
    rows: list[list[str]] = []
    for line in text[start:].splitlines()[1:]:
        if not line.startswith("|"):
            if rows:
                break
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if set("".join(cells)) <= {"-"}:
            continue
        rows.append(cells)
    return rows[1:]  # without the header row


def _word_list(text: str) -> str:
    if text in {"—", "-", ""} or text.startswith("none"):
        return ""
    return " ".join(part.strip() for part in text.split(","))


def viseme_rows(spec: Path) -> list[dict[str, str]]:
    """The 15 visemes of fba_stream.md §3 (phonemes and example words space-separated)."""
    text = (spec / "fba_stream.md").read_text(encoding="utf-8")
    return [
        {
            "number": number,
            "name": name,
            "phonemes": _word_list(phonemes),
            "examples": _word_list(examples),
        }
        for number, name, phonemes, examples in _markdown_table_after(text, "Visemes (")
    ]


def expression_rows(spec: Path) -> list[dict[str, str]]:
    """The 7 expressions of fba_stream.md §3."""
    text = (spec / "fba_stream.md").read_text(encoding="utf-8")
    return [
        {"number": number, "name": name, "description": "" if desc in {"—", "-"} else desc}
        for number, name, desc in _markdown_table_after(text, "Expressions (")
    ]


def bap_pred_scale_rows(spec: Path) -> list[dict[str, str]]:
    """bap_pred_scale[bap_quant] of fba_stream.md §1.4."""
    text = (spec / "fba_stream.md").read_text(encoding="utf-8")
    match = re.search(r"bap_pred_scale\[32\] = \{([0-9, ]+)\}", text)
    if match is None:
        raise SystemExit("fba_stream.md no longer lists bap_pred_scale[32]")
    values = [int(v) for v in match.group(1).split(",")]
    return [{"bap_quant": str(q), "scale": str(v)} for q, v in enumerate(values)]


def tsv_text(rows: Iterable[dict[str, str]], columns: Iterable[str]) -> str:
    """Rows as TSV text with a header line, LF line ends."""
    columns = tuple(columns)
    lines = ["\t".join(columns)]
    for row in rows:
        cells = [row[c] for c in columns]
        if any("\t" in cell or "\n" in cell for cell in cells):
            raise SystemExit(f"a cell of {row} holds a tab or newline")
        lines.append("\t".join(cells))
    return "\n".join(lines) + "\n"


def generated_files(spec: Path) -> dict[str, str]:
    """File name -> text of every generated table."""
    return {
        "faps.tsv": tsv_text(fap_rows(spec), FAP_COLUMNS),
        "baps.tsv": tsv_text(bap_rows(spec), BAP_COLUMNS),
        "bap_groups.tsv": tsv_text(bap_group_rows(spec), ("group", "name", "baps")),
        "visemes.tsv": tsv_text(viseme_rows(spec), ("number", "name", "phonemes", "examples")),
        "expressions.tsv": tsv_text(expression_rows(spec), ("number", "name", "description")),
        "bap_pred_scale.tsv": tsv_text(bap_pred_scale_rows(spec), ("bap_quant", "scale")),
    }


def main(argv: list[str]) -> None:
    """Write the tables next to this file from the spec folder given (or ../shared/spec)."""
    spec = Path(argv[0]) if argv else DEFAULT_SPEC
    for name, text in generated_files(spec).items():
        (HERE / name).write_text(text, encoding="utf-8", newline="\n")
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main(sys.argv[1:])
