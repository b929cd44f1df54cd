"""Periodic (tileable) fractal noise by spectral synthesis."""

from __future__ import annotations

import numpy as np


def periodic_noise(
    rng: np.random.Generator,
    shape: tuple[int, int],
    beta: float = 2.0,
    min_wavelength_px: float = 2.0,
    max_wavelength_px: float | None = None,
) -> np.ndarray:
    """Tileable noise of `shape` (H, W) with a 1/f^beta power spectrum, zero mean, unit std.

    Frequencies with wavelengths outside [min_wavelength_px, max_wavelength_px] are removed.
    """
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f = np.sqrt(fx * fx + fy * fy)
    amp = np.zeros_like(f)
    keep = (f > 0) & (f <= 1.0 / min_wavelength_px)
    if max_wavelength_px is not None:
        keep &= f >= 1.0 / max_wavelength_px
    amp[keep] = f[keep] ** (-beta / 2.0)
    spec = amp * (rng.standard_normal(f.shape) + 1j * rng.standard_normal(f.shape))
    field = np.fft.irfft2(spec, s=shape)
    std = field.std()
    return (field - field.mean()) / (std if std > 0 else 1.0)
