"""Procedural colon: a lumen along a smooth centerline through the flexures, with three
taeniae coli and staggered rows of semilunar haustral folds between them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

from synth.geometry.centerline import Centerline, centerline_from_control_points
from synth.organs.tube import OrganMesh, tube_mesh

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


@dataclass(frozen=True)
class Colon:
    """The generated colon: its mesh and the analytic wall description used to keep the
    camera off the wall."""

    mesh: OrganMesh
    radius: np.ndarray  # (N, M) wall radius per ring and angle, metres
    clear_radius: np.ndarray  # (N,) free radius around the centerline near each ring


def colon_centerline(params: ColonParams, rng: np.random.Generator) -> Centerline:
    """A smooth colon centerline of length `params.length_m` with seeded variation."""
    control = _COLON_PATH.copy()
    control[1:-1] += rng.normal(0.0, params.path_jitter_m, size=control[1:-1].shape)
    for _ in range(60):
        line = centerline_from_control_points(control, spacing=0.002)
        control *= params.length_m / line.length
        line = centerline_from_control_points(control, spacing=params.ring_spacing_m)
        if 1.0 / line.curvature().max() >= params.min_bend_radius_m:
            return line
        # Too tight a bend: relax the control polygon (Laplacian smoothing) and retry.
        control[1:-1] = 0.5 * control[1:-1] + 0.25 * (control[:-2] + control[2:])
    raise RuntimeError("could not build a colon centerline with the requested bend radius")


def colon_radius(
    s: np.ndarray, theta: np.ndarray, params: ColonParams, rng: np.random.Generator
) -> np.ndarray:
    """Wall radius (len(s), len(theta)) in metres at arc lengths s and angles theta."""
    length = s[-1]
    # Base diameter: smooth variation in the anatomical range, wider at the cecum.
    knots = np.linspace(0.0, length, 12)
    lo, hi = params.diameter_m
    base = np.interp(s, knots, rng.uniform(lo, hi, size=knots.size)) / 2.0
    cecum = np.exp(-0.5 * (s / params.cecum_length_m) ** 2)
    base = base + cecum * np.maximum(params.cecum_diameter_m / 2.0 - base, 0.0)

    n_taeniae = 3
    sector = 2.0 * np.pi / n_taeniae
    theta0 = rng.uniform(0, sector) + params.taenia_twist_rad_per_m * s  # (N,)
    rel = (theta[None, :] - theta0[:, None]) % sector  # angle inside the sector, [0, sector)
    phi = rel / sector  # 0 and 1 at the taeniae
    sector_id = ((theta[None, :] - theta0[:, None]) // sector).astype(int) % n_taeniae
    dist_taenia = np.minimum(rel, sector - rel)
    taenia = np.exp(-0.5 * (dist_taenia / params.taenia_width_rad) ** 2)

    haustral = (s > 0.03) & (s < length - params.rectum_length_m)
    fold = np.zeros((s.size, theta.size))
    sac = np.zeros((s.size, theta.size))
    span = np.clip(np.sin(np.pi * phi), 0.0, 1.0)
    # Semilunar folds span the middle part of their sector and fade toward the taeniae.
    edge = (1.0 - params.fold_span) / 2.0
    fold_span = np.clip((np.minimum(phi, 1.0 - phi) - edge * 0.5) / max(edge, 1e-6), 0.0, 1.0)
    fold_span = fold_span**0.7 * span**0.3
    for k in range(n_taeniae):
        spacing = params.haustra_spacing_m
        n_folds = int(length / spacing) + 3
        gaps = spacing * (1.0 + params.haustra_spacing_jitter * rng.uniform(-1, 1, n_folds))
        centres = rng.uniform(0, spacing) - spacing + np.cumsum(gaps)
        heights = params.fold_height * rng.uniform(0.4, 1.0, n_folds)
        # Distance to the nearest fold and position between folds, per ring.
        j = np.clip(np.searchsorted(centres, s) - 1, 0, n_folds - 2)
        left, right = centres[j], centres[j + 1]
        frac = np.clip((s - left) / (right - left), 0.0, 1.0)
        near_left = (s - left) < (right - s)
        d_fold = np.where(near_left, s - left, right - s)
        h_fold = np.where(near_left, heights[j], heights[j + 1])
        ridge = h_fold * np.exp(-0.5 * (d_fold / params.fold_width_m) ** 2) * haustral
        bulge = np.sin(np.pi * frac) * haustral
        in_sector = sector_id == k
        fold = np.where(in_sector, ridge[:, None] * fold_span, fold)
        sac = np.where(in_sector, bulge[:, None] * span, sac)

    radius = base[:, None] * (1.0 - params.taenia_depth * taenia)
    radius = radius * (1.0 + params.haustra_bulge * sac) * (1.0 - fold)
    # Close both ends with domes.
    cap = params.cecum_length_m * 0.5
    dist_end = np.minimum(s, length - s)
    dome = np.sqrt(np.clip(1.0 - (1.0 - np.clip(dist_end / cap, 0, 1)) ** 2, 0.0, 1.0))
    return radius * np.maximum(dome, 0.02)[:, None]


def build_colon(params: ColonParams, rng: np.random.Generator) -> Colon:
    """Generate a colon mesh from `params` with the generator `rng`."""
    line = colon_centerline(params, rng)
    theta = 2.0 * np.pi * np.arange(params.segments_around) / params.segments_around
    radius = colon_radius(line.s, theta, params, rng)
    mesh = tube_mesh(line, radius, params.texture_tile_m)
    # Free radius: the smallest wall radius within one lumen radius along the axis.
    window = max(int(np.ceil(0.03 / params.ring_spacing_m)), 1)
    clear = minimum_filter1d(radius.min(axis=1), size=2 * window + 1, mode="nearest")
    return Colon(mesh=mesh, radius=radius, clear_radius=clear)
