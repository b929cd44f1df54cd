"""2. Depth-dependent defocus: thin-lens circle of confusion from the depth of field.

With the in-focus range [near, far] (metres) the thin lens is focused at the harmonic mean
s = 2 near far / (near + far), and the circle of confusion (CoC) diameter at depth d is
    c(d) = coc_at_limits_px * |1/d - 1/s| / |1/near - 1/s|,
i.e. `coc_at_limits_px` at both limits (the "acceptable" CoC that defines the depth of field)
and growing with defocus in dioptres beyond them. The blur is a Gaussian of std
    sigma(d) = max(0, c(d) - coc_at_limits_px) / 4  (a disc of diameter D has per-axis std D/4),
so depths inside [near, far] stay exactly sharp and the blur is continuous at the limits;
sigma is capped at max_sigma_px, and pixels with depth 0 (no surface) get the cap.
Fast approximation: `layers` Gaussian-blurred copies with sigma evenly spaced in
[0, max_sigma_px], blended per pixel linearly between the two layers around sigma(d).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.effects.context import EffectContext, fail
from synth.effects.filters import masked_gaussian


@dataclass(frozen=True)
class DefocusParams:
    """coc_at_limits_px: CoC diameter (px) at the depth-of-field limits; max_sigma_px: largest
    Gaussian std (px); layers: number of blur levels (>= 2)."""

    enabled: bool = False
    coc_at_limits_px: float = 2.0
    max_sigma_px: float = 5.0
    layers: int = 6

    def __post_init__(self) -> None:
        if not self.coc_at_limits_px > 0:
            fail(f"'effects.defocus.coc_at_limits_px' must be positive, got {self.coc_at_limits_px!r}")
        if not self.max_sigma_px > 0:
            fail(f"'effects.defocus.max_sigma_px' must be positive, got {self.max_sigma_px!r}")
        if self.layers < 2:
            fail(f"'effects.defocus.layers' must be at least 2, got {self.layers!r}")


def defocus_sigma(depth: np.ndarray, depth_of_field_m: tuple[float, float], p: DefocusParams) -> np.ndarray:
    """(H, W) z-depth in metres -> (H, W) float32 Gaussian std in pixels (see module doc)."""
    near, far = (float(x) for x in depth_of_field_m)
    if not 0.0 < near < far:
        raise ValueError(f"depth of field must be 0 < near < far metres, got {depth_of_field_m!r}")
    inv_s = 0.5 * (1.0 / near + 1.0 / far)
    half_range = 0.5 * (1.0 / near - 1.0 / far)
    d = np.asarray(depth, dtype=np.float32)
    inv_d = np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), 0.0).astype(np.float32)
    coc = np.float32(p.coc_at_limits_px / half_range) * np.abs(inv_d - np.float32(inv_s))
    sigma = np.maximum(coc - np.float32(p.coc_at_limits_px), 0.0) / 4.0
    sigma = np.where(d > 0, np.minimum(sigma, p.max_sigma_px), p.max_sigma_px)
    return sigma.astype(np.float32)


def apply_defocus(lin: np.ndarray, ctx: EffectContext, p: DefocusParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear, blurred per pixel by its CoC."""
    if ctx.depth is None or ctx.depth_of_field_m is None:
        raise ValueError("defocus needs EffectContext.depth and EffectContext.depth_of_field_m")
    sigma = defocus_sigma(ctx.depth, ctx.depth_of_field_m, p)
    pos = sigma * np.float32((p.layers - 1) / p.max_sigma_px)  # fractional layer index
    if not pos.any():
        return lin
    i0 = np.clip(np.floor(pos).astype(np.int32), 0, p.layers - 2)
    w = (pos - i0)[..., None]
    step = p.max_sigma_px / (p.layers - 1)
    used = np.unique(i0)
    levels = sorted(set(used.tolist()) | set((used + 1).tolist()))
    stack = np.stack([masked_gaussian(lin, i * step, ctx.mask) if i else lin for i in levels])
    slot = np.searchsorted(np.array(levels), i0)[None, ..., None]  # index of layer i0 in `stack`
    lo = np.take_along_axis(stack, slot, axis=0)[0]
    hi = np.take_along_axis(stack, slot + 1, axis=0)[0]
    return (lo * (1.0 - w) + hi * w).astype(np.float32)
