"""Generate examples/wave.bap: about 4 s of a friendly right-hand wave, made by this project.

Run ``python examples/make_wave.py`` (or with ``-o PATH``) to rebuild it; the output is the same
bytes every time. The motion is ours and ships under the project's licence.

The arm rises, waves three times (elbow and wrist swinging side to side), and comes back down,
while the head nods and tilts toward the hand, the spine leans a little away from the raised arm
and the weight shifts onto the left leg (the right knee relaxes). Every curve is a cosine ease or
a sine under a cosine window, so the motion starts and ends in the H-Anim default pose.

Signs follow the project skeleton (mp4fba/body/skeleton.py, docs/decisions.md): the same axis
for left and right joints, so raising the right arm out to the side is a negative
r_shoulder_abduct and lifting the right clavicle a negative r_sternoclavicular_abduct.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from mp4fba.animation import BodyTrack, Track
from mp4fba.formats.bapfile import write_bap
from mp4fba.params import bap

FPS = 30.0
N_FRAMES = 120  # 4 s
BAP_FILE_VERSION = "3.2"
NAME = "mp4fba wave gesture"
DEFAULT_OUTPUT = Path(__file__).with_name("wave.bap")

RAISE = (0.20, 1.10)  # seconds: the arm goes up
LOWER = (2.95, 3.80)  # seconds: the arm comes down
WAVE_WINDOW = ((0.90, 1.30), (2.70, 3.10))  # fade-in and fade-out of the waving swing
WAVE_HZ = 1.6
WAVE_START = 1.10

Curve = Callable[[np.ndarray], np.ndarray]


def ease(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """0 before `start`, 1 after `end`, a half cosine in between."""
    u = np.clip((t - start) / (end - start), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * u)


def bell(t: np.ndarray, centre: float, width: float) -> np.ndarray:
    """A raised-cosine bump of height 1 at `centre`, zero beyond +-width/2."""
    u = np.clip((t - centre) / width, -0.5, 0.5)
    return 0.5 + 0.5 * np.cos(2.0 * np.pi * u)


def arm_up(t: np.ndarray) -> np.ndarray:
    """How far the right arm is raised: 0 (hanging) to 1 (waving pose)."""
    return ease(t, *RAISE) * (1.0 - ease(t, *LOWER))


def wave_window(t: np.ndarray) -> np.ndarray:
    """How strongly the hand swings: 0 outside the waving part."""
    (in_start, in_end), (out_start, out_end) = WAVE_WINDOW
    return ease(t, in_start, in_end) * (1.0 - ease(t, out_start, out_end))


def swing(t: np.ndarray, lag: float = 0.0) -> np.ndarray:
    """The waving oscillation (-1..1), `lag` radians behind the elbow."""
    return np.sin(2.0 * np.pi * WAVE_HZ * (t - WAVE_START) - lag)


def motion() -> dict[str, Curve]:
    """Each moved BAP (14496-2 name) and its angle in degrees as a function of time in seconds."""
    return {
        # Right arm: clavicle lifted, arm out to the side and a little forward, turned so the
        # elbow bends in the body's coronal plane and the palm faces forward; the elbow and the
        # wrist (deviation in the palm's plane) swing the hand from side to side.
        "r_sternoclavicular_abduct": lambda t: -25.0 * arm_up(t),
        "r_acromioclavicular_abduct": lambda t: -8.0 * arm_up(t),
        "r_shoulder_flexion": lambda t: 40.0 * arm_up(t),
        "r_shoulder_abduct": lambda t: -62.0 * arm_up(t),
        "r_shoulder_twisting": lambda t: 70.0 * arm_up(t),
        "r_elbow_flexion": lambda t: 50.0 * arm_up(t) + 12.0 * wave_window(t) * swing(t),
        "r_elbow_twisting": lambda t: -30.0 * arm_up(t),
        "r_wrist_pivot": lambda t: 20.0 * arm_up(t) + 12.0 * wave_window(t) * swing(t, 0.7),
        # Left arm: relaxed, slightly away from the body.
        "l_shoulder_abduct": lambda t: 4.0 * arm_up(t),
        "l_elbow_flexion": lambda t: 8.0 * arm_up(t),
        # Head: tilts toward the hand and nods twice.
        "skullbase_roll": lambda t: 5.0 * arm_up(t),
        "skullbase_tilt": lambda t: -7.0 * (bell(t, 1.35, 0.6) + bell(t, 2.45, 0.6)),
        # Spine: leans away from the raised arm and sways with the wave.
        "vl3_roll": lambda t: -1.5 * arm_up(t) + 0.8 * wave_window(t) * swing(t, 1.5),
        "vt6_roll": lambda t: -1.5 * arm_up(t) + 0.8 * wave_window(t) * swing(t, 1.8),
        # Weight on the left leg: the right hip and knee relax, the right heel lifts a little.
        "r_hip_flexion": lambda t: 4.0 * arm_up(t),
        "r_knee_flexion": lambda t: -8.0 * arm_up(t),
        "r_ankle_flexion": lambda t: -2.0 * arm_up(t),
    }


def round_half_away(values: np.ndarray) -> np.ndarray:
    """Round to integers with halves away from zero (as the .bap reader rounds)."""
    rounded: np.ndarray = (np.sign(values) * np.floor(np.abs(values) + 0.5)).astype(np.int64)
    return rounded


def wave_track() -> Track:
    """The wave gesture as a body track: N_FRAMES frames at FPS, every moved BAP in every frame."""
    t = np.arange(N_FRAMES, dtype=np.float64) / FPS
    body = BodyTrack.empty(N_FRAMES)
    to_bap_units = math.pi / 180.0 * 1e5  # degrees -> 1e-5 rad
    for name, curve in motion().items():
        column = bap(name).number - 1
        body.mask[:, column] = True
        body.values[:, column] = round_half_away(curve(t) * to_bap_units)
    return Track(fps=FPS, body=body, name=NAME)


def main(argv: Sequence[str] | None = None) -> int:
    """Write the wave gesture to examples/wave.bap (or -o PATH)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=DEFAULT_OUTPUT,
        help=f"where to write the .bap file (default: {DEFAULT_OUTPUT.name} here)",
    )
    args = parser.parse_args(argv)
    write_bap(wave_track(), args.output, version=BAP_FILE_VERSION)
    print(f"wrote {args.output}: {N_FRAMES} frames at {FPS:g} fps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
