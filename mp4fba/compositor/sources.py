"""The compositor's glue to the other parts: MP4 demuxer, BIFS, FBA decoder, TTS synthesis.

Everything the compositor takes from elsewhere passes through here, as a `Presentation`: the
face and body models from the scene, the decoded animation with frame times, the speech, and
notes on what the file lacks.

Binding (the spec does not say how a Face finds its FBA stream, systems.md 1.4): the first FBA
stream drives the scene's Face and Body; the speech is the TTSI stream of the object descriptor
that the Face's ttsSource AudioSource names (url od:N, resolved through the OD track), else the
first TTSI stream. A Face without an FDP mesh shows the compositor's default face, a Body without
a BDP the default body, as 14496 lets a terminal use its own model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mp4fba.animation import Track
from mp4fba.compositor.fill import Fit
from mp4fba.compositor.model import BodyModel, FaceModel
from mp4fba.errors import Mp4fbaError

if TYPE_CHECKING:
    from mp4fba.systems.demux import Mp4File, Mp4Track
    from mp4fba.systems.stream import Sample, StreamKind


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


# ---------------------------------------------------------------- scene


def models_from_scene(
    root: object, presentation: Presentation, *, want_face: bool, want_body: bool
) -> None:
    """Fill the presentation's face/body (and FIT) from a scene root node."""
    from mp4fba.compositor.avatar import default_body, default_face
    from mp4fba.compositor.scene import (
        body_model_from_node,
        defs_of,
        face_model_from_node,
        find_nodes,
    )

    defs = defs_of(root)  # type: ignore[arg-type]
    faces = find_nodes(root, "Face")  # type: ignore[arg-type]
    bodies = find_nodes(root, "Body")  # type: ignore[arg-type]
    notes = presentation.notes
    if faces:
        model, face_notes = face_model_from_node(faces[0], defs)
        notes.extend(face_notes)
        if model is None:
            model = _calibrated_default(faces[0], defs, notes)
        presentation.face = model
        presentation.fit = _fit_of(faces[0], defs)
        if len(faces) > 1:
            notes.append(f"the scene has {len(faces)} Face nodes; the first is shown")
    elif want_face:
        notes.append(
            "the scene has no Face node, so the FAPs have no face to move (the default "
            "face is shown)"
        )
        presentation.face = default_face()
    if bodies:
        body, body_notes = body_model_from_node(bodies[0], defs)
        notes.extend(body_notes)
        if body is None:
            notes.append("the compositor's default body is shown instead")
            body = default_body()
        presentation.body = body
    elif want_body:
        notes.append(
            "the scene has no Body node, so the BAPs have no body to move (the default "
            "body is shown)"
        )
        presentation.body = default_body()


def _calibrated_default(face: object, defs: Mapping[str, object], notes: list[str]) -> FaceModel:
    """The default face, fitted to the FDP's feature points when it gives all 84 of them."""
    from mp4fba.compositor.avatar import default_face
    from mp4fba.compositor.calibrate import calibrate
    from mp4fba.compositor.scene import FEATURE_POINTS, feature_points_of

    points = feature_points_of(face, dict(defs))  # type: ignore[arg-type]
    if len(points) == len(FEATURE_POINTS) and all(p.shape == (3,) for p in points.values()):
        try:
            model = calibrate(default_face(), points)
            model.fapu  # noqa: B018 - the points must give usable FAPU
        except Mp4fbaError as error:
            notes.append(
                f"the FDP's feature points cannot calibrate a face ({error.message}); "
                "the compositor's default face is shown instead"
            )
            return default_face()
        notes.append(
            "the compositor's default face is shown, calibrated to the FDP's 84 feature points"
        )
        return model
    notes.append("the compositor's default face is shown instead")
    if points:
        notes.append(
            f"(its {len(points)} feature points are too few to calibrate it: 84 are needed)"
        )
    return default_face()


def _fit_of(face: object, defs: Mapping[str, object]) -> Fit | None:
    from bifs.nodes import Node, Use

    fit = face.get("fit")  # type: ignore[attr-defined]
    if isinstance(fit, Use):
        fit = fit.node or defs.get(fit.name)
    if not isinstance(fit, Node):
        return None
    return Fit(list(fit.get("FAPs")), list(fit.get("Graph")), list(fit.get("numeratorCoefs")))


