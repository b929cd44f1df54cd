"""Turbid fluid: pools of green-yellow intestinal fluid lying in the lumen, an absorbing and
scattering medium between the camera and the wall.

A pool is a convex region: the slab |(x - c) . t| <= half_length along the centerline's tangent t
at the pool's centre c, within `lateral` x the local wall radius of c across it (two more slabs,
so that another stretch of a looping organ is not in it), below a level surface
((x - c) . up <= level_m; gravity is -up). The
fluid is not geometry: the depth stays the surface's. For each pixel the fragment shader's
TURBID_MEDIUM block (whose NumPy twin is `path_in_fluid`) takes the length L of the ray from the
camera to the surface inside the pools, and composes in linear light

    out = surface x T + scatter_gain x albedo x (1 - T) x E,   T = exp(-extinction_per_m x L)

with E the LEDs' irradiance at the middle of the submerged stretch (single scattering of the
co-located lights). Pixels whose ray runs at least `mask_min_path_m` through fluid are the
`fluid` class of the Artefacts/ stream. The light control's probes see no fluid, so the clean twin
keeps the gains.

Pools are drawn from np.random.default_rng([seed, FLUID_STREAM]): Poisson(`pools_per_m` x the
centerline's length) of them (at most MAX_POOLS), centres uniform in arc length away from the ends
(`end_margin_m`), lengths U(`length_m`), levels U(`level`) x the local wall radius above the
centerline point (negative: below it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.errors import ConfigError
from synth.geometry.centerline import Centerline

FLUID_STREAM = 7_000_004  # np.random.default_rng([seed, FLUID_STREAM]) places the pools
MAX_POOLS = 16  # the shader's loop bound


@dataclass(frozen=True)
class FluidParams:
    """Config section `artefacts.fluid` (metres, per metre and linear RGB where the key says so)."""

    enabled: bool = False
    pools_per_m: float = 3.0
    length_m: tuple[float, float] = (0.02, 0.08)
    level: tuple[float, float] = (-0.6, 0.2)
    extinction_per_m: tuple[float, float, float] = (25.0, 18.0, 70.0)
    albedo: tuple[float, float, float] = (0.55, 0.6, 0.18)
    scatter_gain: float = 0.1
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    mask_min_path_m: float = 0.0005
    end_margin_m: float = 0.05
    lateral: float = 1.5

    def __post_init__(self) -> None:
        for key in ("length_m", "level"):
            lo, hi = getattr(self, key)
            if not lo <= hi:
                raise ConfigError(f"'artefacts.fluid.{key}' must be low <= high, got {getattr(self, key)!r}")
        if not self.length_m[0] > 0:
            raise ConfigError(f"'artefacts.fluid.length_m' must be > 0, got {self.length_m!r}")
        if not np.linalg.norm(self.up) > 0:
            raise ConfigError(f"'artefacts.fluid.up' must be a non-zero vector, got {self.up!r}")


@dataclass(frozen=True)
class Pool:
    """One pool: centre (3,) m, unit axis (3,) along the centerline, half length m, level m
    (height of its surface above the centre along `up`), two unit vectors across the axis and the
    half width m across it."""

    centre: np.ndarray
    axis: np.ndarray
    half_length: float
    level_m: float
    across: tuple[np.ndarray, np.ndarray]
    half_width: float


def unit_up(params: FluidParams) -> np.ndarray:
    up = np.asarray(params.up, dtype=float)
    return up / np.linalg.norm(up)


def sample_pools(centerline: Centerline, ring_radius: np.ndarray, params: FluidParams,
                 rng: np.random.Generator) -> list[Pool]:
    """The pools of `params` along `centerline`; `ring_radius` (N,) m is the mean wall radius at
    each centerline sample. [] when off or when the centerline is shorter than its margins."""
    if not params.enabled:
        return []
    length = centerline.length
    lo, hi = params.end_margin_m, length - params.end_margin_m
    if hi <= lo:
        return []
    count = min(int(rng.poisson(params.pools_per_m * length)), MAX_POOLS)
    s = np.sort(rng.uniform(lo, hi, count))
    half = 0.5 * rng.uniform(*params.length_m, count)
    level = rng.uniform(*params.level, count)
    if not count:
        return []
    points, tangents, _, _ = centerline.interpolate(s)
    radius = np.interp(s, centerline.s, ring_radius)
    from synth.organs.polyps import plane_frame

    return [Pool(points[k], tangents[k], float(half[k]), float(level[k] * radius[k]), plane_frame(tangents[k]),
                 float(params.lateral * radius[k])) for k in range(count)]


def _clip(t0: np.ndarray, t1: np.ndarray, f0: np.ndarray, df: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Narrow [t0, t1] to where f0 + t df <= 0 (elementwise; an empty interval has t1 <= t0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_star = -f0 / df
    t1 = np.where(df > 0, np.minimum(t1, t_star), t1)
    t0 = np.where(df < 0, np.maximum(t0, t_star), t0)
    t1 = np.where((df == 0) & (f0 > 0), -1.0, t1)
    return t0, t1


def path_in_fluid(a: np.ndarray, b: np.ndarray, pools: list[Pool], up: np.ndarray) -> np.ndarray:
    """Length (m) of each segment a -> b ((..., 3) m, e.g. camera to surface) inside the pools
    (summed over pools; the NumPy twin of the shader's medium_path)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = b - a
    total = np.zeros(a.shape[:-1])
    for p in pools:
        t0, t1 = np.zeros(total.shape), np.ones(total.shape)
        t0, t1 = _clip(t0, t1, (a - p.centre) @ up - p.level_m, d @ up)
        for axis, half in ((p.axis, p.half_length), (p.across[0], p.half_width), (p.across[1], p.half_width)):
            along, d_along = (a - p.centre) @ axis, d @ axis
            t0, t1 = _clip(t0, t1, along - half, d_along)
            t0, t1 = _clip(t0, t1, -along - half, -d_along)
        total += np.maximum(t1 - t0, 0.0) * np.linalg.norm(d, axis=-1)
    return total


def _vec4_array(rows: list[tuple[float, ...]]) -> str:
    return "vec4[](" + ", ".join("vec4(" + ", ".join(repr(float(v)) for v in r) + ")" for r in rows) + ")"


def fluid_shader_defines(pools: list[Pool], params: FluidParams) -> dict[str, str]:
    """The TURBID_MEDIUM block's compile-time constants (empty when off or without pools)."""
    if not params.enabled or not pools:
        return {}
    up = unit_up(params)
    vec3 = lambda v: "vec3(" + ", ".join(repr(float(x)) for x in v) + ")"  # noqa: E731
    return {
        "TURBID_MEDIUM": "1",
        "POOL_COUNT": str(len(pools)),
        "POOL_CENTRE_LEVEL": _vec4_array([(*p.centre, p.level_m) for p in pools]),
        "POOL_AXIS_HALF": _vec4_array([(*p.axis, p.half_length) for p in pools]),
        "POOL_ACROSS_ONE": _vec4_array([(*p.across[0], p.half_width) for p in pools]),
        "POOL_ACROSS_TWO": _vec4_array([(*p.across[1], p.half_width) for p in pools]),
        "POOL_UP_DIR": vec3(up),
        "POOL_EXTINCTION": vec3(params.extinction_per_m),
        "POOL_ALBEDO": vec3(np.asarray(params.albedo) * params.scatter_gain),
        "POOL_MIN_PATH": repr(float(params.mask_min_path_m)),
    }
