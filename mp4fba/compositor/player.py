"""The whole pipeline: presentation -> per-frame FAP/BAP values -> deform, pose -> render -> files.

``load_mp4`` / ``load_parts`` (``sources.py``) read the inputs; ``Player`` holds the figure,
renderer and schedules; ``render_to_files`` writes the MP4 (with the speech), PNG frames, a GIF
and a contact sheet, all or nothing; ``render_file`` does both from file names.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mp4fba.compositor.figure import Figure, FigurePose
from mp4fba.compositor.framing import DEFAULT_CAMERA, frame_figure
from mp4fba.compositor.render import Renderer
from mp4fba.compositor.sources import Presentation, load_mp4, load_parts
from mp4fba.compositor.texture import surface
from mp4fba.compositor.timeline import BodySchedule, FaceSchedule, frame_count
from mp4fba.compositor.video import (
    Mp4Writer,
    contact_sheet,
    downscale,
    save_png,
    sheet_indices,
    write_gif,
    write_wav,
)
from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import atomic_output, check_outputs, is_stdout


@dataclass
class RenderResult:
    """What a render made: frame count, wall time, frames per second, notes, files written."""

    frames: int
    seconds: float
    notes: list[str] = field(default_factory=list)
    outputs: list[Path] = field(default_factory=list)

    @property
    def fps(self) -> float:
        """Rendered frames per second of wall time."""
        return self.frames / self.seconds if self.seconds > 0 else 0.0


class Player:
    """Renders a presentation frame by frame at a fixed camera (framed as ``framing.py`` says)."""

    def __init__(
        self,
        presentation: Presentation,
        size: tuple[int, int] = (640, 480),
        fps: float = 30.0,
        msaa: int = 0,
        camera: str = DEFAULT_CAMERA,
    ) -> None:
        self.presentation = presentation
        self.fps = float(fps)
        if not (0 < self.fps <= 240):
            raise Mp4fbaError(f"the frame rate {fps} is outside 0..240 frames/s")
        self.figure = Figure(presentation.face, presentation.body)
        self.size = size
        self.msaa = msaa
        track, times = presentation.track, presentation.times
        self.face_schedule = None
        self.body_schedule = None
        if track is not None and times is not None:
            # a stream coded at a lower rate than the video (encode --fps): interpolate
            step = 1.0 / track.fps if track.fps < self.fps - 1e-6 else None
            if track.face is not None and presentation.face is not None:
                self.face_schedule = FaceSchedule(
                    track.face,
                    times,
                    presentation.fit,
                    frozenset(presentation.face.high_level_tables),
                    step,
                )
            if track.body is not None and presentation.body is not None:
                self.body_schedule = BodySchedule(track.body, times, step)
        self._renderer: Renderer | None = None
        self.camera_mode = camera
        self.camera = frame_figure(self.figure, size[0] / size[1], camera, self.body_schedule)

    @property
    def renderer(self) -> Renderer:
        """The GL renderer (made on first use)."""
        if self._renderer is None:
            self._renderer = Renderer(
                self.figure.triangles,
                self.figure.colors,
                self.size,
                self.camera,
                self.msaa,
                self.figure.influences,
                self.figure.palette_size,
                surface(self.figure.meshes, self.figure.offsets),
            )
        return self._renderer

    def parameters(
        self, t: float
    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """FAP amplitudes (68), BAP values (296) and BAP mask at time t."""
        faps = self.face_schedule.at(t) if self.face_schedule is not None else None
        baps, mask = self.body_schedule.at(t) if self.body_schedule is not None else (None, None)
        return faps, baps, mask

    def points(self, t: float) -> np.ndarray:
        """Every drawn point at time t."""
        faps, baps, mask = self.parameters(t)
        high_level = self.face_schedule.high_level_at(t) if self.face_schedule else []
        return self.figure.points_and_normals(faps, baps, mask, high_level)[0]

    def pose(self, t: float) -> FigurePose:
        """The figure's pose at time t, before skinning (``Figure.pose``)."""
        faps, baps, mask = self.parameters(t)
        high_level = self.face_schedule.high_level_at(t) if self.face_schedule else []
        return self.figure.pose(faps, baps, mask, high_level)

    def frame(self, t: float) -> np.ndarray:
        """The image at time t (height, width, 3) uint8."""
        pose = self.pose(t)
        return self.renderer.render(pose.points, pose.normals, pose.palette)

    def frame_times(self, start: float = 0.0, duration: float | None = None) -> np.ndarray:
        """Times of the output frames: start + k / fps."""
        length = self.presentation.duration - start if duration is None else duration
        if start < 0 or (duration is not None and duration <= 0):
            raise Mp4fbaError("--start must be 0 or more and --duration more than 0")
        if start > 0 and start >= self.presentation.duration:
            raise Mp4fbaError(
                f"--start {start:g} s is past the end: the presentation lasts "
                f"{self.presentation.duration:.3f} s"
            )
        return start + np.arange(frame_count(max(length, 1.0 / self.fps), self.fps)) / self.fps

    def frames(
        self, start: float = 0.0, duration: float | None = None
    ) -> Iterator[tuple[int, np.ndarray]]:
        """(frame number, image) for every output frame, the same images as ``frame`` gives.

        Pipelined: the next frame is posed while the rasterizer threads fill this one, and
        the caller's work on an image runs while the next one is rasterized; so the renderer
        is the generator's until it ends (render nothing else in between)."""
        times = [float(t) for t in self.frame_times(start, duration)]
        self._draw(self.pose(times[0]))
        for k in range(len(times)):
            following = self.pose(times[k + 1]) if k + 1 < len(times) else None
            image = self.renderer.read()
            if following is not None:
                self._draw(following)
            yield k, image

    def _draw(self, pose: FigurePose) -> None:
        self.renderer.draw(pose.points, pose.normals, pose.palette)

    def close(self) -> None:
        """Free the renderer."""
        if self._renderer is not None:
            self._renderer.release()
            self._renderer = None


