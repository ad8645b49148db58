"""A headless rasterizer: moderngl on an EGL context (Mesa llvmpipe on the CPU works).

Lit (a key, a fill and a rim light plus ambient), depth-tested, back faces culled, optionally
multisampled (llvmpipe takes about twice as long with 4 samples). The camera is fixed
(``framing.py`` says where it looks).

The vertex shader poses the points: each vertex carries up to four slots of a palette of 4x4
matrices and their weights (linear blend skinning, ``skinning.py``); the palette is a uniform
block written once a frame. Points given already posed use one identity matrix.
Attributes are named ``in_*`` per vertex, uniforms by what they hold; a texture sampler and its
coordinates would sit beside ``in_color``.

``render`` is ``draw`` (upload, the vertex work, then a glFlush that sets llvmpipe's rasterizer
threads going) and ``read`` (wait for them, copy the pixels); ``Player.frames`` poses the next
frame between the two.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mp4fba.compositor.skinning import Influences
from mp4fba.compositor.texture import GLTextures, Surface
from mp4fba.errors import Mp4fbaError

_VERTEX = """
#version 330
uniform mat4 mvp;
layout(std140) uniform Palette {
    mat4 joint_matrices[PALETTE_SIZE];
};
in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
in ivec4 in_joints;
in vec4 in_weights;
in vec2 in_uv;
out vec3 v_normal;
out vec3 v_color;
out vec3 v_position;
out vec2 v_uv;
void main() {
    mat4 skin = joint_matrices[in_joints.x];
    if (in_weights.x < 1.0) {  // most vertices have one influence: llvmpipe gathers slowly
        skin = in_weights.x * skin
             + in_weights.y * joint_matrices[in_joints.y]
             + in_weights.z * joint_matrices[in_joints.z]
             + in_weights.w * joint_matrices[in_joints.w];
    }
    vec4 world = skin * vec4(in_position, 1.0);
    v_normal = mat3(skin) * in_normal;
    v_color = in_color;
    v_uv = in_uv;
    v_position = world.xyz;
    gl_Position = mvp * world;
}
"""

_FRAGMENT = """
#version 330
uniform vec3 eye;
uniform bool textured;
uniform sampler2D image;
in vec3 v_normal;
in vec3 v_color;
in vec3 v_position;
in vec2 v_uv;
out vec4 f_color;
void main() {
    if (!gl_FrontFacing) { f_color = vec4(0.16, 0.035, 0.045, 1.0); return; }
    vec3 n = normalize(v_normal);
    vec3 view = normalize(eye - v_position);
    vec3 key = normalize(vec3(0.45, 0.55, 0.75));
    vec3 fill = normalize(vec3(-0.6, 0.1, 0.5));
    vec3 rim = normalize(vec3(0.0, 0.4, -0.9));
    float diffuse = 0.72 * max(dot(n, key), 0.0) + 0.28 * max(dot(n, fill), 0.0)
                  + 0.25 * max(dot(n, rim), 0.0);
    float spec = pow(max(dot(n, normalize(key + view)), 0.0), 40.0) * 0.18;
    vec3 base = textured ? v_color * texture(image, v_uv).rgb : v_color;
    vec3 color = base * (0.30 + diffuse) + vec3(spec);
    f_color = vec4(pow(clamp(color, 0.0, 1.0), vec3(1.0 / 1.15)), 1.0);
}
"""

BACKGROUND = (0.80, 0.84, 0.88)


def _headless_environment() -> None:
    # EGL without a display: Mesa's surfaceless platform, its CPU rasterizer if nothing else
    os.environ.setdefault("EGL_PLATFORM", "surfaceless")
    os.environ.setdefault("LIBGL_ALWAYS_SOFTWARE", "1")


def gl_flush() -> Callable[[], None] | None:
    """glFlush of the current EGL context (None where EGL does not give it). moderngl has no
    flush: without one, llvmpipe's rasterizer threads would start on a frame only when its
    pixels are read, so nothing could run beside them."""
    try:
        egl = ctypes.CDLL(ctypes.util.find_library("EGL") or "libEGL.so.1")
        egl.eglGetProcAddress.restype = ctypes.c_void_p
        egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
        address = egl.eglGetProcAddress(b"glFlush")
    except (OSError, AttributeError):
        return None
    return ctypes.CFUNCTYPE(None)(address) if address else None


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """The 4x4 view matrix of a camera at `eye` looking at `target`."""
    up = np.array([0.0, 1.0, 0.0]) if up is None else up
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """The 4x4 OpenGL projection matrix."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


