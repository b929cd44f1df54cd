"""1. Vignetting: radial brightness falloff about the principal point.

Two profiles of the gain g(r), r = distance (px) from the principal point:
  - cos^4-like (default, `profile` empty): g = 1 / (1 + a (r / r_ref)^2)^2 with
    a = corner_factor^-1/2 - 1, so g(r_ref) = corner_factor;
  - calibrated polynomial (`profile` = (c1, ..., cn)): g = max(0, 1 + sum_k c_k rho^(2k)),
    rho = r / radius_px (radius_px 0: rho = r / r_ref), e.g. fitted to a device's flat-field.
r_ref is the farthest content pixel from the principal point (the frame corner, or the
image-circle edge when the context has a mask).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.effects.context import EffectContext, fail, principal_point

MAX_PROFILE_TERMS = 8


@dataclass(frozen=True)
class VignettingParams:
    """corner_factor: linear brightness at the reference radius relative to the centre, in
    (0, 1] (cos^4-like profile). profile: coefficients c1..cn (n <= 8) of the even polynomial
    g = 1 + c1 rho^2 + c2 rho^4 + ... in rho = r / radius_px; empty (default) selects the
    cos^4-like profile. radius_px: normalising radius of `profile` in pixels (>= 0; 0 uses the
    reference radius)."""

    enabled: bool = False
    corner_factor: float = 0.6
    profile: tuple[float, ...] = ()
    radius_px: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.corner_factor <= 1.0:
            fail(f"'effects.vignetting.corner_factor' must be in (0, 1], got {self.corner_factor!r}")
        if len(self.profile) > MAX_PROFILE_TERMS or not all(np.isfinite(c) for c in self.profile):
            fail(f"'effects.vignetting.profile' must be at most {MAX_PROFILE_TERMS} finite numbers, "
                 f"got {list(self.profile)!r}")
        if not (self.radius_px >= 0 and np.isfinite(self.radius_px)):
            fail(f"'effects.vignetting.radius_px' must be >= 0, got {self.radius_px!r}")


def _radius2(shape: tuple[int, int], centre: tuple[float, float], mask: np.ndarray | None
             ) -> tuple[np.ndarray, float]:
    """(H, W) float32 squared distance to `centre` (px^2) and the squared reference radius."""
    h, w = shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = (u - np.float32(centre[0])) ** 2 + (v - np.float32(centre[1])) ** 2
    sel = r2[mask] if mask is not None and mask.any() else r2
    return r2, max(float(sel.max()), 1e-12)


def vignetting_gain(shape: tuple[int, int], centre: tuple[float, float], corner_factor: float,
                    mask: np.ndarray | None = None) -> np.ndarray:
    """(H, W) float32 gain g(r) = 1 / (1 + a (r / r_ref)^2)^2, the cos^4 law of an equivalent
    focal length, with a = corner_factor^-1/2 - 1 so that g(r_ref) = corner_factor exactly."""
    r2, r2_ref = _radius2(shape, centre, mask)
    a = np.float32(corner_factor**-0.5 - 1.0)
    return (1.0 / (1.0 + a * (r2 / np.float32(r2_ref))) ** 2).astype(np.float32)


def profile_gain(rho: np.ndarray, profile: tuple[float, ...]) -> np.ndarray:
    """Polynomial gain max(0, 1 + sum_k c_k rho^(2k)) at normalised radii `rho` (any shape)."""
    rho2 = np.asarray(rho, dtype=np.float32) ** 2
    g = np.zeros_like(rho2)
    for c in reversed(profile):  # Horner in rho^2: ((c_n rho^2 + c_{n-1}) rho^2 + ...) rho^2
        g = (g + np.float32(c)) * rho2
    return np.maximum(g + np.float32(1.0), np.float32(0.0))


def vignetting_profile_gain(shape: tuple[int, int], centre: tuple[float, float], profile: tuple[float, ...],
                            radius_px: float = 0.0, mask: np.ndarray | None = None) -> np.ndarray:
    """(H, W) float32 gain of the polynomial profile in rho = r / radius_px (0: r / r_ref)."""
    r2, r2_ref = _radius2(shape, centre, mask)
    norm2 = np.float32(radius_px**2 if radius_px > 0 else r2_ref)
    return profile_gain(np.sqrt(r2 / norm2), profile)


# The gain image of the last few (shape, centre, params, mask) seen: it is the same for every
# frame of a sequence (about 4 ms to recompute at 320 x 320).
_GAIN_CACHE: dict[tuple, np.ndarray] = {}
_GAIN_CACHE_SIZE = 4


def gain_image(shape: tuple[int, int], centre: tuple[float, float], p: VignettingParams, mask: np.ndarray | None
               ) -> np.ndarray:
    """(H, W) float32 gain of `p` about `centre` (cached: the same for every frame of a sequence)."""
    key = (shape, centre, p, None if mask is None else (mask.shape, hash(np.asarray(mask, bool).tobytes())))
    gain = _GAIN_CACHE.get(key)
    if gain is None:
        if p.profile:
            gain = vignetting_profile_gain(shape, centre, p.profile, p.radius_px, mask)
        else:
            gain = vignetting_gain(shape, centre, p.corner_factor, mask)
        if len(_GAIN_CACHE) >= _GAIN_CACHE_SIZE:
            _GAIN_CACHE.pop(next(iter(_GAIN_CACHE)))
        _GAIN_CACHE[key] = gain
    return gain


def apply_vignetting(lin: np.ndarray, ctx: EffectContext, p: VignettingParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear with the radial falloff."""
    return lin * gain_image(lin.shape[:2], principal_point(ctx, lin.shape), p, ctx.mask)[..., None]
