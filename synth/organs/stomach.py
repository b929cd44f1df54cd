"""Procedural stomach seen from inside: a J-shaped sac (fundus -> body -> antrum ->
pylorus) built as a closed tube around a J-shaped centerline, with a radius profile that
is large in the fundus and body, narrows through the antrum and closes at the pylorus,
and mostly longitudinal, slightly wavy rugae, strongest toward the pylorus and along the
greater curvature.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from synth.geometry.centerline import Centerline, relaxed_centerline
from synth.organs.geometry import OrganGeometry
from synth.organs.small_intestine import dome, free_radius, limit_to_mesh
from synth.organs.tube import tube_mesh

_FWHM_PER_SIGMA = 2.0 * np.sqrt(2.0 * np.log(2.0))

# Suggested synth.trajectory.TrajectoryParams overrides for this organ: slow, wide lateral
# wander through the large volume (up to near the wall) and large, slow view swings, so
# that the camera mostly looks at the walls rather than along the axis.
TRAJECTORY_OVERRIDES: dict[str, float] = {
    "speed_median_mm_s": 6.0,
    "lateral_fraction": 1.5,
    "lateral_tau_s": 6.0,
    "yaw_pitch_std_deg": 35.0,
    "yaw_pitch_tau_s": 3.0,
    "clearance_m": 0.006,
    "end_margin_m": 0.05,
}

# J-shaped path (metres) in the world frame (x patient left, y anterior, z cranial): the
# fundus apex (start) high on the left, the body descending, the antrum curving to the
# patient's right and up to the pylorus (end).
_STOMACH_PATH = np.array(
    [
        [0.000, 0.000, 0.100],
        [0.012, 0.000, 0.050],
        [0.010, 0.000, 0.000],
        [-0.015, 0.000, -0.050],
        [-0.060, 0.000, -0.075],
        [-0.100, 0.000, -0.060],
        [-0.120, 0.000, -0.030],
    ]
)


@dataclass(frozen=True)
class StomachParams:
    """Stomach shape parameters (metres unless stated). Diameters are drawn uniformly from
    the (low, high) ranges per stomach."""

    length_m: float = 0.28  # centerline length, fundus apex to pylorus
    fundus_diameter_m: tuple[float, float] = (0.085, 0.10)
    body_diameter_m: tuple[float, float] = (0.075, 0.09)
    antrum_diameter_m: tuple[float, float] = (0.04, 0.055)
    pylorus_diameter_m: float = 0.006
    path_jitter_m: float = 0.005
    min_bend_radius_m: float = 0.05
    max_bend_ratio: float = 0.8  # largest wall radius x centerline curvature (no ring overlap)
    rugae_count: int = 22
    rugae_height_m: float = 0.005  # largest ruga height (inward), before the s/theta gains
    rugae_width_m: tuple[float, float] = (0.003, 0.005)  # thickness (full width at half height)
    rugae_wave_m: float = 0.003  # amplitude of the rugae's sideways waviness
    rugae_wavelength_m: float = 0.05
    rugae_oblique: float = 0.15  # std of the rugae's sideways drift (metres per metre)
    rugae_fundus_gain: float = 0.3  # rugae strength in the fundus relative to the antrum
    rugae_lesser_gain: float = 0.3  # strength at the lesser curvature relative to the greater
    ring_spacing_m: float = 0.0015  # along the wall surface (rings crowd at the domes)
    segments_around: int = 320
    texture_tile_m: float = 0.56


KNOT_FRACTIONS = np.array([0.0, 0.2, 0.45, 0.72, 0.9, 1.0])  # of the length: profile knots


def sample_profile(params: StomachParams, rng: np.random.Generator) -> np.ndarray:
    """Profile radii (6,) metres at KNOT_FRACTIONS: fundus, fundus/body, body, antrum,
    pyloric canal, pylorus."""
    r_f = rng.uniform(*params.fundus_diameter_m) / 2.0
    r_b = rng.uniform(*params.body_diameter_m) / 2.0
    r_a = rng.uniform(*params.antrum_diameter_m) / 2.0
    r_p = params.pylorus_diameter_m / 2.0
    return np.array([r_f, r_f, r_b, r_a, max(1.8 * r_p, 0.5 * r_a), r_p])


def profile_radius(knots: np.ndarray, length: float, s: np.ndarray) -> np.ndarray:
    """Smooth monotone-piecewise profile radius (metres) through `knots` at arc lengths s."""
    return PchipInterpolator(KNOT_FRACTIONS * length, knots)(np.clip(s, 0.0, length))


def stomach_centerline(params: StomachParams, knots: np.ndarray, rng: np.random.Generator) -> Centerline:
    """The J-shaped centerline of length `params.length_m` with seeded variation, bent
    no tighter than `min_bend_radius_m` nor than the wall allows (profile radius times
    curvature at most `max_bend_ratio`, so that neighbouring rings never cross)."""
    control = _STOMACH_PATH.copy()
    control[1:-1] += rng.normal(0.0, params.path_jitter_m, size=control[1:-1].shape)

    def accept(line: Centerline) -> bool:
        curv = line.curvature()
        ratio = np.max(curv * profile_radius(knots, line.length, line.s))
        return 1.0 / curv.max() >= params.min_bend_radius_m and ratio <= params.max_bend_ratio

    return relaxed_centerline(control, params.length_m, accept, "stomach")


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def greater_curvature_angle(line: Centerline, s: np.ndarray) -> np.ndarray:
    """Angle theta (rad, from the frame normal toward the binormal) of the greater
    curvature (the convex side of the J) at arc lengths s."""
    # Plane of the J (best fit), and its in-plane outward direction along the curve.
    centred = line.points - line.points.mean(axis=0)
    plane_n = np.linalg.svd(centred, full_matrices=False)[2][2]
    _, tan, nrm, binormal = line.interpolate(s)
    out = np.cross(tan, plane_n)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    # Orient it away from the centre of the bend at the most curved sample.
    k = int(np.argmax(line.curvature()))
    _, t_k, _, _ = line.interpolate(line.s[[max(k - 1, 0), min(k + 1, len(line.s) - 1)]])
    bend = t_k[1] - t_k[0]  # points toward the centre of the bend
    out_k = np.cross(line.tangent[k], plane_n)
    if out_k @ bend > 0:
        out = -out
    return np.arctan2(np.sum(out * binormal, axis=1), np.sum(out * nrm, axis=1))


@dataclass(frozen=True)
class StomachWall:
    """The random draws that fix one stomach's wall; `radius` evaluates it anywhere."""

    params: StomachParams
    length: float
    radius_knots: np.ndarray  # (6,) profile radii at KNOT_FRACTIONS of the length
    greater_s: np.ndarray  # (G,) arc lengths where the greater-curvature angle is tabulated
    greater_theta: np.ndarray  # (G,) unwrapped greater-curvature angle
    rugae_phase: np.ndarray  # (K,) angle from the greater curvature
    rugae_start: np.ndarray  # (K,) arc lengths
    rugae_end: np.ndarray  # (K,)
    rugae_height: np.ndarray  # (K,) metres
    rugae_width: np.ndarray  # (K,) metres (full width at half height)
    rugae_drift: np.ndarray  # (K,) sideways metres per metre
    rugae_wave_phase: np.ndarray  # (K,)

    def base_radius(self, s: np.ndarray) -> np.ndarray:
        """Profile radius (metres) without rugae or domes at arc lengths s."""
        return profile_radius(self.radius_knots, self.length, s)

    def rugae(self, s: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Inward displacement (len(s), len(theta)) metres of the rugae."""
        p, length = self.params, self.length
        base = self.base_radius(s)
        r_ref = float(np.max(self.radius_knots))
        theta_g = np.interp(s, self.greater_s, self.greater_theta)
        t = s / length
        gain_s = p.rugae_fundus_gain + (1.0 - p.rugae_fundus_gain) * _smoothstep((t - 0.2) / 0.6)
        fold = np.zeros((s.size, theta.size))
        for k in range(len(self.rugae_phase)):
            mid = 0.5 * (self.rugae_start[k] + self.rugae_end[k])
            phase = 2.0 * np.pi * s / p.rugae_wavelength_m + self.rugae_wave_phase[k]
            wave = np.sin(phase) + 0.4 * np.sin(2.2 * phase + 1.7 * self.rugae_wave_phase[k])
            side = self.rugae_drift[k] * (s - mid) + p.rugae_wave_m * wave
            centre = theta_g + self.rugae_phase[k] + side / r_ref  # (N,)
            d = base[:, None] * _wrap(theta[None, :] - centre[:, None])  # arc length, metres
            sigma = self.rugae_width[k] / _FWHM_PER_SIGMA
            ends = _smoothstep((s - self.rugae_start[k]) / 0.02) * _smoothstep((self.rugae_end[k] - s) / 0.02)
            phi = _wrap(centre - theta_g)
            gain_theta = p.rugae_lesser_gain + (1.0 - p.rugae_lesser_gain) * (0.5 + 0.5 * np.cos(phi))
            amp = self.rugae_height[k] * ends * gain_s * gain_theta  # (N,)
            fold = np.maximum(fold, amp[:, None] * np.exp(-0.5 * (d / sigma) ** 2))
        return fold

    def radius(self, s: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Wall radius (len(s), len(theta)) in metres at arc lengths s and angles theta."""
        s = np.asarray(s, dtype=float)
        theta = np.asarray(theta, dtype=float)
        base = self.base_radius(s)
        cap0, cap1 = self.radius_knots[0], self.radius_knots[-1]
        dist0, dist1 = s, self.length - s
        end = np.where(dist0 < dist1, dome(dist0, cap0), dome(dist1, cap1))
        # No rugae on the domes; never more than a third of the local radius.
        fade = _smoothstep(np.minimum(dist0 / cap0 - 0.5, (dist1 - cap1) / (2.0 * cap1)))
        fold = np.minimum(self.rugae(s, theta) * fade[:, None], base[:, None] / 3.0)
        return (base * end)[:, None] - fold * end[:, None]


def sample_stomach_wall(
    params: StomachParams, knots: np.ndarray, line: Centerline, rng: np.random.Generator
) -> StomachWall:
    """Draw the rugae of a stomach with profile `knots` around `line`."""
    length = line.length
    g_s = np.linspace(0.0, length, 64)
    g_theta = np.unwrap(greater_curvature_angle(line, g_s))
    k = params.rugae_count
    phase = 2.0 * np.pi * (np.arange(k) + rng.uniform(-0.3, 0.3, k)) / k
    # Rugae start in the fundus or body and run toward the antrum; longer ones reach the pylorus.
    start = length * rng.uniform(0.12, 0.5, k)
    end = length * rng.uniform(0.7, 0.97, k)
    return StomachWall(
        params=params,
        length=length,
        radius_knots=knots,
        greater_s=g_s,
        greater_theta=g_theta,
        rugae_phase=phase,
        rugae_start=start,
        rugae_end=end,
        rugae_height=params.rugae_height_m * rng.uniform(0.5, 1.0, k),
        rugae_width=rng.uniform(*params.rugae_width_m, k),
        rugae_drift=rng.normal(0.0, params.rugae_oblique, k),
        rugae_wave_phase=rng.uniform(0.0, 2.0 * np.pi, k),
    )


def ring_positions(s_fine: np.ndarray, r_fine: np.ndarray, spacing_m: float) -> np.ndarray:
    """Arc lengths of rings spaced `spacing_m` apart along the wall's meridian (profile
    radius r_fine at s_fine), so that domes and narrowings get as many rings as their
    surface needs. Includes both ends."""
    ds = np.diff(s_fine)
    dr = np.diff(r_fine)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(ds, dr))])
    n = max(int(np.ceil(arc[-1] / spacing_m)), 2) + 1
    return np.interp(np.linspace(0.0, arc[-1], n), arc, s_fine)


