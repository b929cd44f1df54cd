"""Procedural colon: a lumen along a smooth centerline through the flexures, with three
taeniae coli and staggered rows of semilunar haustral folds between them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

from synth.geometry.centerline import Centerline, relaxed_centerline
from synth.organs.geometry import OrganGeometry
from synth.organs.tube import tube_mesh

# Rough colon path (metres) in the world frame: x to the patient's left, y anterior,
# z cranial. Cecum (start) -> ascending -> hepatic flexure -> transverse (sagging) ->
# splenic flexure -> descending -> sigmoid loop -> rectum (end).
_COLON_PATH = np.array(
    [
        [-0.07, 0.00, -0.11],
        [-0.08, 0.00, -0.03],
        [-0.08, -0.01, 0.06],
        [-0.06, 0.02, 0.12],
        [-0.02, 0.05, 0.07],
        [0.03, 0.05, 0.06],
        [0.07, 0.02, 0.13],
        [0.09, -0.01, 0.08],
        [0.09, -0.01, -0.02],
        [0.08, 0.00, -0.10],
        [0.04, 0.04, -0.13],
        [-0.01, 0.05, -0.10],
        [-0.01, 0.02, -0.16],
        [0.00, -0.01, -0.22],
    ]
)


@dataclass(frozen=True)
class ColonParams:
    """Colon shape parameters (metres unless stated)."""

    length_m: float = 1.5
    diameter_m: tuple[float, float] = (0.04, 0.06)
    cecum_diameter_m: float = 0.075
    cecum_length_m: float = 0.08
    path_jitter_m: float = 0.012
    min_bend_radius_m: float = 0.05
    haustra_spacing_m: float = 0.028
    haustra_spacing_jitter: float = 0.2
    fold_height: float = 0.35
    fold_width_m: float = 0.0025
    fold_span: float = 0.8
    haustra_bulge: float = 0.15
    taenia_depth: float = 0.14
    taenia_width_rad: float = 0.12
    taenia_twist_rad_per_m: float = 1.0
    rectum_length_m: float = 0.12
    ring_spacing_m: float = 0.0012
    segments_around: int = 96
    texture_tile_m: float = 0.32


def colon_centerline(params: ColonParams, rng: np.random.Generator) -> Centerline:
    """A smooth colon centerline of length `params.length_m` with seeded variation."""
    control = _COLON_PATH.copy()
    control[1:-1] += rng.normal(0.0, params.path_jitter_m, size=control[1:-1].shape)
    return relaxed_centerline(control, params.length_m,
                              lambda line: 1.0 / line.curvature().max() >= params.min_bend_radius_m, "colon")


@dataclass(frozen=True)
class ColonWall:
    """The random draws that fix one colon's wall; `radius` evaluates it anywhere."""

    params: ColonParams
    length: float
    diameter_knots: np.ndarray  # (12,) base diameters at evenly spaced arc lengths
    taenia_phase: float
    fold_centres: tuple[np.ndarray, ...]  # per taenia sector, fold arc lengths
    fold_heights: tuple[np.ndarray, ...]

    def radius(self, s: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Wall radius (len(s), len(theta)) in metres at arc lengths s and angles theta."""
        p, length = self.params, self.length
        knots = np.linspace(0.0, length, len(self.diameter_knots))
        base = np.interp(s, knots, self.diameter_knots) / 2.0
        cecum = np.exp(-0.5 * (s / p.cecum_length_m) ** 2)
        base = base + cecum * np.maximum(p.cecum_diameter_m / 2.0 - base, 0.0)

        n_taeniae = len(self.fold_centres)
        sector = 2.0 * np.pi / n_taeniae
        theta0 = self.taenia_phase + p.taenia_twist_rad_per_m * s  # (N,)
        rel = (theta[None, :] - theta0[:, None]) % sector  # angle inside the sector
        phi = rel / sector  # 0 and 1 at the taeniae
        sector_id = ((theta[None, :] - theta0[:, None]) // sector).astype(int) % n_taeniae
        dist_taenia = np.minimum(rel, sector - rel)
        taenia = np.exp(-0.5 * (dist_taenia / p.taenia_width_rad) ** 2)

        haustral = (s > 0.03) & (s < length - p.rectum_length_m)
        fold = np.zeros((s.size, theta.size))
        sac = np.zeros((s.size, theta.size))
        span = np.clip(np.sin(np.pi * phi), 0.0, 1.0)
        # Semilunar folds span the middle part of their sector and fade toward the taeniae.
        edge = (1.0 - p.fold_span) / 2.0
        fold_span = np.clip((np.minimum(phi, 1.0 - phi) - edge * 0.5) / max(edge, 1e-6), 0.0, 1.0)
        fold_span = fold_span**0.7 * span**0.3
        for k, (centres, heights) in enumerate(zip(self.fold_centres, self.fold_heights, strict=True)):
            j = np.clip(np.searchsorted(centres, s) - 1, 0, len(centres) - 2)
            left, right = centres[j], centres[j + 1]
            frac = np.clip((s - left) / (right - left), 0.0, 1.0)
            near_left = (s - left) < (right - s)
            d_fold = np.where(near_left, s - left, right - s)
            h_fold = np.where(near_left, heights[j], heights[j + 1])
            ridge = h_fold * np.exp(-0.5 * (d_fold / p.fold_width_m) ** 2) * haustral
            bulge = np.sin(np.pi * frac) * haustral
            in_sector = sector_id == k
            fold = np.where(in_sector, ridge[:, None] * fold_span, fold)
            sac = np.where(in_sector, bulge[:, None] * span, sac)

        radius = base[:, None] * (1.0 - p.taenia_depth * taenia)
        radius = radius * (1.0 + p.haustra_bulge * sac) * (1.0 - fold)
        # Close both ends with domes.
        cap = p.cecum_length_m * 0.5
        dist_end = np.minimum(s, length - s)
        dome = np.sqrt(np.clip(1.0 - (1.0 - np.clip(dist_end / cap, 0, 1)) ** 2, 0.0, 1.0))
        return radius * np.maximum(dome, 0.02)[:, None]


def sample_colon_wall(params: ColonParams, length: float, rng: np.random.Generator) -> ColonWall:
    """Draw the wall's random parameters (diameters, taenia phase, folds)."""
    lo, hi = params.diameter_m
    diameters = rng.uniform(lo, hi, size=12)
    n_taeniae = 3
    phase = rng.uniform(0, 2.0 * np.pi / n_taeniae)
    centres, heights = [], []
    spacing = params.haustra_spacing_m
    for _ in range(n_taeniae):
        n_folds = int(length / spacing) + 3
        gaps = spacing * (1.0 + params.haustra_spacing_jitter * rng.uniform(-1, 1, n_folds))
        centres.append(rng.uniform(0, spacing) - spacing + np.cumsum(gaps))
        heights.append(params.fold_height * rng.uniform(0.4, 1.0, n_folds))
    return ColonWall(params, length, diameters, phase, tuple(centres), tuple(heights))


def build_colon(params: ColonParams, rng: np.random.Generator) -> OrganGeometry:
    """Generate a colon mesh from `params` with the generator `rng`."""
    line = colon_centerline(params, rng)
    wall = sample_colon_wall(params, line.length, rng)
    theta = 2.0 * np.pi * np.arange(params.segments_around) / params.segments_around
    s_rings = np.linspace(0.0, line.length, int(np.ceil(line.length / params.ring_spacing_m)) + 1)
    fine_step = params.ring_spacing_m / 3.0
    s_fine = np.linspace(0.0, line.length, int(np.ceil(line.length / fine_step)) + 1)
    r_fine = wall.radius(s_fine, theta)
    pts, tan, nrm, binormal = line.interpolate(s_rings)
    rings = Centerline(s_rings, pts, tan, nrm, binormal)
    radius = wall.radius(s_rings, theta)
    mesh = tube_mesh(rings, radius, params.texture_tile_m)
    # Free radius: the smallest wall radius within 3 cm along the axis.
    window = max(int(np.ceil(0.03 / fine_step)), 1)
    clear_fine = minimum_filter1d(r_fine.min(axis=1), size=2 * window + 1, mode="nearest")
    return OrganGeometry(mesh=mesh, radius=radius, clear_radius=np.interp(s_rings, s_fine, clear_fine))
