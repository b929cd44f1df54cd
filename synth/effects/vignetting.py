"""1. Vignetting: cos^4-like radial brightness falloff about the principal point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.effects.context import EffectContext, fail, principal_point


@dataclass(frozen=True)
class VignettingParams:
    """corner_factor: linear brightness at the reference radius relative to the centre, in (0, 1].
    The reference radius is the farthest content pixel from the principal point (the frame
    corner, or the image-circle edge when the context has a mask)."""

    enabled: bool = False
    corner_factor: float = 0.6

    def __post_init__(self) -> None:
        if not 0.0 < self.corner_factor <= 1.0:
            fail(f"'effects.vignetting.corner_factor' must be in (0, 1], got {self.corner_factor!r}")


def vignetting_gain(shape: tuple[int, int], centre: tuple[float, float], corner_factor: float,
                    mask: np.ndarray | None = None) -> np.ndarray:
    """(H, W) float32 gain g(r) = 1 / (1 + a (r / r_ref)^2)^2, the cos^4 law of an equivalent
    focal length, with a = corner_factor^-1/2 - 1 so that g(r_ref) = corner_factor exactly."""
    h, w = shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = (u - np.float32(centre[0])) ** 2 + (v - np.float32(centre[1])) ** 2
    sel = r2[mask] if mask is not None and mask.any() else r2
    r2_ref = max(float(sel.max()), 1e-12)
    a = np.float32(corner_factor**-0.5 - 1.0)
    return (1.0 / (1.0 + a * (r2 / np.float32(r2_ref))) ** 2).astype(np.float32)


def apply_vignetting(lin: np.ndarray, ctx: EffectContext, p: VignettingParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear with the radial falloff."""
    gain = vignetting_gain(lin.shape[:2], principal_point(ctx, lin.shape), p.corner_factor, ctx.mask)
    return lin * gain[..., None]
