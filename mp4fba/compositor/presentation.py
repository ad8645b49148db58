"""What the compositor plays, whatever it came from: the face and body models, the decoded
animation with frame times, the speech, and notes on what the input lacks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mp4fba.animation import Track
from mp4fba.compositor.fill import Fit
from mp4fba.compositor.model import BodyModel, FaceModel


@dataclass
class Speech:
    """Audio to play: int16 mono samples at `rate`; `source` says where it came from."""

    samples: np.ndarray
    rate: int
    source: str = ""
    synthesized: object = None  # the espeak-ng Speech (phoneme and bookmark times) when we spoke it

    @property
    def duration(self) -> float:
        """Seconds of audio."""
        return len(self.samples) / self.rate


@dataclass
class Presentation:
    """What the compositor plays: models, animation (with frame times in s), speech, notes."""

    face: FaceModel | None = None
    body: BodyModel | None = None
    track: Track | None = None
    times: np.ndarray | None = None
    speech: Speech | None = None
    fit: Fit | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def animation_duration(self) -> float:
        """End of the animation in seconds (last frame time + one frame)."""
        if self.track is None or self.times is None or not len(self.times):
            return 0.0
        return float(self.times[-1]) + 1.0 / self.track.fps

    @property
    def duration(self) -> float:
        """The speech's length when there is speech, else the animation's."""
        if self.speech is not None:
            return self.speech.duration
        return self.animation_duration
