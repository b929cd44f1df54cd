"""4. Lateral chromatic aberration: R magnified by (1 + k), B by (1 - k) about the principal point.

An edge at radius r px from the principal point moves to r (1 + k) in red and r (1 - k) in
blue (k > 0: red fringes outward, blue inward); green is the reference. Bilinear resampling.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from synth.effects.context import EffectContext, fail, principal_point


@dataclass(frozen=True)
class ChromaticAberrationParams:
    """k: relative magnification difference of R (+k) and B (-k) versus G, |k| < 0.1."""

    enabled: bool = False
    k: float = 0.004

    def __post_init__(self) -> None:
        if not abs(self.k) < 0.1:
            fail(f"'effects.chromatic_aberration.k' must be in (-0.1, 0.1), got {self.k!r}")


def _scale_channel(channel: np.ndarray, centre: tuple[float, float], scale: float) -> np.ndarray:
    h, w = channel.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    cx, cy = np.float32(centre[0]), np.float32(centre[1])
    inv = np.float32(1.0 / scale)
    return cv2.remap(channel, cx + (u - cx) * inv, cy + (v - cy) * inv, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def apply_chromatic_aberration(lin: np.ndarray, ctx: EffectContext, p: ChromaticAberrationParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear with R and B radially rescaled."""
    if p.k == 0:
        return lin
    centre = principal_point(ctx, lin.shape)
    out = lin.copy()
    out[..., 0] = _scale_channel(np.ascontiguousarray(lin[..., 0]), centre, 1.0 + p.k)
    out[..., 2] = _scale_channel(np.ascontiguousarray(lin[..., 2]), centre, 1.0 - p.k)
    return out
