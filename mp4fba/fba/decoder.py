"""Decoder of the FBA elementary stream, predictive mode.

Follows 14496-2 fba_object() and the reference decoder. The decoder itself needs no
numpy (so that `mp4fba info` starts quickly): a part's values live in `array.array`s that the
compiled coder updates in place, and the Track (numpy arrays) is built when first asked for.
"""

from __future__ import annotations

import io
import math
from array import array
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from construct import ConstructError

from mp4fba.bitgrammar import expand_bits
from mp4fba.bits import bit_at, read_bits_at
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import layout, syntax
from mp4fba.fba.arith import PartModels, apply_levels
from mp4fba.fba.rate import FrameRate
from mp4fba.inputs import SNIFF_BYTES, recognised
from mp4fba.params import BAP_GROUPS, FAP_GROUPS, NUM_BAPS, NUM_FAPS

if TYPE_CHECKING:
    from mp4fba.animation import Track

DEFAULT_FRAME_RATE = 30.0  # used when no I frame has sent a frame rate (V-DEC; decisions.md)
PADDING = bytes(16)  # zero bits the arithmetic decoder may look ahead into
KNOWN_CODES = frozenset((syntax.END_CODE, *syntax.PLANE_START_CODES, *syntax.OBJECT_START_CODES))
PARSE_WINDOW = 1024  # bytes bit-expanded for a header grammar at first (grown when too short)
COMPILE_AFTER = 8  # a header grammar is compiled (7 to 30 ms) once used this many times
_GRAMMARS = {
    "plane_header_parser": syntax.fba_object_plane_header,
    "fap_intra_parser": syntax.fap_intra_header,
    "bap_intra_parser": syntax.bap_intra_header,
}
_GRAMMAR_USES = dict.fromkeys(_GRAMMARS, 0)


def _grammar(name: str) -> Any:
    """A header grammar: as written for its first uses, compiled (syntax.py) after that."""
    uses = _GRAMMAR_USES[name] = _GRAMMAR_USES[name] + 1
    return getattr(syntax, name) if uses > COMPILE_AFTER else _GRAMMARS[name]


@dataclass
class FrameInfo:
    """One decoded fba_object_plane: type, time and place in the stream."""

    index: int  # 0-based count of decoded planes
    number: int  # frame number counting skipped frames (the n of .dec.txt)
    is_intra: bool
    paramset: int  # fba_paramset_mask of this plane
    pts_ms: float  # our timestamp: time code, else accumulated at the true frame rate
    ref_pts: int  # the timestamp the reference (visage) decoder computes, quirks included
    bit_offset: int  # first bit of the plane header (after any plane start code)
    bit_length: int = 0  # bits of the plane itself, up to the next stuffing/start code or plane
    start_code_offset: int | None = None  # bit offset of a plane start code before it, if any
    fap_quant: int = -1  # of the last FAP I frame (-1: none yet)
    bap_quant: int = -1
    frame_rate: int = 0
    seconds: int = 0
    frequency_offset: int = 0
    skip: int = 0
    time_code: tuple[int, int, int] | None = None
    header_bits: int = 0  # plane header plus I-frame part headers and ranges
    fap_bits: int = 0  # FAP part: its I header, ranges, segments and fixed bits
    bap_bits: int = 0
    pts: Fraction = Fraction(0)  # pts_ms exactly, in seconds (fba.rate)


@dataclass
class _Rows:
    """What every frame shows of one part (FAPs or BAPs), kept compact until the Track is built:
    per I frame its mask (0/1 bytes) and coded parameter numbers, per frame the I frame it
    follows (-1: the frame does not carry the part) and its values (int64 bytes, coding order)."""

    epochs: list[tuple[bytes, tuple[int, ...]]] = field(default_factory=list)
    frame_epoch: list[int] = field(default_factory=list)
    values: list[bytes] = field(default_factory=list)
    extras: list[tuple[list[int], list[int]]] = field(default_factory=list)  # FAP 1 and 2

    def frames_by_epoch(self) -> list[list[int]]:
        """Per I frame (epoch), the frames that follow its mask."""
        frames_of: list[list[int]] = [[] for _ in self.epochs]
        for i, epoch in enumerate(self.frame_epoch):
            if epoch >= 0:
                frames_of[epoch].append(i)
        return frames_of


