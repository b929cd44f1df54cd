"""6. Sensor noise in linear units: shot noise (Poisson-like) plus Gaussian read noise.

Per pixel and channel, x' = x + sqrt(gain * x + read_std^2) * n, n ~ N(0, 1): the Gaussian
limit of Poisson photon noise with `gain` linear units per photo-electron (variance
gain * x, i.e. a full well of 1 / gain electrons at x = 1) plus read noise of std read_std.
Drawn from frame_rng(seed, frame_index, "noise").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.effects.context import EffectContext, fail, frame_rng


@dataclass(frozen=True)
class NoiseParams:
    """gain: linear units per electron (shot-noise variance = gain * signal); read_std: read
    noise std in linear units."""

    enabled: bool = False
    gain: float = 3.0e-4
    read_std: float = 0.004

    def __post_init__(self) -> None:
        if not self.gain >= 0:
            fail(f"'effects.noise.gain' must be >= 0, got {self.gain!r}")
        if not self.read_std >= 0:
            fail(f"'effects.noise.read_std' must be >= 0, got {self.read_std!r}")


def noise_std(lin: np.ndarray, p: NoiseParams) -> np.ndarray:
    """Noise std (same shape as `lin`) of the model at linear signal `lin`."""
    return np.sqrt(np.float32(p.gain) * np.maximum(lin, 0.0) + np.float32(p.read_std**2))


def apply_noise(lin: np.ndarray, ctx: EffectContext, p: NoiseParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear plus noise."""
    if p.gain == 0 and p.read_std == 0:
        return lin
    n = frame_rng(ctx.seed, ctx.frame_index, "noise").standard_normal(lin.shape, dtype=np.float32)
    return lin + noise_std(lin, p) * n
