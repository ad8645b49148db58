"""FAP bookmarks in text and the split into TTS sentences."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba import params
from mp4fba.errors import Mp4fbaError
from mp4fba.tts.bookmarks import (
    Bookmark,
    amplitude_limits,
    bookmarks_in,
    parse_text,
    split_sentences,
)

PLAIN = st.text(st.characters(blacklist_characters="<>", blacklist_categories=("Cs",)), max_size=40)


def test_bookmarks_are_parsed_with_their_positions() -> None:
    text = "Hello <FAP 3 200 300>world. <FAP 2 1 40 500>Joy!"
    parsed = parse_text(text)
    assert parsed.spoken == "Hello world. Joy!"
    first, second = parsed.bookmarks
    assert (first.fap, first.amplitude, first.transition_ms, first.expression) == (
        3,
        200,
        300,
        None,
    )
    assert (second.fap, second.expression, second.amplitude, second.transition_ms) == (
        2,
        1,
        40,
        500,
    )
    assert text[first.position : first.position + first.length] == "<FAP 3 200 300>"
    assert text[second.position : second.position + second.length] == "<FAP 2 1 40 500>"
    assert parsed.spoken[first.spoken_position :].startswith("world")
    assert parsed.spoken[second.spoken_position :].startswith("Joy")


def test_other_bookmarks_are_dropped_and_case_does_not_matter() -> None:
    parsed = parse_text("a <smile> b <fap 4 -100 0> c")
    assert parsed.spoken == "a  b  c"
    assert [(m.fap, m.amplitude) for m in parsed.bookmarks] == [(4, -100)]
    assert len(parsed.spans) == 2


@pytest.mark.parametrize(
    ("text", "column", "words"),
    [
        ("ab <FAP 3 100>", 4, "form <FAP n a T>"),
        ("x\n  <FAP 3 1.5 100>", 3, "whole number"),
        ("<FAP 2 1 40>", 1, "form <FAP 2 s a T>"),
        ("hi <FAP 3 100 200", 4, "not closed"),
        ("hi <FAP 3 <FAP 4 1 1>", 4, "not closed"),
        ("hi <FAP 3 1\n00 2>", 4, "not closed"),
    ],
)
def test_malformed_bookmarks_name_their_column(text: str, column: int, words: str) -> None:
    with pytest.raises(Mp4fbaError) as caught:
        parse_text(text)
    assert caught.value.column == column
    assert words in caught.value.message


@pytest.mark.parametrize(
    ("tag", "words"),
    [
        ("<FAP 0 1 1>", "FAP 0 does not exist"),
        ("<FAP 69 1 1>", "FAP 69 does not exist"),
        ("<FAP 1 5 100>", "FAP 1 (viseme)"),
        ("<FAP 2 7 10 100>", "expression 7 does not exist"),
        ("<FAP 2 1 64 100>", "intensity 64"),
        ("<FAP 3 -1 100>", "outside FAP 3 (open_jaw)'s range 0..4320"),
        ("<FAP 4 1201 100>", "range -1200..1200"),
        ("<FAP 31 10 -5>", "transition time -5 ms"),
        ("<FAP 31 10 3600001>", "transition time"),
    ],
)
def test_unknown_faps_and_out_of_range_values_are_errors(tag: str, words: str) -> None:
    with pytest.raises(Mp4fbaError) as caught:
        parse_text(f"Say {tag} this.")
    assert words in caught.value.message
    assert caught.value.column == 5


def test_text_that_is_not_unicode_is_an_error() -> None:
    with pytest.raises(Mp4fbaError, match="not valid Unicode") as caught:
        parse_text("ok\nab\udcff")
    assert (caught.value.line, caught.value.column) == (2, 3)


def test_amplitude_limits_follow_the_fap_table() -> None:
    for info in params.FAPS[2:]:
        low, high = amplitude_limits(info.number)
        assert high == info.i_range * info.step
        assert low == (-high if info.bidirectional else 0)
        text = f"<FAP {info.number} {low} 0><FAP {info.number} {high} 0>"
        assert [m.amplitude for m in parse_text(text).bookmarks] == [low, high]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            PLAIN, st.integers(2, 68), st.integers(0, 6), st.integers(0, 63), st.integers(0, 5000)
        ),
        max_size=5,
    ),
    PLAIN,
)
def test_written_bookmarks_are_found_again(
    pieces: list[tuple[str, int, int, int, int]], tail: str
) -> None:
    marks, text = [], ""
    for plain, fap, expression, amplitude, duration in pieces:
        mark = (
            Bookmark(2, amplitude, duration, expression)
            if fap == 2
            else Bookmark(fap, max(amplitude_limits(fap)[0], amplitude), duration)
        )
        text += plain
        marks.append((len(text), mark))
        text += mark.tag()
    text += tail
    parsed = parse_text(text)
    assert parsed.spoken == "".join(p[0] for p in pieces) + tail
    assert [(m.position, m.tag()) for m in parsed.bookmarks] == [(p, m.tag()) for p, m in marks]


@settings(max_examples=60, deadline=None)
@given(
    st.text(st.characters(blacklist_characters="<>", blacklist_categories=("Cs",)), max_size=300),
    st.integers(8, 60),
)
def test_sentences_join_up_to_the_text_and_fit(text: str, limit: int) -> None:
    parsed = parse_text(text)
    sentences = split_sentences(parsed, max_bytes=limit)
    assert "".join(s.text for s in sentences) == text
    assert all(len(s.text.encode("utf-8")) <= limit for s in sentences)
    assert all(s.text == text[s.start : s.end] for s in sentences)


def test_sentences_end_after_terminators_and_keep_bookmarks() -> None:
    text = "One. <FAP 3 10 0>Two? Three!  Four (five.) Six"
    parsed = parse_text(text)
    sentences = split_sentences(parsed)
    assert [s.text for s in sentences] == [
        "One. ",
        "<FAP 3 10 0>Two? ",
        "Three!  ",
        "Four (five.) ",
        "Six",
    ]
    assert [m.fap for m in bookmarks_in(parsed, sentences[1])] == [3]
    assert bookmarks_in(parsed, sentences[0]) == []


def test_a_long_sentence_is_cut_at_a_blank_outside_bookmarks() -> None:
    text = "word " * 2000 + "<FAP 3 10 0>end."
    parsed = parse_text(text)
    sentences = split_sentences(parsed)
    assert len(sentences) > 2 and "".join(s.text for s in sentences) == text
    assert all(len(s.text.encode()) <= 4095 for s in sentences)
    assert all(s.text.endswith(" ") for s in sentences[:-1])
    assert sum(len(bookmarks_in(parsed, s)) for s in sentences) == 1
