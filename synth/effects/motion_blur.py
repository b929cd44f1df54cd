"""3. Motion blur from the camera's pose change during the exposure.

Every pixel with depth is unprojected, moved into the previous camera frame with
T_prev_from_cur and projected again: v = uv_cur - uv_prev is its image motion over one
frame interval (pixels). The exposure is centred on the frame time and lasts
`exposure_fraction` frame intervals; assuming constant velocity, the pixel integrates the
image along uv + s v for s in [-exposure_fraction / 2, +exposure_fraction / 2], sampled at
`samples` evenly spaced points with bilinear cv2.remap and averaged (inside the mask only).
Pixels without depth or whose point leaves the camera model do not move. The written pose is
the mid-exposure pose, so the blur is symmetric about the ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from synth.effects.context import EffectContext, fail
from synth.ground_truth import unit_depth_points

MIN_BLUR_PX = 0.05  # below this longest blur streak the frame is returned unchanged


@dataclass(frozen=True)
class MotionBlurParams:
    """exposure_fraction: shutter time / frame interval, in [0, 1]; samples: points per
    streak (>= 2); max_length_px: streaks are clipped to this length (px)."""

    enabled: bool = False
    exposure_fraction: float = 0.1
    samples: int = 9
    max_length_px: float = 40.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.exposure_fraction <= 1.0:
            fail(f"'effects.motion_blur.exposure_fraction' must be in [0, 1], got {self.exposure_fraction!r}")
        if self.samples < 2:
            fail(f"'effects.motion_blur.samples' must be at least 2, got {self.samples!r}")
        if not self.max_length_px > 0:
            fail(f"'effects.motion_blur.max_length_px' must be positive, got {self.max_length_px!r}")




def image_motion(ctx: EffectContext) -> np.ndarray:
    """(H, W, 2) float32 image motion uv_cur - uv_prev in pixels per frame interval (0 where
    undefined). Needs ctx.depth, ctx.camera and ctx.T_prev_from_cur."""
    if ctx.depth is None or ctx.camera is None or ctx.T_prev_from_cur is None:
        raise ValueError("motion blur needs EffectContext.depth, .camera and .T_prev_from_cur")
    grid, unit, valid = unit_depth_points(ctx.camera)
    depth = np.asarray(ctx.depth, dtype=np.float64)
    if depth.shape != grid.shape[:2]:
        raise ValueError(f"depth {depth.shape} does not match the camera's {grid.shape[:2]} pixels")
    T = np.asarray(ctx.T_prev_from_cur, dtype=np.float64)
    points = unit * depth[..., None]
    prev = points @ T[:3, :3].T + T[:3, 3]
    uv_prev, ok = ctx.camera.project(prev)
    ok = ok & valid & (depth > 0) & np.all(np.isfinite(uv_prev), axis=-1)
    flow = np.where(ok[..., None], grid - uv_prev, 0.0)
    return flow.astype(np.float32)


def apply_motion_blur(lin: np.ndarray, ctx: EffectContext, p: MotionBlurParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear, averaged along each pixel's motion streak."""
    if ctx.T_prev_from_cur is None or p.exposure_fraction == 0:
        return lin
    streak = image_motion(ctx) * np.float32(p.exposure_fraction)  # full streak vector per pixel
    length = np.linalg.norm(streak, axis=-1)
    longest = float(length.max(initial=0.0))
    if longest < MIN_BLUR_PX:
        return lin
    if longest > p.max_length_px:
        streak *= np.minimum(1.0, p.max_length_px / np.maximum(length, 1e-12))[..., None].astype(np.float32)
    h, w = lin.shape[:2]
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    # RGB premultiplied by the mask plus the mask as a 4th channel: one remap per sample
    m = np.ones((h, w), np.float32) if ctx.mask is None else ctx.mask.astype(np.float32)
    src = np.concatenate([lin * m[..., None], m[..., None]], axis=-1)
    acc = np.zeros_like(src)
    for s in np.linspace(-0.5, 0.5, p.samples, dtype=np.float32):
        acc += cv2.remap(src, u + s * streak[..., 0], v + s * streak[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
    wsum = acc[..., 3:]
    out = np.where(wsum > 1e-6, acc[..., :3] / np.maximum(wsum, 1e-6), lin)
    if ctx.mask is not None:
        out[~ctx.mask] = 0.0
    return out.astype(np.float32)
