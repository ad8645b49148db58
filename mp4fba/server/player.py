"""The web player's routes on `mp4fba serve`: the page and its modules, the tables the decoder
reads, and for each animation the avatar as glTF with the compositor's camera.

  GET  /player/               the page (mp4fba/web/player/); `/` sends browsers here
  GET  /player/NAME           its modules and style sheet
  GET  /fba/NAME              the JavaScript FBA decoder (mp4fba/web/fba/)
  GET  /modules/PKG/PATH      three.js and mp4box.js from the npm packages (npm ci in mp4fba/web)
  GET  /player/tables/NAME    the FAP/BAP tables and the viseme/expression sets
  GET  /player/view.json      ?file=PATH (of --files DIR) or ?live=1, &width=&height=&camera=:
  POST /player/view.json      (the MP4 as body) {"camera": {eye, target, fovY}, "avatar": URL}
  GET  /player/avatar/KEY.glb the avatar that view.json named

Every file served is looked up by name in a fixed folder, never by a path the client makes.
"""

from __future__ import annotations

import hashlib
import json
import re
import tempfile
from collections import OrderedDict
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

from aiohttp import web

from mp4fba.errors import Mp4fbaError

PACKAGE = Path(__file__).resolve().parents[1]
WEB = PACKAGE / "web"
PAGE = WEB / "player"
DECODER = WEB / "fba"
NODE_MODULES = WEB / "node_modules"
MODULE_PACKAGES = ("three", "mp4box", "meshoptimizer")
TABLES = {
    "faps.tsv": PACKAGE / "params" / "faps.tsv",
    "baps.tsv": PACKAGE / "params" / "baps.tsv",
    "bap_groups.tsv": PACKAGE / "params" / "bap_groups.tsv",
    "bap_pred_scale.tsv": PACKAGE / "params" / "bap_pred_scale.tsv",
    "highlevel.tsv": PACKAGE / "compositor" / "data" / "highlevel.tsv",
    "viseme_poses.tsv": PACKAGE / "tts" / "viseme_poses.tsv",
}
CONTENT_TYPES = {
    ".js": "text/javascript",
    ".mjs": "text/javascript",
    ".html": "text/html",
    ".css": "text/css",
    ".tsv": "text/tab-separated-values",
}
PAGE_FILE = re.compile(r"^[a-z0-9_]+\.(js|html|css)$")
MAX_UPLOAD_BYTES = 256 << 20  # an MP4 posted for its avatar and camera
CAMERAS = ("face", "upper", "full")
CACHED_AVATARS = 8

Work = Callable[..., Awaitable[Any]]


