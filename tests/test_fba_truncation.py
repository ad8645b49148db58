"""A cut stream is reported where it ends: a marker bit read from past the end (the decoder's
zero padding) is the truncation, not a '0' marker bit."""

from __future__ import annotations

import numpy as np
import pytest

from mp4fba.animation import FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, decode, encode


def test_every_cut_inside_the_headers_is_reported_at_the_end_of_the_stream():
    face = FaceTrack.empty(4)
    face.mask[:, 2:20] = True
    face.values[:, 2:20] = np.arange(4)[:, None] * 30
    data = encode(Track(25.0, face=face), EncoderSettings(ranges="tight"))
    for length in range(4, 60):
        with pytest.raises(Mp4fbaError) as error:
            decode(data[:length])
        assert error.value.bit is not None and error.value.bit <= length * 8, length
        if "marker_bit" in error.value.message:
            assert error.value.bit < length * 8, length


def test_a_cut_inside_a_two_bit_field_is_the_end_of_the_stream_not_a_bad_value():
    """bap_mask_type cut after its first bit: the zero padding past the end makes it read 2,
    which is not allowed; the stream ended there (as the JavaScript decoder says too)."""
    from mp4fba.animation import BodyTrack

    rng = np.random.default_rng(0)
    body = BodyTrack.empty(3)
    columns = rng.choice(186, rng.integers(1, 60), replace=False)
    body.mask[:, columns] = True
    body.values[:, columns] = rng.integers(-500, 500, (3, len(columns)))
    data = encode(Track(25.0, body=body), EncoderSettings(intra_period=1))
    for length in range(4, len(data)):
        try:
            decode(data[:length])
        except Mp4fbaError as error:
            assert "bap_mask_type is 2" not in error.message, length
    with pytest.raises(Mp4fbaError, match="ends inside a plane") as error:
        decode(data[:286])
    assert error.value.bit == 286 * 8
