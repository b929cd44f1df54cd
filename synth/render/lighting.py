"""Capsule LED lighting: the parameters, the LED ring and the emission lobe (backend-free)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LightingParams:
    """Capsule LED lighting.

    LEDs sit on a ring of `ring_radius_m` around the lens in the lens plane and point along
    the optical axis. Each emits intensity * cos(theta)^exponent inside a cone of half angle
    `cone_half_angle_deg`, falling off as (ref_distance / d)^2 with ref_distance 1 cm.
    `intensity` is the total over all LEDs, split evenly. The sensor response scales by
    `exposure`, subtracts `black_level` (linear units; dim far tissue goes black as in real
    capsule video), compresses highlights with 1 - exp(-x) and encodes sRGB-like gamma.
    """

    ring_radius_m: float = 0.0045
    intensity: float = 2.5
    exponent: float = 1.5
    cone_half_angle_deg: float = 80.0
    cone_softness_deg: float = 10.0
    ambient: float = 0.0
    exposure: float = 2.0
    black_level: float = 0.015
    color: tuple[float, float, float] = (1.0, 0.97, 0.92)


def led_positions(n_leds: int, ring_radius_m: float) -> np.ndarray:
    """(n, 3) LED positions in the OpenCV camera frame (z = 0 plane, evenly on a ring)."""
    ang = 2.0 * np.pi * (np.arange(n_leds) + 0.5) / n_leds
    return np.stack([ring_radius_m * np.cos(ang), ring_radius_m * np.sin(ang), np.zeros(n_leds)], 1)


def lobe_expression(exponent: float) -> str:
    """GLSL for cos^exponent of `c`, without pow() for the common exponents."""
    exact = {0.0: "1.0", 0.5: "sqrt(c)", 1.0: "c", 1.5: "c * sqrt(c)", 2.0: "c * c", 3.0: "c * c * c",
             4.0: "(c * c) * (c * c)"}
    return exact.get(float(exponent), f"pow(c, {float(exponent)!r})")
