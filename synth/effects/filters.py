"""Mask-aware Gaussian blur shared by the effects."""

from __future__ import annotations

import cv2
import numpy as np


def gaussian(img: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian blur of (H, W) or (H, W, C) float32 with std `sigma_px` (kernel +-3 sigma);
    sigma 0 returns the input."""
    if sigma_px <= 0:
        return img
    k = 2 * int(np.ceil(3.0 * sigma_px)) + 1
    return cv2.GaussianBlur(img, (k, k), sigmaX=sigma_px, sigmaY=sigma_px, borderType=cv2.BORDER_REFLECT)


def masked_gaussian(img: np.ndarray, sigma_px: float, mask: np.ndarray | None) -> np.ndarray:
    """Normalised Gaussian blur that averages only pixels inside `mask` ((H, W) bool), so
    black outside an image circle does not darken its rim; outside pixels are 0."""
    if mask is None or sigma_px <= 0:
        out = gaussian(img, sigma_px)
        return out if mask is None else np.where(_expand(mask, out), out, 0).astype(np.float32)
    m = mask.astype(np.float32)
    num = gaussian(img * _expand(m, img), sigma_px)
    den = gaussian(m, sigma_px)
    den = np.where(mask, np.maximum(den, 1e-6), np.inf).astype(np.float32)
    return num / _expand(den, num)


def _expand(a: np.ndarray, like: np.ndarray) -> np.ndarray:
    return a[..., None] if like.ndim == 3 else a
