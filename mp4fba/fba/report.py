"""`mp4fba info` for FBA streams: frames, rate, I/P planes, bit rates overall and per group."""

from __future__ import annotations

from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.decoder import decode
from mp4fba.params import BAP_GROUP_NAMES, bap, fap


def info_report(data: bytes, name: str, **options: Any) -> dict[str, Any]:
    """What the stream holds, as a JSON-ready dict (decodes it with `bap_steps`)."""
    try:
        decoded = decode(
            data, bap_steps=options.get("bap_steps", "std"), name=name, group_bits=True
        )
    except Mp4fbaError as error:
        raise error.located(file=name) from None
    frames = decoded.frames
    fps = decoded.fps
    n = len(frames)
    duration = (frames[-1].pts_ms - frames[0].pts_ms) / 1000 + (frames[-1].skip + 1) / fps
    seconds = duration if duration > 0 else n / fps

    def rate(bits: float) -> float:
        return round(bits / seconds / 1000, 4)

    total_bits = len(data) * 8
    groups = {
        label: bits
        for label, bits in sorted(
            decoded.stats["group_bits"].items(), key=lambda item: _group_key(item[0])
        )
    }
    parts = {
        "total": total_bits,
        "start and end codes, stuffing": total_bits - sum(f.bit_length for f in frames),
        "plane headers, I-frame part headers, masks and ranges": sum(f.header_bits for f in frames),
        "FAP part (its headers included)": sum(f.fap_bits for f in frames),
        "BAP part (its headers included)": sum(f.bap_bits for f in frames),
        "segments with no symbol (flush bits only)": round(groups.pop("headers", 0.0), 1),
    }
    report: dict[str, Any] = {
        "file": name,
        "kind": "FBA elementary stream (ISO/IEC 14496-2), predictive mode",
        "bytes": len(data),
        "frames": n,
        "frame_numbers_with_skips": int(frames[-1].number + frames[-1].skip + 1),
        "fps": fps,
        "frame_rate_fields": {
            "frame_rate": frames[0].frame_rate,
            "seconds": frames[0].seconds,
            "frequency_offset": frames[0].frequency_offset,
        },
        "duration_s": round(seconds, 6),
        "intra_frames": sum(f.is_intra for f in frames),
        "predicted_frames": sum(not f.is_intra for f in frames),
        "paramset": sorted({f.paramset for f in frames}),
        "fap_quant": sorted({f.fap_quant for f in frames if f.fap_quant >= 0}),
        "bap_quant": sorted({f.bap_quant for f in frames if f.bap_quant >= 0}),
        "bap_steps": options.get("bap_steps", "std"),
        "plane_start_codes": decoded.has_plane_start_codes,
        "kbit_s": rate(total_bits),
        "kbit_s_at_30fps": round(total_bits / n * 30 / 1000, 4),
        "bits": parts,
        "groups": {
            label: {"bits": round(bits, 1), "kbit_s": rate(bits)} for label, bits in groups.items()
        },
        "active_faps": _active(decoded.active_counts("FAP"), fap),
        "active_baps": _active(decoded.active_counts("BAP"), bap),
        "trailing_bytes": decoded.trailing_bytes,
    }
    return report


def _group_key(label: str) -> tuple[int, int]:
    if label == "headers":
        return (9, 0)
    kind, _, number = label.split()
    return (0 if kind == "FAP" else 1, int(number))


def _active(counts: list[int], lookup: Any) -> list[dict[str, Any]]:
    """The parameters sent in some frame: number, name and the frames that send it."""
    return [
        {"number": i + 1, "name": lookup(i + 1).name, "frames": count}
        for i, count in enumerate(counts)
        if count
    ]


def format_report(report: dict[str, Any]) -> str:
    """The report as text for a person."""
    lines = [
        f"{report['file']}: {report['kind']}",
        (
            f"  {report['bytes']} bytes, {report['frames']} frames at {report['fps']:g} fps "
            f"(frame_rate {report['frame_rate_fields']['frame_rate']}, seconds "
            f"{report['frame_rate_fields']['seconds']}, frequency_offset "
            f"{report['frame_rate_fields']['frequency_offset']}), {report['duration_s']:g} s"
        ),
        (
            f"  {report['intra_frames']} I and {report['predicted_frames']} P frames; paramset "
            f"{', '.join(map(str, report['paramset']))}; fap_quant {report['fap_quant'] or '-'}; "
            f"bap_quant {report['bap_quant'] or '-'} (BAP steps: {report['bap_steps']})"
        ),
        f"  plane start codes: {'yes' if report['plane_start_codes'] else 'no (bit-contiguous)'}",
        f"  {report['kbit_s']:g} kbit/s ({report['kbit_s_at_30fps']:g} kbit/s at 30 fps)",
        "  bits:",
    ]
    for key, bits in report["bits"].items():
        lines.append(f"    {key}: {bits:g}")
    lines.append("  arithmetic-coded bits per group (shared out by code length):")
    for label, entry in report["groups"].items():
        suffix = ""
        if label.startswith("BAP group"):
            suffix = f" ({BAP_GROUP_NAMES[int(label.split()[-1]) - 1]})"
        lines.append(f"    {label}{suffix}: {entry['bits']:g} bits, {entry['kbit_s']:g} kbit/s")
    for key, title in (("active_faps", "FAPs"), ("active_baps", "BAPs")):
        if report[key]:
            items = ", ".join(f"{a['number']} {a['name']} ({a['frames']})" for a in report[key])
            lines.append(f"  active {title} (frames sent): {items}")
    if report["trailing_bytes"]:
        lines.append(f"  {report['trailing_bytes']} bytes follow the end code")
    return "\n".join(lines)