VIDEO_SUFFIXES = (".mp4", ".m4v")  # the video is H.264 + AAC in MP4 (through ffmpeg)


def check_video_name(output: str | os.PathLike[str] | None) -> None:
    """Refuse a video name whose extension promises another container than the MP4 written."""
    if output is None:
        return
    suffix = Path(output).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise Mp4fbaError(
            f"the video is written as MP4 (H.264 + AAC); name it .mp4, not "
            f"{suffix or 'without an extension'}",
            file=str(output),
        )


def render_to_files(
    presentation: Presentation,
    output: str | os.PathLike[str] | None,
    *,
    size: tuple[int, int] = (640, 480),
    fps: float = 30.0,
    frames_dir: str | os.PathLike[str] | None = None,
    gif: str | os.PathLike[str] | None = None,
    sheet: str | os.PathLike[str] | None = None,
    start: float = 0.0,
    duration: float | None = None,
    msaa: int = 0,
    camera: str = DEFAULT_CAMERA,
    progress: Callable[[int, int], None] | None = None,
) -> RenderResult:
    """Render and write every asked-for output; on failure nothing half-written is left."""
    if output is None and frames_dir is None and gif is None and sheet is None:
        raise Mp4fbaError("give at least one output: a video, --frames, --gif or --sheet")
    check_render_outputs(output, frames_dir, gif, sheet)
    check_video_name(output)
    player = Player(presentation, size, fps, msaa, camera)
    times = player.frame_times(start, duration)
    total = len(times)
    result = RenderResult(total, 0.0, list(presentation.notes))
    result.notes.extend(_describe(presentation))
    gif_step = max(1, round(fps / 10))
    gif_factor = max(1, int(np.ceil(size[0] / 360)))
    gif_frames: list[np.ndarray] = []
    sheet_wanted = set(sheet_indices(total)) if sheet is not None else set()
    sheet_frames: list[tuple[int, np.ndarray]] = []
    written_pngs: list[Path] = []
    writer: Mp4Writer | None = None
    audio_path: str | None = None
    began = time.perf_counter()
    try:
        if output is not None:
            audio_path = _audio_file(presentation, start, total / fps)
            writer = Mp4Writer(output, size, fps, audio_path)
        if frames_dir is not None:
            Path(frames_dir).mkdir(parents=True, exist_ok=True)
        for k, image in player.frames(start, duration):
            if writer is not None:
                writer.write(image)
            if frames_dir is not None:
                path = Path(frames_dir) / f"frame_{k:05d}.png"
                save_png(path, image)
                written_pngs.append(path)
            if gif is not None and k % gif_step == 0:
                gif_frames.append(downscale(image, gif_factor))
            if k in sheet_wanted:
                sheet_frames.append((k, downscale(image, 2 if size[0] > 640 else 1)))
            if progress is not None:
                progress(k + 1, total)
        if writer is not None:
            writer.close()
            result.outputs.append(Path(output))  # type: ignore[arg-type]
            writer = None
        if gif is not None:
            write_gif(gif, gif_frames, fps / gif_step)
            result.outputs.append(Path(gif))
        if sheet is not None:
            with atomic_output(sheet, "wb") as handle:
                from PIL import Image

                Image.fromarray(contact_sheet(sheet_frames)).save(handle, format="PNG")
            result.outputs.append(Path(sheet))
        if frames_dir is not None:
            result.outputs.append(Path(frames_dir))
    except BaseException:
        if writer is not None:
            writer.abort()
        for path in written_pngs:
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
        raise
    finally:
        if audio_path is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(audio_path)
        player.close()
    result.seconds = time.perf_counter() - began
    result.notes.extend(player.figure.deformer.reports if player.figure.deformer else [])
    return result