def scene_root_from_xmt(data: bytes, name: str) -> object:
    """The root node of an XMT-A scene's first SceneReplace."""
    from bifs.xmt import read_xmt

    return _first_root(read_xmt(data, name), name)


def _first_root(doc: object, name: str) -> object:
    from bifs.scene import SceneReplace

    for au in doc.stream_units("bifs"):  # type: ignore[attr-defined]
        for command in au.commands:
            if isinstance(command, SceneReplace):
                return command.root
    raise Mp4fbaError("the scene has no SceneReplace, so there is nothing to show", file=name)


# ---------------------------------------------------------------- streams


def decode_fba(data: bytes, name: str, first_time: float = 0.0,
               bap_steps: str = "std") -> tuple[Track, np.ndarray]:
    """Decode an FBA stream (BAPs with the `bap_steps` table): its track and each frame's time
    in seconds."""
    from mp4fba.fba.decoder import decode

    decoded = decode(data, name=name, bap_steps=bap_steps)
    pts = np.array([f.pts_ms for f in decoded.frames], np.float64) / 1000.0
    if len(pts) and pts[0] != 0:
        pts = pts - pts[0]
    return decoded.track, pts + first_time


def speech_from_text(text: str, voice: str | None = None) -> Speech:
    """Synthesize a text (bookmarks allowed) with espeak-ng."""
    from mp4fba.tts.espeak import DEFAULT_VOICE, synthesize

    spoken = synthesize(text, voice=voice or DEFAULT_VOICE)
    return Speech(np.asarray(spoken.samples, np.int16), int(spoken.sample_rate), "espeak-ng")


def speech_from_ttsi(
    config: bytes,
    sentences: list[tuple[float, bytes]],
    name: str,
    end_ms: float | None = None,
    notes: list[str] | None = None,
) -> Speech:
    """Decode the TTS_Sentences of a TTSI stream and speak each at its own time (in ms), as
    ``speech.py`` lays them out; `end_ms` is the stream's stated end, notes go to `notes`."""
    from mp4fba.compositor.speech import lay_out, voice_for
    from mp4fba.tts.ttsi import decode_config, decode_sentence

    try:
        tts_config = decode_config(config)
    except Mp4fbaError as error:
        raise error.located(file=name, path="TTSI AudioSpecificConfig") from None
    decoded = []
    for index, (time, au) in enumerate(sentences):
        try:
            decoded.append((time, decode_sentence(au, config)))
        except Mp4fbaError as error:
            raise error.located(file=name, path=f"TTS_Sentence {index + 1}") from None
    language = tts_config.sequence.language
    timed = lay_out(
        decoded,
        language=language,
        sample_rate=tts_config.sampling_frequency or 22050,
        end_ms=end_ms,
        name=name,
    )
    if notes is not None:
        notes.extend(timed.notes)
    spoken = any(not item.silent for item in timed.placed)
    source = f"TTSI ({voice_for(language)})" if spoken else "silence"
    return Speech(timed.samples, timed.rate, source, timed.spoken)


def speech_from_ttsi_file(path: str | Path, notes: list[str] | None = None) -> Speech:
    """A .ttsi file spoken on its own time base (its duration, when stated, is its end)."""
    from mp4fba.tts.ttsi_file import read_ttsi_file

    stream = read_ttsi_file(path)
    end = stream.duration_ms
    return speech_from_ttsi(
        stream.config,
        stream.sentences,
        str(path),
        end if end is not None and np.isfinite(end) else None,
        notes,
    )


def read_wav(path: str | Path) -> Speech:
    """A 16-bit PCM WAV file (mono, or the first channel)."""
    import wave

    try:
        with wave.open(str(path), "rb") as w:
            if w.getsampwidth() != 2:
                raise Mp4fbaError("only 16-bit PCM WAV is read", file=str(path))
            frames = w.readframes(w.getnframes())
            samples = np.frombuffer(frames, "<i2").reshape(-1, w.getnchannels())[:, 0]
            return Speech(samples.copy(), w.getframerate(), str(path))
    except (wave.Error, EOFError, OSError) as error:
        raise Mp4fbaError(f"not a readable WAV file: {error}", file=str(path)) from None


# ---------------------------------------------------------------- whole inputs


def _animated_parts(presentation: Presentation) -> tuple[bool, bool]:
    """Whether the presentation's animation has a face part and a body part."""
    track = presentation.track
    return (track is not None and track.face is not None,
            track is not None and track.body is not None)


