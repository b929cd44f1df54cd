"""Per-frame "look" statistics that the pooled colour and gradient distances of synth.realism
do not catch: specular glints, the near-white share, the high-frequency energy (the radial
power-spectrum slope of L), and the saturation and hue of the tissue.

All functions take an (H, W, 3) uint8 RGB frame and its content mask ((H, W) bool, e.g.
synth.realism.content_mask) and return plain floats. L is OpenCV's 8-bit Lab L (255 L*/100).

  near_white_share  fraction of content pixels with L >= NEAR_WHITE_L (250).
  glint_count       8-connected blobs of L >= GLINT_L (245) with at least GLINT_MIN_PX (2)
                    pixels inside the content mask, counted after resampling the frame and
                    its mask to GLINT_SIZE x GLINT_SIZE (256; INTER_AREA for the frame,
                    nearest for the mask), so that cameras of different resolution compare.
  spectral_slope    the square inscribed in the content's enclosing circle (centre and
                    radius of the mask's minimum enclosing circle, side r sqrt(2)), resampled
                    to SPECTRUM_SIZE (128) px, mean removed, Hann window; the slope of
                    log10(radially averaged power) against log10(spatial frequency) over
                    SPECTRUM_BAND cycles per patch (4-32), by least squares. Natural images
                    give about -2 to -3; sharper texture and noise make it shallower.
  saturation        median HSV saturation (0..1) of the content pixels.
  hue_deg           the saturation-weighted circular mean hue of the content pixels
                    (degrees in (-180, 180], 0 = red).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

NEAR_WHITE_L = 250
GLINT_L = 245
GLINT_MIN_PX = 2
GLINT_SIZE = 256
SPECTRUM_SIZE = 128
SPECTRUM_BAND = (4.0, 32.0)
LOOK_KEYS = ("glints", "near_white_share", "spectral_slope", "saturation", "hue_deg")


def _lab_l(rgb: np.ndarray) -> np.ndarray:
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"frame must be (H, W, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}")
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)[..., 0]


def _mask(mask: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    mask = np.asarray(mask, bool)
    if mask.shape != rgb.shape[:2]:
        raise ValueError(f"mask shape {mask.shape} does not match frame {rgb.shape[:2]}")
    if not mask.any():
        raise ValueError("empty content mask")
    return mask


def near_white_share(rgb: np.ndarray, mask: np.ndarray) -> float:
    """Fraction of content pixels with 8-bit L >= NEAR_WHITE_L."""
    mask = _mask(mask, rgb)
    return float(np.mean(_lab_l(rgb)[mask] >= NEAR_WHITE_L))


def glint_count(rgb: np.ndarray, mask: np.ndarray) -> int:
    """Near-white blobs (L >= GLINT_L, >= GLINT_MIN_PX px, 8-connected) inside the content, at
    GLINT_SIZE x GLINT_SIZE."""
    mask = _mask(mask, rgb)
    small = cv2.resize(rgb, (GLINT_SIZE, GLINT_SIZE), interpolation=cv2.INTER_AREA)
    small_mask = cv2.resize(mask.astype(np.uint8), (GLINT_SIZE, GLINT_SIZE), interpolation=cv2.INTER_NEAREST) > 0
    bright = ((_lab_l(small) >= GLINT_L) & small_mask).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(bright, connectivity=8)
    return int(np.sum(stats[1:, cv2.CC_STAT_AREA] >= GLINT_MIN_PX)) if n > 1 else 0


def radial_power(patch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies in cycles per patch (K,), radially averaged power (K,)) of a square
    float patch (N, N) after removing its mean and applying a Hann window."""
    n = patch.shape[0]
    if patch.ndim != 2 or patch.shape[1] != n:
        raise ValueError(f"need a square patch, got {patch.shape}")
    window = np.outer(np.hanning(n), np.hanning(n))
    spec = np.abs(np.fft.fftshift(np.fft.fft2((patch - patch.mean()) * window))) ** 2
    yy, xx = np.indices((n, n)) - n // 2
    radius = np.hypot(xx, yy).round().astype(int)
    k = np.arange(1, n // 2)
    power = np.bincount(radius.ravel(), spec.ravel(), minlength=n)[k] / np.maximum(
        np.bincount(radius.ravel(), minlength=n)[k], 1)
    return k.astype(float), power


def spectral_slope(rgb: np.ndarray, mask: np.ndarray) -> float:
    """Slope of log power against log frequency of L over SPECTRUM_BAND (see the module doc)."""
    mask = _mask(mask, rgb)
    pts = np.argwhere(mask)[:, ::-1].astype(np.float32)
    (cx, cy), r = cv2.minEnclosingCircle(pts)
    half = r / math.sqrt(2.0)
    x0, x1 = int(round(cx - half)), int(round(cx + half))
    y0, y1 = int(round(cy - half)), int(round(cy + half))
    h, w = mask.shape
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    side = min(x1 - x0, y1 - y0)
    if side < 16:
        raise ValueError("content region too small for a spectrum")
    L = _lab_l(rgb)[y0:y0 + side, x0:x0 + side].astype(np.float32) / 255.0
    patch = cv2.resize(L, (SPECTRUM_SIZE, SPECTRUM_SIZE), interpolation=cv2.INTER_AREA)
    f, p = radial_power(patch.astype(np.float64))
    band = (f >= SPECTRUM_BAND[0]) & (f <= SPECTRUM_BAND[1]) & (p > 1e-20)
    if band.sum() < 3:  # a flat patch has no spectrum to fit
        return float("nan")
    slope, _ = np.polyfit(np.log10(f[band]), np.log10(p[band]), 1)
    return float(slope)


def saturation_and_hue(rgb: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """(median HSV saturation in 0..1, saturation-weighted circular mean hue in degrees,
    0 = red) of the content pixels."""
    mask = _mask(mask, rgb)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    s = hsv[..., 1][mask].astype(np.float64) / 255.0
    hue = np.radians(hsv[..., 0][mask].astype(np.float64) * 2.0)
    mean = math.degrees(math.atan2(np.sum(s * np.sin(hue)), np.sum(s * np.cos(hue))))
    return float(np.median(s)), float(mean)


def frame_look(rgb: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """Every look statistic of one frame, by LOOK_KEYS."""
    sat, hue = saturation_and_hue(rgb, mask)
    return {"glints": float(glint_count(rgb, mask)), "near_white_share": near_white_share(rgb, mask),
            "spectral_slope": spectral_slope(rgb, mask), "saturation": sat, "hue_deg": hue}


def look_range(set_looks: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    """(lowest, highest) of each look statistic over sets' `set_look`s (the real range)."""
    if not set_looks:
        raise ValueError("no sets")
    return {k: (min(s[k] for s in set_looks), max(s[k] for s in set_looks)) for k in LOOK_KEYS}


def set_look(looks: list[dict[str, float]]) -> dict[str, float]:
    """Medians over a set's frames of each look statistic."""
    if not looks:
        raise ValueError("no frames")
    return {k: float(np.nanmedian([x[k] for x in looks])) for k in LOOK_KEYS}