class PlayerRoutes:
    """The routes above, for one server: its --files folder and its thread pool."""

    def __init__(
        self, files: Path | None, work: Work, resolve: Callable[[Path, str], Path | None]
    ) -> None:
        self.files = files
        self.work = work
        self.resolve = resolve  # a path of --files DIR, never outside it (or None)
        self.avatars: OrderedDict[str, bytes] = OrderedDict()

    def add_to(self, app: web.Application) -> None:
        """Register the routes on the server's application."""
        app.router.add_get("/player", self.to_page)
        app.router.add_get("/player/", self.page)
        app.router.add_get("/player/view.json", self.view)
        app.router.add_post("/player/view.json", self.view_of_upload)
        app.router.add_get("/player/avatar/{key}.glb", self.avatar)
        app.router.add_get("/player/tables/{name}", self.table)
        app.router.add_get("/player/{name}", self.page_file)
        app.router.add_get("/fba/{name}", self.decoder_file)
        app.router.add_get("/modules/{package}/{path:.*}", self.module_file)

    # -- files --------------------------------------------------------------------------------
    async def to_page(self, request: web.Request) -> web.Response:
        raise web.HTTPFound("/player/")

    async def page(self, request: web.Request) -> web.StreamResponse:
        return _file(PAGE / "index.html")

    async def page_file(self, request: web.Request) -> web.StreamResponse:
        return _named(PAGE, request.match_info["name"])

    async def decoder_file(self, request: web.Request) -> web.StreamResponse:
        return _named(DECODER, request.match_info["name"])

    async def table(self, request: web.Request) -> web.StreamResponse:
        path = TABLES.get(request.match_info["name"])
        if path is None:
            raise _not_found("no such table")
        return _file(path)

    async def module_file(self, request: web.Request) -> web.StreamResponse:
        package = request.match_info["package"]
        if package not in MODULE_PACKAGES:
            raise _not_found("the page uses three, mp4box and meshoptimizer only")
        root = (NODE_MODULES / package).resolve()
        if not root.is_dir():
            raise _not_found(
                f"the npm package {package} is not installed: run `npm ci --prefix mp4fba/web`"
            )
        relative = request.match_info["path"]
        if ".." in Path(relative).parts or relative.startswith("/"):
            raise _not_found("no such module")
        target = (root / relative).resolve()
        if (
            not target.is_relative_to(root)
            or not target.is_file()
            or target.suffix not in (".js", ".mjs")
        ):
            raise _not_found("no such module")
        return _file(target)

    # -- avatar and camera --------------------------------------------------------------------
    async def view(self, request: web.Request) -> web.Response:
        size, camera = _size_and_camera(request)
        if request.query.get("live"):
            return await self._answer(None, size, camera, b"live")
        relative = request.query.get("file", "")
        if self.files is None:
            raise _bad("this server has no --files folder: post the MP4 instead")
        target = self.resolve(self.files, relative)
        if target is None:
            raise _not_found("no such MP4 file here")
        return await self._answer(target, size, camera, target.read_bytes())

    async def view_of_upload(self, request: web.Request) -> web.Response:
        size, camera = _size_and_camera(request)
        body = bytearray()
        async for chunk in request.content.iter_chunked(1 << 16):
            body += chunk
            if len(body) > MAX_UPLOAD_BYTES:
                raise _bad(f"the MP4 is larger than {MAX_UPLOAD_BYTES >> 20} MiB")
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "upload.mp4"
            path.write_bytes(bytes(body))
            return await self._answer(path, size, camera, bytes(body))

    async def _answer(
        self, path: Path | None, size: tuple[int, int], camera: str, content: bytes
    ) -> web.Response:
        key = hashlib.sha256(content + repr((size, camera)).encode()).hexdigest()[:32]
        try:
            eye, target, fov, glb = await self.work(avatar_and_camera, path, size, camera)
        except Mp4fbaError as error:
            raise _bad(str(error)) from None
        self.avatars[key] = glb
        while len(self.avatars) > CACHED_AVATARS:
            self.avatars.popitem(last=False)
        return web.json_response(
            {
                "camera": {"eye": eye, "target": target, "fovY": fov},
                "avatar": f"/player/avatar/{key}.glb",
            }
        )

    async def avatar(self, request: web.Request) -> web.Response:
        glb = self.avatars.get(request.match_info["key"])
        if glb is None:
            raise _not_found("no such avatar (ask view.json for it again)")
        return web.Response(body=glb, content_type="model/gltf-binary")


def avatar_and_camera(
    path: Path | None, size: tuple[int, int], camera: str
) -> tuple[list[float], list[float], float, bytes]:
    """The avatar an MP4 shows (the compositor's default parts where it has none) as glTF, and
    the camera `mp4fba render` frames it with; without a path, the live server's face."""
    from mp4fba.compositor.avatar import default_face
    from mp4fba.compositor.player import Player
    from mp4fba.compositor.sources import Presentation
    from mp4fba.export.gltf import export_glb
    from mp4fba.export.source import STREAM, load_avatar

    if path is None:
        presentation = Presentation(face=default_face())
    else:
        presentation = load_avatar(path, STREAM)
    player = Player(presentation, size, camera=camera)
    glb = export_glb(presentation)
    cam = player.camera
    return list(cam.eye), list(cam.target), float(cam.fov_y), glb


def _size_and_camera(request: web.Request) -> tuple[tuple[int, int], str]:
    try:
        size = (int(request.query.get("width", "640")), int(request.query.get("height", "480")))
    except ValueError:
        raise _bad("width and height are whole numbers of pixels") from None
    if not all(16 <= s <= 8192 for s in size):
        raise _bad("width and height must be 16..8192 pixels")
    camera = request.query.get("camera", "upper")
    if camera not in CAMERAS:
        raise _bad(f"camera is one of {', '.join(CAMERAS)}")
    return size, camera


def _named(folder: Path, name: str) -> web.StreamResponse:
    if not PAGE_FILE.match(name):
        raise _not_found("no such file")
    return _file(folder / name)


def _file(path: Path) -> web.StreamResponse:
    if not path.is_file():
        raise _not_found("no such file")
    return web.FileResponse(
        path,
        headers={
            "Content-Type": CONTENT_TYPES.get(path.suffix, "text/plain"),
            "Cache-Control": "no-cache",
        },
    )


def _not_found(message: str) -> web.HTTPNotFound:
    return web.HTTPNotFound(
        text=json.dumps({"error": "not-found", "message": message}), content_type="application/json"
    )


def _bad(message: str) -> web.HTTPBadRequest:
    return web.HTTPBadRequest(
        text=json.dumps({"error": "bad-request", "message": message}),
        content_type="application/json",
    )
