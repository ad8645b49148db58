"""XMT-A (ISO/IEC 14496-11) for the scenes of this project: the reader (`bifs.xmt_reader`) and
the writer (`bifs.xmt_writer`), gathered here under the names callers use."""

from __future__ import annotations

from bifs.xmt_reader import (
    EXTENDED,
    MAX_DEPTH,
    MAX_DOCUMENT_BYTES,
    XMTA_NAMESPACE,
    od_names,
    parse_xml,
    read_parsed,
    read_xmt,
    read_xmt_file,
)
from bifs.xmt_writer import format_field, format_float32, write_xmt

__all__ = [
    "EXTENDED",
    "MAX_DEPTH",
    "MAX_DOCUMENT_BYTES",
    "XMTA_NAMESPACE",
    "format_field",
    "format_float32",
    "od_names",
    "parse_xml",
    "read_parsed",
    "read_xmt",
    "read_xmt_file",
    "write_xmt",
]
