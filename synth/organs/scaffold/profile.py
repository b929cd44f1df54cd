"""Small numeric helpers of the scaffold and the foam's cross-section profile."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from synth.errors import ConfigError


def smoothstep(x: np.ndarray) -> np.ndarray:
    """3 x^2 - 2 x^3 of x clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def draw_uniform(rng: np.random.Generator, bounds: tuple[float, float], name: str) -> float:
    """One uniform draw from the (low, high) range `bounds` of ScaffoldParams field `name`."""
    lo, hi = float(bounds[0]), float(bounds[1])
    if hi < lo:
        raise ConfigError(f"ex_vivo.{name} must be (low, high) with low <= high, got {bounds!r}")
    return float(rng.uniform(lo, hi))


def unit(v: np.ndarray) -> np.ndarray:
    """`v` (..., 3) normalised along its last axis."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Profile:
    """The foam's cross-section (channel) or meridian (bowl) in 2D (y lateral >= 0, z up
    relative to the top plane), by arc length c >= 0 from the bottom: a circular arc of
    radius R (c <= c1), a convex rim fillet of radius rf (c1 < c <= c_rim) ending on the top
    plane at y = y_rim, then the flat top (z = 0)."""

    R: float
    rf: float

    @property
    def phi(self) -> float:
        return math.acos(self.rf / (self.R + self.rf))

    @property
    def c1(self) -> float:
        return self.R * self.phi

    @property
    def c_rim(self) -> float:
        return (self.R + self.rf) * self.phi

    @property
    def y_rim(self) -> float:
        return math.sqrt((self.R + self.rf) ** 2 - self.rf**2)

    def __call__(self, c: np.ndarray) -> tuple[np.ndarray, ...]:
        """y, z (m) and the unit normal (ny, nz) toward the open side, each shaped like c."""
        R, rf, phi, c1, c_rim, y_rim = self.R, self.rf, self.phi, self.c1, self.c_rim, self.y_rim
        c = np.asarray(c, dtype=float)
        ang = np.clip(c, 0.0, c1) / R  # on the arc
        arc = (R * np.sin(ang), -R * np.cos(ang), -np.sin(ang), np.cos(ang))
        gam = np.clip(c - c1, 0.0, c_rim - c1) / max(rf, 1e-12)
        theta = 0.5 * np.pi + phi - gam  # fillet normal angle from +y
        fil = (y_rim + rf * np.cos(theta), -rf + rf * np.sin(theta), np.cos(theta), np.sin(theta))
        flat = (y_rim + (c - c_rim), np.zeros_like(c), np.zeros_like(c), np.ones_like(c))
        on_arc, on_fil = c <= c1, c <= c_rim
        return tuple(np.where(on_arc, a, np.where(on_fil, f, t)) for a, f, t in zip(arc, fil, flat, strict=True))