def check_render_outputs(
    output: str | os.PathLike[str] | None,
    frames_dir: str | os.PathLike[str] | None,
    gif: str | os.PathLike[str] | None,
    sheet: str | os.PathLike[str] | None,
    inputs: Iterable[str | os.PathLike[str] | None] = (),
) -> None:
    """Refuse, before the first frame, outputs that could not all be written."""
    if output is not None and is_stdout(output):
        raise Mp4fbaError(
            "ffmpeg makes the video in a file: give a file name, not standard output",
            file=os.fspath(output),
        )
    first_png = Path(frames_dir) / "frame_00000.png" if frames_dir is not None else None
    check_outputs((output, first_png, gif, sheet), inputs)


def render_file(
    input_path: str | None,
    output: str | None,
    *,
    size: tuple[int, int] = (640, 480),
    fps: float = 30.0,
    frames: str | None = None,
    gif: str | None = None,
    sheet: str | None = None,
    start: float = 0.0,
    duration: float | None = None,
    scene: str | None = None,
    fba: str | None = None,
    wav: str | None = None,
    text: str | None = None,
    ttsi: str | None = None,
    msaa: int = 0,
    camera: str = DEFAULT_CAMERA,
    progress: Callable[[int, int], None] | None = None,
    bap_steps: str = "std",
) -> RenderResult:
    """Load an MP4 (or the separate parts) and render it to the files asked for, the BAPs
    dequantised with the `bap_steps` table; `progress(done, total)` counts the frames."""
    check_render_outputs(output, frames, gif, sheet, (input_path, scene, fba, wav, ttsi))
    if input_path is not None:
        if scene or fba or wav or text or ttsi:
            raise Mp4fbaError("give an MP4, or --scene/--fba/--wav/--ttsi/--text, not both")
        presentation = load_mp4(input_path, bap_steps=bap_steps)
    elif scene or fba or wav or text or ttsi:
        if sum(x is not None for x in (wav, ttsi, text)) > 1:
            raise Mp4fbaError("give one sound: --wav, --ttsi or --text")
        presentation = load_parts(
            scene=scene, fba=fba, wav=wav, text=text, ttsi=ttsi, bap_steps=bap_steps
        )
    else:
        raise Mp4fbaError("give an MP4 file to render (or --scene/--fba/--wav/--ttsi/--text)")
    return render_to_files(
        presentation,
        output,
        size=size,
        fps=fps,
        frames_dir=frames,
        gif=gif,
        sheet=sheet,
        start=start,
        duration=duration,
        msaa=msaa,
        camera=camera,
        progress=progress,
    )


def audio_samples(presentation: Presentation, start: float, length: float) -> np.ndarray:
    """The int16 samples the video's sound track gets for `length` s from `start` s."""
    speech = presentation.speech
    if speech is None:
        return np.zeros(0, np.int16)
    first = round(start * speech.rate)
    last = first + round(length * speech.rate)
    return np.asarray(speech.samples[first:last], np.int16)


def _audio_file(presentation: Presentation, start: float, length: float) -> str | None:
    samples = audio_samples(presentation, start, length)
    if presentation.speech is None or not len(samples):
        return None
    fd, path = tempfile.mkstemp(prefix="mp4fba-speech-", suffix=".wav")
    os.close(fd)
    write_wav(path, samples, presentation.speech.rate)
    return path


def _describe(presentation: Presentation) -> list[str]:
    parts = []
    if presentation.face is not None:
        parts.append(
            f"face: {sum(len(m.points) for m in presentation.face.meshes)} points, "
            f"{len(presentation.face.tables)} FaceDefTables"
        )
    if presentation.body is not None:
        parts.append(f"body: {len(presentation.body.segments)} segments")
    if presentation.speech is not None:
        parts.append(
            f"speech: {presentation.speech.duration:.2f} s from {presentation.speech.source}"
        )
    return parts
