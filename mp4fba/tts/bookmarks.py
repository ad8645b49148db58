"""Bookmarks in TTS text: ``<FAP n a T>`` and ``<FAP 2 s a T>`` (paper §2.2; 14496-3 TTS_Text).

Text between ``<`` and ``>`` is a bookmark. A bookmark starting with ``FAP`` drives face
animation: FAP number n, for n = 2 the expression s, the amplitude a (FAPU, or the intensity
0..63 for n = 2) and the transition time T in ms. Other bookmarks are ignored, as TTS_Text's
semantics say. The text also splits here into the sentences that become TTS_Sentence units.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from mp4fba import params
from mp4fba.errors import Mp4fbaError

MAX_TRANSITION_MS = 3_600_000  # an hour: longer transitions are surely a typing error
MAX_TEXT_BYTES = 4095  # Length_of_Text has 12 bits
_NUMBER = re.compile(r"[+-]?\d{1,9}\Z")
_SURROGATE = re.compile("[\ud800-\udfff]")
_TERMINATOR = re.compile(r"[.!?]+[\"')\]]*(?=\s|\Z)")


@dataclass(frozen=True)
class Bookmark:
    """One FAP bookmark: its FAP, target amplitude, transition time, and where it was written.

    ``position`` is the offset of its ``<`` in the text, ``spoken_position`` the offset in the
    text with every bookmark removed, ``length`` its length including the brackets.
    """

    fap: int
    amplitude: int
    transition_ms: int
    expression: int | None = None
    position: int = 0
    length: int = 0
    spoken_position: int = 0

    def tag(self) -> str:
        """The bookmark as written in canonical form, e.g. ``<FAP 2 1 40 500>``."""
        middle = f" {self.expression}" if self.expression is not None else ""
        return f"<FAP {self.fap}{middle} {self.amplitude} {self.transition_ms}>"


@dataclass(frozen=True)
class ParsedText:
    """A text split into what is spoken and its FAP bookmarks (other bookmarks dropped)."""

    text: str
    spoken: str
    bookmarks: tuple[Bookmark, ...]
    spans: tuple[tuple[int, int], ...]  # (start, end) of every bookmark, FAP or not
    spoken_offsets: tuple[int, ...]  # spoken_offsets[i] = offset in `text` of spoken[i]


@dataclass(frozen=True)
class Sentence:
    """One sentence of the text: its raw text (bookmarks included) and where it starts."""

    start: int
    end: int
    text: str


def line_and_column(text: str, offset: int) -> tuple[int, int]:
    """1-based line and column of a character offset."""
    line = text.count("\n", 0, offset) + 1
    column = offset - (text.rfind("\n", 0, offset) + 1) + 1
    return line, column


def _error(text: str, offset: int, message: str) -> Mp4fbaError:
    line, column = line_and_column(text, offset)
    return Mp4fbaError(message, line=line, column=column)


def amplitude_limits(fap: int) -> tuple[int, int]:
    """The amplitudes a bookmark may set on low-level FAP 3..68, in FAPU (see decisions.md)."""
    info = params.fap(fap)
    largest = info.i_range * info.step
    return (-largest if info.bidirectional else 0), largest


def _number(text: str, offset: int, word: str, what: str) -> int:
    if not _NUMBER.match(word):
        raise _error(
            text, offset, f"the {what} of a FAP bookmark must be a whole number, not {word!r}"
        )
    return int(word)


def _check_bookmark(
    text: str, offset: int, fap: int, expression: int | None, amplitude: int, transition_ms: int
) -> None:
    if not 1 <= fap <= params.NUM_FAPS:
        raise _error(
            text, offset, f"FAP {fap} does not exist: FAPs are numbered 1 to {params.NUM_FAPS}"
        )
    if fap == 1:
        raise _error(
            text,
            offset,
            "FAP 1 (viseme) follows the phonemes and cannot be set by a "
            "bookmark; use FAP 2 for expressions or FAPs 3..68",
        )
    if not 0 <= transition_ms <= MAX_TRANSITION_MS:
        raise _error(
            text,
            offset,
            f"the transition time {transition_ms} ms is outside 0..{MAX_TRANSITION_MS} ms",
        )
    if fap == 2:
        assert expression is not None
        if not 0 <= expression < params.NUM_EXPRESSIONS:
            raise _error(
                text,
                offset,
                f"expression {expression} does not exist: FAP 2 "
                f"expressions are 0 to {params.NUM_EXPRESSIONS - 1}",
            )
        if not 0 <= amplitude <= params.FAPS[1].i_range:
            raise _error(
                text,
                offset,
                f"the expression intensity {amplitude} is outside 0..{params.FAPS[1].i_range}",
            )
        return
    low, high = amplitude_limits(fap)
    if not low <= amplitude <= high:
        name = params.fap(fap).name
        raise _error(
            text,
            offset,
            f"amplitude {amplitude} is outside FAP {fap} ({name})'s range {low}..{high}",
        )


def parse_bookmark(body: str, *, text: str = "", offset: int = 0) -> Bookmark:
    """A FAP bookmark from what is between its brackets, e.g. ``FAP 3 200 300``."""
    words = body.split()
    expected = 5 if len(words) >= 2 and words[1] == "2" else 4
    if len(words) != expected:
        form = "<FAP 2 s a T>" if expected == 5 else "<FAP n a T>"
        raise _error(
            text or body, offset, f"a FAP bookmark has the form {form}, not <{body.strip()}>"
        )
    fap = _number(text or body, offset, words[1], "FAP number")
    expression = _number(text or body, offset, words[2], "expression") if fap == 2 else None
    amplitude = _number(text or body, offset, words[-2], "amplitude")
    transition_ms = _number(text or body, offset, words[-1], "transition time")
    _check_bookmark(text or body, offset, fap, expression, amplitude, transition_ms)
    return Bookmark(
        fap=fap,
        amplitude=amplitude,
        transition_ms=transition_ms,
        expression=expression,
        position=offset,
    )


def _is_fap_bookmark(body: str) -> bool:
    # Case-insensitive, so that a mistyped <fap ...> is checked instead of silently ignored.
    head = body.lstrip()
    return head[:3].upper() == "FAP" and (len(head) == 3 or head[3].isspace())


def parse_text(text: str) -> ParsedText:
    """Split `text` into the spoken text and its FAP bookmarks; a malformed one is an error."""
    broken = _SURROGATE.search(text)
    if broken:  # e.g. undecodable bytes that reached a str through surrogateescape
        raise _error(
            text,
            broken.start(),
            "the text holds a character that is not valid Unicode (a lone surrogate)",
        )
    bookmarks: list[Bookmark] = []
    spans: list[tuple[int, int]] = []
    spoken: list[str] = []
    offsets: list[int] = []
    index = 0
    while True:
        opening = text.find("<", index)
        chunk_end = len(text) if opening < 0 else opening
        spoken.append(text[index:chunk_end])
        offsets.extend(range(index, chunk_end))
        if opening < 0:
            break
        closing = _closing_bracket(text, opening)
        body = text[opening + 1 : closing]
        spans.append((opening, closing + 1))
        if _is_fap_bookmark(body):
            mark = parse_bookmark(body, text=text, offset=opening)
            bookmarks.append(
                Bookmark(
                    mark.fap,
                    mark.amplitude,
                    mark.transition_ms,
                    mark.expression,
                    opening,
                    closing + 1 - opening,
                    len(offsets),
                )
            )
        index = closing + 1
    return ParsedText(text, "".join(spoken), tuple(bookmarks), tuple(spans), tuple(offsets))


def _closing_bracket(text: str, opening: int) -> int:
    for index in range(opening + 1, len(text)):
        char = text[index]
        if char == ">":
            return index
        if char in "<\n":
            break
    raise _error(text, opening, "this bookmark is not closed by '>' on its line")


def _inside(spans: tuple[tuple[int, int], ...], offset: int) -> bool:
    return any(start <= offset < end for start, end in spans)


def split_sentences(parsed: ParsedText, max_bytes: int = MAX_TEXT_BYTES) -> list[Sentence]:
    """Sentences of the text (each ends after . ! ? and the blanks after it), none over
    `max_bytes` UTF-8 bytes: a longer one is cut at its last blank before the limit."""
    text = parsed.text
    ends: list[int] = []
    for match in _TERMINATOR.finditer(text):
        if _inside(parsed.spans, match.start()):
            continue
        end = match.end()
        while end < len(text) and text[end].isspace():
            end += 1
        ends.append(end)
    if not ends or ends[-1] != len(text):
        ends.append(len(text))
    sentences: list[Sentence] = []
    start = 0
    for end in ends:
        if end > start:
            sentences.extend(_cut_to_size(parsed, start, end, max_bytes))
            start = end
    return sentences


def _cut_to_size(parsed: ParsedText, start: int, end: int, max_bytes: int) -> list[Sentence]:
    text = parsed.text
    pieces: list[Sentence] = []
    while len(text[start:end].encode("utf-8")) > max_bytes:
        cut = _cut_point(parsed, start, end, max_bytes)
        pieces.append(Sentence(start, cut, text[start:cut]))
        start = cut
    pieces.append(Sentence(start, end, text[start:end]))
    return pieces


def _cut_point(parsed: ParsedText, start: int, end: int, max_bytes: int) -> int:
    text = parsed.text
    size, limit = 0, start
    while limit < end:  # the longest prefix that fits
        size += len(text[limit].encode("utf-8"))
        if size > max_bytes:
            break
        limit += 1
    for cut in range(limit, start, -1):  # prefer the last blank outside a bookmark
        if text[cut - 1].isspace() and not _inside(parsed.spans, cut - 1):
            return cut
    for cut in range(limit, start, -1):  # else any place outside a bookmark
        if not any(s < cut < e for s, e in parsed.spans):
            return cut
    raise _error(text, start, f"a bookmark here is longer than {max_bytes} bytes")


def bookmarks_in(parsed: ParsedText, sentence: Sentence) -> list[Bookmark]:
    """The FAP bookmarks written inside `sentence`."""
    return [mark for mark in parsed.bookmarks if sentence.start <= mark.position < sentence.end]
