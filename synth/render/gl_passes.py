"""pyrender adapted to the endoscope: the shader cache, uniform caching and the off-screen
renderer (single-sample float-depth framebuffer, label readback, masked draws, occlusion).

These subclass pyrender's classes and override private methods (OffscreenRenderer._create and
Renderer._compute_max_n_lights, _update_context, _bind_lighting, _configure_main_framebuffer,
_sorted_mesh_nodes, _bind_and_draw_primitive, _read_main_framebuffer) of the pyrender2
versions pinned in pyproject.toml; tests/test_pyrender_contract.py fails loudly when an
upgrade changes them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from synth.profiling import StageTimer
from synth.render.interface import FLUID_BIT

SHADER_DIR = Path(__file__).with_name("shaders")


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


def shader_cache(defines: dict[str, str]):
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


def offscreen_renderer(width: int, height: int, n_spot_lights: int):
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
        waves_now = None  # (centres (K,), amplitudes (K,), sigma) of the active waves, or None
        medium_off = 0  # 1 while a probe view renders: the turbid fluid (if any) is left out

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
            program.set_uniform("medium_off", int(self.medium_off))  # ignored by programs without fluid
            if self.waves_now is not None:  # peristalsis: the waves at this frame's time
                centres, amplitudes, sigma = self.waves_now
                program.set_uniform("n_waves", int(len(centres)))
                program.set_uniform("wave_sigma", float(sigma))
                for i, (c, a) in enumerate(zip(centres, amplitudes, strict=True)):
                    program.set_uniform(f"wave_centre[{i}]", float(c))
                    program.set_uniform(f"wave_amplitude[{i}]", float(a))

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
            # alpha: 32 x the surface label (the material's emissive r: 0 wall, 32 polyp, ..., 128 mucus)
            # + 16 where the view crosses fluid
            alpha = rgba[..., 3]
            labels = ((alpha >> 5) | (((alpha >> 4) & 1) * FLUID_BIT)).astype(np.uint8)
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
