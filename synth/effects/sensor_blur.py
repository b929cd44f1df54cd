"""5. Sensor blur: a constant isotropic Gaussian PSF of std sigma_px pixels.

The depth-independent part of the camera's point spread function (lens aberrations at best
focus, pixel aperture, demosaicing, the codec's smoothing of edges), separate from the
depth-dependent defocus. Mask-aware (synth.effects.filters.masked_gaussian): black outside the
image circle does not darken its rim, and a flat image stays flat (the blur keeps the mean).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.effects.context import EffectContext, fail
from synth.effects.filters import masked_gaussian

MAX_SIGMA_PX = 20.0


@dataclass(frozen=True)
class SensorBlurParams:
    """sigma_px: Gaussian PSF std in pixels, in [0, 20]; 0 leaves the frame unchanged."""

    enabled: bool = False
    sigma_px: float = 0.8

    def __post_init__(self) -> None:
        if not 0.0 <= self.sigma_px <= MAX_SIGMA_PX:
            fail(f"'effects.sensor_blur.sigma_px' must be in [0, {MAX_SIGMA_PX:g}], got {self.sigma_px!r}")


def apply_sensor_blur(lin: np.ndarray, ctx: EffectContext, p: SensorBlurParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear convolved with the Gaussian PSF (inside ctx.mask)."""
    if p.sigma_px == 0:
        return lin
    mask = None if ctx.mask is None else np.asarray(ctx.mask, dtype=bool)
    return masked_gaussian(np.ascontiguousarray(lin, dtype=np.float32), p.sigma_px, mask)
