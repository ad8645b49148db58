"""Demo step: check the example scenes and write each one back in our normalised XMT-A."""

from __future__ import annotations

from pathlib import Path

from bifs.check import check
from bifs.scene import canonical
from bifs.xmt import read_xmt, write_xmt
from mp4fba.outputs import write_bytes_atomic


def demo_step(examples: Path, out: Path) -> list[str]:
    """`mp4fba check` every examples/*.xmt, write it to out/scene/NAME.normalised.xmt and
    confirm that the written file reads back as the same scene."""
    lines: list[str] = []
    for path in sorted(Path(examples).glob("*.xmt")):
        data = path.read_bytes()
        problems = check(data, path.name)
        if problems:
            lines.append(f"{path.name}: {len(problems)} problem(s)")
            lines.extend(f"  {problem}" for problem in problems)
            continue
        doc = read_xmt(data, path.name)
        target = Path(out) / "scene" / f"{path.stem}.normalised.xmt"
        written = write_xmt(doc)
        write_bytes_atomic(target, written)
        same = canonical(read_xmt(written, str(target)), names=True) == canonical(doc, names=True)
        nodes = sum(1 for _ in doc.nodes())
        lines.append(
            f"{path.name}: schema and semantic checks OK; {nodes} nodes, "
            f"{len(doc.node_ids)} DEF'd, {len(doc.stream_units('bifs'))} BIFS and "
            f"{len(doc.stream_units('od'))} OD access units -> {target} "
            f"({'reads back the same' if same else 'DIFFERS when read back'})"
        )
    if not lines:
        lines.append(f"no .xmt scene in {examples}")
    return lines
