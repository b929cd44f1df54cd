"""The endoscope renderer: pyrender scene, LED lights on the capsule, custom shader.

`Renderer` is the interface the pipeline uses; `PyrenderEndoscopeRenderer` implements it
with pyrender's off-screen renderer and our endoscope shader (installed through pyrender's
shader-program cache in place of its generic PBR shader).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from synth.geometry.culling import frustum_planes, spheres_in_frustum
from synth.geometry.render_plan import PinholeView, unused_rectangles
from synth.geometry.transforms import cv_pose_to_gl
from synth.organs.polyps import SurfaceMesh
from synth.organs.tube import OrganMesh
from synth.profiling import StageTimer
from synth.render.gl_platform import open_context
from synth.render.occlusion import OcclusionQueries, camera_chunk, guarding_portals, ring_radii, tube_portals
from synth.texture.mucosa import MucosaTexture

SHADER_DIR = Path(__file__).with_name("shaders")


@dataclass(frozen=True)
class LightingParams:
    """Capsule LED lighting.

    LEDs sit on a ring of `ring_radius_m` around the lens in the lens plane and point along
    the optical axis. Each emits intensity * cos(theta)^exponent inside a cone of half angle
    `cone_half_angle_deg`, falling off as (ref_distance / d)^2 with ref_distance 1 cm.
    `intensity` is the total over all LEDs, split evenly. The sensor response scales by
    `exposure`, subtracts `black_level` (linear units; dim far tissue goes black as in real
    capsule video), compresses highlights with 1 - exp(-x) and encodes sRGB-like gamma.
    """

    ring_radius_m: float = 0.0045
    intensity: float = 2.5
    exponent: float = 1.5
    cone_half_angle_deg: float = 80.0
    cone_softness_deg: float = 10.0
    ambient: float = 0.0
    exposure: float = 2.0
    black_level: float = 0.015
    color: tuple[float, float, float] = (1.0, 0.97, 0.92)


def led_positions(n_leds: int, ring_radius_m: float) -> np.ndarray:
    """(n, 3) LED positions in the OpenCV camera frame (z = 0 plane, evenly on a ring)."""
    ang = 2.0 * np.pi * (np.arange(n_leds) + 0.5) / n_leds
    return np.stack([ring_radius_m * np.cos(ang), ring_radius_m * np.sin(ang), np.zeros(n_leds)], 1)


class Renderer(Protocol):
    """Renders undistorted pinhole frames of a fixed scene from camera poses."""

    def render(self, pose_c2w: np.ndarray, light_gain: float = 1.0, probe: bool = False
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(4, 4) OpenCV camera-to-world pose -> the atlas of the plan's views (with
        probe=True: of the probe views, a coarse copy for brightness estimates): RGB (H, W, 3)
        uint8, each view's z-depth (H, W) float32 metres (0 where no surface), surface labels
        (H, W) uint8 (0 wall, 1 polyp). light_gain scales the LED drive (light control)."""

    def close(self) -> None:
        """Release the GL context; calling it twice is harmless."""


def _cache_uniforms(program) -> None:
    """Make `program.set_uniform` skip values the program already holds.

    pyrender sets every uniform of every primitive on every draw (a location lookup and a
    PyOpenGL call each, about 130 per frame, several milliseconds), although V, P, the
    camera position, the lights and the material hardly change between draws. Uniform
    values live in the program object, so skipping a repeat of the value last set through
    this method changes nothing.
    """
    set_uniform = program.set_uniform
    values: dict = {}

    def cached_set_uniform(name, value, unsigned=False):
        if isinstance(value, np.ndarray):
            key = (value.dtype.str, value.shape, value.tobytes())
        else:
            key = (type(value), value)
        if values.get((name, unsigned)) == key:
            return
        values[(name, unsigned)] = key
        set_uniform(name, value, unsigned)

    program._uniform_values = values
    program.set_uniform = cached_set_uniform


