"""Lens fouling: smears and droplets of mucus or water on the capsule's dome, in image space.

A deposit on the dome sits far out of focus, in front of the lens: the light through it is
blurred (Gaussian, `blur_px`), attenuated (`transmission`) and overlaid with a veil of the LED
light that the deposit scatters back into the lens (`haze`, linear, tinted `tint`):

    out = (1 - a) x img + a x (transmission x blur(img) + haze x tint)

a in [0, 1] is the deposits' coverage: `count` blobs, each a disc of radius U(radius_frac) x
the image circle's radius with a wavy outline (boundary radius x (1 + 0.25 x low-frequency
noise of the angle)) and a soft edge (`edge_frac` of its radius), centres uniform over the
image circle. The deposits stay put for the whole sequence (the dome moves with the camera),
drawn from np.random.default_rng([seed, LENS_FOULING_STREAM]). Pixels with a >= 0.5 are the
`lens_fouling` class of the Artefacts/ stream. Works on float32 linear light (H, W, 3).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from synth.errors import ConfigError

LENS_FOULING_STREAM = 36_001  # the random stream id of the deposits (independent of the effects')
MASK_THRESHOLD = 0.5


@dataclass(frozen=True)
class LensFoulingParams:
    """enabled; count: deposits (1-20); radius_frac: (low, high) deposit radius as a fraction of
    the image circle's radius; edge_frac: soft edge width, fraction of a deposit's radius;
    blur_px: Gaussian std of the blur through a deposit (px of the written image); transmission:
    light through a deposit, (0, 1]; haze: scattered LED light added, linear; tint: its colour,
    linear RGB in [0, 1]."""

    enabled: bool = False
    count: int = 2
    radius_frac: tuple[float, float] = (0.08, 0.25)
    edge_frac: float = 0.3
    blur_px: float = 4.0
    transmission: float = 0.85
    haze: float = 0.12
    tint: tuple[float, float, float] = (1.0, 0.97, 0.85)

    def __post_init__(self) -> None:
        lo, hi = self.radius_frac
        if not 0 < lo <= hi:
            raise ConfigError(f"'artefacts.lens_fouling.radius_frac' must be 0 < low <= high, got {self.radius_frac!r}")
        if not 0 < self.transmission <= 1:
            raise ConfigError(f"'artefacts.lens_fouling.transmission' must be in (0, 1], got {self.transmission!r}")


def fouling_coverage(shape: tuple[int, int], circle: tuple[float, float, float], params: LensFoulingParams,
                     seed: int) -> np.ndarray:
    """(H, W) float32 coverage a in [0, 1] of the deposits, for an image circle (cx, cy, radius) px
    (read-only: drawn once per sequence and shared by its frames)."""
    return _coverage(tuple(int(v) for v in shape), tuple(float(v) for v in circle), params, int(seed))


@functools.lru_cache(maxsize=8)
def _coverage(shape: tuple[int, int], circle: tuple[float, float, float], params: LensFoulingParams,
              seed: int) -> np.ndarray:
    rng = np.random.default_rng([int(seed), LENS_FOULING_STREAM])
    h, w = shape
    cx, cy, rc = circle
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    cover = np.zeros(shape, np.float64)
    for _ in range(int(params.count)):
        rr = rc * np.sqrt(rng.uniform(0.0, 1.0))  # uniform over the circle's area
        phi = rng.uniform(0.0, 2.0 * np.pi)
        x0, y0 = cx + rr * np.cos(phi), cy + rr * np.sin(phi)
        radius = rc * rng.uniform(*params.radius_frac)
        harmonics = rng.normal(0.0, 1.0, (3, 2)) / np.sqrt(3.0)
        ang = np.arctan2(yy - y0, xx - x0)
        wobble = sum(a * np.cos((k + 2) * ang) + b * np.sin((k + 2) * ang) for k, (a, b) in enumerate(harmonics))
        boundary = radius * (1.0 + 0.25 * np.tanh(wobble))
        edge = max(params.edge_frac * radius, 0.5)
        d = np.hypot(xx - x0, yy - y0)
        cover = np.maximum(cover, np.clip((boundary - d) / edge + 0.5, 0.0, 1.0))
    # smoothstep: a soft, not a linear, edge
    out = (cover * cover * (3.0 - 2.0 * cover)).astype(np.float32)
    out.setflags(write=False)  # shared by every frame of the sequence
    return out


def apply_lens_fouling(lin: np.ndarray, coverage: np.ndarray, params: LensFoulingParams) -> np.ndarray:
    """(H, W, 3) float32 linear -> (H, W, 3) float32 linear, seen through the deposits."""
    if lin.ndim != 3 or lin.shape[2] != 3 or coverage.shape != lin.shape[:2]:
        raise ValueError(f"need (H, W, 3) linear light and (H, W) coverage, got {lin.shape} and {coverage.shape}")
    ys, xs = np.nonzero(coverage > 0)
    out = lin.astype(np.float32, copy=True)
    if len(xs) == 0:
        return out
    # only the deposits' bounding box (plus the blur's reach) is touched
    pad = int(np.ceil(3 * params.blur_px)) + 1
    y0, y1 = max(ys.min() - pad, 0), min(ys.max() + pad + 1, lin.shape[0])
    x0, x1 = max(xs.min() - pad, 0), min(xs.max() + pad + 1, lin.shape[1])
    box = lin[y0:y1, x0:x1]
    a = coverage[y0:y1, x0:x1, None].astype(np.float32)
    through = cv2.GaussianBlur(box, (0, 0), params.blur_px) if params.blur_px > 0 else box
    veil = np.float32(params.haze) * np.asarray(params.tint, np.float32)
    out[y0:y1, x0:x1] = (1.0 - a) * box + a * (np.float32(params.transmission) * through + veil)
    return out


def fouling_mask(coverage: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels of the lens_fouling class."""
    return coverage >= MASK_THRESHOLD
