"""Procedural white high-density foam (the EndoSLAM bench scaffolds): a white to off-white
albedo with faint blotches and small pores, and a relief height field in alpha.

Material numbers for the foam, as `MucosaTexture` carries them for the mucosa:
FOAM_ROUGHNESS (dry, matte: high), FOAM_SPECULAR (weak), FOAM_HEIGHT_SCALE_M (metres of
relief for alpha 0..255), and FOAM_TEXEL_SIZE_M, the surface size of one texel (so the
scaffold's foam_tile_m should be about size_px x FOAM_TEXEL_SIZE_M; 512 px -> 7.7 cm).
The texture tiles in both axes.
"""

from __future__ import annotations

import numpy as np

from synth.texture.mucosa import MucosaTexture
from synth.texture.noise import periodic_noise

FOAM_ROUGHNESS = 0.8
FOAM_SPECULAR = 0.1
FOAM_HEIGHT_SCALE_M = 0.0002
FOAM_TEXEL_SIZE_M = 0.00015
FOAM_COLOR = (0.93, 0.93, 0.90)  # sRGB of the clean foam surface
FOAM_TINT = (0.90, 0.88, 0.80)  # sRGB of its faint yellowish blotches
PORE_COLOR = (0.78, 0.78, 0.76)  # sRGB at the bottom of a pore (shadowed)


def _pore_field(rng: np.random.Generator, size: int, radius_px: float, count: int) -> np.ndarray:
    """Periodic field in [0, 1]: 1 at the bottom of a pore of about `radius_px`, `count`
    pores scattered at random (circular convolution of impulses with a bowl)."""
    impulses = np.zeros((size, size))
    ij = rng.integers(0, size, size=(count, 2))
    np.add.at(impulses, (ij[:, 0], ij[:, 1]), rng.uniform(0.5, 1.0, count))
    r = int(np.ceil(radius_px))
    ax = np.arange(-r, r + 1)
    d2 = (ax[:, None] ** 2 + ax[None, :] ** 2) / max(radius_px, 0.5) ** 2
    bowl = np.clip(1.0 - d2, 0.0, None) ** 0.7
    kernel = np.zeros((size, size))
    kernel[np.ix_(ax % size, ax % size)] = bowl
    field = np.fft.irfft2(np.fft.rfft2(impulses) * np.fft.rfft2(kernel), s=(size, size))
    return np.clip(field, 0.0, 1.0)


def make_foam_texture(rng: np.random.Generator, size_px: int = 512) -> np.ndarray:
    """(size_px, size_px, 4) uint8 RGBA, tileable: sRGB albedo of white foam and the relief
    in alpha (255 = the surface, low = pores; metres = alpha / 255 * FOAM_HEIGHT_SCALE_M)."""
    size = int(size_px)
    if size < 8:
        raise ValueError("size_px must be at least 8")
    shape = (size, size)
    blotch = periodic_noise(rng, shape, beta=3.0, min_wavelength_px=size / 16, max_wavelength_px=size)
    grain = periodic_noise(rng, shape, beta=1.0, min_wavelength_px=2.0, max_wavelength_px=16.0)
    # Pores: many tiny, some small, a few larger (0.2 to 1 mm across at FOAM_TEXEL_SIZE_M).
    area = size * size
    pores = np.maximum.reduce([
        _pore_field(rng, size, 1.2, area // 90),
        _pore_field(rng, size, 2.2, area // 400),
        _pore_field(rng, size, 3.5, area // 2500),
    ])
    base = np.asarray(FOAM_COLOR, np.float32)
    tint = np.asarray(FOAM_TINT, np.float32)
    t = np.clip(0.35 * (blotch + 1.0), 0.0, 1.0)[..., None] * 0.5
    albedo = base + t * (tint - base)
    albedo = albedo * (1.0 + 0.02 * grain[..., None])
    p = pores[..., None]
    albedo = albedo * (1.0 - p) + np.asarray(PORE_COLOR, np.float32) * p
    height = 1.0 - 0.85 * pores + 0.05 * grain
    lo, hi = float(height.min()), float(height.max())
    alpha = np.round((height - lo) / max(hi - lo, 1e-12) * 255.0)
    rgb = np.round(np.clip(albedo, 0.0, 1.0) * 255.0)
    return np.concatenate([rgb, alpha[..., None]], axis=-1).astype(np.uint8)


def make_foam_material(rng: np.random.Generator, size_px: int = 512) -> MucosaTexture:
    """The foam texture as a `MucosaTexture` (albedo, relief, its scale and the foam's
    roughness and specular), the form the renderer takes a material in."""
    rgba = make_foam_texture(rng, size_px)
    return MucosaTexture(albedo=rgba[..., :3].copy(), height=rgba[..., 3].copy(), height_scale_m=FOAM_HEIGHT_SCALE_M,
                         roughness=FOAM_ROUGHNESS, specular=FOAM_SPECULAR)