def _shader_cache(defines: dict[str, str]):
    """A pyrender ShaderProgramCache that serves the endoscope shader for lit meshes and
    pyrender's own shaders for everything else."""
    from pyrender.shader_program import ShaderProgramCache

    class EndoscopeShaderCache(ShaderProgramCache):
        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            if (vertex_shader, fragment_shader) == ("mesh.vert", "mesh.frag"):
                # Absolute paths survive pyrender's os.path.join with its shader folder.
                vertex_shader = str(SHADER_DIR / "endoscope.vert")
                fragment_shader = str(SHADER_DIR / "endoscope.frag")
                defines = {**(defines or {}), **extra}
            program = super().get_program(vertex_shader, fragment_shader, geometry_shader, defines)
            if not hasattr(program, "_uniform_values"):
                _cache_uniforms(program)
            return program

    extra = dict(defines)
    return EndoscopeShaderCache()


def _offscreen_renderer(width: int, height: int, n_spot_lights: int):
    """A pyrender OffscreenRenderer adapted to the endoscope:

    - binds up to `n_spot_lights` spot lights (pyrender's cap is 4, fewer than a capsule's LEDs);
    - renders into one single-sample framebuffer (RGBA8 + 32-bit float depth) instead of
      pyrender's 4x MSAA buffer plus resolve blit: depth is never blended across edges and
      z precision is float32 (anti-aliasing, if wanted, comes from `oversample`);
    - reads back colour (alpha = surface label) and depth once, linearising depth in float32;
    - keeps one framebuffer of the largest view (`width` x `height`) and renders smaller
      views into its corner by changing only the viewport;
    - after the clear, sets depth to 0 (nothing passes) in rectangles of pixels no output
      pixel reads (`mask_rects`, GL coordinates), so they are never shaded;
    - skips far chunks whose portal an occlusion query finds hidden (synth.render.occlusion;
      `occlusion`, `chunk_of`, `guard`);
    - is deterministic: pyrender walks Python sets of lights and textures (ordered by object
      id, which changes from run to run), so LED contributions were summed and textures
      uploaded in a different order each run and llvmpipe's output differed in the last bit.
      Lights are bound in the order given and textures uploaded in material-slot order.
    """
    import pyrender
    from OpenGL import GL
    from pyrender.renderer import Renderer as GLRenderer

    class EndoscopeGLRenderer(GLRenderer):
        led_nodes: list = []  # spot-light nodes in binding order, set by the owner
        timer = StageTimer()
        draw_order: list = []
        frame_id = 0
        _lit: set = set()
        mask_rects: list = []  # (x, y, w, h) in GL coordinates of the current view
        occlusion = None  # OcclusionQueries or None
        chunk_of: dict = {}  # id(primitive) -> organ chunk index
        guard: dict = {}  # chunk index -> portal index that guards it in the current view
        portals: list = []  # the guarding portals of the current view's frustum chunks
        _view_projection = np.eye(4)
        _passed = None  # portals whose query passed in the current view

        def _compute_max_n_lights(self, flags):
            return [1, max(n_spot_lights, 1), 1]

        def _update_context(self, scene, flags):
            for mesh in sorted(scene.meshes, key=lambda m: m.name or ""):
                for prim in mesh.primitives:
                    mat = prim.material
                    for tex in (mat.normalTexture, mat.occlusionTexture, mat.emissiveTexture,
                                getattr(mat, "baseColorTexture", None),
                                getattr(mat, "metallicRoughnessTexture", None)):
                        if tex is not None and tex not in self._mesh_textures:
                            tex._add_to_context()
                            self._mesh_textures.add(tex)
            super()._update_context(scene, flags)

        def _bind_lighting(self, scene, program, node, flags):
            # pyrender binds lights per primitive; the values only change per frame and
            # persist in the program, so bind them once per frame and program.
            key = (id(program), self.frame_id)
            if key in self._lit:
                return
            self._lit = {key}
            program.set_uniform("ambient_light", scene.ambient_light)
            program.set_uniform("n_directional_lights", 0)
            program.set_uniform("n_point_lights", 0)
            program.set_uniform("n_spot_lights", len(self.led_nodes))
            for i, n in enumerate(self.led_nodes):
                light, pose = n.light, scene.get_pose(n)
                scale = 1.0 / max(0.001, np.cos(light.innerConeAngle) - np.cos(light.outerConeAngle))
                b = f"spot_lights[{i}]."
                program.set_uniform(b + "position", pose[:3, 3])
                program.set_uniform(b + "direction", -pose[:3, 2])
                program.set_uniform(b + "light_angle_scale", scale)
                program.set_uniform(b + "light_angle_offset", -np.cos(light.outerConeAngle) * scale)
                program.set_uniform(b + "color", light.color)
                program.set_uniform(b + "intensity", light.intensity)

        def _configure_main_framebuffer(self):
            dims = (width, height)
            if self._main_fb is not None and self._main_fb_dims != dims:
                self._delete_main_framebuffer()
            if self._main_fb is not None:
                return
            self._main_cb, self._main_db = GL.glGenRenderbuffers(2)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._main_cb)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_RGBA8, *dims)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._main_db)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT32F, *dims)
            self._main_fb = GL.glGenFramebuffers(1)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._main_fb)
            GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0,
                                         GL.GL_RENDERBUFFER, self._main_cb)
            GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT,
                                         GL.GL_RENDERBUFFER, self._main_db)
            # pyrender draws into _main_fb_ms: make it the same single-sample framebuffer.
            self._main_fb_ms, self._main_cb_ms, self._main_db_ms = self._main_fb, self._main_cb, self._main_db
            self._main_fb_dims = dims

        def _sorted_mesh_nodes(self, scene):
            # pyrender calls this right after clearing the framebuffer: mask the unread pixels
            # and keep the view-projection matrix for the occlusion queries.
            if self.mask_rects:
                GL.glEnable(GL.GL_SCISSOR_TEST)
                GL.glClearDepth(0.0)
                for x, y, w, h in self.mask_rects:
                    GL.glScissor(x, y, w, h)
                    GL.glClear(GL.GL_DEPTH_BUFFER_BIT)
                GL.glClearDepth(1.0)
                GL.glDisable(GL.GL_SCISSOR_TEST)
            if self.occlusion is not None:
                V, P = self._get_camera_matrices(scene)
                self._view_projection = P @ V
                self.occlusion.reset()
                self._passed = None
            # Front to back (early depth rejection), a fixed order for identical output.
            return self.draw_order or sorted(scene.mesh_nodes, key=lambda n: n.name or "")

        def _bind_and_draw_primitive(self, primitive, pose, program, flags):
            k = self.chunk_of.get(id(primitive))
            if self.occlusion is None or k is None or k not in self.guard:
                return super()._bind_and_draw_primitive(primitive, pose, program, flags)
            if self._passed is None:
                # First guarded chunk: the chunks around the camera are drawn; query every
                # guarding portal against them at once and wait once for the results.
                for j in self.portals:
                    self.occlusion.query(j, self._view_projection)
                self._passed = set(self.portals) - set(self.occlusion.culled())
                program._bind()
            if self.guard[k] in self._passed:
                super()._bind_and_draw_primitive(primitive, pose, program, flags)

        def _read_main_framebuffer(self, scene, flags):
            GL.glFinish()  # attribute the draw to gl_draw, not to the read-back
            with self.timer("readback"):
                return self._read_pixels(scene)

        def _read_pixels(self, scene):
            width, height = self.viewport_width, self.viewport_height
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb)
            GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
            raw = GL.glReadPixels(0, 0, width, height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT)
            ndc = np.frombuffer(raw, dtype=np.float32).reshape(height, width)[::-1]
            camera = scene.main_camera_node.camera
            near, far = np.float32(camera.znear), np.float32(camera.zfar)
            with np.errstate(divide="ignore"):
                depth = (2.0 * near * far) / (far + near - (2.0 * ndc - 1.0) * (far - near))
            # 1: cleared (no surface); 0: masked pixel (never read)
            depth = np.where((ndc < 1.0) & (ndc > 0.0), depth, 0.0).astype(np.float32)
            raw = GL.glReadPixels(0, 0, width, height, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE)
            rgba = np.frombuffer(raw, dtype=np.uint8).reshape(height, width, 4)[::-1]
            labels = (rgba[..., 3] > 127).astype(np.uint8)
            return np.ascontiguousarray(rgba[..., :3]), depth, labels

    class EndoscopeOffscreenRenderer(pyrender.OffscreenRenderer):
        def _create(self):
            super()._create()
            # pyrender reads OSMesa's default framebuffer; we render into our own framebuffer
            # object on every platform (Mesa supports them), so views can change size freely.
            self._platform.supports_framebuffers = lambda: True
            self._renderer.delete()
            self._renderer = EndoscopeGLRenderer(self.viewport_width, self.viewport_height)

    return EndoscopeOffscreenRenderer(width, height)


