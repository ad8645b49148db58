"""The animation data model: a track of FAP and BAP frames as numpy arrays.

Column ``i`` of a face array is FAP ``i + 1`` (FAP 1 = viseme, FAP 2 = expression, 3..68 the
low-level FAPs); column ``i`` of a body array is BAP ``i + 1`` (1..186 predefined, 187..296
extension). Values are integers in the parameter's unit (FAPU, 1e-5 rad, ...). A value whose
mask bit is clear is 0 and means "not transmitted in this frame". FAP 1 and FAP 2 carry their
sub-fields in ``viseme`` and ``expression``; their columns in ``values`` stay 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.params import NUM_BAPS, NUM_FAPS  # their one home (14496-2 FAP and BAP tables)

NUM_PREDEFINED_BAPS = 186
VISEME_FIELDS = ("viseme_select1", "viseme_select2", "viseme_blend", "viseme_def")
EXPRESSION_FIELDS = (
    "expression_select1",
    "expression_intensity1",
    "expression_select2",
    "expression_intensity2",
    "init_face",
    "expression_def",
)


def _as_frames(array: np.ndarray | list[Any], width: int, dtype: type, what: str) -> np.ndarray:
    result: np.ndarray = np.asarray(array, dtype=dtype)
    if result.ndim != 2 or result.shape[1] != width:
        raise Mp4fbaError(f"{what} must be an array of frames x {width}, not {result.shape}")
    return result


@dataclass(eq=False)
class FaceTrack:
    """FAP frames: masks, low-level values, and the FAP 1/2 sub-fields."""

    mask: np.ndarray
    values: np.ndarray
    viseme: np.ndarray
    expression: np.ndarray

    def __post_init__(self) -> None:
        self.mask = _as_frames(self.mask, NUM_FAPS, bool, "a FAP mask")
        self.values = _as_frames(self.values, NUM_FAPS, np.int64, "FAP values")
        self.viseme = _as_frames(self.viseme, len(VISEME_FIELDS), np.int64, "viseme fields")
        self.expression = _as_frames(
            self.expression, len(EXPRESSION_FIELDS), np.int64, "expression fields"
        )
        n = len(self.mask)
        if not len(self.values) == len(self.viseme) == len(self.expression) == n:
            raise Mp4fbaError(
                "FAP masks, values, viseme and expression fields differ in frame count"
            )

    @classmethod
    def empty(cls, n_frames: int) -> FaceTrack:
        """A face track of `n_frames` frames with nothing transmitted."""
        return cls(
            mask=np.zeros((n_frames, NUM_FAPS), bool),
            values=np.zeros((n_frames, NUM_FAPS), np.int64),
            viseme=np.zeros((n_frames, len(VISEME_FIELDS)), np.int64),
            expression=np.zeros((n_frames, len(EXPRESSION_FIELDS)), np.int64),
        )

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.mask)

    def equals(self, other: FaceTrack) -> bool:
        """True when masks and every transmitted value are the same."""
        return (
            np.array_equal(self.mask, other.mask)
            and np.array_equal(
                np.where(self.mask, self.values, 0), np.where(other.mask, other.values, 0)
            )
            and np.array_equal(
                np.where(self.mask[:, :1], self.viseme, 0),
                np.where(other.mask[:, :1], other.viseme, 0),
            )
            and np.array_equal(
                np.where(self.mask[:, 1:2], self.expression, 0),
                np.where(other.mask[:, 1:2], other.expression, 0),
            )
        )


@dataclass(eq=False)
class BodyTrack:
    """BAP frames: masks and values."""

    mask: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        self.mask = _as_frames(self.mask, NUM_BAPS, bool, "a BAP mask")
        self.values = _as_frames(self.values, NUM_BAPS, np.int64, "BAP values")
        if len(self.values) != len(self.mask):
            raise Mp4fbaError("BAP masks and values differ in frame count")

    @classmethod
    def empty(cls, n_frames: int) -> BodyTrack:
        """A body track of `n_frames` frames with nothing transmitted."""
        return cls(
            mask=np.zeros((n_frames, NUM_BAPS), bool),
            values=np.zeros((n_frames, NUM_BAPS), np.int64),
        )

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.mask)

    def equals(self, other: BodyTrack) -> bool:
        """True when masks and every transmitted value are the same."""
        return np.array_equal(self.mask, other.mask) and np.array_equal(
            np.where(self.mask, self.values, 0), np.where(other.mask, other.values, 0)
        )


@dataclass(eq=False)
class Track:
    """Face and body animation at one frame rate; either part may be absent."""

    fps: float
    face: FaceTrack | None = None
    body: BodyTrack | None = None
    name: str = ""
    frame_numbers: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        if self.face is None and self.body is None:
            raise Mp4fbaError("a track needs face frames, body frames or both")
        if (
            self.face is not None
            and self.body is not None
            and self.face.n_frames != self.body.n_frames
        ):
            raise Mp4fbaError(
                f"the face part has {self.face.n_frames} frames and the body part "
                f"{self.body.n_frames}: one stream needs the same number of frames"
            )
        if not (self.fps > 0 and np.isfinite(self.fps)):
            raise Mp4fbaError(f"the frame rate must be a positive number, not {self.fps}")
        if self.frame_numbers is not None:
            self.frame_numbers = np.asarray(self.frame_numbers, np.int64)
            if self.frame_numbers.shape != (self.n_frames,):
                raise Mp4fbaError("there must be one frame number per frame")

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        part = self.face if self.face is not None else self.body
        assert part is not None
        return part.n_frames

    @property
    def duration(self) -> float:
        """Length in seconds: frames / fps."""
        return self.n_frames / self.fps

    @property
    def paramset_mask(self) -> int:
        """fba_paramset_mask: 1 = FAPs, 2 = BAPs, 3 = both."""
        return (1 if self.face is not None else 0) | (2 if self.body is not None else 0)

    def equals(self, other: Track) -> bool:
        """True when both tracks carry the same parameters in the same frames (fps included)."""
        if self.fps != other.fps or (self.face is None) != (other.face is None):
            return False
        if (self.body is None) != (other.body is None):
            return False
        if self.face is not None and other.face is not None and not self.face.equals(other.face):
            return False
        return not (
            self.body is not None and other.body is not None and not self.body.equals(other.body)
        )
