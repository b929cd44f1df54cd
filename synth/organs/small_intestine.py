"""Procedural small intestine: a rendered segment of tortuous, loopy bowel with dense
plicae circulares (Kerckring folds) that span part of the circumference.

The centerline is a seeded self-avoiding meander inside a box (bends tighter than the
colon's, never passing closer than `min_separation_m` to itself); the wall is a pure
function `SmallIntestineWall.radius(s, theta)` so that it can be tested analytically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d
from scipy.spatial import cKDTree

from synth.geometry.centerline import Centerline, centerline_from_control_points
from synth.organs.geometry import OrganGeometry
from synth.organs.tube import OrganMesh, tube_mesh

_FWHM_PER_SIGMA = 2.0 * np.sqrt(2.0 * np.log(2.0))  # Gaussian full width at half maximum / sigma

# Suggested synth.trajectory.TrajectoryParams overrides for this organ: the colon's motion
# model, with more view wander in the tight bends and shorter end margins.
TRAJECTORY_OVERRIDES: dict[str, float] = {
    "lateral_fraction": 0.5,
    "yaw_pitch_std_deg": 15.0,
    "clearance_m": 0.004,
    "end_margin_m": 0.05,
}


@dataclass(frozen=True)
class SmallIntestineParams:
    """Small-intestine shape parameters (metres unless stated).

    A rendered segment (`length_m`), not the whole ~6 m bowel. Tuples given as
    (proximal, distal) vary linearly along the segment: plicae are densest and tallest
    proximally (jejunum) and sparser distally (ileum).
    """

    length_m: float = 0.8
    diameter_m: tuple[float, float] = (0.025, 0.04)
    box_m: tuple[float, float, float] = (0.22, 0.16, 0.22)  # region the loops stay in
    bend_radius_m: float = 0.05  # typical bend radius of the meander
    bend_tau_m: float = 0.05  # correlation length of the meander's curvature along the bowel
    min_bend_radius_m: float = 0.025
    min_separation_m: float = 0.07  # closest approach of parts far apart along the bowel
    fold_spacing_m: tuple[float, float] = (0.005, 0.009)  # (proximal, distal)
    fold_spacing_jitter: float = 0.25  # relative, uniform +-
    fold_height: tuple[float, float] = (0.32, 0.22)  # fraction of the radius, (proximal, distal)
    fold_width_m: float = 0.003  # fold thickness (full width at half height along the axis)
    fold_span: tuple[float, float] = (0.5, 0.67)  # fraction of the circumference, uniform range
    fold_wave_m: float = 0.0015  # axial waviness of each fold around the circumference
    ring_spacing_m: float = 0.0006
    segments_around: int = 72
    texture_tile_m: float = 0.2


def separation_window_m(min_separation_m: float) -> float:
    """Arc-length window within which parts of a centerline are not separation-checked:
    the arc of a U-turn whose two legs are exactly `min_separation_m` apart."""
    return 0.5 * np.pi * min_separation_m


def self_separation(line: Centerline, window_m: float, search_m: float) -> float:
    """Smallest distance (metres) between centerline samples more than `window_m` apart in
    arc length, or inf if no such pair is closer than `search_m`."""
    pairs = cKDTree(line.points).query_pairs(search_m, output_type="ndarray")
    if len(pairs) == 0:
        return float(np.inf)
    far = np.abs(line.s[pairs[:, 0]] - line.s[pairs[:, 1]]) > window_m
    if not far.any():
        return float(np.inf)
    p = pairs[far]
    return float(np.linalg.norm(line.points[p[:, 0]] - line.points[p[:, 1]], axis=1).min())


def _meander(params: SmallIntestineParams, rng: np.random.Generator, step: float = 0.002) -> np.ndarray:
    """Points (K, 3) every `step` metres along a seeded, mostly self-avoiding meander
    (the caller checks the separation).

    The curve is integrated from its curvature vector: a smooth random process in the
    plane normal to the tangent (typical bend radius `bend_radius_m`, correlation length
    `bend_tau_m`) plus steering away from the box walls and from earlier parts of the
    curve, its magnitude capped below 1 / `min_bend_radius_m`.
    """
    n = int(np.ceil(params.length_m * 1.02 / step)) + 1
    half = 0.5 * np.asarray(params.box_m)
    k_max = 0.75 / params.min_bend_radius_m
    k_typ = 1.0 / params.bend_radius_m
    window = separation_window_m(params.min_separation_m)
    skip = int(np.ceil(window / step))
    reach = 2.0 * params.min_separation_m  # start steering away from old parts within this
    a = np.exp(-step / params.bend_tau_m)
    pos = np.empty((n, 3))
    pos[0] = rng.uniform(-0.3, 0.3, 3) * half
    tangent = rng.standard_normal(3)
    tangent /= np.linalg.norm(tangent)
    helper = np.array([0.0, 0.0, 1.0]) if abs(tangent[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.cross(tangent, helper)
    normal /= np.linalg.norm(normal)
    k_rand = rng.standard_normal(2) * k_typ
    b = np.exp(-step / 0.01)
    applied = np.zeros(3)
    margin = 0.35 * params.min_separation_m + 0.5 * params.diameter_m[1]
    for i in range(1, n):
        k_rand = a * k_rand + np.sqrt(1.0 - a * a) * k_typ * rng.standard_normal(2)
        binormal = np.cross(tangent, normal)
        steer = k_rand[0] * normal + k_rand[1] * binormal
        p = pos[i - 1]
        # Box walls: push back toward the inside when within `margin` of a face.
        depth = np.clip((np.abs(p) - (half - margin)) / margin, 0.0, None)
        push = -np.sign(p) * depth**2 * 4.0 * k_max
        # Earlier parts of the curve (far in arc length): push away, stronger when closer.
        if i > skip:
            old = pos[: i - skip]
            diff = p - old
            dist = np.linalg.norm(diff, axis=1)
            near = dist < reach
            if near.any():
                w = ((reach - dist[near]) / (reach - 0.5 * params.min_separation_m)) ** 2
                push = push + 4.0 * k_max * (w[:, None] * diff[near] / dist[near, None]).sum(axis=0)
        steer = steer + push
        # Low-pass the curvature vector (no curvature jumps), keep it normal to the tangent.
        applied = b * applied + (1.0 - b) * steer
        applied -= (applied @ tangent) * tangent
        steer = applied.copy()
        mag = np.linalg.norm(steer)
        if mag > k_max:
            steer *= k_max / mag
        tangent = tangent + step * steer
        tangent /= np.linalg.norm(tangent)
        normal -= (normal @ tangent) * tangent
        normal /= np.linalg.norm(normal)
        pos[i] = p + step * tangent
    return pos


def small_intestine_centerline(params: SmallIntestineParams, rng: np.random.Generator) -> Centerline:
    """A tortuous centerline of length `params.length_m` whose bend radius is at least
    `min_bend_radius_m` and which never comes closer than `min_separation_m` to itself
    (parts more than `separation_window_m` apart along it)."""
    window = separation_window_m(params.min_separation_m)
    for _ in range(50):
        control = _meander(params, rng)[::2].copy()  # every 4 mm
        for _ in range(20):
            line = centerline_from_control_points(control, spacing=0.002)
            control *= params.length_m / line.length
            line = centerline_from_control_points(control, spacing=0.002)
            if self_separation(line, window, params.min_separation_m) < params.min_separation_m:
                break  # draw a new meander
            if 1.0 / line.curvature().max() >= params.min_bend_radius_m:
                return line
            # Too tight a bend: relax the control polygon (Laplacian smoothing) and retry.
            control[1:-1] = 0.5 * control[1:-1] + 0.25 * (control[:-2] + control[2:])
    raise RuntimeError("could not build a small-intestine centerline with the requested constraints")


def dome(dist_end: np.ndarray, cap: np.ndarray | float) -> np.ndarray:
    """Radius factor in [0.02, 1] of a hemispherical end: 1 beyond `cap` metres from the end."""
    x = np.clip(dist_end / cap, 0.0, 1.0)
    return np.maximum(np.sqrt(np.clip(1.0 - (1.0 - x) ** 2, 0.0, 1.0)), 0.02)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class SmallIntestineWall:
    """The random draws that fix one bowel segment's wall; `radius` evaluates it anywhere."""

    params: SmallIntestineParams
    length: float
    diameter_knots: np.ndarray  # (K,) base diameters at evenly spaced arc lengths
    fold_centres: np.ndarray  # (F,) arc lengths, increasing
    fold_heights: np.ndarray  # (F,) fraction of the radius
    fold_phases: np.ndarray  # (F,) angle (rad) of the middle of each fold's span
    fold_spans: np.ndarray  # (F,) fraction of the circumference
    wave_phases: np.ndarray  # (F,) phase of each fold's axial waviness

    def base_radius(self, s: np.ndarray) -> np.ndarray:
        """Radius (metres) without folds or domes at arc lengths s."""
        knots = np.linspace(0.0, self.length, len(self.diameter_knots))
        return np.interp(s, knots, self.diameter_knots) / 2.0

    def fold_depth(self, s: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Fractional inward displacement (len(s), len(theta)) of the plicae."""
        p = self.params
        sigma = p.fold_width_m / _FWHM_PER_SIGMA
        centres = self.fold_centres
        j = np.searchsorted(centres, s)
        fold = np.zeros((s.size, theta.size))
        for off in (-2, -1, 0, 1):
            k = np.clip(j + off, 0, len(centres) - 1)
            ph = self.wave_phases[k][:, None]
            wave = p.fold_wave_m * (np.sin(theta[None, :] + ph) + 0.5 * np.sin(3.0 * theta[None, :] + 2.3 * ph))
            d = s[:, None] - centres[k][:, None] - wave
            profile = np.exp(-0.5 * (d / sigma) ** 2)
            d_theta = np.abs((theta[None, :] - self.fold_phases[k][:, None] + np.pi) % (2 * np.pi) - np.pi)
            half = np.pi * self.fold_spans[k][:, None]
            # Full height over the middle of the span, tapering to nothing at its ends.
            window = _smoothstep((half - d_theta) / (0.45 * half))
            fold = np.maximum(fold, self.fold_heights[k][:, None] * profile * window)
        return fold

    def radius(self, s: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Wall radius (len(s), len(theta)) in metres at arc lengths s and angles theta."""
        s = np.asarray(s, dtype=float)
        theta = np.asarray(theta, dtype=float)
        base = self.base_radius(s)
        # Hemispherical blind ends, with no folds inside them.
        cap0, cap1 = self.base_radius(np.array([0.0, self.length]))
        dist0, dist1 = s, self.length - s
        end = np.where(dist0 < dist1, dome(dist0, cap0), dome(dist1, cap1))
        no_folds = _smoothstep(np.minimum((dist0 - cap0) / cap0, (dist1 - cap1) / cap1))
        fold = self.fold_depth(s, theta) * no_folds[:, None]
        return (base * end)[:, None] * (1.0 - fold)


def sample_small_intestine_wall(
    params: SmallIntestineParams, length: float, rng: np.random.Generator
) -> SmallIntestineWall:
    """Draw the wall's random parameters (diameters, plicae positions, heights, spans)."""
    lo, hi = params.diameter_m
    n_knots = max(int(np.ceil(length / 0.1)) + 1, 2)
    diameters = rng.uniform(lo, hi, size=n_knots)
    centres = [rng.uniform(0.0, params.fold_spacing_m[0])]
    while centres[-1] < length:
        frac = centres[-1] / length
        spacing = (1.0 - frac) * params.fold_spacing_m[0] + frac * params.fold_spacing_m[1]
        centres.append(centres[-1] + spacing * (1.0 + params.fold_spacing_jitter * rng.uniform(-1, 1)))
    c = np.asarray(centres)
    frac = np.clip(c / length, 0.0, 1.0)
    height = (1.0 - frac) * params.fold_height[0] + frac * params.fold_height[1]
    n = len(c)
    return SmallIntestineWall(
        params=params,
        length=length,
        diameter_knots=diameters,
        fold_centres=c,
        fold_heights=height * rng.uniform(0.6, 1.0, n),
        fold_phases=rng.uniform(0.0, 2.0 * np.pi, n),
        fold_spans=rng.uniform(params.fold_span[0], params.fold_span[1], n),
        wave_phases=rng.uniform(0.0, 2.0 * np.pi, n),
    )


def free_radius(
    s_rings: np.ndarray, s_fine: np.ndarray, r_fine: np.ndarray, window_m: float
) -> np.ndarray:
    """Free radius (metres) at `s_rings`: the smallest wall radius of `r_fine`
    (len(s_fine), M) within +-`window_m` along the axis (s_fine evenly spaced)."""
    step = s_fine[1] - s_fine[0]
    half = max(int(np.ceil(window_m / step)), 1)
    clear = minimum_filter1d(r_fine.min(axis=1), size=2 * half + 1, mode="nearest")
    return np.interp(s_rings, s_fine, clear)


def limit_to_mesh(clear: np.ndarray, mesh: OrganMesh) -> np.ndarray:
    """`clear` (per ring, metres) capped by each ring centre's distance to the nearest wall
    vertex less half the ring's longest edge (a bound on the distance to the surface), so
    that it holds in every direction (domed ends, other loops), never below 0."""
    line = mesh.centerline
    n_rings = len(line.s)
    grid = mesh.vertices[mesh.ring >= 0].reshape(n_rings, -1, 3)
    edge = np.linalg.norm(np.diff(grid, axis=1), axis=-1).max(axis=1)
    dist, _ = cKDTree(mesh.vertices).query(line.points)
    return np.maximum(np.minimum(clear, dist - 0.5 * edge), 0.0)


def build_small_intestine(params: SmallIntestineParams, rng: np.random.Generator) -> OrganGeometry:
    """Generate a small-intestine segment mesh from `params` with the generator `rng`.

    Returns the `OrganGeometry` (mesh, per-ring wall radii, free radius per ring).
    """
    line = small_intestine_centerline(params, rng)
    wall = sample_small_intestine_wall(params, line.length, rng)
    theta = 2.0 * np.pi * np.arange(params.segments_around) / params.segments_around
    s_rings = np.linspace(0.0, line.length, int(np.ceil(line.length / params.ring_spacing_m)) + 1)
    pts, tan, nrm, binormal = line.interpolate(s_rings)
    rings = Centerline(s_rings, pts, tan, nrm, binormal)
    radius = wall.radius(s_rings, theta)
    mesh = tube_mesh(rings, radius, params.texture_tile_m)
    s_fine = np.linspace(0.0, line.length, int(np.ceil(line.length / (params.ring_spacing_m / 3.0))) + 1)
    clear = free_radius(s_rings, s_fine, wall.radius(s_fine, theta), window_m=0.02)
    return OrganGeometry(mesh=mesh, radius=radius, clear_radius=limit_to_mesh(clear, mesh))