def _lobe_expression(exponent: float) -> str:
    """GLSL for cos^exponent of `c`, without pow() for the common exponents."""
    exact = {0.0: "1.0", 0.5: "sqrt(c)", 1.0: "c", 1.5: "c * sqrt(c)", 2.0: "c * c", 3.0: "c * c * c",
             4.0: "(c * c) * (c * c)"}
    return exact.get(float(exponent), f"pow(c, {float(exponent)!r})")


BACKDROP_TILE_M = 0.05  # backdrop surfaces are frustum-culled in square tiles of this size


def tile_faces(vertices: np.ndarray, faces: np.ndarray, tile_m: float) -> list[np.ndarray]:
    """Split `faces` (F, 3) into square tiles of `tile_m` metres in x and y (by each face's
    first vertex), for frustum culling; returns the non-empty tiles' face arrays."""
    xy = vertices[faces[:, 0], :2].astype(np.float64)
    cell = np.floor((xy - xy.min(axis=0)) / tile_m).astype(np.int64)
    key = cell[:, 0] * (int(cell[:, 1].max()) + 1) + cell[:, 1]
    order = np.argsort(key, kind="stable")
    _, starts = np.unique(key[order], return_index=True)
    return [faces[idx] for idx in np.split(order, starts[1:])]


def chunk_faces(mesh: OrganMesh, chunk_length_m: float) -> list[np.ndarray]:
    """Split the faces of a tube mesh into chunks of about `chunk_length_m` along the
    centerline (by the ring of each face's first vertex); returns face-index arrays."""
    ring = mesh.ring[mesh.faces].max(axis=1)  # cap fans (ring -1) join the end chunks
    s = mesh.centerline.s
    s_face = s[np.clip(ring, 0, len(s) - 1)]
    n_chunks = max(int(np.ceil(s[-1] / chunk_length_m)), 1)
    which = np.minimum((s_face / s[-1] * n_chunks).astype(int), n_chunks - 1)
    return [np.nonzero(which == k)[0] for k in range(n_chunks) if np.any(which == k)]