@dataclass(frozen=True)
class Camera:
    """A fixed camera: where it is, what it looks at, its vertical field of view."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_y: float = 24.0

    @classmethod
    def framing(
        cls,
        low: np.ndarray,
        high: np.ndarray,
        aspect: float,
        fov_y: float = 24.0,
        margin: float = 1.12,
        keep_top: bool = False,
    ) -> Camera:
        """A camera on +z that fits the front face of the box low..high, with a margin.

        With `keep_top`, a box wider than the frame keeps its top edge at the frame's top edge
        (the spare height goes below it), else the box sits in the middle.
        """
        low, high = np.asarray(low, float), np.asarray(high, float)
        centre = (low + high) / 2
        height = float(high[1] - low[1]) * margin
        width = float(high[0] - low[0]) * margin
        half_height = max(height / 2, width / 2 / aspect, 1e-3)
        tan_half = np.tan(np.radians(fov_y) / 2)
        y = float(centre[1])
        if keep_top:
            y = float(centre[1]) + height / 2 - half_height
        eye = (float(centre[0]), y, float(high[2] + half_height / tan_half))
        return cls(eye, (float(centre[0]), y, float(centre[2])), fov_y)

    def matrix(self, aspect: float) -> np.ndarray:
        """Projection x view."""
        eye, target = np.array(self.eye), np.array(self.target)
        distance = float(np.linalg.norm(eye - target))
        return np.asarray(
            perspective(self.fov_y, aspect, distance * 0.1, distance * 4) @ look_at(eye, target)
        )


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals of a triangle mesh."""
    return unit_rows(summed_normals(points, corner_columns(triangles)))


def unit_rows(vectors: np.ndarray) -> np.ndarray:
    """Each row scaled to length 1 (rows of length 0 stay 0)."""
    length = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.asarray(vectors / np.maximum(length, 1e-12))


def corner_columns(triangles: np.ndarray) -> tuple[np.ndarray, ...]:
    """For ``summed_normals``: the triangles' first, second and third corners, and every
    corner in order, each as one contiguous index array."""
    triangles = np.asarray(triangles, np.intp)
    return (*(np.ascontiguousarray(triangles[:, c]) for c in range(3)), triangles.reshape(-1))


def summed_normals(points: np.ndarray, columns: tuple[np.ndarray, ...]) -> np.ndarray:
    """(len(points), 3): the sum of the (twice area-long) normals of the triangles at each
    vertex, added in triangle order; `columns` is ``corner_columns`` of the triangles.
    Worked one coordinate at a time (contiguous arrays: three times faster than rows), the
    same terms as np.cross and np.bincount over rows."""
    first, second, third, flat = columns
    x, y, z = (np.ascontiguousarray(points[:, k]) for k in range(3))
    ax, ay, az = x.take(first), y.take(first), z.take(first)
    ux, uy, uz = x.take(second) - ax, y.take(second) - ay, z.take(second) - az
    vx, vy, vz = x.take(third) - ax, y.take(third) - ay, z.take(third) - az
    sums = np.empty((len(points), 3))
    for k, face in enumerate((uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx)):
        sums[:, k] = np.bincount(flat, np.repeat(face, 3), minlength=len(points))
    return sums