def _animate_from_scene(doc: object, root: object, presentation: Presentation) -> str:
    """Let the scene's own FAP/BAP values and commands animate the avatar when no stream does.

    Returns "used", "ignored" (a stream already drives the avatar) or "none" (the scene has
    no animation of its own)."""
    animated = scene_track(doc, root)
    if animated is None:
        return "none"
    if presentation.track is not None:
        return "ignored"
    presentation.track, presentation.times = animated
    presentation.notes.append("the scene's own FAP/BAP values and commands animate the avatar")
    return "used"


def load_mp4(path: str | Path, bap_steps: str = "std") -> Presentation:
    """Demux an MP4, decode its scene, FBA (BAPs with the `bap_steps` table) and TTSI
    streams, and bind them."""
    from mp4fba.systems.demux import open_mp4, samples
    from mp4fba.systems.kinds.fba import fba_stream_of
    from mp4fba.systems.stream import StreamKind

    name = str(path)
    mp4 = open_mp4(path)
    presentation = Presentation()
    by_kind: dict[StreamKind, list[Mp4Track]] = {}
    for track in mp4.tracks:
        by_kind.setdefault(track.kind, []).append(track)
    fba_tracks = by_kind.get(StreamKind.FBA, [])
    tts_tracks = by_kind.get(StreamKind.TTSI, [])
    if fba_tracks:
        track = fba_tracks[0]
        units = samples(mp4, track)
        data = fba_stream_of([u.data for u in units])
        first = float(units[0].cts_ms or 0) / 1000.0 if units else 0.0
        try:
            presentation.track, presentation.times = decode_fba(data, name, first, bap_steps)
        except Mp4fbaError as error:
            raise error.located(file=name, path=f"FBA track {track.track_id}") from None
        if len(fba_tracks) > 1:
            presentation.notes.append(
                f"the file has {len(fba_tracks)} FBA tracks; the first one is played"
            )
    else:
        presentation.notes.append(
            "the file has no FBA stream: the face and body do not move "
            "except as the speech drives the face"
        )
    scene = _decode_scene_track(mp4, by_kind.get(StreamKind.BIFS, []), name)
    if tts_tracks:
        track = _bound_tts_track(mp4, by_kind, scene, presentation.notes)
        units = samples(mp4, track)
        presentation.speech = speech_from_ttsi(
            track.decoder_specific_info,
            [(float(u.cts_ms or 0), u.data) for u in units],
            name,
            _stream_end_ms(track, units),
            presentation.notes,
        )
    else:
        presentation.notes.append("the file has no TTSI stream, so the video is silent")
    if scene is not None:
        doc, root = scene
        if _animate_from_scene(doc, root, presentation) == "ignored":
            presentation.notes.append(
                "the scene's FAP/BAP commands are not played: the FBA stream drives the avatar"
            )
    has_faps, has_baps = _animated_parts(presentation)
    if scene is not None:
        models_from_scene(
            root, presentation, want_face=has_faps or bool(tts_tracks), want_body=has_baps
        )
    else:
        presentation.notes.append("the file has no scene (BIFS): the default avatar is shown")
        _default_models(presentation, has_faps or bool(tts_tracks), has_baps)
    if presentation.track is None and presentation.speech is not None and tts_tracks:
        presentation.notes.append("the face follows the speech's visemes (no FBA stream)")
        _speech_track(presentation)
    if presentation.face is None and presentation.body is None:
        raise Mp4fbaError("the file has neither a face nor a body to show", file=name)
    if (
        presentation.face is not None
        and presentation.track is not None
        and presentation.track.face is None
    ):
        presentation.notes.append("the FBA stream has no FAPs: the face keeps its neutral pose")
    if presentation.body is not None and (
        presentation.track is None or presentation.track.body is None
    ):
        presentation.notes.append("the FBA stream has no BAPs: the body keeps its default pose")
    if presentation.body is None:
        presentation.notes.append("the scene has no body")
    return presentation


def _stream_end_ms(track: Mp4Track, units: list[Sample]) -> float | None:
    """Where the track says its stream ends: the last sample's time plus its duration (ms)."""
    if not units:
        return None
    last = track.layout.last_duration * 1000.0 / track.timescale if track.timescale else 0.0
    return float(units[-1].dts_ms or 0) + last


