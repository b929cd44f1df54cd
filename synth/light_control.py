"""Automatic light control (ALC): the per-frame LED drive of a capsule, set from the
brightness of the frames before it (or the auto-exposure of a conventional endoscope).

A capsule's controller measures the mean brightness of each frame it takes and sets the
LED drive of a later frame from it. Here the loop runs in the log domain with a lag of
`lag_frames` frames (>= 1) and a loop gain `loop_gain`:

    m_i      = mean linear luminance of frame i as the sensor records it at gain g_i
    log g_i  = log g_{i-1} + loop_gain * (log target - log m_{i-lag})   (i >= lag)
    g_i      = clip(g_i, min_gain, max_gain)

The first `lag_frames` frames use the gain that brings frame 0 to the target (a capsule
that has settled before the sequence starts). The lag makes a step from a near, bright wall
to an open, dark lumen under-expose for a few frames (and the reverse over-expose, up to
saturation) before the loop settles again, as on real capsule video.

m_i is measured on the image the device delivers: the renderer's output through the
device's vignetting and colour response (`device_response`), before noise and JPEG.

Frames are rendered in any order by several processes, while g_i depends on the frames
before it: so the brightness is first estimated for every frame from a cheap, low-resolution
render at unit gain (`exposure_samples`: the renderer's 8-bit output inverted through its
tone curve back to the linear exposure), the whole gain sequence is computed from those
estimates (`control_gains`, a pure function), and only then are the frames rendered, each
with its own gain. The gains are ground truth: they are written per frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from synth.effects.color import LUMA
from synth.effects.params import EffectsParams
from synth.errors import ConfigError

KINDS = ("alc", "auto-exposure")
_LUMA64 = LUMA.astype(np.float64)


@dataclass(frozen=True)
class LightControlParams:
    """enabled: scale the LED drive per frame (off: every frame at gain 1, the fixed drive of
    `lighting.intensity`); kind: 'alc' (capsule LED drive) or 'auto-exposure' (a conventional
    endoscope's exposure; the same loop, the gain scales the exposure); target: the mean
    linear luminance of the frame (inside the image circle) the loop aims for (0.18 = mid
    grey); loop_gain in (0, 2): fraction of the log error corrected per frame (1: corrected in
    one step, > 1: over-corrects and rings); lag_frames >= 1: frames between a measurement and
    the gain it sets; min_gain, max_gain: the drive's range relative to `lighting.intensity`;
    probe_scale >= 1: the brightness estimate renders at 1/probe_scale of the render size and
    samples every probe_scale-th output pixel; probe_cell_m in [0, 0.02]: the estimate renders the
    organ and backdrops decimated to this cell size (synth.geometry.decimate; 0: the full mesh;
    benchmarks/probe_lod.py measures the error)."""

    enabled: bool = True
    kind: str = "alc"
    target: float = 0.2
    loop_gain: float = 0.8
    lag_frames: int = 1
    min_gain: float = 0.05
    max_gain: float = 64.0
    probe_scale: int = 8
    probe_cell_m: float = 0.0

    def __post_init__(self) -> None:
        pre = "'light_control."
        if self.kind not in KINDS:
            raise ConfigError(f"unknown light_control.kind {self.kind!r}; allowed: {', '.join(KINDS)}")
        if not 0.0 < self.target < 1.0:
            raise ConfigError(f"{pre}target' must be in (0, 1), got {self.target!r}")
        if not 0.0 < self.loop_gain < 2.0:
            raise ConfigError(f"{pre}loop_gain' must be in (0, 2), got {self.loop_gain!r}")
        if not 1 <= self.lag_frames <= 100:
            raise ConfigError(f"{pre}lag_frames' must be an integer in [1, 100], got {self.lag_frames!r}")
        if not (0.0 < self.min_gain <= 1.0 <= self.max_gain < 1e4):
            raise ConfigError(f"{pre}min_gain' and 'max_gain' need 0 < min_gain <= 1 <= max_gain < 10000, "
                              f"got {self.min_gain!r}, {self.max_gain!r}")
        if not 0.0 <= self.probe_cell_m <= 0.02:
            raise ConfigError(f"{pre}probe_cell_m' must be in [0, 0.02] m, got {self.probe_cell_m!r}")
        if not 1 <= self.probe_scale <= 32:
            raise ConfigError(f"{pre}probe_scale' must be an integer in [1, 32], got {self.probe_scale!r}")


# 8-bit output -> the shader's tone-mapped linear value y = 1 - exp(-x) (inverse gamma 2.2;
# 255 is read as half a code value below white, so that saturated pixels stay finite).
_Y_OF_CODE = np.minimum(np.arange(256, dtype=np.float64), 254.5) / 255.0
_Y_OF_CODE = _Y_OF_CODE ** 2.2


def exposure_samples(rgb: np.ndarray, black_level: float) -> np.ndarray:
    """Renderer output (K, 3) uint8 at unit gain -> (K, 3) float64 linear exposure e (the
    shader's EXPOSURE * radiance, before the black level), inverting its tone curve
    y = 1 - exp(-max(e - b, 0) / (1 - b)). Pixels at 0 (at or below the black level) give
    e = 0."""
    y = _Y_OF_CODE[np.asarray(rgb, dtype=np.uint8)]
    x = -np.log1p(-y)
    return np.where(y > 0.0, x * (1.0 - black_level) + black_level, 0.0)


Response = Callable[[np.ndarray], np.ndarray]


def sensor_luminance(samples: np.ndarray, gain: float, black_level: float, response: Response | None = None
                     ) -> float:
    """Mean linear luminance of the frame when its LED drive is `gain` times the unit drive;
    samples (K, 3) from `exposure_samples` (0 for no samples). `response` maps the renderer's
    (K, 3) linear output to the device's (its vignetting and colour response, see
    `device_response`), so that the loop measures the image the device delivers."""
    if len(samples) == 0:
        return 0.0
    x = np.maximum(gain * samples - black_level, 0.0) / (1.0 - black_level)
    y = -np.expm1(-x)
    if response is not None:
        y = response(y)
    return float(np.mean(y @ _LUMA64))


def device_response(effects: EffectsParams, camera, valid: np.ndarray, scale: int) -> Response | None:
    """The part of the lens and sensor effects that changes a frame's mean brightness (the
    vignetting and the colour response, in their chain order), as a function of the (K, 3)
    linear samples of a `probe_scale` probe: `valid` (H, W) is the full frame's content mask
    and the samples are its pixels [scale // 2 :: scale] in both axes inside it. None when
    neither effect is on."""
    from synth.effects.color_response import apply_color_response
    from synth.effects.context import EffectContext
    from synth.effects.vignetting import apply_vignetting

    vig, col = effects.vignetting, effects.color_response
    if not (vig.enabled or col.enabled):
        return None
    ctx = EffectContext(camera=camera, mask=valid)
    rows = slice(scale // 2, None, scale)
    weight = None
    if vig.enabled:
        ones = np.ones((*valid.shape, 3), np.float32)
        weight = apply_vignetting(ones, ctx, vig)[..., 0][rows, rows][valid[rows, rows]].astype(np.float64)

    def response(y: np.ndarray) -> np.ndarray:
        if weight is not None:
            y = y * weight[:, None]
        if col.enabled:
            y = apply_color_response(y.astype(np.float32)[:, None, :], ctx, col)[:, 0, :].astype(np.float64)
        return y

    return response


def control_gains(samples: list[np.ndarray], black_level: float, p: LightControlParams,
                  response: Response | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The controller (module docstring) over a whole sequence: per frame, the gain g_i and
    the luminance m_i the sensor records at that gain. samples: one (K_i, 3) array per frame
    (`exposure_samples`); response: see `sensor_luminance`. Returns (gains (N,), luminance
    (N,)), float64."""
    n = len(samples)
    gains, lum = np.ones(n), np.zeros(n)
    if n == 0:
        return gains, lum
    if not p.enabled:
        lum[:] = [sensor_luminance(s, 1.0, black_level, response) for s in samples]
        return gains, lum
    g = _settled_gain(samples[0], black_level, p, response)
    log_t = math.log(p.target)
    for i in range(n):
        if i >= p.lag_frames:
            m = max(lum[i - p.lag_frames], 1e-6)
            g = float(np.clip(g * math.exp(p.loop_gain * (log_t - math.log(m))), p.min_gain, p.max_gain))
        gains[i] = g
        lum[i] = sensor_luminance(samples[i], g, black_level, response)
    return gains, lum


def _settled_gain(samples: np.ndarray, black_level: float, p: LightControlParams, response: Response | None
                  ) -> float:
    """The gain in [min_gain, max_gain] that brings these samples to the target (bisection in
    log gain; the luminance grows monotonically with the gain)."""
    lo, hi = math.log(p.min_gain), math.log(p.max_gain)
    if sensor_luminance(samples, p.max_gain, black_level, response) <= p.target:
        return p.max_gain
    if sensor_luminance(samples, p.min_gain, black_level, response) >= p.target:
        return p.min_gain
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if sensor_luminance(samples, math.exp(mid), black_level, response) < p.target:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))
