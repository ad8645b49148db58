"""The default avatar's BIFS scene downloads in at most 1 MB (QuantizationParameter, quads) and
renders as the avatar does: silhouettes within one pixel of each other."""

from __future__ import annotations

import numpy as np
import pytest

from bifs.codec import decode_scene, encode_scene
from mp4fba.compositor.avatar import default_body, default_face
from mp4fba.compositor.framing import camera_box
from mp4fba.compositor.scene_document import avatar_document
from mp4fba.compositor.sources import Presentation, first_root, models_from_scene
from mp4fba.params import fap_by_name

MAX_BYTES = 1_000_000


@pytest.fixture(scope="module")
def coded() -> tuple[bytes, Presentation]:
    """The avatar scene's one BIFS AU, and the models the compositor reads back from it."""
    encoded = encode_scene(avatar_document(default_face(), default_body()))
    (au,) = [data for _time, data in encoded.access_units]
    doc = decode_scene(
        encoded.config, [(0.0, au)], object_type_indication=encoded.object_type_indication
    )
    presentation = Presentation()
    models_from_scene(first_root(doc, "avatar"), presentation, want_face=True, want_body=True)
    return au, presentation


def test_the_avatar_scene_is_at_most_a_megabyte(coded: tuple[bytes, Presentation]) -> None:
    au, presentation = coded
    assert len(au) <= MAX_BYTES, len(au)
    assert presentation.face is not None and presentation.body is not None
    assert len(presentation.face.tables) == len(default_face().tables)


def silhouette(image: np.ndarray) -> np.ndarray:
    return np.any(np.abs(image.astype(int) - image[0, 0].astype(int)) >= 3, axis=2)


def grown(mask: np.ndarray) -> np.ndarray:
    """`mask` and every pixel next to it (8-neighbourhood)."""
    out = mask.copy()
    padded = np.pad(mask, 1)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out |= padded[1 + dy : 1 + dy + mask.shape[0], 1 + dx : 1 + dx + mask.shape[1]]
    return out


@pytest.mark.parametrize("view", ["face", "figure"])
def test_a_frame_from_the_scene_matches_the_avatar_within_a_pixel(
    coded: tuple[bytes, Presentation], view: str
) -> None:
    pytest.importorskip("moderngl")
    from mp4fba.compositor.figure import Figure
    from mp4fba.compositor.render import Camera, Renderer

    _au, presentation = coded
    size = (320, 240) if view == "face" else (640, 480)
    body = None if view == "face" else default_body()
    today = Figure(default_face(), body)
    scene = Figure(presentation.face, None if view == "face" else presentation.body)
    low, high = camera_box(today)
    camera = Camera.framing(low, high, size[0] / size[1])
    faps = np.zeros(68)
    for name, value in (
        ("open_jaw", 600),
        ("stretch_l_cornerlip", 300),
        ("head_yaw", 20000),
        ("raise_l_i_eyebrow", 200),
        ("close_t_r_eyelid", 400),
    ):
        faps[fap_by_name(name).number - 1] = value
    images = []
    for figure in (today, scene):
        renderer = Renderer(figure.triangles, figure.colors, size, camera)
        try:
            images.append(renderer.render(figure.points(faps, None)))
        finally:
            renderer.release()
    before, after = (silhouette(image) for image in images)
    assert before.mean() > 0.1
    assert not (after & ~grown(before)).any() and not (before & ~grown(after)).any()
