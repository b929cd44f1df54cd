"""7. Auto-exposure and LED brightness flicker: frame gain = flicker(t) * AE.

AE (measured on the current frame, no temporal state, so frames render independently):
    AE = clip((target_mean / mean) ** ae_strength, min_gain, max_gain),
mean = mean linear luminance over the mask (before flicker, so flicker survives as AE lag
would let it). ae_strength 0 disables the correction, 1 reaches the target exactly.
Flicker, a deterministic function of the frame time, the seed and the frame index:
    flicker(t) = max(0, 1 + flicker_amplitude * mean_k sin(2 pi f_k t + phi_k) + flicker_jitter * z),
phases phi_k from np.random.default_rng([seed, EFFECT_IDS["exposure"]]) (one set per sequence),
z ~ N(0, 1) from frame_rng(seed, frame_index, "exposure") (one value per frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.effects.color import luminance
from synth.effects.context import EFFECT_IDS, EffectContext, fail, frame_rng


@dataclass(frozen=True)
class ExposureParams:
    """ae_strength in [0, 1]; target_mean: linear luminance AE aims for (0.18 = mid grey);
    min_gain, max_gain: AE gain limits; flicker_amplitude: peak relative amplitude of the slow
    sinusoidal LED flicker; flicker_frequencies_hz: its three frequencies (Hz);
    flicker_jitter: std of the per-frame random relative brightness change."""

    enabled: bool = False
    ae_strength: float = 0.7
    target_mean: float = 0.12
    min_gain: float = 0.25
    max_gain: float = 4.0
    flicker_amplitude: float = 0.05
    flicker_frequencies_hz: tuple[float, float, float] = (0.23, 0.71, 1.9)
    flicker_jitter: float = 0.02

    def __post_init__(self) -> None:
        pre = "'effects.exposure."
        if not 0.0 <= self.ae_strength <= 1.0:
            fail(f"{pre}ae_strength' must be in [0, 1], got {self.ae_strength!r}")
        if not 0.0 < self.target_mean < 1.0:
            fail(f"{pre}target_mean' must be in (0, 1), got {self.target_mean!r}")
        if not 0.0 < self.min_gain <= self.max_gain:
            fail(f"{pre}min_gain' and 'max_gain' need 0 < min_gain <= max_gain, got {self.min_gain!r}, "
                 f"{self.max_gain!r}")
        if not 0.0 <= self.flicker_amplitude < 1.0:
            fail(f"{pre}flicker_amplitude' must be in [0, 1), got {self.flicker_amplitude!r}")
        if len(self.flicker_frequencies_hz) != 3 or any(not f >= 0 for f in self.flicker_frequencies_hz):
            fail(f"{pre}flicker_frequencies_hz' must be 3 numbers >= 0, got {self.flicker_frequencies_hz!r}")
        if not self.flicker_jitter >= 0:
            fail(f"{pre}flicker_jitter' must be >= 0, got {self.flicker_jitter!r}")


def flicker_gain(time_s: float, frame_index: int, seed: int, p: ExposureParams) -> float:
    """The LED brightness factor of one frame (see module doc); reproducible per (seed, frame)."""
    phases = np.random.default_rng([int(seed), EFFECT_IDS["exposure"]]).uniform(0.0, 2 * np.pi, 3)
    freqs = np.asarray(p.flicker_frequencies_hz, dtype=float)
    slow = float(np.mean(np.sin(2 * np.pi * freqs * float(time_s) + phases)))
    z = float(frame_rng(seed, frame_index, "exposure").standard_normal())
    return max(0.0, 1.0 + p.flicker_amplitude * slow + p.flicker_jitter * z)


def auto_exposure_gain(lin: np.ndarray, mask: np.ndarray | None, p: ExposureParams) -> float:
    """AE gain of one frame from its mean linear luminance over `mask` (see module doc)."""
    lum = luminance(lin)
    sel = lum[mask] if mask is not None else lum
    return gain_for_mean(float(sel.mean()) if sel.size else 0.0, p)


def gain_for_mean(mean: float, p: ExposureParams) -> float:
    """AE gain for a frame of mean linear luminance `mean` (see module doc)."""
    if mean <= 1e-6:
        return float(p.max_gain) if p.ae_strength > 0 else float(np.clip(1.0, p.min_gain, p.max_gain))
    return float(np.clip((p.target_mean / mean) ** p.ae_strength, p.min_gain, p.max_gain))


def frame_gain(lin: np.ndarray, ctx: EffectContext, p: ExposureParams) -> float:
    """flicker(t) * AE for this frame."""
    return flicker_gain(ctx.time_s, ctx.frame_index, ctx.seed, p) * auto_exposure_gain(lin, ctx.mask, p)


def apply_exposure(lin: np.ndarray, ctx: EffectContext, p: ExposureParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear times the frame gain."""
    return lin * np.float32(frame_gain(lin, ctx, p))