class Renderer:
    """Draws one triangle mesh (fixed topology and colours, moving points) to RGB images.

    With `influences` (palette slots and weights per vertex) and `palette_size`, ``render``
    takes points in their rest place and a palette of matrices that poses them."""

    def __init__(
        self,
        triangles: np.ndarray,
        colors: np.ndarray,
        size: tuple[int, int],
        camera: Camera,
        samples: int = 0,
        influences: Influences | None = None,
        palette_size: int = 1,
        surface: Surface | None = None,
    ) -> None:
        _headless_environment()
        try:
            import moderngl
        except ImportError as error:
            raise Mp4fbaError("rendering needs moderngl: pip install 'mp4fba[render]'") from error
        try:
            self.ctx = moderngl.create_standalone_context(backend="egl")  # type: ignore[arg-type]
        except Exception as error:  # the GL stack is not ours: say what is missing
            raise Mp4fbaError(
                f"no headless OpenGL context (EGL): {error}; install libegl1 and libgl1-mesa-dri"
            ) from error
        if samples not in (0, 2, 4, 8):
            raise Mp4fbaError(f"multisampling takes 0, 2, 4 or 8 samples, not {samples}")
        width, height = size
        if not (16 <= width <= 8192 and 16 <= height <= 8192):
            raise Mp4fbaError(f"a frame size of {width}x{height} is outside 16..8192 pixels")
        self.size = (int(width), int(height))
        self.samples = samples
        if surface is not None:  # textured meshes: their triangles grouped by texture
            triangles, colors = np.asarray(triangles)[surface.order], surface.colors
        self.triangles = np.ascontiguousarray(triangles, np.int32)
        self.n_points = len(colors)
        if influences is None:
            influences = Influences.rigid(np.zeros(self.n_points, np.int64))
        self.palette_size = max(int(palette_size), 1)
        if len(influences.joints) != self.n_points or influences.joints.max(initial=0) >= (
            self.palette_size
        ):
            raise Mp4fbaError("the skin influences do not match the points or the palette")
        most = int(self.ctx.info.get("GL_MAX_UNIFORM_BLOCK_SIZE", 16384)) // 64
        if self.palette_size > most:
            raise Mp4fbaError(f"{self.palette_size} joint matrices exceed this GL's {most}")
        vertex = _VERTEX.replace("PALETTE_SIZE", str(self.palette_size))
        self.program = self.ctx.program(vertex_shader=vertex, fragment_shader=_FRAGMENT)
        self.dynamic = self.ctx.buffer(reserve=self.n_points * 24, dynamic=True)
        self.color_buffer = self.ctx.buffer(np.ascontiguousarray(colors, np.float32).tobytes())
        skin = np.empty(self.n_points, [("joints", "<i4", 4), ("weights", "<f4", 4)])
        skin["joints"], skin["weights"] = influences.joints, influences.weights
        self.skin_buffer = self.ctx.buffer(skin.tobytes())
        self.palette_buffer = self.ctx.buffer(reserve=self.palette_size * 64, dynamic=True)
        self.index_buffer = self.ctx.buffer(self.triangles.tobytes())
        content = [
            (self.dynamic, "3f 3f", "in_position", "in_normal"),
            (self.color_buffer, "3f", "in_color"),
            (self.skin_buffer, "4i 4f", "in_joints", "in_weights"),
        ]
        self.textures = GLTextures(self.ctx, self.program, surface)
        content += self.textures.content()
        self.vao = self.ctx.vertex_array(self.program, content, self.index_buffer)
        block = self.program["Palette"]
        assert isinstance(block, moderngl.UniformBlock)
        block.binding = 0
        self.palette_buffer.bind_to_uniform_block(0)
        self._identity = np.tile(np.eye(4, dtype=np.float32), (self.palette_size, 1, 1))
        self.msaa = self.ctx.framebuffer(
            color_attachments=[self.ctx.renderbuffer(self.size, 4, samples=samples)],
            depth_attachment=self.ctx.depth_renderbuffer(self.size, samples=samples),
        )
        self.resolved = self.ctx.framebuffer(
            color_attachments=[self.ctx.renderbuffer(self.size, 4)]
        )
        aspect = self.size[0] / self.size[1]
        mvp, eye = self.program["mvp"], self.program["eye"]
        assert isinstance(mvp, moderngl.Uniform) and isinstance(eye, moderngl.Uniform)
        mvp.write(camera.matrix(aspect).T.astype("f4").tobytes())
        eye.value = tuple(float(v) for v in camera.eye)
        self._flush = gl_flush()

    def render(
        self,
        points: np.ndarray,
        normals: np.ndarray | None = None,
        palette: np.ndarray | None = None,
    ) -> np.ndarray:
        """One frame as an (height, width, 3) uint8 array, top row first. Without a palette
        the points (and normals) are drawn where they are."""
        self.draw(points, normals, palette)
        return self.read()

    def draw(
        self,
        points: np.ndarray,
        normals: np.ndarray | None = None,
        palette: np.ndarray | None = None,
    ) -> None:
        """Start one frame (as ``render``): the vertex work is done on return, the rasterizer
        threads fill the pixels meanwhile; ``read`` waits for them and gives the image. The
        arrays are copied, so the caller may overwrite them at once."""
        import moderngl

        if normals is None:
            normals = vertex_normals(points, self.triangles)
        data = np.empty((self.n_points, 6), np.float32)
        data[:, :3], data[:, 3:] = points, normals
        self.dynamic.write(data)
        matrices = self._identity if palette is None else np.asarray(palette, np.float32)
        self.palette_buffer.write(np.ascontiguousarray(matrices.transpose(0, 2, 1)))
        self.msaa.use()
        # back faces are culled: llvmpipe would shade them all; the mouth has its own dark cavity
        self.ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.ctx.clear(*BACKGROUND, 1.0)
        self.textures.draw(self.vao, len(self.triangles))
        if self._flush is not None:
            self._flush()

    def read(self) -> np.ndarray:
        """The frame ``draw`` started, once rasterized: (height, width, 3) uint8, top row first."""
        if self.samples:
            self.ctx.copy_framebuffer(self.resolved, self.msaa)
            raw = self.resolved.read(components=4)
        else:
            raw = self.msaa.read(components=4)
        image = np.frombuffer(raw, np.uint8).reshape(self.size[1], self.size[0], 4)[::-1, :, :3]
        return np.ascontiguousarray(image)

    def release(self) -> None:
        """Free the GL objects and the context."""
        self.ctx.release()