def _decode_scene_track(
    mp4: Mp4File, scenes: list[Mp4Track], name: str
) -> tuple[object, object] | None:
    """The first scene track's document and root node (None without a scene track)."""
    from bifs.codec import decode_scene
    from mp4fba.systems.demux import samples

    if not scenes:
        return None
    track = scenes[0]
    units = samples(mp4, track)
    try:
        doc = decode_scene(
            track.decoder_specific_info,
            [(float(u.cts_ms or 0) / 1000.0, u.data) for u in units],
            object_type_indication=track.object_type or 1,
        )
    except Mp4fbaError as error:
        raise error.located(file=name) from None
    return doc, _first_root(doc, name)


def object_descriptor_streams(mp4: Mp4File) -> dict[int, list[int]]:
    """ObjectDescriptorID -> the ES_IDs (track IDs) of its streams, from every OD track."""
    from mp4fba.systems import descriptors as od
    from mp4fba.systems.demux import samples
    from mp4fba.systems.kinds.od import restore_od_access_unit
    from mp4fba.systems.stream import StreamKind

    streams: dict[int, list[int]] = {}
    for track in mp4.tracks:
        if track.kind != StreamKind.OD:
            continue
        for unit in samples(mp4, track):
            for command in od.parse_od_commands(restore_od_access_unit(mp4, track, unit.data)):
                if isinstance(command, od.ObjectDescriptorUpdate):
                    for item in command.object_descriptors:
                        if isinstance(item, od.ObjectDescriptor):
                            ids = [e.es_id for e in item.es_descriptors]
                            streams[item.object_descriptor_id] = ids
    return streams


def _bound_tts_track(
    mp4: Mp4File,
    by_kind: dict[StreamKind, list[Mp4Track]],
    scene: tuple[object, object] | None,
    notes: list[str],
) -> Mp4Track:
    """The TTSI track the Face's ttsSource names through its object descriptor, else the first."""
    from bifs.nodes import Node, Use
    from mp4fba.compositor.scene import defs_of, find_nodes
    from mp4fba.systems.stream import StreamKind

    tts_tracks = by_kind[StreamKind.TTSI]
    if scene is None:
        return tts_tracks[0]
    root = scene[1]
    defs = defs_of(root)  # type: ignore[arg-type]
    for face in find_nodes(root, "Face"):  # type: ignore[arg-type]
        source = face.get("ttsSource")
        if isinstance(source, Use):
            source = source.node or defs.get(source.name)
        if not isinstance(source, Node) or not source.type.has_field("url"):
            continue
        od_ids = [u for u in source.get("url") if isinstance(u, int)]
        if not od_ids:
            continue
        es_ids = object_descriptor_streams(mp4).get(od_ids[0], [])
        for track in tts_tracks:
            if track.track_id in es_ids:
                notes.append(
                    f"speech: the TTSI stream of object descriptor {od_ids[0]} "
                    f"(track {track.track_id}), which the Face's ttsSource names"
                )
                return track
        notes.append(
            f"the Face's ttsSource names object descriptor {od_ids[0]}, which holds "
            "no TTSI stream; the file's first TTSI stream is spoken"
        )
    return tts_tracks[0]


def _default_models(presentation: Presentation, face: bool, body: bool) -> None:
    from mp4fba.compositor.avatar import default_body, default_face

    presentation.face = default_face() if face or not body else None
    presentation.body = default_body() if body else None


def _speech_track(presentation: Presentation) -> None:
    """Drive the face from the TTS stream's phonemes and bookmarks (paper Figure 2), each
    sentence's where it plays."""
    from mp4fba.tts.converter import speech_to_track
    from mp4fba.tts.espeak import Speech as Spoken

    spoken = presentation.speech.synthesized if presentation.speech is not None else None
    if isinstance(spoken, Spoken):
        presentation.track = speech_to_track(spoken, 30.0)
        presentation.times = np.arange(presentation.track.n_frames) / 30.0