@dataclass
class DecodedStream:
    """What a stream holds: per plane its FrameInfo, and the animation track (`track`, built
    from the decoded rows when first used)."""

    frames: list[FrameInfo]
    end_bit: int  # bit offset of the end code
    trailing_bytes: int = 0  # bytes after the end code
    has_plane_start_codes: bool = False
    stats: dict[str, Any] = field(default_factory=dict)
    fps: float = DEFAULT_FRAME_RATE  # the true rate of the first frame rate sent
    name: str = ""
    face_rows: _Rows | None = field(default=None, repr=False)  # None: no plane carried FAPs
    body_rows: _Rows | None = field(default=None, repr=False)
    _track: Track | None = field(default=None, repr=False)

    @property
    def track(self) -> Track:
        """The animation track: masks and values of every frame (numpy arrays)."""
        if self._track is None:
            self._track = _build_track(self)
        return self._track

    def active_counts(self, kind: str) -> list[int]:
        """Per parameter (index = number - 1), the frames that send it: FAPs ("FAP") or BAPs."""
        rows = self.face_rows if kind == "FAP" else self.body_rows
        width = NUM_FAPS if kind == "FAP" else NUM_BAPS
        counts = [0] * width
        if rows is None:
            return counts
        per_epoch = [0] * len(rows.epochs)
        for epoch in rows.frame_epoch:
            if epoch >= 0:
                per_epoch[epoch] += 1
        for (mask, _coded), frames in zip(rows.epochs, per_epoch):
            if frames:
                for i, flag in enumerate(mask):
                    if flag:
                        counts[i] += frames
        return counts


def _build_track(decoded: DecodedStream) -> Track:
    import numpy as np

    from mp4fba.animation import BodyTrack, FaceTrack, Track

    n = len(decoded.frames)
    face = body = None
    for rows, width in ((decoded.face_rows, NUM_FAPS), (decoded.body_rows, NUM_BAPS)):
        if rows is None:
            continue
        part = FaceTrack.empty(n) if width == NUM_FAPS else BodyTrack.empty(n)
        for (mask, coded), frames in zip(rows.epochs, rows.frames_by_epoch()):
            if not frames:
                continue
            index = np.array(frames, np.int64)
            part.mask[index] = np.frombuffer(mask, np.uint8).astype(bool)
            if coded:
                values = np.frombuffer(b"".join(rows.values[i] for i in frames), np.int64)
                part.values[np.ix_(index, np.array(coded, np.int64) - 1)] = values.reshape(
                    len(frames), len(coded)
                )
        if isinstance(part, FaceTrack):
            extras = rows.extras
            part.viseme[:] = np.array([vis for vis, _ in extras], np.int64).reshape(n, 4)
            part.expression[:] = np.array([expr for _, expr in extras], np.int64).reshape(n, 6)
            face = part
        else:
            body = part
    return Track(
        fps=decoded.fps,
        face=face,
        body=body,
        name=decoded.name,
        frame_numbers=np.array([f.number for f in decoded.frames], np.int64),
    )


@dataclass
class _Part:
    """Decoder state of the FAP or the BAP part, set by its last I frame."""

    ranges: dict[str, list[int]]
    quant: int = -1
    mask: bytes | None = None  # 0/1 per parameter (index = number - 1)
    coded: tuple[int, ...] = ()  # parameter numbers in coding order
    i_models: PartModels | None = None
    p_models: PartModels | None = None
    segment_labels: list[Any] = field(default_factory=list)
    i_offsets: array[int] = field(default_factory=lambda: array("q"))
    p_offsets: array[int] = field(default_factory=lambda: array("q"))
    steps: array[int] = field(default_factory=lambda: array("q"))
    recon: array[int] = field(default_factory=lambda: array("q"))
    labels: list[str] = field(default_factory=list)
    viseme: list[int] | None = None  # FAP only: reconstructed sub-values of FAP 1 / 2
    expression: list[int] | None = None
    fixed_viseme: int = 0
    fixed_expression: tuple[int, int] = (0, 0)
    rows: _Rows = field(default_factory=_Rows)
    seen: bool = False  # some plane carried this part