class PyrenderEndoscopeRenderer:
    """pyrender implementation of `Renderer` for one organ mesh and texture, and optional
    extra surfaces (polyps, label 1 in the label image).

    The organ is split into chunks along its length; each view of each frame draws only the
    chunks whose bounding spheres meet its frustum and, with `occlusion_culling`, whose
    portal is not hidden behind the chunks around the camera (synth.render.occlusion; the
    camera must be inside the lumen, as on every synth trajectory).
    `used_pixels` (one (h, w) bool mask per view, see render_plan.view_sample_masks) marks
    the render pixels the output reads; the others are never shaded. All of this is
    lossless: no output pixel changes. The LEDs ride on the capsule, so the views of a
    cube-map plan all see the same lighting. `chunk_stats` counts views, chunks in the
    frustum, portals queried and chunks culled.
    """

    def __init__(
        self,
        mesh: OrganMesh,
        texture: MucosaTexture,
        views: Sequence[PinholeView],
        lighting: LightingParams,
        n_leds: int,
        platform: str = "egl",
        znear: float = 0.0005,
        zfar: float = 2.0,
        chunk_length_m: float = 0.04,
        timer: StageTimer | None = None,
        extra_surfaces: Sequence[SurfaceMesh] = (),
        extra_tint: tuple[float, float, float] = (1.0, 1.0, 1.0),
        used_pixels: Sequence[np.ndarray] | None = None,
        occlusion_culling: bool = True,
        probe_views: Sequence[PinholeView] = (),
        backdrops: Sequence[tuple[SurfaceMesh, MucosaTexture]] = (),
    ) -> None:
        self.views = tuple(views)
        self.probe_views = tuple(probe_views)
        if used_pixels is not None and [u.shape for u in used_pixels] != [(v.pinhole.height, v.pinhole.width)
                                                                           for v in self.views]:
            raise ValueError("used_pixels must hold one (height, width) mask per view")
        self.timer = timer if timer is not None else StageTimer()
        all_views = self.views + self.probe_views
        max_w = max(v.pinhole.width for v in all_views)
        max_h = max(v.pinhole.height for v in all_views)
        self._offscreen = open_context(platform, lambda: _offscreen_renderer(max_w, max_h, n_leds))
        import pyrender

        sampler = pyrender.Sampler(
            magFilter=pyrender.constants.GLTF.LINEAR,
            minFilter=pyrender.constants.GLTF.LINEAR_MIPMAP_LINEAR,
            wrapS=pyrender.constants.GLTF.REPEAT,
            wrapT=pyrender.constants.GLTF.REPEAT,
        )
        albedo = pyrender.Texture(source=texture.rgba, source_channels="RGBA", sampler=sampler)
        material = pyrender.MetallicRoughnessMaterial(
            baseColorTexture=albedo, metallicFactor=0.0, roughnessFactor=texture.roughness,
            baseColorFactor=[1.0, 1.0, 1.0, 1.0],
        )
        light_cfg = lighting
        self.scene = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[light_cfg.ambient] * 3)
        organ_chunks = chunk_faces(mesh, chunk_length_m)
        n_organ_chunks = len(organ_chunks)
        parts = [(mesh.vertices, mesh.normals, mesh.uv, mesh.faces[f], material) for f in organ_chunks]
        if extra_surfaces:
            label_material = pyrender.MetallicRoughnessMaterial(
                baseColorTexture=albedo, metallicFactor=0.0, roughnessFactor=texture.roughness,
                baseColorFactor=[*extra_tint, 1.0], emissiveFactor=[1.0, 0.0, 0.0], doubleSided=True,
            )
            parts += [(s.vertices, s.normals, s.uv, s.faces, label_material) for s in extra_surfaces]
        for surface, tex in backdrops:  # e.g. the ex-vivo foam scaffold: own texture, label 0
            # the shader scales every relief by the organ texture's height scale
            relief = np.clip(tex.height.astype(np.float64) * (tex.height_scale_m / texture.height_scale_m), 0, 255)
            rgba = np.concatenate([tex.albedo, relief.round().astype(np.uint8)[..., None]], axis=-1)
            mat = pyrender.MetallicRoughnessMaterial(
                baseColorTexture=pyrender.Texture(source=rgba, source_channels="RGBA", sampler=sampler),
                metallicFactor=0.0, roughnessFactor=tex.roughness, baseColorFactor=[1.0, 1.0, 1.0, 1.0],
                doubleSided=True)
            parts += [(surface.vertices, surface.normals, surface.uv, f, mat)
                      for f in tile_faces(surface.vertices, surface.faces, BACKDROP_TILE_M)]
        self._chunks, centres, radii = [], [], []
        for k, (verts, norms, uvs, faces, mat) in enumerate(parts):
            used, local_faces = np.unique(faces, return_inverse=True)
            primitive = pyrender.Primitive(
                positions=verts[used], normals=norms[used], texcoord_0=uvs[used],
                indices=local_faces.reshape(-1, 3).astype(np.int32), material=mat,
            )
            chunk = pyrender.Mesh([primitive], name=f"chunk{k:04d}")
            self._chunks.append(self.scene.add(chunk, name=chunk.name))
            pts = verts[used].astype(np.float64)
            centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
            centres.append(centre)
            radii.append(np.linalg.norm(pts - centre, axis=1).max())
        self._chunk_centres, self._chunk_radii = np.array(centres), np.array(radii)
        self._znear, self._zfar = znear, zfar
        self._planes, self._camera_nodes = [], []
        for view in all_views:
            pin = view.pinhole
            self._planes.append(frustum_planes(pin.width, pin.height, pin.f, pin.cx, pin.cy))
            # pyrender's pixel grid has pixel centres at +0.5; ours (OpenCV) at integers.
            camera = pyrender.IntrinsicsCamera(fx=pin.f, fy=pin.f, cx=pin.cx + 0.5, cy=pin.cy + 0.5,
                                               znear=znear, zfar=zfar)
            self._camera_nodes.append(self.scene.add(camera, pose=np.eye(4), name=f"view_{view.name}"))
        self._capsule_node = pyrender.Node(name="capsule", matrix=np.eye(4))
        self.scene.add_node(self._capsule_node)
        outer = math.radians(light_cfg.cone_half_angle_deg)
        inner = max(outer - math.radians(light_cfg.cone_softness_deg), 0.0)
        led_nodes = []
        self._led_intensity = light_cfg.intensity / n_leds
        for pos_cv in led_positions(n_leds, light_cfg.ring_radius_m):
            led = pyrender.SpotLight(
                color=list(light_cfg.color), intensity=self._led_intensity,
                innerConeAngle=inner, outerConeAngle=outer,
            )
            local = np.eye(4)
            local[:3, 3] = pos_cv * np.array([1.0, -1.0, -1.0])  # OpenCV -> GL capsule frame
            led_nodes.append(self.scene.add(led, pose=local, parent_node=self._capsule_node))
        defines = {
            "N_LEDS": str(n_leds),
            "LED_LOBE_EXPR": _lobe_expression(light_cfg.exponent),
            "LED_REF_DIST": "0.01",
            "EXPOSURE": repr(float(light_cfg.exposure)),
            "BLACK_LEVEL": repr(float(light_cfg.black_level)),
            "SPECULAR": repr(float(texture.specular)),
            "HEIGHT_SCALE": repr(float(texture.height_scale_m)),
            **({"WRAP": repr(float(texture.translucency))} if texture.translucency > 0 else {}),
            "F0": "0.02",
        }
        gl_renderer = self._offscreen._renderer
        gl_renderer._program_cache = _shader_cache(defines)
        gl_renderer.led_nodes = led_nodes
        gl_renderer.timer = self.timer
        self._flags = pyrender.RenderFlags.NONE
        # Unread pixels of each view as GL scissor rectangles (origin bottom left).
        self._mask_rects = [[] for _ in self.views] if used_pixels is None else [
            [(x, v.pinhole.height - y - h, w, h) for x, y, w, h in unused_rectangles(u)]
            for v, u in zip(self.views, used_pixels, strict=True)
        ]
        self._mask_rects += [[] for _ in self.probe_views]
        self._led_nodes = led_nodes
        self.chunk_stats = {"views": 0, "in_frustum": 0, "queried": 0, "culled": 0}
        self._n_organ_chunks = n_organ_chunks
        if occlusion_culling and n_organ_chunks > 3:
            self._centerline = np.asarray(mesh.centerline.points, dtype=np.float64)
            portals, self._ring_chunk = tube_portals(mesh.vertices, mesh.ring, self._centerline,
                                                     mesh.faces, organ_chunks)
            self._ring_radii = ring_radii(mesh.vertices, mesh.ring, self._centerline)
            self._ring_spacing = float(np.median(np.diff(mesh.centerline.s)))
            self._offscreen._platform.make_current()
            gl_renderer.occlusion = OcclusionQueries(portals)
            gl_renderer.chunk_of = {id(p): k for k, node in enumerate(self._chunks[:n_organ_chunks])
                                    for p in node.mesh.primitives}

    def visible_chunks(self, pose_c2w: np.ndarray, view: int = 0) -> np.ndarray:
        """Mask of the chunks that may be visible in view `view` (an index into views +
        probe_views) from `pose_c2w`."""
        return spheres_in_frustum(self._chunk_centres, self._chunk_radii,
                                  (self.views + self.probe_views)[view].pose(pose_c2w),
                                  self._planes[view], self._znear, self._zfar)

    def _render_view(self, pose_c2w: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        view = (self.views + self.probe_views)[k]
        with self.timer("scene_update"):
            self.scene.main_camera_node = self._camera_nodes[k]
            self.scene.set_pose(self._camera_nodes[k], cv_pose_to_gl(view.pose(pose_c2w)))
            visible = self.visible_chunks(pose_c2w, k)
            for node, vis in zip(self._chunks, visible, strict=True):
                node.mesh.is_visible = bool(vis)
            dist = np.linalg.norm(self._chunk_centres - pose_c2w[:3, 3], axis=1)
            order = np.lexsort((np.arange(len(dist)), dist))
            gl_renderer = self._offscreen._renderer
            gl_renderer.draw_order = [self._chunks[j] for j in order if visible[j]]
            gl_renderer.mask_rects = self._mask_rects[k]
            if gl_renderer.occlusion is not None:
                chunk = camera_chunk(pose_c2w[:3, 3], self._centerline, self._ring_radii, self._ring_chunk,
                                     self._ring_spacing)
                guard = guarding_portals(self._n_organ_chunks, chunk)
                gl_renderer.guard = guard
                gl_renderer.portals = sorted({guard[j] for j in np.nonzero(visible)[0].tolist() if j in guard})
            self._offscreen.viewport_width = view.pinhole.width
            self._offscreen.viewport_height = view.pinhole.height
        readback_before = self.timer.seconds["readback"]
        start = time.perf_counter()
        out = self._offscreen.render(self.scene, flags=self._flags)
        elapsed = time.perf_counter() - start
        self.timer.add("gl_draw", elapsed - (self.timer.seconds["readback"] - readback_before))
        stats = self.chunk_stats
        stats["views"] += 1
        stats["in_frustum"] += int(visible.sum())
        if gl_renderer.occlusion is not None:
            stats["queried"] += len(gl_renderer.occlusion.issued)
            stats["culled"] += len(gl_renderer.occlusion.issued) - len(gl_renderer._passed or ())
        return out

    def render(self, pose_c2w: np.ndarray, light_gain: float = 1.0, probe: bool = False
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The atlas of `views` (or of `probe_views` with probe=True) from `pose_c2w`, with
        the LED drive `light_gain` times the configured intensity (light control)."""
        intensity = self._led_intensity * float(light_gain)
        for node in self._led_nodes:
            node.light.intensity = intensity
        self.scene.set_pose(self._capsule_node, cv_pose_to_gl(pose_c2w))
        self._offscreen._renderer.frame_id += 1  # lights are re-bound once per frame
        first = len(self.views) if probe else 0
        views = self.probe_views if probe else self.views
        if not views:
            raise ValueError("this renderer has no probe views")
        if len(views) == 1:
            return self._render_view(pose_c2w, first)
        width = max(v.pinhole.width for v in views)
        height = sum(v.pinhole.height for v in views)
        color = np.zeros((height, width, 3), np.uint8)
        depth = np.zeros((height, width), np.float32)
        labels = np.zeros((height, width), np.uint8)
        for k, view in enumerate(views):
            c, d, lab = self._render_view(pose_c2w, first + k)
            rows = slice(view.row_offset, view.row_offset + view.pinhole.height)
            cols = slice(0, view.pinhole.width)
            color[rows, cols], depth[rows, cols], labels[rows, cols] = c, d, lab
        return color, depth, labels

    def close(self) -> None:
        if self._offscreen is not None:
            if self._offscreen._renderer.occlusion is not None:
                self._offscreen._platform.make_current()
                self._offscreen._renderer.occlusion.delete()
                self._offscreen._renderer.occlusion = None
            self._offscreen.delete()
            self._offscreen = None