def load_parts(
    *,
    scene: str | Path | None = None,
    fba: str | Path | None = None,
    wav: str | Path | None = None,
    text: str | None = None,
    ttsi: str | Path | None = None,
    bap_steps: str = "std",
) -> Presentation:
    """A presentation from separate files: an XMT-A scene, an .fba stream (BAPs with the
    `bap_steps` table), and a WAV, a .ttsi stream (spoken on its own time base) or a text."""
    from mp4fba.inputs import read_input

    presentation = Presentation()
    if fba is not None:
        presentation.track, presentation.times = decode_fba(read_input(fba), str(fba),
                                                            bap_steps=bap_steps)
    if wav is not None:
        presentation.speech = read_wav(wav)
    elif ttsi is not None:
        presentation.speech = speech_from_ttsi_file(ttsi, presentation.notes)
        if presentation.track is None:
            _speech_track(presentation)
    elif text is not None:
        presentation.speech = speech_from_text(text)
        if presentation.track is None:
            from mp4fba.tts.converter import speech_to_track
            from mp4fba.tts.espeak import synthesize

            presentation.track = speech_to_track(synthesize(text), 30.0)
            presentation.times = np.arange(presentation.track.n_frames) / 30.0
    if scene is not None:
        from bifs.xmt import read_xmt

        doc = read_xmt(read_input(scene), str(scene))
        root = _first_root(doc, str(scene))
        _animate_from_scene(doc, root, presentation)
    has_faps, has_baps = _animated_parts(presentation)
    if scene is not None:
        models_from_scene(root, presentation, want_face=has_faps, want_body=has_baps)
    else:
        _default_models(presentation, has_faps or presentation.speech is not None, has_baps)
    if presentation.speech is None:
        presentation.notes.append("no speech was given, so the video is silent")
    if presentation.track is None:
        presentation.notes.append("no animation was given: the avatar stands still")
    return presentation


# ---------------------------------------------------------------- BIFS-driven animation


def scene_track(doc: object, root: object, fps: float = 30.0) -> tuple[Track, np.ndarray] | None:
    """FAP/BAP values the scene itself sets: the FAP and BAP nodes' fields, and FieldReplace
    commands on them at later times (systems.md 1.4: a scene may animate without an FBA stream)."""
    from bifs.nodes import Node, Use
    from bifs.scene import FieldReplace
    from mp4fba.animation import BodyTrack, FaceTrack
    from mp4fba.compositor.scene import find_nodes
    from mp4fba.params import bap_by_node_field, fap_by_node_field

    def node_of(owner: list[Node], slot: str) -> Node | None:
        if not owner:
            return None
        value = owner[0].get(slot)
        return value.node if isinstance(value, Use) else value if isinstance(value, Node) else None

    fap_node = node_of(find_nodes(root, "Face"), "fap")  # type: ignore[arg-type]
    bap_node = node_of(find_nodes(root, "Body"), "bap")  # type: ignore[arg-type]
    events: dict[float, list[tuple[str, int, int]]] = {}

    def add(time: float, kind: str, number: int, value: object) -> None:
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**31:
            events.setdefault(round(time, 6), []).append((kind, number, value))

    def fields_of(node: Node | None, kind: str, time: float) -> None:
        if node is None:
            return
        for name, value in node.fields.items():
            number = _parameter_number(kind, name, fap_by_node_field, bap_by_node_field)
            if number is not None:
                add(time, kind, number, value)

    fields_of(fap_node, "fap", 0.0)
    fields_of(bap_node, "bap", 0.0)
    names = {n.def_name: n for n in (fap_node, bap_node) if n is not None and n.def_name}
    for au in doc.stream_units("bifs"):  # type: ignore[attr-defined]
        for command in au.commands:
            if isinstance(command, FieldReplace) and command.target in names:
                kind = "fap" if names[command.target] is fap_node else "bap"
                number = _parameter_number(
                    kind, command.field, fap_by_node_field, bap_by_node_field
                )
                if number is not None:
                    add(au.time, kind, number, command.value)
    if not events:
        return None
    times = np.array(sorted(events))
    face = (
        FaceTrack.empty(len(times))
        if any(k == "fap" for e in events.values() for k, _, _ in e)
        else None
    )
    body = (
        BodyTrack.empty(len(times))
        if any(k == "bap" for e in events.values() for k, _, _ in e)
        else None
    )
    for row, time in enumerate(times):
        for kind, number, value in events[float(time)]:
            part = face if kind == "fap" else body
            assert part is not None
            part.mask[row, number - 1] = True
            part.values[row, number - 1] = value
    return Track(fps=fps, face=face, body=body, name="scene"), times


def _parameter_number(
    kind: str, name: str, fap_by_node_field: object, bap_by_node_field: object
) -> int | None:
    lookup = fap_by_node_field if kind == "fap" else bap_by_node_field
    try:
        number = int(lookup(name).number)  # type: ignore[operator]
    except Mp4fbaError:
        return None
    return number if (kind == "bap" or number >= 3) else None