def build_stomach(params: StomachParams, rng: np.random.Generator) -> OrganGeometry:
    """Generate a stomach mesh from `params` with the generator `rng`.

    Returns the `OrganGeometry` (mesh, per-ring wall radii, free radius per ring).
    """
    knots = sample_profile(params, rng)
    line = stomach_centerline(params, knots, rng)
    wall = sample_stomach_wall(params, knots, line, rng)
    theta = 2.0 * np.pi * np.arange(params.segments_around) / params.segments_around
    s_fine = np.linspace(0.0, line.length, int(np.ceil(line.length / 0.0002)) + 1)
    r_mean = wall.radius(s_fine, np.array([0.0, np.pi / 2, np.pi, 1.5 * np.pi])).mean(axis=1)
    s_rings = ring_positions(s_fine, r_mean, params.ring_spacing_m)
    pts, tan, nrm, binormal = line.interpolate(s_rings)
    rings = Centerline(s_rings, pts, tan, nrm, binormal)
    radius = wall.radius(s_rings, theta)
    mesh = tube_mesh(rings, radius, params.texture_tile_m)
    # Free radius: the smallest wall radius nearby along the axis, and never more than the
    # distance to the wall in any direction.
    s_even = np.linspace(0.0, line.length, int(np.ceil(line.length / 0.001)) + 1)
    clear = free_radius(s_rings, s_even, wall.radius(s_even, theta), window_m=0.02)
    return OrganGeometry(mesh=mesh, radius=radius, clear_radius=limit_to_mesh(clear, mesh))
