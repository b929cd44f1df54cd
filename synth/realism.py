"""How close a set of rendered frames is to a set of real endoscope frames.

Every frame is reduced to per-pixel samples inside its content region (the image circle):
OpenCV 8-bit Lab L, a, b and the log gradient magnitude of L. A set of frames pools the
samples of all its frames; two sets are compared channel by channel with the 1-D
Wasserstein-1 distance (the mean absolute difference between the two sorted sample sets,
i.e. the area between the two CDFs), each divided by a fixed per-channel scale so that the
channels count alike, and the mean of the four is the set distance.

Definitions (all frames are (H, W, 3) uint8 RGB):

  content mask   m0 = max(R, G, B) > CONTENT_THRESHOLD (8-bit levels); opened with a
                 CONTENT_OPEN_PX ellipse (drops specks and lines thinner than that); the
                 largest 8-connected component C; mask = convex hull of C (dark regions inside
                 the circle, e.g. a dark lumen, stay in) minus the bright islands of m0 that lie
                 outside C's filled outline and on true black (median max channel <= BLACK_LEVEL
                 in a band of 2 * CONTENT_ERODE_PX + 1 px around them: figure labels in a
                 crop's corner, not highlights in a dark lumen), then eroded by
                 CONTENT_ERODE_PX with the image border counting as outside (drops the circle's
                 dark, blurred or JPEG-ringing rim and crop edges). With a known circle
                 (cx, cy, r): pixels whose centre lies within r of (cx, cy), eroded likewise.
                 The PillCam crops' dark vignetted dome rim (max channel 10-20) is inside
                 the found mask: it is part of what that camera delivers.
  L, a, b        cv2.cvtColor(rgb, COLOR_RGB2LAB) on uint8: L = 255 L*/100 (0..255), a, b
                 = a*, b* + 128 (128 = neutral grey).
  log_grad       log10(|grad L| + GRAD_EPS) with |grad L| = hypot(Sx, Sy) / 8, Sx, Sy the
                 3x3 Sobel derivatives of L / 255 (reflected border) at the frame's native
                 resolution: units are full-scale L per pixel (a linear ramp of slope k gives
                 k). GRAD_EPS = 1e-3 is about twice the smallest non-zero 8-bit gradient
                 (1/255/8), so exactly flat 8-bit areas read -3. Native resolution because
                 the real crops (323 px, image circle diameter ~340 px) and our frames (256-320
                 px, circle diameter ~356 px for MiroCam) have image circles within ~10 % of
                 each other, and resampling would itself smooth away the pixel noise and
                 JPEG/8-bit texture whose statistics this channel is meant to compare.
  scale          per channel, the standard deviation of that channel over the pooled real
                 tissue reference frames (reference_scale); DEFAULT_SCALE holds the values of
                 the shipped reference frames (pillcam, highcam, lowcam).

Summary numbers (set_summary): median and 90th percentile of L, medians of a and b, median
chroma hypot(a - 128, b - 128), and the highlight fraction, the fraction of content pixels
with L > HIGHLIGHT_L (real mucosa shows many small saturated specular highlights).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np
from scipy.stats import wasserstein_distance

from synth.io.images import read_rgb_png

CHANNELS: tuple[str, ...] = ("L", "a", "b", "log_grad")
CONTENT_THRESHOLD = 10
CONTENT_OPEN_PX = 5
CONTENT_ERODE_PX = 3
BLACK_LEVEL = 2
GRAD_EPS = 1e-3
HIGHLIGHT_L = 250
MAX_SAMPLES = 200_000

# std of each channel over the pooled pillcam + highcam + lowcam reference frames, as
# reference_scale computes it from ../shared/reference_frames (L, a, b in 8-bit Lab
# levels, log_grad in log10 units).
DEFAULT_SCALE: dict[str, float] = {"L": 62.44, "a": 5.419, "b": 11.59, "log_grad": 0.4088}

# Real reference sets: name -> file names in the reference folder. The tissue sets make the
# default comparison and the scale; the checkerboard set is an optional extra (not tissue).
TISSUE_REFERENCE_SETS: dict[str, tuple[str, ...]] = {
    "pillcam": ("pillcam_colon2_1.png", "pillcam_colon2_2.png"),
    "highcam": ("highcam_exvivo_1.png", "highcam_exvivo_2.png"),
    "lowcam": ("lowcam_exvivo_1.png", "lowcam_exvivo_2.png"),
}
EXTRA_REFERENCE_SETS: dict[str, tuple[str, ...]] = {
    "mirocam-checkerboard": tuple(f"mirocam_checkerboard_{i}.jpg" for i in range(1, 11)),
}

Stats = dict[str, np.ndarray]


def _check_rgb(rgb: np.ndarray) -> None:
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"frame must be (H, W, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}")


def _erode(mask: np.ndarray, px: int) -> np.ndarray:
    if px <= 0:
        return mask
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * px + 1, 2 * px + 1))
    out = cv2.erode(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return out.astype(bool)


def content_mask(rgb: np.ndarray, circle: tuple[float, float, float] | None = None, *,
                 threshold: int = CONTENT_THRESHOLD, erode_px: int = CONTENT_ERODE_PX) -> np.ndarray:
    """(H, W) bool content region (image circle) of an (H, W, 3) uint8 RGB frame.

    Without `circle`: convex hull of the largest bright region (max channel > `threshold`),
    minus bright islands on black outside that region's outline, eroded by `erode_px` pixels (see the
    module docstring). With `circle` = (cx, cy, r) in pixels (pixel centres at integer
    coordinates): the disc of radius r, eroded likewise. All False when nothing is bright.
    """
    _check_rgb(rgb)
    H, W = rgb.shape[:2]
    if circle is not None:
        cx, cy, r = (float(v) for v in circle)
        yy, xx = np.mgrid[0:H, 0:W]
        return _erode((xx - cx) ** 2 + (yy - cy) ** 2 <= r * r, erode_px)
    bright = (rgb.max(axis=2) > threshold).astype(np.uint8)
    opened = cv2.morphologyEx(bright, cv2.MORPH_OPEN,
                              cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (CONTENT_OPEN_PX, CONTENT_OPEN_PX)))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    if n <= 1:
        return np.zeros((H, W), bool)
    main = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    region = (labels == main).astype(np.uint8)
    contours, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    outline = max(contours, key=cv2.contourArea)
    filled = np.zeros((H, W), np.uint8)
    cv2.drawContours(filled, [outline], -1, 1, thickness=cv2.FILLED)
    hull = np.zeros((H, W), np.uint8)
    cv2.fillPoly(hull, [cv2.convexHull(outline)], 1)
    islands = ((opened > 0) & (filled == 0)).astype(np.uint8)
    if islands.any():
        k = 2 * max(erode_px, 1) + 1
        grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
        peak = rgb.max(axis=2)
        n_isl, isl_labels = cv2.connectedComponents(islands, connectivity=8)
        for i in range(1, n_isl):
            island = (isl_labels == i).astype(np.uint8)
            grown = cv2.dilate(island, grow)
            if np.median(peak[(grown > 0) & (island == 0)]) <= BLACK_LEVEL:
                hull[grown > 0] = 0
    return _erode(hull > 0, erode_px)


def frame_statistics(rgb: np.ndarray, mask: np.ndarray) -> Stats:
    """Per-pixel samples inside `mask` ((H, W) bool) of an (H, W, 3) uint8 RGB frame.

    Returns {"L", "a", "b", "log_grad"} -> (N,) float32, N = mask.sum(): OpenCV 8-bit Lab
    (0..255 levels) and log10(|grad L/255| per pixel + GRAD_EPS), native resolution. L, a, b
    read only the masked pixels; log_grad at a masked pixel reads its 3x3 neighbourhood.
    """
    _check_rgb(rgb)
    mask = np.asarray(mask, bool)
    if mask.shape != rgb.shape[:2]:
        raise ValueError(f"mask shape {mask.shape} does not match frame {rgb.shape[:2]}")
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)
    L = lab[..., 0].astype(np.float32)
    Ln = L / 255.0
    gx = cv2.Sobel(Ln, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REFLECT)
    gy = cv2.Sobel(Ln, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REFLECT)
    log_grad = np.log10(np.hypot(gx, gy) / 8.0 + GRAD_EPS).astype(np.float32)
    return {"L": L[mask], "a": lab[..., 1][mask].astype(np.float32), "b": lab[..., 2][mask].astype(np.float32),
            "log_grad": log_grad[mask]}


def set_statistics(frames: Iterable[np.ndarray], masks: Iterable[np.ndarray] | None = None, *,
                   max_samples: int = MAX_SAMPLES, seed: int = 0) -> Stats:
    """Pooled samples of all frames of a set: {"L", "a", "b", "log_grad"} -> (N,) float32.

    `masks` (one (H, W) bool per frame) defaults to content_mask of each frame. When more than
    `max_samples` pixels pool, the same `max_samples` pixel indices, drawn without replacement
    by a generator seeded with `seed`, are kept in every channel (deterministic).
    """
    frames = list(frames)
    masks = [content_mask(f) for f in frames] if masks is None else list(masks)
    if len(masks) != len(frames):
        raise ValueError(f"{len(frames)} frames but {len(masks)} masks")
    per_frame = [frame_statistics(f, m) for f, m in zip(frames, masks, strict=True)]
    pooled = {c: np.concatenate([s[c] for s in per_frame]) if per_frame else np.zeros(0, np.float32)
              for c in CHANNELS}
    n = pooled["L"].size
    if n > max_samples:
        keep = np.sort(np.random.default_rng(seed).choice(n, max_samples, replace=False))
        pooled = {c: v[keep] for c, v in pooled.items()}
    return pooled


def reference_scale(sets: Iterable[Stats]) -> dict[str, float]:
    """Per-channel std of the pooled samples of `sets` (the real tissue reference sets)."""
    sets = list(sets)
    scale = {c: float(np.std(np.concatenate([s[c] for s in sets]))) for c in CHANNELS}
    if not all(v > 0 for v in scale.values()):
        raise ValueError(f"reference scale must be positive, got {scale}")
    return scale


def set_distance(stats_a: Stats, stats_b: Stats, scale: Mapping[str, float] | None = None) -> dict:
    """Per-channel Wasserstein-1 distance of two pooled sample sets, divided by `scale`.

    Returns {"L", "a", "b", "log_grad"} -> W1 / scale[channel] (dimensionless; 1 = one real
    std), "mean" -> the average of those four, and "raw" -> the unscaled W1 per channel
    (8-bit Lab levels, log10 units for log_grad). Symmetric; 0 for identical samples.
    `scale` defaults to DEFAULT_SCALE.
    """
    scale = DEFAULT_SCALE if scale is None else scale
    raw: dict[str, float] = {}
    for c in CHANNELS:
        if stats_a[c].size == 0 or stats_b[c].size == 0:
            raise ValueError("cannot compare a set without content pixels")
        raw[c] = float(wasserstein_distance(stats_a[c], stats_b[c]))
    out: dict = {c: raw[c] / float(scale[c]) for c in CHANNELS}
    out["mean"] = float(np.mean([out[c] for c in CHANNELS]))
    out["raw"] = raw
    return out


def set_summary(stats: Stats) -> dict[str, float]:
    """Summary numbers of pooled samples: median_L, p90_L, median_a, median_b (8-bit Lab
    levels), median_chroma = median hypot(a - 128, b - 128), highlight_fraction = fraction
    of pixels with L > HIGHLIGHT_L, median_log_grad, and pixels (the sample count)."""
    L, a, b = stats["L"], stats["a"], stats["b"]
    if L.size == 0:
        raise ValueError("cannot summarise a set without content pixels")
    return {"median_L": float(np.median(L)), "p90_L": float(np.percentile(L, 90)),
            "median_a": float(np.median(a)), "median_b": float(np.median(b)),
            "median_chroma": float(np.median(np.hypot(a - 128.0, b - 128.0))),
            "highlight_fraction": float(np.mean(L > HIGHLIGHT_L)),
            "median_log_grad": float(np.median(stats["log_grad"])), "pixels": int(L.size)}


def load_reference_sets(directory: str | Path, names: Sequence[str] | None = None) -> dict[str, list[np.ndarray]]:
    """Read real reference sets from `directory`: name -> list of (H, W, 3) uint8 RGB frames.

    `names` picks from TISSUE_REFERENCE_SETS and EXTRA_REFERENCE_SETS (default: the tissue sets).
    """
    known = {**TISSUE_REFERENCE_SETS, **EXTRA_REFERENCE_SETS}
    names = list(TISSUE_REFERENCE_SETS) if names is None else list(names)
    directory = Path(directory)
    out: dict[str, list[np.ndarray]] = {}
    for name in names:
        if name not in known:
            raise ValueError(f"unknown reference set {name!r} (known: {', '.join(known)})")
        out[name] = [read_rgb_png(directory / f) for f in known[name]]
    return out
