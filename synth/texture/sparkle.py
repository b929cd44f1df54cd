"""Wet sparkle: a clear mucus film of small droplets whose caps mirror the capsule's LEDs.

Real wet mucosa under co-located LEDs shows dozens of small saturated glints per frame: every
convex droplet of the mucus film holds a point whose normal faces the camera, and there the
LEDs' reflection (Fresnel of water, F0 = 0.02, of a source far brighter than the lit wall)
saturates the sensor. A smooth wall holds such a point only where it faces the camera squarely.

The droplets are a shading model of the film (the surface's depth and normals stay the
tissue's): a jittered lattice of cubic cells of side `cell_m` in the rest (undeformed) world
frame; a cell holds a droplet with probability fill x 2u (u uniform per block of 4 x 4 x 4
cells: droplets cluster), a ball of radius a ~ U[0.5, 1] x radius_m at a uniform position
inside the cell (the ball inside it). Where the ball cuts the wall, the footprint disc (radius
rho = sqrt(a^2 - h^2), h the centre's height over the wall) is a spherical cap of radius
R = rho / (sin(contact_angle_deg) x U[0.5, 1]); the film is clear, so the cap's normal shapes
the specular lobe only (the diffuse light comes from the tissue under it), a GGX lobe of
roughness `roughness` scaled by `gain`, widened by the
normal's spread over the pixel (specular anti-aliasing: alpha^2 += (pixel size / R)^2,
Kaplanyan et al. 2016) so that a glint smaller than a pixel keeps its energy instead of
flickering between pixels. The fragment shader (synth/render/shaders/endoscope.frag, block
WET_SPARKLE) evaluates one cell per fragment with the PCG3D hash (Jarzynski and Olano 2020),
seeded per sequence; `droplet_field` below is its NumPy twin, used by the tests.

Expected droplets per unit wall area, for a stationary point process of centres with
intensity fill / cell^3 cut by a plane: 2 fill E[a] / cell^3 (a ball cuts the plane when its
centre lies within a of it). With cell = CELL_RATIO x radius_m and E[a] = 0.75 radius_m this
gives fill = density x cell^3 / (1.5 radius_m), which must be <= MAX_FILL (0.5, as clusters
double it at most).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from synth.errors import ConfigError

CELL_RATIO = 2.2  # cell side / largest droplet radius: the ball fits with room to move
MIN_RADIUS_FRACTION = 0.5  # droplet radii are uniform in [0.5, 1] x radius_m
MAX_FILL = 0.5  # clusters scale a cell's fill by up to 2


@dataclass(frozen=True)
class SparkleParams:
    """enabled; density_per_cm2: droplets per cm^2 of wall (> 0); radius_mm: largest droplet
    ball radius (mm, > 0); contact_angle_deg: the caps' contact angle (degrees, (0, 90]);
    roughness: the film's GGX roughness (perceptual, alpha = roughness^2, (0, 1]);
    gain: factor on the caps' specular term over the wall's (texture.specular), > 0 (calibrated
    against the real frames' glints, not a physical constant); seed: offset of the hash (the sequence seed is added)."""

    enabled: bool = False
    density_per_cm2: float = 8.5
    radius_mm: float = 0.9
    contact_angle_deg: float = 75.0
    roughness: float = 0.15
    gain: float = 30.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.density_per_cm2 > 0:
            raise ConfigError(f"'sparkle.density_per_cm2' must be positive, got {self.density_per_cm2!r}")
        if not self.radius_mm > 0:
            raise ConfigError(f"'sparkle.radius_mm' must be positive, got {self.radius_mm!r}")
        if not 0 < self.contact_angle_deg <= 90:
            raise ConfigError(f"'sparkle.contact_angle_deg' must be in (0, 90], got {self.contact_angle_deg!r}")
        if not 0 < self.roughness <= 1:
            raise ConfigError(f"'sparkle.roughness' must be in (0, 1], got {self.roughness!r}")
        if not self.gain > 0:
            raise ConfigError(f"'sparkle.gain' must be positive, got {self.gain!r}")
        if self.fill > MAX_FILL:
            top = max_density_per_cm2(self.radius_mm)
            raise ConfigError(
                f"'sparkle.density_per_cm2' {self.density_per_cm2!r} is more than droplets of radius_mm "
                f"{self.radius_mm!r} can pack: at most {top:.4g} per cm^2 (smaller droplets pack more)")

    @property
    def radius_m(self) -> float:
        return self.radius_mm * 1e-3

    @property
    def cell_m(self) -> float:
        """Side of one lattice cell (m)."""
        return CELL_RATIO * self.radius_m

    @property
    def fill(self) -> float:
        """Probability that a cell holds a droplet."""
        mean_radius = 0.5 * (1.0 + MIN_RADIUS_FRACTION) * self.radius_m
        return self.density_per_cm2 * 1e4 * self.cell_m ** 3 / (2.0 * mean_radius)


def max_density_per_cm2(radius_mm: float) -> float:
    """The largest density (per cm^2) the lattice holds for droplets of `radius_mm`."""
    r = radius_mm * 1e-3
    return MAX_FILL * 2.0 * 0.5 * (1.0 + MIN_RADIUS_FRACTION) * r / (CELL_RATIO * r) ** 3 / 1e4


def shader_defines(params: SparkleParams, sequence_seed: int) -> dict[str, str]:
    """The WET_SPARKLE block's compile-time constants (empty when disabled)."""
    if not params.enabled:
        return {}
    return {
        "WET_SPARKLE": "1",
        "DROPLET_CELL": repr(float(params.cell_m)),
        "DROPLET_FILL": repr(float(params.fill)),
        "DROPLET_RADIUS": repr(float(params.radius_m)),
        "DROPLET_SIN_CONTACT": repr(float(math.sin(math.radians(params.contact_angle_deg)))),
        "DROPLET_ALPHA2": repr(float(params.roughness ** 4)),
        "DROPLET_GAIN": repr(float(params.gain)),
        "DROPLET_SEED": f"{(int(params.seed) + int(sequence_seed)) % (1 << 32)}u",
    }


def pcg3d(v: np.ndarray) -> np.ndarray:
    """PCG3D hash of (..., 3) uint32 -> (..., 3) uint32 (wrapping arithmetic, as in GLSL)."""
    v = np.asarray(v, np.uint32).copy()
    with np.errstate(over="ignore"):
        v = v * np.uint32(1664525) + np.uint32(1013904223)
        for _ in range(2):
            v[..., 0] += v[..., 1] * v[..., 2]
            v[..., 1] += v[..., 2] * v[..., 0]
            v[..., 2] += v[..., 0] * v[..., 1]
            if _ == 0:
                v ^= v >> np.uint32(16)
    return v


CLUSTER_BLOCK = 4  # cells per side of a cluster block
CLUSTER_SALT = 0x85EBCA6B
CELL_SALT = 0x9E3779B9


def _uniform24(h: np.ndarray) -> np.ndarray:
    """uint32 hash -> float in [0, 1) with 24 bits (exact in float32, as in the shader)."""
    return (h >> np.uint32(8)).astype(np.float64) / 16777216.0


def _cell_droplets(params: SparkleParams, points: np.ndarray, seed: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For rest-frame points (..., 3): (their cell holds a droplet (...,) bool, its centre
    (..., 3) m, its radius (...,) m, its contact factor (...,) in [0.5, 1])."""
    s = params.cell_m
    cell = np.floor(points / s).astype(np.int64)
    key = cell.astype(np.uint32) ^ np.uint32(seed)  # two's complement, as GLSL's uvec3(ivec3)
    block = np.floor(points / (CLUSTER_BLOCK * s)).astype(np.int64).astype(np.uint32) ^ np.uint32(seed ^ CLUSTER_SALT)
    h1 = _uniform24(pcg3d(key))
    cluster = 2.0 * _uniform24(pcg3d(block)[..., 0])
    has = h1[..., 0] < params.fill * cluster
    h2 = _uniform24(pcg3d(key ^ np.uint32(CELL_SALT)))
    radius = params.radius_m * (MIN_RADIUS_FRACTION + (1.0 - MIN_RADIUS_FRACTION) * h1[..., 1])
    centre = cell * s + radius[..., None] + h2 * (s - 2.0 * radius[..., None])
    return has, centre, radius, 0.5 + 0.5 * h1[..., 2]


def droplet_field(params: SparkleParams, points: np.ndarray, normals: np.ndarray, sequence_seed: int = 0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """NumPy twin of the shader's droplet lookup (float64 here, float32 there).

    points: (N, 3) rest-frame wall points (m); normals: (N, 3) unit wall normals.
    Returns (inside (N,) bool, the film's normal (N, 3): the cap's inside a droplet, else the
    wall's)."""
    points = np.asarray(points, np.float64)
    normals = np.asarray(normals, np.float64)
    seed = (int(params.seed) + int(sequence_seed)) % (1 << 32)
    has, centre, radius, contact = _cell_droplets(params, points, seed)
    rel = points - centre
    h = np.sum(rel * normals, axis=-1)
    rho2 = radius ** 2 - h ** 2
    d_t = rel - h[:, None] * normals
    q2 = np.sum(d_t * d_t, axis=-1)
    inside = has & (rho2 > 0) & (q2 < rho2)
    sin_c = math.sin(math.radians(params.contact_angle_deg)) * contact
    big_r = np.sqrt(np.maximum(rho2, 0.0)) / sin_c
    big_r = np.where(big_r > 0, big_r, 1.0)
    n_drop = d_t / big_r[:, None] + normals * np.sqrt(np.maximum(1.0 - q2 / big_r ** 2, 0.0))[:, None]
    n_drop /= np.linalg.norm(n_drop, axis=-1, keepdims=True)
    return inside, np.where(inside[:, None], n_drop, normals)
