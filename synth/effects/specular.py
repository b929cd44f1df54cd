"""8. Specular saturation: highlights clip to white and bloom into a small halo.

With m = max over channels of the linear value, the highlight weight
w = clip((m - threshold) / softness, 0, 1) mixes the pixel toward white (1, 1, 1) (the sensor
saturates in every channel, so the tint of wet-tissue highlights is lost), and a white halo
halo_strength * Gaussian(max(m - threshold, 0), halo_sigma_px) is added around them.
Pixels with m <= threshold far from highlights are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.effects.color import channel_max
from synth.effects.context import EffectContext, fail
from synth.effects.filters import masked_gaussian


@dataclass(frozen=True)
class SpecularParams:
    """threshold: linear level where saturation starts, in (0, 1]; softness: linear range over
    which a highlight turns fully white (> 0); halo_sigma_px: halo Gaussian std (px);
    halo_strength: halo gain (>= 0)."""

    enabled: bool = False
    threshold: float = 0.9
    softness: float = 0.1
    halo_sigma_px: float = 2.0
    halo_strength: float = 0.3

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold <= 1.0:
            fail(f"'effects.specular.threshold' must be in (0, 1], got {self.threshold!r}")
        if not self.softness > 0:
            fail(f"'effects.specular.softness' must be positive, got {self.softness!r}")
        if not self.halo_sigma_px >= 0:
            fail(f"'effects.specular.halo_sigma_px' must be >= 0, got {self.halo_sigma_px!r}")
        if not self.halo_strength >= 0:
            fail(f"'effects.specular.halo_strength' must be >= 0, got {self.halo_strength!r}")


def apply_specular(lin: np.ndarray, ctx: EffectContext, p: SpecularParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear with saturated, blooming highlights."""
    m = channel_max(lin)
    excess = np.maximum(m - np.float32(p.threshold), 0.0)
    if not excess.any():
        return lin
    w = np.minimum(excess / np.float32(p.softness), 1.0)[..., None]
    out = lin * (1.0 - w) + w
    if p.halo_strength > 0 and p.halo_sigma_px > 0:
        out = out + np.float32(p.halo_strength) * masked_gaussian(excess, p.halo_sigma_px, ctx.mask)[..., None]
    return out.astype(np.float32)
