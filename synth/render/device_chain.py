"""The device chain (synth.effects) in GL: fragment-shader passes on the renderer's context.

`GLDeviceChain.apply(rgb, ctx)` runs effects 1-9 of EFFECT_ORDER that are on (vignetting,
chromatic aberration, sensor blur, noise, exposure, specular, colour response) over one
distorted (H, W, 3) uint8 frame on the GPU (or llvmpipe), in float32 linear light, and returns
the 8-bit frame; the JPEG round trip (10) stays on the CPU. The NumPy chain
(synth.effects.apply_effects) is the reference it is tested against
(tests/synth/test_device_chain.py states the tolerances). Where they differ by design:

- noise: a counter-based hash of (pixel, frame key) instead of NumPy's random stream, the same
  distribution (synth.effects.noise.hash_normals is its NumPy twin);
- exposure: the auto-exposure gain is measured on the CPU from the vignetted frame before the
  blur and noise (the NumPy chain measures after them; the blur keeps the mean inside the
  mask and the noise has zero mean, so the gains differ by well under 1%);
- chromatic aberration: exact bilinear weights (cv2.remap rounds them to 1/32 px).

Defocus and motion blur are not in GL: a chain with either on runs wholly in NumPy
(`gl_supported`), since the effects' order cannot change.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.effects.context import EffectContext, principal_point
from synth.effects.exposure import flicker_gain, gain_for_mean
from synth.effects.noise import gl_noise_key
from synth.effects.params import EffectsParams
from synth.effects.vignetting import gain_image

SHADER = Path(__file__).with_name("shaders") / "device_chain.frag"
VERTEX = """#version 330 core
void main()
{
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""
GL_EFFECTS = ("vignetting", "chromatic_aberration", "sensor_blur", "noise", "exposure", "specular",
              "color_response")
CPU_ONLY_EFFECTS = ("defocus", "motion_blur")
MAX_RADIUS = 63  # taps on each side of a GL Gaussian (the shader's weights[64])


def gl_supported(params: EffectsParams) -> bool:
    """True when the GL chain can run every enabled effect of `params` (with 1-9 of them on)."""
    enabled = params.enabled
    if any(name in CPU_ONLY_EFFECTS for name in enabled) or not any(n in GL_EFFECTS for n in enabled):
        return False
    radii = [_radius(params.sensor_blur.sigma_px) if "sensor_blur" in enabled else 0,
             _radius(params.specular.halo_sigma_px) if "specular" in enabled else 0]
    return max(radii) <= MAX_RADIUS


def _radius(sigma_px: float) -> int:
    """Taps on each side of synth.effects.filters.gaussian's kernel (size 2 ceil(3 sigma) + 1)."""
    return int(np.ceil(3.0 * sigma_px)) if sigma_px > 0 else 0


def gaussian_half_kernel(sigma_px: float) -> np.ndarray:
    """(64,) float32: cv2.getGaussianKernel(2 r + 1, sigma)'s centre and right half, zero-padded."""
    import cv2

    r = _radius(sigma_px)
    out = np.zeros(64, np.float32)
    if r > 0:
        out[: r + 1] = cv2.getGaussianKernel(2 * r + 1, sigma_px, cv2.CV_64F).ravel()[r:]
    else:
        out[0] = 1.0
    return out


def exposure_mean(rgb: np.ndarray, valid: np.ndarray, vignetting: np.ndarray | None) -> float:
    """Mean linear luminance inside `valid` of the decoded frame times the vignetting gain: the
    GL chain's auto-exposure measurement (module doc)."""
    from synth.effects.color import LUMA, to_linear

    lin = to_linear(rgb)[valid]
    lum = lin @ LUMA
    if vignetting is not None:
        lum = lum * vignetting[valid]
    return float(lum.mean()) if lum.size else 0.0


@dataclass
class _Pass:
    program: int
    uniforms: dict[str, int]
    target: str | None  # the float texture it writes, None for the 8-bit output


class GLDeviceChain:
    """The device chain for frames of one size and content mask, on the current GL context.

    make_current: makes the renderer's context current (the chain shares it); params: the
    effects (`gl_supported(params)` must hold); valid: (H, W) bool content mask; camera: the
    camera model (principal point)."""

    def __init__(self, make_current: Callable[[], None], params: EffectsParams, valid: np.ndarray, camera) -> None:
        if not gl_supported(params):
            raise ValueError(f"the GL device chain cannot run effects {', '.join(params.enabled)}")
        from OpenGL import GL

        self._gl = GL
        self._make_current = make_current
        self.params = params
        self.valid = np.ascontiguousarray(valid, dtype=bool)
        self.height, self.width = self.valid.shape
        enabled = set(params.enabled)
        self.enabled = enabled
        ctx = EffectContext(camera=camera, mask=self.valid)
        self.centre = principal_point(ctx, self.valid.shape)
        self.vignetting = (gain_image(self.valid.shape, self.centre, params.vignetting, self.valid)
                           if "vignetting" in enabled else None)
        make_current()
        self._textures: dict[str, int] = {}
        self._fbos: dict[str, int] = {}
        self._closed = False
        try:
            self._build()
        except Exception:
            self.close()
            raise

    # -- set-up ---------------------------------------------------------------------------------
    def _texture(self, name: str, internal, fmt, dtype, data=None) -> None:
        GL = self._gl
        tex = GL.glGenTextures(1)
        GL.glBindTexture(GL.GL_TEXTURE_2D, tex)
        for pname in (GL.GL_TEXTURE_MIN_FILTER, GL.GL_TEXTURE_MAG_FILTER):
            GL.glTexParameteri(GL.GL_TEXTURE_2D, pname, GL.GL_NEAREST)
        for pname in (GL.GL_TEXTURE_WRAP_S, GL.GL_TEXTURE_WRAP_T):
            GL.glTexParameteri(GL.GL_TEXTURE_2D, pname, GL.GL_CLAMP_TO_EDGE)
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
        GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, internal, self.width, self.height, 0, fmt, dtype, data)
        self._textures[name] = tex

    def _target(self, name: str, internal, fmt, dtype) -> None:
        GL = self._gl
        self._texture(name, internal, fmt, dtype)
        fbo = GL.glGenFramebuffers(1)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
        GL.glFramebufferTexture2D(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_TEXTURE_2D,
                                  self._textures[name], 0)
        status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
        if status != GL.GL_FRAMEBUFFER_COMPLETE:
            raise RuntimeError(f"device chain framebuffer {name!r} incomplete (status {status:#x})")
        self._fbos[name] = fbo

    def _program(self, defines: list[str], target: str | None) -> _Pass:
        from OpenGL.GL import shaders

        GL = self._gl
        version, body = self._source
        header = "".join(f"#define {d}\n" for d in defines)
        fragment = shaders.compileShader(f"{version}\n{header}{body}", GL.GL_FRAGMENT_SHADER)
        program = GL.glCreateProgram()
        for s in (self._vertex, fragment):
            GL.glAttachShader(program, s)
        GL.glLinkProgram(program)
        GL.glDeleteShader(fragment)
        if GL.glGetProgramiv(program, GL.GL_LINK_STATUS) != GL.GL_TRUE:
            raise RuntimeError(f"device chain shader link failed: {GL.glGetProgramInfoLog(program)!r}")
        self._programs.append(program)
        return _Pass(program, {}, target)

    def _build(self) -> None:
        from OpenGL.GL import shaders

        GL = self._gl
        p, on = self.params, self.enabled
        self._programs: list[int] = []
        self._source = tuple(SHADER.read_text().split("\n", 1))  # (#version line, the rest)
        self._vertex = shaders.compileShader(VERTEX, GL.GL_VERTEX_SHADER)
        self._vao = GL.glGenVertexArrays(1)
        self._texture("rgb8", GL.GL_RGB8, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        self._texture("valid", GL.GL_R8, GL.GL_RED, GL.GL_UNSIGNED_BYTE, self.valid.astype(np.uint8) * 255)
        effects = [d for d, name in (("VIGNETTING", "vignetting"), ("CHROMATIC", "chromatic_aberration"),
                                     ("SENSOR_BLUR", "sensor_blur"), ("NOISE", "noise"), ("EXPOSURE", "exposure"),
                                     ("SPECULAR", "specular"), ("COLOR_RESPONSE", "color_response"))
                   if name in on]
        if self.vignetting is not None:
            self._texture("vignetting_gain", GL.GL_R32F, GL.GL_RED, GL.GL_FLOAT,
                          np.ascontiguousarray(self.vignetting, dtype=np.float32))
        for name in ("a", "b", "c"):
            self._target(name, GL.GL_RGBA32F, GL.GL_RGBA, GL.GL_FLOAT)
        self._target("out", GL.GL_RGBA8, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE)
        blur = "sensor_blur" in on and p.sensor_blur.sigma_px > 0
        specular = "specular" in on
        # (pass define, source texture(s), target); float targets ping-pong between a, b and c
        plan: list[tuple[str, dict[str, str], str | None]] = [("PASS_DECODE", {"rgb8": "rgb8"}, "a")]
        current = "a"
        if "chromatic_aberration" in on and p.chromatic_aberration.k != 0:
            plan.append(("PASS_CHROMATIC", {"src": current}, "b"))
            current = "b"
        if blur:
            nxt = "c" if current == "b" else "b"
            plan.append(("PASS_BLUR_H", {"src": current}, nxt))
            current = nxt
        if specular:
            lin = "a" if current != "a" else "b"
            plan.append(("PASS_FINISH", {"src": current}, lin))
            src = [t for t in ("a", "b", "c") if t != lin]
            plan.append(("PASS_HALO_SOURCE", {"src": lin}, src[0]))
            plan.append(("PASS_HALO_H", {"src": src[0]}, src[1]))
            plan.append(("PASS_FINAL", {"src": lin, "halo_h": src[1]}, None))
        else:
            plan.append(("PASS_FINISH", {"src": current}, None))
        self._passes: list[tuple[_Pass, dict[str, str]]] = []
        for define, sources, target in plan:
            extra = ["SENSOR_BLUR"] if define == "PASS_FINISH" and blur else []
            defines = [define, *[e for e in effects if e != "SENSOR_BLUR"], *extra]
            gl_pass = self._program(defines, target)
            self._passes.append((gl_pass, {**sources, "valid": "valid",
                                           **({"vignetting_gain": "vignetting_gain"}
                                              if self.vignetting is not None else {})}))
            self._static_uniforms(gl_pass, define, blur)

    def _location(self, gl_pass: _Pass, name: str) -> int:
        if name not in gl_pass.uniforms:
            gl_pass.uniforms[name] = self._gl.glGetUniformLocation(gl_pass.program, name)
        return gl_pass.uniforms[name]

    def _static_uniforms(self, gl_pass: _Pass, define: str, blur: bool) -> None:
        GL, p = self._gl, self.params
        GL.glUseProgram(gl_pass.program)
        GL.glUniform2i(self._location(gl_pass, "size"), self.width, self.height)
        sigma = None
        if define in ("PASS_BLUR_H", "PASS_FINISH") and blur:
            sigma = p.sensor_blur.sigma_px
        if define in ("PASS_HALO_H", "PASS_FINAL"):
            sigma = p.specular.halo_sigma_px if p.specular.halo_strength > 0 else 0.0
        if sigma is not None:
            GL.glUniform1fv(self._location(gl_pass, "weights"), 64, gaussian_half_kernel(sigma))
            GL.glUniform1i(self._location(gl_pass, "radius"), _radius(sigma))
        if define == "PASS_CHROMATIC":
            GL.glUniform2f(self._location(gl_pass, "centre"), *self.centre)
            GL.glUniform1f(self._location(gl_pass, "k"), p.chromatic_aberration.k)
        if define == "PASS_FINISH" and "noise" in self.enabled:
            GL.glUniform1f(self._location(gl_pass, "noise_gain"), p.noise.gain)
            GL.glUniform1f(self._location(gl_pass, "read_var"), p.noise.read_std**2)
        if define in ("PASS_HALO_SOURCE", "PASS_FINAL"):
            GL.glUniform1f(self._location(gl_pass, "threshold"), p.specular.threshold)
        if define == "PASS_FINAL":
            GL.glUniform1f(self._location(gl_pass, "softness"), p.specular.softness)
            GL.glUniform1f(self._location(gl_pass, "halo_strength"),
                           p.specular.halo_strength if p.specular.halo_sigma_px > 0 else 0.0)
        encodes = define == "PASS_FINAL" or (define == "PASS_FINISH" and "specular" not in self.enabled)
        if encodes and "color_response" in self.enabled:
            c = p.color_response
            GL.glUniform3f(self._location(gl_pass, "white_balance"), *c.white_balance)
            GL.glUniform1f(self._location(gl_pass, "saturation"), c.saturation)
            GL.glUniform3f(self._location(gl_pass, "gamma"), *c.gamma)
            GL.glUniform1f(self._location(gl_pass, "black_point"), c.black_point)
            GL.glUniform1f(self._location(gl_pass, "white_clip"), c.white_clip)

    # -- per frame ------------------------------------------------------------------------------
    def exposure_gain(self, rgb: np.ndarray, ctx: EffectContext) -> float:
        """flicker(t) * AE of this frame, AE measured on the vignetted input (module doc)."""
        p = self.params.exposure
        ae = gain_for_mean(exposure_mean(rgb, self.valid, self.vignetting), p)
        return flicker_gain(ctx.time_s, ctx.frame_index, ctx.seed, p) * ae

    def apply(self, rgb: np.ndarray, ctx: EffectContext) -> np.ndarray:
        """(H, W, 3) uint8 distorted frame -> (H, W, 3) uint8 after effects 1-9 (no JPEG)."""
        if rgb.shape != (self.height, self.width, 3) or rgb.dtype != np.uint8:
            raise ValueError(f"RGB frame must be ({self.height}, {self.width}, 3) uint8, got {rgb.shape} {rgb.dtype}")
        GL = self._gl
        self._make_current()
        GL.glBindTexture(GL.GL_TEXTURE_2D, self._textures["rgb8"])
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
        GL.glTexSubImage2D(GL.GL_TEXTURE_2D, 0, 0, 0, self.width, self.height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE,
                           np.ascontiguousarray(rgb))
        for cap in (GL.GL_DEPTH_TEST, GL.GL_BLEND, GL.GL_CULL_FACE, GL.GL_SCISSOR_TEST):
            GL.glDisable(cap)
        GL.glViewport(0, 0, self.width, self.height)
        GL.glBindVertexArray(self._vao)
        exposure = self.exposure_gain(rgb, ctx) if "exposure" in self.enabled else None
        for gl_pass, sources in self._passes:
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._fbos[gl_pass.target or "out"])
            GL.glUseProgram(gl_pass.program)
            for unit, (uniform, tex) in enumerate(sources.items()):
                loc = self._location(gl_pass, uniform)
                if loc < 0:
                    continue
                GL.glActiveTexture(GL.GL_TEXTURE0 + unit)
                GL.glBindTexture(GL.GL_TEXTURE_2D, self._textures[tex])
                GL.glUniform1i(loc, unit)
            if "noise" in self.enabled and (loc := self._location(gl_pass, "noise_key")) >= 0:
                GL.glUniform1ui(loc, gl_noise_key(ctx.seed, ctx.frame_index))
            if exposure is not None and (loc := self._location(gl_pass, "exposure_gain")) >= 0:
                GL.glUniform1f(loc, exposure)
            GL.glDrawArrays(GL.GL_TRIANGLES, 0, 3)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._fbos["out"])
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        raw = GL.glReadPixels(0, 0, self.width, self.height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        GL.glBindVertexArray(0)
        GL.glActiveTexture(GL.GL_TEXTURE0)
        GL.glEnable(GL.GL_DEPTH_TEST)
        return np.frombuffer(raw, dtype=np.uint8).reshape(self.height, self.width, 3).copy()

    def close(self) -> None:
        """Free the chain's GL objects (its context must still exist); twice is harmless."""
        if self._closed:
            return
        self._closed = True
        GL = self._gl
        try:
            self._make_current()
            for fbo in self._fbos.values():
                GL.glDeleteFramebuffers(1, [fbo])
            if self._textures:
                GL.glDeleteTextures(list(self._textures.values()))
            for program in getattr(self, "_programs", []):
                GL.glDeleteProgram(program)
            if hasattr(self, "_vertex"):
                GL.glDeleteShader(self._vertex)
            if hasattr(self, "_vao"):
                GL.glDeleteVertexArrays(1, [self._vao])
        except Exception:  # noqa: BLE001 - the context may already be gone, and its objects with it
            return
