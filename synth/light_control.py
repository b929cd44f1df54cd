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

Frames are rendered in any order by several processes, while g_i depends on the frames
before it: so the brightness is first estimated for every frame from a cheap, low-resolution
render at unit gain (`exposure_samples`: the renderer's 8-bit output inverted through its
tone curve back to the linear exposure), the whole gain sequence is computed from those
estimates (`control_gains`, a pure function), and only then are the frames rendered, each
with its own gain. The gains are ground truth: they are written per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from synth.effects.color import LUMA
from synth.errors import ConfigError

KINDS = ("alc", "auto-exposure")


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
    samples every probe_scale-th output pixel."""

    enabled: bool = True
    kind: str = "alc"
    target: float = 0.2
    loop_gain: float = 0.8
    lag_frames: int = 1
    min_gain: float = 0.05
    max_gain: float = 16.0
    probe_scale: int = 8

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


def sensor_luminance(samples: np.ndarray, gain: float, black_level: float) -> float:
    """Mean linear luminance of the tone-mapped frame when its LED drive is `gain` times
    the unit drive; samples (K, 3) from `exposure_samples` (0 for no samples)."""
    if len(samples) == 0:
        return 0.0
    x = np.maximum(gain * samples - black_level, 0.0) / (1.0 - black_level)
    y = -np.expm1(-x)
    return float(np.mean(y @ LUMA.astype(np.float64)))


def control_gains(samples: list[np.ndarray], black_level: float, p: LightControlParams
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The controller (module docstring) over a whole sequence: per frame, the gain g_i and
    the luminance m_i the sensor records at that gain. samples: one (K_i, 3) array per frame
    (`exposure_samples`). Returns (gains (N,), luminance (N,)), float64."""
    n = len(samples)
    gains, lum = np.ones(n), np.zeros(n)
    if n == 0:
        return gains, lum
    if not p.enabled:
        lum[:] = [sensor_luminance(s, 1.0, black_level) for s in samples]
        return gains, lum
    g = _settled_gain(samples[0], black_level, p)
    log_t = math.log(p.target)
    for i in range(n):
        if i >= p.lag_frames:
            m = max(lum[i - p.lag_frames], 1e-6)
            g = float(np.clip(g * math.exp(p.loop_gain * (log_t - math.log(m))), p.min_gain, p.max_gain))
        gains[i] = g
        lum[i] = sensor_luminance(samples[i], g, black_level)
    return gains, lum


def _settled_gain(samples: np.ndarray, black_level: float, p: LightControlParams) -> float:
    """The gain in [min_gain, max_gain] that brings these samples to the target (bisection in
    log gain; the luminance grows monotonically with the gain)."""
    lo, hi = math.log(p.min_gain), math.log(p.max_gain)
    if sensor_luminance(samples, p.max_gain, black_level) <= p.target:
        return p.max_gain
    if sensor_luminance(samples, p.min_gain, black_level) >= p.target:
        return p.min_gain
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if sensor_luminance(samples, math.exp(mid), black_level) < p.target:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))
