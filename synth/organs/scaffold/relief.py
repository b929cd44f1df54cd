"""Tissue relief of the ex-vivo scaffold (metres, along the wall normal): transverse
folds, longitudinal wrinkles, low-frequency bumps and gastric rugae. The organ's
`BenchSpec.relief` ("folds" or "rugae", synth.organs.registry) picks the combination."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from synth.errors import ConfigError
from synth.organs.registry import BenchSpec, organ_spec
from synth.organs.scaffold.params import ScaffoldParams
from synth.organs.scaffold.profile import smoothstep


def wave_noise(rng: np.random.Generator, p: np.ndarray, q: np.ndarray, wavelength: tuple[float, float],
                n: int = 6) -> np.ndarray:
    """Smooth random field of about unit std: a sum of `n` plane waves with wavelengths (m)
    drawn from `wavelength`, evaluated at surface coordinates p, q (metres, same shape)."""
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    lam = rng.uniform(wavelength[0], wavelength[1], n)
    phase = rng.uniform(0.0, 2.0 * np.pi, n)
    out = np.zeros_like(p)
    for a, lm, ph in zip(ang, lam, phase, strict=True):
        out += np.cos(2.0 * np.pi * (p * math.cos(a) + q * math.sin(a)) / lm + ph)
    return out * math.sqrt(2.0 / n)


def _folds(rng: np.random.Generator, p: np.ndarray, q: np.ndarray, q_range: tuple[float, float], p_len: float,
           spacing: tuple[float, float], height: tuple[float, float], width: float, span: tuple[float, float],
           bow: float) -> np.ndarray:
    """Transverse folds (m, >= 0): ridges across q at positions along p spaced by `spacing`,
    each spanning a random part (`span`, fraction) of q_range, bowed along p by up to `bow`."""
    q_lo, q_hi = q_range
    gaps = []
    total = -rng.uniform(0.0, spacing[1])
    while total < p_len + spacing[1]:
        gaps.append(total)
        total += rng.uniform(spacing[0], spacing[1])
    out = np.zeros_like(p)
    for centre in gaps:
        h = rng.uniform(height[0], height[1])
        half = 0.5 * rng.uniform(span[0], span[1]) * (q_hi - q_lo)
        q0 = rng.uniform(q_lo + half, q_hi - half)
        b = rng.uniform(-bow, bow)
        near = np.abs(p - centre) < abs(b) + 5.0 * width
        if not near.any():
            continue
        u = (q[near] - q0) / half
        env = smoothstep((1.0 - np.abs(u)) / 0.35)
        ridge = h * np.exp(-0.5 * ((p[near] - centre - b * u * u) / width) ** 2) * env
        out[near] = np.maximum(out[near], ridge)
    return out


def _wrinkles(rng: np.random.Generator, p: np.ndarray, q: np.ndarray, spacing: tuple[float, float],
              height: float) -> np.ndarray:
    """Longitudinal wrinkles (m, >= 0): meandering ridges along p, `spacing` apart across q."""
    lam = rng.uniform(spacing[0], spacing[1])
    meander = np.zeros_like(p)
    for _ in range(2):
        meander += rng.uniform(0.3, 0.8) * lam * np.sin(2.0 * np.pi * p / rng.uniform(0.03, 0.08)
                                                         + rng.uniform(0.0, 2.0 * np.pi))
    env = 0.5 * (1.0 + np.tanh(1.5 * wave_noise(rng, p, q, (0.02, 0.05))))
    return height * env * (0.5 * (1.0 + np.cos(2.0 * np.pi * (q + meander) / lam))) ** 2


def _bumps(rng: np.random.Generator, p: np.ndarray, q: np.ndarray, height: float,
           wavelength: tuple[float, float]) -> np.ndarray:
    """Low-frequency bumps (m) in (0, height)."""
    return height * 0.5 * (1.0 + np.tanh(wave_noise(rng, p, q, wavelength, n=8)))


def crumple(rng: np.random.Generator, p: np.ndarray, q: np.ndarray, height: float,
            wavelength: tuple[float, float], sharpness: float) -> np.ndarray:
    """Crumpled micro-folds of the opened organ (m, in [0, height]): the crest network of ridged
    noise, height x (1 - min(|f|, 1))^sharpness for a smooth random field f of unit std (two
    octaves of `wave_noise`, the second at half the wavelength and half the weight), times a
    patchy envelope in [0.35, 1] (the tissue is crumpled more in some places than others).
    The crests, where f crosses zero, meander about a quarter wavelength apart."""
    f = wave_noise(rng, p, q, wavelength, n=10) + 0.5 * wave_noise(rng, p, q, (0.5 * wavelength[0],
                                                                            0.5 * wavelength[1]), n=10)
    f /= math.sqrt(1.25)
    ridge = (1.0 - np.minimum(np.abs(f), 1.0)) ** sharpness
    env = 0.35 + 0.65 * 0.5 * (1.0 + np.tanh(wave_noise(rng, p, q, (4 * wavelength[0], 8 * wavelength[1]))))
    return height * env * ridge


def _rugae(rng: np.random.Generator, x: np.ndarray, y: np.ndarray, params: ScaffoldParams) -> np.ndarray:
    """Gastric rugae (m, >= 0): wavy parallel ridges, broken into segments several cm long."""
    alpha = rng.uniform(0.0, np.pi)
    q = x * math.cos(alpha) + y * math.sin(alpha)  # across the rugae
    p = -x * math.sin(alpha) + y * math.cos(alpha)  # along them
    lam = rng.uniform(*params.rugae_spacing_m)
    lam_w = rng.uniform(*params.rugae_wavelength_m)
    wave = params.rugae_wave_m * (np.sin(2.0 * np.pi * p / lam_w + rng.uniform(0, 2 * np.pi))
                                  + 0.4 * np.sin(2.0 * np.pi * p / (0.43 * lam_w) + rng.uniform(0, 2 * np.pi)))
    drift = 0.3 * lam * wave_noise(rng, x, y, (0.04, 0.1))
    phase = 2.0 * np.pi * (q + wave + drift) / lam
    sharp = (lam / (2.0 * np.pi * params.rugae_width_m)) ** 2
    ridge = np.exp(-sharp * (1.0 - np.cos(phase)))
    seg = params.rugae_segment_m
    env = smoothstep((wave_noise(rng, x, y, (0.7 * seg, 1.4 * seg)) + 0.3) / 0.8)
    lo, hi = params.rugae_height_m
    h = lo + (hi - lo) * 0.5 * (1.0 + np.tanh(wave_noise(rng, x, y, (0.04, 0.1))))
    return h * ridge * env


@dataclass(frozen=True)
class ReliefGrid:
    """Surface coordinates (m) of the tissue grid for the relief. along/across: along the
    camera path and across it (folds; `across_range` the wall's part of `across`, `length`
    the path's); lines: coordinates whose first runs along the longitudinal wrinkles;
    plane: a flat unrolling of the surface (rugae, bumps); fold_gain: factor on the folds."""

    along: np.ndarray
    across: np.ndarray
    across_range: tuple[float, float]
    length: float
    lines: tuple[np.ndarray, np.ndarray]
    plane: tuple[np.ndarray, np.ndarray]
    fold_gain: np.ndarray | float = 1.0


def _fold_relief(bench: BenchSpec, params: ScaffoldParams, rng: np.random.Generator, grid: ReliefGrid) -> np.ndarray:
    """Transverse folds (the organ's <bench.folds>_fold_* parameters) plus wrinkles."""
    spacing, height = (getattr(params, f"{bench.folds}_fold_{k}") for k in ("spacing_m", "height_m"))
    width, span = (getattr(params, f"{bench.folds}_fold_{k}") for k in ("width_m", "span"))
    relief = grid.fold_gain * _folds(rng, grid.along, grid.across, grid.across_range, grid.length, spacing, height,
                                     width, span, params.fold_bow_m)
    relief += _wrinkles(rng, grid.lines[0], grid.lines[1], params.wrinkle_spacing_m, params.wrinkle_height_m)
    return relief


def _rugae_relief(bench: BenchSpec, params: ScaffoldParams, rng: np.random.Generator, grid: ReliefGrid
                  ) -> np.ndarray:
    """Gastric rugae plus half-height wrinkles."""
    relief = _rugae(rng, grid.plane[0], grid.plane[1], params)
    relief += 0.5 * _wrinkles(rng, grid.lines[0], grid.lines[1], params.wrinkle_spacing_m, params.wrinkle_height_m)
    return relief


# BenchSpec.relief -> the relief it names (bumps are added to every kind)
RELIEF_KINDS: dict[str, Callable[[BenchSpec, ScaffoldParams, np.random.Generator, ReliefGrid], np.ndarray]] = {
    "folds": _fold_relief,
    "rugae": _rugae_relief,
}


def tissue_relief(organ: str, params: ScaffoldParams, rng: np.random.Generator, grid: ReliefGrid) -> np.ndarray:
    """The wall relief (m, >= 0) of `organ` on the tissue grid: its bench relief kind, then
    low-frequency bumps over the flat unrolling."""
    bench = organ_spec(organ).bench
    kind = RELIEF_KINDS.get(bench.relief)
    if kind is None:
        raise ConfigError(f"organ {organ!r}: unknown bench relief {bench.relief!r}; allowed: {', '.join(RELIEF_KINDS)}")
    relief = kind(bench, params, rng, grid)
    x, y = grid.plane
    relief = relief + _bumps(rng, x, y, params.bump_height_m, params.bump_wavelength_m)
    if params.crumple_height_m > 0:  # drawn last: with no crumple the other terms are as before
        relief = relief + crumple(rng, x, y, params.crumple_height_m, params.crumple_wavelength_m,
                                  params.crumple_sharpness)
    return relief