def decode(
    data: bytes,
    *,
    bap_steps: str = "std",
    name: str = "",
    group_bits: bool = False,
    pure_python: bool = False,
) -> DecodedStream:
    """Decode a whole FBA stream (bytes) into a Track and per-frame FrameInfo.

    `bap_steps` is the BAP step table ("std" or "visage"): the stream does not say which one
    its encoder used. With `group_bits`, `stats["group_bits"]` shares each segment's bits
    among parameter groups by the ideal code length of their symbols. `pure_python` runs the
    pure-Python arithmetic decoder even where the compiled one is built (same result). Bad
    input raises Mp4fbaError with the bit offset.
    """
    decoder = _Decoder(data, layout.check_bap_table(bap_steps), name)
    decoder.group_bits = {} if group_bits else None
    if pure_python:
        decoder.fast = False
    return decoder.run()


class _Decoder:
    def __init__(self, data: bytes, table: str, name: str) -> None:
        self.data = bytes(data) + PADDING
        self.nbits = len(data) * 8
        self.table = table
        self.name = name
        self.face = _Part(
            ranges={
                "i_max": list(layout.DEFAULT_FAP_I_RANGE),
                "i_min": list(layout.DEFAULT_FAP_I_RANGE),
                "p_max": list(layout.DEFAULT_FAP_P_RANGE),
                "p_min": list(layout.DEFAULT_FAP_P_RANGE),
            }
        )
        self.body = _Part(
            ranges={
                k: [layout.DEFAULT_BAP_RANGE] * (NUM_BAPS + 1)
                for k in ("i_max", "i_min", "p_max", "p_min")
            }
        )
        self.frame_rate = (0, 0, 0)
        self.rate_sent = False
        self.first_rate: float | None = None  # the first frame rate sent: the track's fps
        self.ref_rate = DEFAULT_FRAME_RATE
        # our clock in seconds, exact: anchor + ticks frame periods, kept as integers
        # (numerator anchor_num + ticks * tick_num over denominator clock_den)
        self.anchor = Fraction(0)
        self.frame_seconds = 1 / Fraction(DEFAULT_FRAME_RATE)
        self.ticks = 0
        self._reanchor(Fraction(0))
        self.ref_next = 0.0
        self.number = 0
        self.group_bits: dict[str, float] | None = None
        self.fast: bool | None = None  # None: the compiled kernels where they are built
        self.pending_bits: dict[str, float] = {}
        self.suspect: Mp4fbaError | None = None  # bad stuffing before a start code, if no plane

    # -- bits -------------------------------------------------------------------------------
    def bit(self, pos: int) -> int:
        if pos >= self.nbits:
            raise Mp4fbaError("the stream ends inside a plane", bit=self.nbits, rule=syntax.RULE)
        return bit_at(self.data, pos)

    def bits_at(self, pos: int, n: int) -> int:
        if pos + n > self.nbits:
            raise Mp4fbaError("the stream ends inside a plane", bit=self.nbits, rule=syntax.RULE)
        return read_bits_at(self.data, pos, n)

    def parse(self, grammar: Any, pos: int, **context: Any) -> tuple[Any, int]:
        """Parse a grammar at bit `pos`; returns (value, next bit).

        The grammar runs over the bit-expanded bytes of a window from `pos` on (context
        `base` = the window's first bit, so errors give stream offsets), grown when too short.
        """
        size = PARSE_WINDOW
        while True:
            first = pos >> 3
            last = min(first + size, len(self.data))
            base = first * 8
            stream = io.BytesIO(expand_bits(self.data[first:last]))
            stream.seek(pos - base)
            try:
                value = grammar.parse_stream(stream, base=base, **context)
            except ConstructError:
                if last < len(self.data):
                    size *= 8
                    continue
                raise Mp4fbaError(
                    "the stream ends inside a plane", bit=self.nbits, rule=syntax.RULE
                ) from None
            except Mp4fbaError as error:
                # a field read from the zero padding past the end (a marker bit, a 2-bit
                # bap_mask_type, a range list): the stream was cut there, whatever its value
                if (error.bit is not None and error.bit >= self.nbits) or (
                    base + stream.tell() > self.nbits
                ):
                    raise Mp4fbaError(
                        "the stream ends inside a plane", bit=self.nbits, rule=syntax.RULE
                    ) from None
                raise
            end = base + stream.tell()
            if end > self.nbits:
                raise Mp4fbaError(
                    "the stream ends inside a plane", bit=self.nbits, rule=syntax.RULE
                )
            return value, end

    def aligned_code(self, pos: int) -> tuple[int | None, int]:
        """nextbits_bytealigned(): a start code after valid next_start_code() stuffing, if any.

        Returns (code, bit after the code) or (None, pos). Only the codes an FBA stream can hold
        count, and only behind valid stuffing: planes are bit-contiguous, so plane data may look
        like a start-code prefix at a byte boundary (decisions.md).
        """
        aligned = (pos + 7) & ~7
        if aligned == pos:
            aligned = pos + 8  # already aligned: the stuffing is a whole byte 0x7F
            if (
                pos + 32 <= self.nbits
                and int.from_bytes(self.data[pos >> 3 : (pos >> 3) + 4], "big") in KNOWN_CODES
            ):
                raise Mp4fbaError(
                    "a start code follows without next_start_code() stuffing "
                    "(a byte 0x7F must come first when the stream is byte-aligned)",
                    bit=pos,
                    rule="14496-2 next_start_code",
                )
        if aligned + 32 > self.nbits:
            return None, pos
        byte = aligned >> 3
        word = int.from_bytes(self.data[byte : byte + 4], "big")
        if word not in KNOWN_CODES:
            return None, pos
        n = aligned - pos
        stuffing = self.bits_at(pos, n)
        if stuffing != (1 << (n - 1)) - 1:
            # plane data (a short plane, or an emulated prefix), unless no plane parses here
            self.suspect = Mp4fbaError(
                f"the {n} bits before the start code 0x{word:08X} at bit {aligned} are "
                f"{stuffing:0{n}b}, which is neither next_start_code() stuffing (a '0' then '1's "
                "up to the byte boundary) nor a plane",
                bit=pos,
                rule="14496-2 next_start_code",
            )
            return None, pos
        return word, aligned + 32

    # -- stream -----------------------------------------------------------------------------
    def run(self) -> DecodedStream:
        if self.nbits < 32:
            raise Mp4fbaError(
                "the stream is shorter than its 32-bit start code", bit=self.nbits, rule=syntax.RULE
            )
        first = int.from_bytes(self.data[:4], "big")
        if first not in syntax.OBJECT_START_CODES:
            instead = recognised(self.data[:SNIFF_BYTES])
            raise Mp4fbaError(
                f"the stream starts with 0x{first:08X}, not with the "
                "fba_object_start_code 0x000001BA"
                + (f": it looks like {instead}" if instead else ""),
                bit=0,
                rule=syntax.RULE,
            )
        pos = 32
        frames: list[FrameInfo] = []
        has_start_codes = False
        while True:
            start_code_at = None
            if pos >= self.nbits:
                raise Mp4fbaError(
                    "the stream ends without the end code 0x000001B1",
                    bit=self.nbits,
                    rule=syntax.RULE,
                )
            code, after = self.aligned_code(pos)
            if code is not None:
                if code == syntax.END_CODE:
                    end_bit = after - 32
                    break
                if code in syntax.PLANE_START_CODES:
                    start_code_at = after - 32
                    has_start_codes = True
                    pos = after
                elif code in syntax.OBJECT_START_CODES:
                    raise Mp4fbaError(
                        "a second fba_object_start_code inside the stream",
                        bit=after - 32,
                        rule=syntax.RULE,
                    )
                else:
                    raise Mp4fbaError(
                        f"unexpected start code 0x{code:08X} between planes",
                        bit=after - 32,
                        rule=syntax.RULE,
                    )
            if self.suspect is not None:
                suspect, self.suspect = self.suspect, None
                try:
                    info = self.plane(pos, len(frames))
                except Mp4fbaError:
                    raise suspect from None
            else:
                info = self.plane(pos, len(frames))
            info.start_code_offset = start_code_at
            frames.append(info)
            pos = info.bit_offset + info.bit_length
        if not frames:
            raise Mp4fbaError("the stream holds no fba_object_plane", bit=32, rule=syntax.RULE)
        trailing = len(self.data) - len(PADDING) - (end_bit + 32) // 8
        stats = {"group_bits": self.group_bits} if self.group_bits is not None else {}
        return DecodedStream(
            frames,
            end_bit,
            trailing,
            has_start_codes,
            stats,
            fps=self.true_fps(),
            name=self.name,
            face_rows=self.face.rows if self.face.seen else None,
            body_rows=self.body.rows if self.body.seen else None,
        )

    def true_fps(self) -> float:
        return self.first_rate if self.first_rate is not None else DEFAULT_FRAME_RATE

    # -- plane ------------------------------------------------------------------------------
    def plane(self, pos: int, index: int) -> FrameInfo:
        intra = self.bit(pos) == 1
        temporal = None
        if intra:
            header, p = self.parse(_grammar("plane_header_parser"), pos)
            paramset = header.fba_paramset_mask
            skip = sum(header.number_of_frames_to_skip) if header.skip_frames else 0
            temporal = header.temporal
        else:
            # a P plane's header (fba_object_plane_header, no temporal_header) read directly:
            # it is most of the planes and 4 bits long
            head = self.bits_at(pos, 4)
            paramset = (head >> 1) & 3
            skip = 0
            p = pos + 4
            if head & 1:  # number_of_frames_to_skip: 4-bit values until one is not 15
                while True:
                    nibble = self.bits_at(p, 4)
                    p += 4
                    skip += nibble
                    if nibble != 15:
                        break
        if paramset == 0:
            raise Mp4fbaError(
                "fba_paramset_mask is 0: the plane carries neither FAPs nor BAPs",
                bit=pos + 1,
                rule=syntax.RULE,
            )
        time_code = self.temporal(temporal, pos) if intra else None
        info = FrameInfo(
            index=index,
            number=self.number,
            is_intra=intra,
            paramset=paramset,
            pts_ms=0.0,
            ref_pts=0,
            bit_offset=pos,
            skip=skip,
            time_code=time_code,
        )
        self.timestamps(info, paramset)
        self.number += 1 + skip
        header_bits = p - pos
        if paramset & 1:
            start = p
            p, extra = self.fap_part(p, intra)
            info.fap_bits = p - start
            header_bits += extra
        if paramset & 2:
            start = p
            p, extra = self.bap_part(p, intra)
            info.bap_bits = p - start
            header_bits += extra
        self.rows(paramset)
        info.header_bits = header_bits
        info.fap_quant = self.face.quant
        info.bap_quant = self.body.quant
        info.frame_rate, info.seconds, info.frequency_offset = self.frame_rate
        info.bit_length = p - pos
        return info

    def temporal(self, temporal: Any, pos: int) -> tuple[int, int, int] | None:
        """Take the frame rate and time code of an I-frame header."""
        if temporal.is_frame_rate:
            fr = temporal.frame_rate
            self.frame_rate = (fr.frame_rate, fr.seconds, fr.frequency_offset)
            fields = FrameRate(fr.frame_rate, fr.seconds, fr.frequency_offset)
            if not fields.sixteenths:
                raise Mp4fbaError(
                    "frame_rate and seconds are both 0: a frame rate of 0",
                    bit=pos + 4,
                    rule=syntax.RULE,
                )
            rate = fields.fps
            self._reanchor(self.clock(), fields.frame_duration)
            if self.first_rate is None:
                self.first_rate = rate
            self.rate_sent = True
        elif not self.rate_sent:
            self.frame_rate = (int(DEFAULT_FRAME_RATE), 0, 0)
        if temporal.is_time_code:
            tc = temporal.time_code
            if tc.time_code_minutes > 59 or tc.time_code_seconds > 59 or tc.time_code_hours > 23:
                raise Mp4fbaError(
                    f"time code {tc.time_code_hours}:{tc.time_code_minutes}:"
                    f"{tc.time_code_seconds} is not a time of day",
                    bit=pos,
                    rule=syntax.RULE,
                )
            return (tc.time_code_hours, tc.time_code_minutes, tc.time_code_seconds)
        return None

    def _reanchor(self, at: Fraction, frame_seconds: Fraction | None = None) -> None:
        """Restart the clock's integer count at `at` (seconds), with a new frame period."""
        if frame_seconds is not None:
            self.frame_seconds = frame_seconds
        self.anchor = at
        self.ticks = 0
        a, b = at.numerator, at.denominator
        p, q = self.frame_seconds.numerator, self.frame_seconds.denominator
        self.anchor_num, self.tick_num, self.clock_den = a * q, p * b, b * q

    def clock(self) -> Fraction:
        """Our clock now, in seconds."""
        return Fraction(self.anchor_num + self.ticks * self.tick_num, self.clock_den)

    def timestamps(self, info: FrameInfo, paramset: int) -> None:
        """Our pts (exact rate, time code) and the reference decoder's (its double sum of
        1000/rate, docs/reference/standards.md)."""
        if info.is_intra:
            r, c, o = self.frame_rate
            if paramset & 1 or self.face.seen:
                ref_rate = 0.0 if o else r + c / 16
            else:
                ref_rate = float(r)
            self.ref_rate = ref_rate if self.rate_sent else DEFAULT_FRAME_RATE
        if info.time_code is not None:
            h, m, s = info.time_code
            self._reanchor(Fraction(3600 * h + 60 * m + s))
            self.ref_next = float(self.anchor * 1000)
        numerator = self.anchor_num + self.ticks * self.tick_num
        info.pts = Fraction(numerator, self.clock_den)
        info.pts_ms = numerator * 1000 / self.clock_den
        info.ref_pts = _c_int(self.ref_next)
        self.ticks += info.skip + 1
        self.ref_next += (info.skip + 1) * (1000.0 / self.ref_rate if self.ref_rate else math.inf)

    # -- FAP part ---------------------------------------------------------------------------
    def fap_part(self, p: int, intra: bool) -> tuple[int, int]:
        part = self.face
        extra = 0
        if intra:
            start = p
            head, p = self.parse(_grammar("fap_intra_parser"), p)
            if head.coding_type == 1:
                raise _dct_error(p - 1)
            mask = _mask(head, FAP_GROUPS, "fap", (1, 2))
            lists, p = self.parse(syntax.fap_range_lists, p, mask=mask, flags=head.flags)
            self.take_ranges(part, lists)
            part.quant = head.fap_quant
            part.mask = mask
            coded = tuple(n for n in layout.LOW_LEVEL_FAPS if mask[n - 1])
            part.viseme = [0, 0, 0] if mask[0] else None
            part.expression = [0, 0, 0, 0] if mask[1] else None
            self.setup_models(
                part, coded, layout.fap_scaler(part.quant), layout.fap_step_list(part.quant), "FAP"
            )
            extra = p - start
        elif part.mask is None:
            raise Mp4fbaError(
                "a P plane carries FAPs before any I plane has sent them", bit=p, rule=syntax.RULE
            )
        p = self.part_data(part, p, intra)
        return p, extra

    def take_ranges(self, part: _Part, lists: Any) -> None:
        for key in ("i_max", "i_min", "p_max", "p_min"):
            values = lists[f"{key[0]}_new_{key[2:]}"]
            if values:
                ranges = part.ranges[key]
                for number, value in values.items():
                    ranges[number] = value

    def setup_models(
        self, part: _Part, coded: tuple[int, ...], scaler: int, steps: list[int], kind: str
    ) -> None:
        """Models of an I frame and the P frames after it: viseme, expression, then low-level."""
        part.coded = coded
        part.rows.epochs.append((part.mask or b"", coded))
        if self.group_bits is not None:
            group_of = layout.FAP_GROUP_OF if kind == "FAP" else layout.BAP_GROUP_OF
            part.labels = [f"{kind} group {group_of[n]}" for n in coded]
        r = part.ranges
        i_max = [layout.range_limit(r["i_max"][n], scaler) for n in coded]
        i_min = [layout.range_limit(r["i_min"][n], scaler) for n in coded]
        p_max = [layout.range_limit(r["p_max"][n], scaler) for n in coded]
        p_min = [layout.range_limit(r["p_min"][n], scaler) for n in coded]
        i_segments: list[list[int]] = []
        p_segments: list[list[int]] = []
        gaps: list[int] = []
        part.segment_labels = []
        if kind == "FAP":
            q = part.quant
            for present, models, gap in (
                (part.viseme is not None, layout.viseme_models(q), 1),
                (part.expression is not None, layout.expression_models(q), 2),
            ):
                if present:
                    i_segments.append(list(models.i_sizes))
                    p_segments.append(list(models.p_sizes))
                    gaps.append(gap)
                    part.segment_labels.append("FAP group 1")
        i_segments.append([hi + lo + 1 for hi, lo in zip(i_max, i_min)])
        p_segments.append([hi + lo + 1 for hi, lo in zip(p_max, p_min)])
        gaps.append(0)
        part.segment_labels.append(part.labels)
        part.i_models = PartModels(i_segments, gaps, adaptive=False, fast=self.fast)
        part.p_models = PartModels(p_segments, gaps, adaptive=True, fast=self.fast)
        part.i_offsets = array("q", i_min)
        part.p_offsets = array("q", p_min)
        part.steps = array("q", [steps[n - 1] for n in coded])
        part.recon = array("q", bytes(8 * len(coded)))

    def part_data(self, part: _Part, p: int, intra: bool) -> int:
        """The coded data of a part: its segments and fixed bits, then the reconstruction."""
        models = part.i_models if intra else part.p_models
        offsets = part.i_offsets if intra else part.p_offsets
        assert models is not None
        if self.group_bits is not None:
            costs: list[list[float]] = []
            start = p
            segments, fixed, p = models.decode(self.data, self.nbits, p, costs)
            for seg_costs, labels in zip(costs, part.segment_labels):
                self.share_bits(seg_costs, 0, labels)
            self.rescale_bits(start, p, costs)
            apply_levels(part.recon, segments[-1], offsets, part.steps, not intra)
            segments = segments[:-1]
        else:
            segments, fixed, p = models.decode_levels(
                self.data, self.nbits, p, offsets, part.steps, part.recon, not intra
            )
        if part.viseme is None and part.expression is None:
            return p
        q = part.quant
        mult = q or 1
        k = 0
        g = 0
        if part.viseme is not None:
            sym = segments[k]
            k += 1
            if intra:
                part.viseme = [int(sym[0]), int(sym[1]), int(sym[2]) * mult]
            else:
                o = layout.viseme_models(q).p_offsets
                v = part.viseme
                part.viseme = [
                    v[0] + int(sym[0]) - o[0],
                    v[1] + int(sym[1]) - o[1],
                    v[2] + (int(sym[2]) - o[2]) * mult,
                ]
            part.fixed_viseme = fixed[g]
            g += 1
        if part.expression is not None:
            sym = segments[k]
            if intra:
                part.expression = [int(sym[0]), int(sym[1]) * mult, int(sym[2]), int(sym[3]) * mult]
            else:
                o = layout.expression_models(q).p_offsets
                e = part.expression
                part.expression = [
                    e[0] + int(sym[0]) - o[0],
                    e[1] + (int(sym[1]) - o[1]) * mult,
                    e[2] + int(sym[2]) - o[2],
                    e[3] + (int(sym[3]) - o[3]) * mult,
                ]
            part.fixed_expression = (fixed[g], fixed[g + 1])
        return p

    def share_bits(self, costs: list[float], bits: int, labels: Any) -> None:
        """Add a segment's code lengths to its groups (scaled to real bits by rescale_bits)."""
        assert self.group_bits is not None
        if isinstance(labels, str):
            labels = [labels] * len(costs)
        pending = self.pending_bits
        for label, cost in zip(labels, costs):
            pending[label] = pending.get(label, 0.0) + cost

    def rescale_bits(self, start: int, end: int, costs: list[list[float]]) -> None:
        """Share the part's coded bits (fixed bits and flushes included) by code length."""
        assert self.group_bits is not None
        pending, self.pending_bits = self.pending_bits, {}
        total = sum(pending.values())
        bits = end - start
        if not total:
            self.group_bits["headers"] = self.group_bits.get("headers", 0.0) + bits
            return
        for label, cost in pending.items():
            self.group_bits[label] = self.group_bits.get(label, 0.0) + cost * bits / total

    # -- BAP part ---------------------------------------------------------------------------
    def bap_part(self, p: int, intra: bool) -> tuple[int, int]:
        part = self.body
        extra = 0
        if intra:
            start = p
            head, p = self.parse(_grammar("bap_intra_parser"), p)
            if head.coding_type == 1:
                raise _dct_error(p - 1)
            mask = _mask(head, BAP_GROUPS, "bap", (1,))
            lists, p = self.parse(syntax.bap_range_lists, p, mask=mask, flags=head.flags)
            self.take_ranges(part, lists)
            part.quant = head.bap_quant
            part.mask = mask
            coded = tuple(n for n in layout.BAP_CODING_ORDER if mask[n - 1])
            self.setup_models(
                part,
                coded,
                layout.bap_scaler(part.quant),
                layout.bap_step_list(part.quant, self.table),
                "BAP",
            )
            extra = p - start
        elif part.mask is None:
            raise Mp4fbaError(
                "a P plane carries BAPs before any I plane has sent them", bit=p, rule=syntax.RULE
            )
        return self.part_data(part, p, intra), extra

    # -- output rows ------------------------------------------------------------------------
    def rows(self, paramset: int) -> None:
        """Keep what this frame shows of each part (its values in coding order)."""
        for part, flag in ((self.face, paramset & 1), (self.body, paramset & 2)):
            rows = part.rows
            if flag:
                part.seen = True
                rows.frame_epoch.append(len(rows.epochs) - 1)
                rows.values.append(part.recon.tobytes())
            else:
                rows.frame_epoch.append(-1)
                rows.values.append(b"")
        face = self.face
        if paramset & 1:
            vis = face.viseme + [face.fixed_viseme] if face.viseme is not None else [0] * 4
            expr = (
                face.expression + list(face.fixed_expression)
                if face.expression is not None
                else [0] * 6
            )
            face.rows.extras.append((vis, expr))
        else:
            face.rows.extras.append(([0] * 4, [0] * 6))


