"""Descriptors as `mp4fba info` shows them: plain JSON values, and indented text lines of that
JSON. Shared by `systems/report.py` and the stream kinds' report hooks (`systems/kinds/`)."""

from __future__ import annotations

import dataclasses
import sys
from typing import Any


def to_json(value: Any) -> Any:
    """Descriptors, numpy values and bytes as plain JSON values (bytes as hex)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {"descriptor": type(value).__name__}
        tag = getattr(type(value), "tag", None)  # the tag a descriptor class is registered by
        if isinstance(tag, int):
            out["tag"] = tag
        out.update(
            {
                f.name: to_json(getattr(value, f.name))
                for f in dataclasses.fields(value)
                if f.name != "size_field_bytes" or getattr(value, f.name)
            }
        )
        return out
    if isinstance(value, (bytes, bytearray, memoryview)):
        return bytes(value).hex()
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, dict):
        return {str(k): to_json(v) for k, v in value.items() if k != "_io"}
    numpy = sys.modules.get("numpy")  # a value can be an array only when numpy is loaded
    if numpy is not None and isinstance(value, numpy.ndarray):
        return value.tolist()
    if numpy is not None and isinstance(value, numpy.generic):
        return value.item()
    return value


def descriptor_lines(value: Any, depth: int) -> list[str]:
    """A descriptor's JSON (`to_json`) as text lines indented by `depth` levels."""
    pad = "  " * depth
    if not isinstance(value, dict):
        return [f"{pad}{value}"]
    lines = [f"{pad}{value.get('descriptor', '')}"]
    for key, item in value.items():
        if key == "descriptor" or item in (None, [], "") or key == "reserved":
            continue
        if isinstance(item, dict):
            lines.append(f"{pad}  {key}:")
            lines += descriptor_lines(item, depth + 2)
        elif isinstance(item, list) and item and isinstance(item[0], dict):
            lines.append(f"{pad}  {key}:")
            for entry in item:
                lines += descriptor_lines(entry, depth + 2)
        else:
            lines.append(f"{pad}  {key} = {item}")
    return lines
