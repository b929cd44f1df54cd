"""Colours of the preview and video tools: palettes, and depth, normals and masks as RGB images.

Every function returns (H, W, 3) uint8 RGB; depth is z-depth in metres (0 = no surface).
"""

from __future__ import annotations

import cv2
import numpy as np

# Row tags / frustum colours (RGB), distinguishable and visible on the pink organ.
ROW_COLOURS = [(31, 119, 180), (44, 160, 44), (255, 127, 14), (148, 103, 189), (23, 190, 207),
               (188, 189, 34), (140, 86, 75), (227, 119, 194)]
MASK_PALETTE = np.array([(0, 0, 0), (0, 255, 0), (255, 255, 0), (0, 200, 255), (255, 0, 255),
                         (255, 128, 0), (128, 128, 255), (255, 255, 255)], dtype=np.float32)
BACKGROUND = (250, 250, 250)
TEXT = (30, 30, 30)


def depth_range(depths: list[np.ndarray]) -> tuple[float, float]:
    """(near, far) metres for a shared colour scale: 1st and 99th percentile of valid depth."""
    valid = np.concatenate([d[d > 0] for d in depths]) if depths else np.zeros(0)
    if valid.size == 0:
        return 0.01, 0.1
    lo, hi = (float(x) for x in np.percentile(valid, [1, 99]))
    return lo, max(hi, lo * 1.01)


def colorize_depth(depth: np.ndarray, near: float, far: float) -> np.ndarray:
    """(H, W) z-depth in metres -> (H, W, 3) uint8 RGB, turbo colour map on log depth
    (near = red, far = blue), black where depth is 0."""
    valid = depth > 0
    d = np.log(np.clip(np.where(valid, depth, near), near, far))
    t = (np.log(far) - d) / max(np.log(far) - np.log(near), 1e-9)
    idx = np.round(t * 255).astype(np.uint8)
    rgb = cv2.applyColorMap(idx, cv2.COLORMAP_TURBO)[..., ::-1]
    return np.where(valid[..., None], rgb, 0).astype(np.uint8)


def colorize_normals(normals: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Camera-frame normals (H, W, 3) -> (H, W, 3) uint8, RGB = (n_x, -n_y, -n_z) mapped from [-1, 1]
    (the usual normal-map look: surfaces facing the camera are lavender), black where invalid."""
    n = normals * np.array([1.0, -1.0, -1.0])
    rgb = np.round((np.clip(n, -1, 1) + 1.0) * 127.5).astype(np.uint8)
    return np.where(valid[..., None], rgb, 0).astype(np.uint8)


def colorize_mask(mask: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """Mask labels (H, W) over the dimmed frame: label k > 0 tinted with palette colour k."""
    labels = mask.astype(np.int64)
    if labels.max(initial=0) > len(MASK_PALETTE) - 1:  # e.g. 0/255 masks: any non-zero is label 1
        uniq = np.unique(labels)
        labels = np.searchsorted(uniq, labels) % (len(MASK_PALETTE) - 1) + (uniq[0] != 0)
        labels[mask == 0] = 0
    colour = MASK_PALETTE[labels]
    base = rgb.astype(np.float32) * 0.55
    out = np.where((labels > 0)[..., None], 0.45 * rgb + 0.55 * colour, base)
    return np.clip(out, 0, 255).astype(np.uint8)



__all__ = ["BACKGROUND", "MASK_PALETTE", "ROW_COLOURS", "TEXT", "colorize_depth", "colorize_mask", "colorize_normals",
           "depth_range"]