def _mask(
    head: Any, groups: tuple[tuple[int, ...], ...], kind: str, partial_types: tuple[int, ...]
) -> bytes:
    """The parameter mask (0/1 per number - 1) of an I-frame part header's group masks."""
    mask = bytearray(NUM_FAPS if kind == "fap" else NUM_BAPS)
    for g, group in enumerate(groups):
        field_ = head[f"group{g + 1}"]
        mask_type = field_[f"{kind}_mask_type"]
        if mask_type == 3:
            for number in group:
                mask[number - 1] = 1
        elif mask_type in partial_types:
            bits = field_[f"{kind}_group_mask"]
            for j, number in enumerate(group):
                mask[number - 1] = (bits >> (len(group) - 1 - j)) & 1
    return bytes(mask)


def _dct_error(bit: int) -> Mp4fbaError:
    return Mp4fbaError(
        "coding_type is 1 (DCT segments): the syntax of the DCT mode of 14496-2 is "
        "not available to this implementation, so the stream cannot be decoded; "
        "only predictive (arithmetic-coded) mode is supported",
        bit=bit,
        rule="14496-2 FBA coding_type",
    )


def _c_int(x: float) -> int:
    """C's (int) of a double on x86: truncation, and INT_MIN for inf/NaN/out of range."""
    if not math.isfinite(x) or not -2147483648.0 < x < 2147483648.0:
        return -2147483648
    return int(x)
