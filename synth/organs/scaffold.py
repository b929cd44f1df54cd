"""Ex-vivo bench scene (EndoSLAM): an opened porcine organ sewn onto a white foam block.

The EndoSLAM bench recordings show cleaned porcine organs cut open and sewn onto white
high-density foam blocks (30 x 30 x 17 cm) with an L- or Z-shaped semi-cylindrical channel
(colon, small intestine) or an O-shaped semi-spherical bowl (stomach), filmed in a dark
room by a robot-held camera moving along the channel. This module builds that geometry
(no GL): the tissue lining the channel (an `OrganMesh` whose centerline is the camera
path), the visible foam surfaces, and the free radius that keeps the camera off them.

World frame: metres, +z up (gravity -z). The block's bottom face is z = 0, its top face
z = block height ("top"), centred on x = y = 0.

Channel (L, Z): the channel axis is a planar path of straight runs and 90-degree circular
bends in the top plane. Its cross-section is a half circle of radius R below the top plane,
joined to the top face by a rim fillet; the tissue lines it with a thickness, laps over the
rim onto the foam top by `overlap_m`, and carries transverse folds, longitudinal wrinkles
and low-frequency bumps as a displacement along the wall normal (toward the camera path).
The tissue just ends at its first and last ring (an open cut edge); beyond each end the bare
foam channel goes on for `channel_extension_m` and is closed by a vertical foam end wall.
The camera path runs under the axis at a depth of `path_depth` x R below the top plane;
tissue ring i is the channel's cross-section at path sample i (columns across the channel
from one lap edge to the other).

Bowl (O): a hemisphere of radius R carved into the block top, lined the same way (rugae for
the stomach). The camera path is an open arc of `bowl_arc_deg` of a horizontal circle inside
the bowl; tissue ring i is the meridian (pole to lap edge) at the azimuth of path sample i.
The tissue still covers the whole bowl: the meridians of the arc's gap are appended after
the path's rings and belong to the nearer end ring.

The foam is a heightfield grid over the block top (z = top outside the channel; under the
tissue's lap it drops by `foam_drop_m` and the faces entirely under the tissue are left
out, so it never shows through the tissue), the bare channel ends (swept profile) with
their end walls, and the block's four side faces. The tissue is an open surface: the
renderer's portal occlusion culling (made for closed tubes) does not apply to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from trimesh.triangles import closest_point

from synth.geometry.centerline import Centerline, rotation_minimizing_frames
from synth.organs.polyps import SurfaceMesh, merge_surfaces
from synth.organs.tube import OrganMesh

SHAPES = ("auto", "L", "Z", "O")

# Suggested synth.trajectory.TrajectoryParams overrides for the bench scenes: the free
# radius along the path is 3-10 mm in small-intestine channels (1.5-2.5 cm in the others),
# and the path starts and ends at the tissue's cut edges.
TRAJECTORY_OVERRIDES: dict[str, float] = {
    "clearance_m": 0.002,
    "end_margin_m": 0.03,
}
ORGAN_KINDS = ("colon", "small-intestine", "stomach")


@dataclass(frozen=True)
class ScaffoldParams:
    """Scaffold, channel, tissue relief and mesh parameters (metres unless stated).

    (low, high) tuples are ranges drawn uniformly per scaffold. Fractions of R refer to the
    channel (L, Z) or bowl (O) radius.
    """

    shape: str = "auto"  # "auto": L or Z (drawn) for colon and small intestine, O for the stomach
    block_m: tuple[float, float, float] = (0.30, 0.30, 0.17)  # foam block x, y, z size
    margin_m: float = 0.015  # least foam between the tissue's footprint and the block's sides
    layout_jitter_m: float = 0.01  # extra random inset of each channel end and run
    colon_radius_m: tuple[float, float] = (0.02, 0.035)  # channel radius R (colon; stomach in L/Z)
    small_intestine_radius_m: tuple[float, float] = (0.012, 0.02)
    bowl_radius_m: tuple[float, float] = (0.06, 0.09)  # O bowl radius R (any organ)
    bend_radius_m: tuple[float, float] = (0.055, 0.08)  # channel axis bends (L, Z)
    min_bend_ratio: float = 1.2  # bend radius >= this x the tissue's half-width (no folding)
    rim_fillet_m: float = 0.003  # radius of the rounded foam edge at the channel's rim
    overlap_m: tuple[float, float] = (0.005, 0.01)  # tissue lap onto the foam top beyond the rim
    tissue_thickness_m: float = 0.001  # tissue over the foam (channel wall and rim)
    tissue_edge_thickness_m: float = 0.0002  # at the tissue's outer (cut) edge on the foam top
    path_depth: tuple[float, float] = (0.25, 0.4)  # camera path below the top plane, fraction of R (L, Z)
    bowl_path_radius: tuple[float, float] = (0.5, 0.6)  # horizontal radius of the camera circle / R (O)
    bowl_path_depth: tuple[float, float] = (0.3, 0.4)  # camera circle below the top plane / R (O)
    bowl_arc_deg: tuple[float, float] = (270.0, 320.0)  # camera arc length (O), degrees
    colon_fold_spacing_m: tuple[float, float] = (0.02, 0.04)  # transverse folds along the path
    colon_fold_height_m: tuple[float, float] = (0.002, 0.005)
    colon_fold_width_m: float = 0.002  # Gaussian sigma along the path
    colon_fold_span: tuple[float, float] = (0.45, 0.9)  # fraction of the wall's width
    small_intestine_fold_spacing_m: tuple[float, float] = (0.004, 0.008)  # circular folds
    small_intestine_fold_height_m: tuple[float, float] = (0.001, 0.0025)
    small_intestine_fold_width_m: float = 0.0012
    small_intestine_fold_span: tuple[float, float] = (0.6, 1.0)
    fold_bow_m: float = 0.004  # largest along-path bow of a fold across its span
    rugae_spacing_m: tuple[float, float] = (0.008, 0.014)  # stomach rugae: ridge spacing
    rugae_height_m: tuple[float, float] = (0.002, 0.005)
    rugae_width_m: float = 0.002  # ridge Gaussian sigma
    rugae_wave_m: float = 0.004  # sideways waviness amplitude
    rugae_wavelength_m: tuple[float, float] = (0.03, 0.06)  # waviness wavelength along a ruga
    rugae_segment_m: float = 0.05  # typical length of a continuous ruga
    wrinkle_spacing_m: tuple[float, float] = (0.005, 0.009)  # longitudinal wrinkles, across spacing
    wrinkle_height_m: float = 0.0005
    bump_height_m: float = 0.0012  # low-frequency bumps, largest height
    bump_wavelength_m: tuple[float, float] = (0.02, 0.06)
    ring_spacing_m: float = 0.001  # L/Z: along the path; O: between meridians at the tissue's outer edge
    segments_across: int = 80  # L/Z: tissue segments from one lap edge to the other
    bowl_segments: int = 120  # O: tissue segments along a meridian, pole to lap edge
    texture_tile_m: tuple[float, float] = (0.32, 0.16)  # tissue surface per texture repeat along u, v
    channel_extension_m: float = 0.015  # bare foam channel beyond each tissue end, then a foam end wall (L, Z)
    foam_cell_m: float = 0.0015  # foam heightfield grid spacing
    foam_drop_m: float = 0.002  # foam under the tissue lap sinks this far below the top
    foam_tile_m: float = 0.08  # foam surface per foam-texture repeat
    foam_sides: bool = True  # add the block's four vertical side faces


@dataclass(frozen=True)
class Scaffold:
    """A generated bench scene.

    mesh: the tissue; mesh.centerline is the camera path, one sample per ring. Tissue
    vertex (i, j) is vertex i * (M + 1) + j for path rings i < N (the layout of
    `tube_mesh`; O appends the gap meridians after them). radius: (N, M) float32 distance
    (m) from path sample i to tissue vertex (i, j), j < M (M = segments across; the last
    column, the far lap edge, is left out as tube_mesh leaves out its seam duplicate), so
    `sample_polyps` works on it. clear_radius: (N,) float32 exact distance (m) from each
    path sample to the nearest tissue or foam triangle. foam: the foam's visible surfaces.
    shape: "L", "Z" or "O"; channel_radius: R (m); top_z: the block's top plane (m).
    """

    mesh: OrganMesh
    radius: np.ndarray
    clear_radius: np.ndarray
    foam: SurfaceMesh
    shape: str
    channel_radius: float = 0.0
    top_z: float = 0.0


# --- small helpers ----------------------------------------------------------------------


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _uniform(rng: np.random.Generator, bounds: tuple[float, float], name: str) -> float:
    lo, hi = float(bounds[0]), float(bounds[1])
    if hi < lo:
        raise ValueError(f"ex_vivo.{name} must be (low, high) with low <= high, got {bounds!r}")
    return float(rng.uniform(lo, hi))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _wave_noise(rng: np.random.Generator, p: np.ndarray, q: np.ndarray, wavelength: tuple[float, float],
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


# --- cross-section profile --------------------------------------------------------------


@dataclass(frozen=True)
class _Profile:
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


# --- relief -----------------------------------------------------------------------------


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
        env = _smoothstep((1.0 - np.abs(u)) / 0.35)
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
    env = 0.5 * (1.0 + np.tanh(1.5 * _wave_noise(rng, p, q, (0.02, 0.05))))
    return height * env * (0.5 * (1.0 + np.cos(2.0 * np.pi * (q + meander) / lam))) ** 2


def _bumps(rng: np.random.Generator, p: np.ndarray, q: np.ndarray, height: float,
           wavelength: tuple[float, float]) -> np.ndarray:
    """Low-frequency bumps (m) in (0, height)."""
    return height * 0.5 * (1.0 + np.tanh(_wave_noise(rng, p, q, wavelength, n=8)))


def _rugae(rng: np.random.Generator, x: np.ndarray, y: np.ndarray, params: ScaffoldParams) -> np.ndarray:
    """Gastric rugae (m, >= 0): wavy parallel ridges, broken into segments several cm long."""
    alpha = rng.uniform(0.0, np.pi)
    q = x * math.cos(alpha) + y * math.sin(alpha)  # across the rugae
    p = -x * math.sin(alpha) + y * math.cos(alpha)  # along them
    lam = rng.uniform(*params.rugae_spacing_m)
    lam_w = rng.uniform(*params.rugae_wavelength_m)
    wave = params.rugae_wave_m * (np.sin(2.0 * np.pi * p / lam_w + rng.uniform(0, 2 * np.pi))
                                  + 0.4 * np.sin(2.0 * np.pi * p / (0.43 * lam_w) + rng.uniform(0, 2 * np.pi)))
    drift = 0.3 * lam * _wave_noise(rng, x, y, (0.04, 0.1))
    phase = 2.0 * np.pi * (q + wave + drift) / lam
    sharp = (lam / (2.0 * np.pi * params.rugae_width_m)) ** 2
    ridge = np.exp(-sharp * (1.0 - np.cos(phase)))
    seg = params.rugae_segment_m
    env = _smoothstep((_wave_noise(rng, x, y, (0.7 * seg, 1.4 * seg)) + 0.3) / 0.8)
    lo, hi = params.rugae_height_m
    h = lo + (hi - lo) * 0.5 * (1.0 + np.tanh(_wave_noise(rng, x, y, (0.04, 0.1))))
    return h * ridge * env


def _relief(organ: str, params: ScaffoldParams, rng: np.random.Generator, along: np.ndarray, across: np.ndarray,
            across_range: tuple[float, float], length: float, lines: tuple[np.ndarray, np.ndarray],
            plane: tuple[np.ndarray, np.ndarray], fold_gain: np.ndarray | float = 1.0) -> np.ndarray:
    """The organ's wall relief (m, >= 0) on the tissue grid. along/across: surface
    coordinates (m) along the camera path and across it (folds, `across_range` the wall's
    part of `across`, `length` the path's); lines: coordinates whose first runs along the
    longitudinal wrinkles; plane: a flat unrolling of the surface (m; rugae, bumps)."""
    x, y = plane
    if organ == "stomach":
        relief = _rugae(rng, x, y, params)
        relief += 0.5 * _wrinkles(rng, lines[0], lines[1], params.wrinkle_spacing_m, params.wrinkle_height_m)
    else:
        if organ == "colon":
            spacing, height = params.colon_fold_spacing_m, params.colon_fold_height_m
            width, span = params.colon_fold_width_m, params.colon_fold_span
        else:
            spacing, height = params.small_intestine_fold_spacing_m, params.small_intestine_fold_height_m
            width, span = params.small_intestine_fold_width_m, params.small_intestine_fold_span
        relief = fold_gain * _folds(rng, along, across, across_range, length, spacing, height, width, span,
                                    params.fold_bow_m)
        relief += _wrinkles(rng, lines[0], lines[1], params.wrinkle_spacing_m, params.wrinkle_height_m)
    return relief + _bumps(rng, x, y, params.bump_height_m, params.bump_wavelength_m)


# --- channel layout (L, Z) --------------------------------------------------------------


def _sample_runs(pieces: list[tuple], spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample a planar path of ("line", start (2,), direction (2,), length) and ("arc",
    centre (2,), radius, start angle, signed sweep) pieces every ~`spacing` metres of arc
    length: s (N,), points (N, 2), unit tangents (N, 2)."""
    lengths = np.array([p[3] if p[0] == "line" else p[2] * abs(p[4]) for p in pieces])
    ends = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(ends[-1])
    s = np.linspace(0.0, total, max(int(math.ceil(total / spacing)), 2) + 1)
    pts = np.empty((len(s), 2))
    tan = np.empty((len(s), 2))
    which = np.clip(np.searchsorted(ends, s, side="right") - 1, 0, len(pieces) - 1)
    for k, piece in enumerate(pieces):
        sel = which == k
        local = s[sel] - ends[k]
        if piece[0] == "line":
            _, start, direction, _ = piece
            pts[sel] = start + local[:, None] * direction
            tan[sel] = direction
        else:
            _, centre, radius, a0, sweep = piece
            sign = math.copysign(1.0, sweep)
            ang = a0 + sign * local / radius
            pts[sel] = centre + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            tan[sel] = sign * np.stack([-np.sin(ang), np.cos(ang)], axis=1)
    return s, pts, tan


def _channel_layout(shape: str, half_width: float, params: ScaffoldParams, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The channel axis in the top plane (xy): s (N,), points (N, 2), tangents (N, 2).

    half_width: the tissue footprint's half-width (m). L: a run along +x near one side, a
    90-degree left bend, a run along +y; Z: runs along +x, +y, +x with a left then a right
    bend. Then a random symmetry of the block (mirrors, a quarter turn if square) and a
    random direction."""
    hx, hy = 0.5 * params.block_m[0], 0.5 * params.block_m[1]
    m, jit = params.margin_m, params.layout_jitter_m
    inset = m + half_width
    end = m + params.channel_extension_m  # room for the bare channel and its end wall
    j = rng.uniform(0.0, jit, 4)
    lo_bend = max(params.bend_radius_m[0], params.min_bend_ratio * half_width)
    if shape == "L":
        y0 = -hy + inset + j[0]
        x1 = hx - inset - j[1]
        x_start, y_end = -hx + end + j[2], hy - end - j[3]
        hi_bend = min(params.bend_radius_m[1], x1 - x_start - 0.02, y_end - y0 - 0.02)
        if hi_bend < lo_bend:
            raise ValueError("ex_vivo: the block is too small for an L channel of this width and bend radius")
        rb = rng.uniform(lo_bend, hi_bend)
        pieces = [
            ("line", np.array([x_start, y0]), np.array([1.0, 0.0]), x1 - rb - x_start),
            ("arc", np.array([x1 - rb, y0 + rb]), rb, -0.5 * np.pi, 0.5 * np.pi),
            ("line", np.array([x1, y0 + rb]), np.array([0.0, 1.0]), y_end - y0 - rb),
        ]
    else:
        y_lo, y_hi = -hy + inset + j[0], hy - inset - j[1]
        x_start, x_end = -hx + end + j[2], hx - end - j[3]
        hi_bend = min(params.bend_radius_m[1], 0.5 * (y_hi - y_lo - 0.01), 0.5 * (x_end - x_start - 0.04) - 0.01)
        if hi_bend < lo_bend:
            raise ValueError("ex_vivo: the block is too small for a Z channel of this width and bend radius")
        rb = rng.uniform(lo_bend, hi_bend)
        x_mid = rng.uniform(x_start + rb + 0.02, x_end - rb - 0.02)
        pieces = [
            ("line", np.array([x_start, y_lo]), np.array([1.0, 0.0]), x_mid - rb - x_start),
            ("arc", np.array([x_mid - rb, y_lo + rb]), rb, -0.5 * np.pi, 0.5 * np.pi),
            ("line", np.array([x_mid, y_lo + rb]), np.array([0.0, 1.0]), y_hi - y_lo - 2.0 * rb),
            ("arc", np.array([x_mid + rb, y_hi - rb]), rb, np.pi, -0.5 * np.pi),
            ("line", np.array([x_mid + rb, y_hi]), np.array([1.0, 0.0]), x_end - x_mid - rb),
        ]
    pieces = [p for p in pieces if p[0] == "arc" or p[3] > 1e-9]
    s, pts, tan = _sample_runs(pieces, params.ring_spacing_m)
    flip = np.where(rng.random(2) < 0.5, -1.0, 1.0)
    pts, tan = pts * flip, tan * flip
    square = abs(params.block_m[0] - params.block_m[1]) < 1e-12
    if rng.random() < 0.5 and square:
        pts, tan = pts[:, ::-1], tan[:, ::-1]
    if rng.random() < 0.5:
        pts, tan = pts[::-1].copy(), -tan[::-1]
    return s, pts, tan


def _path(s: np.ndarray, points: np.ndarray, tangents: np.ndarray) -> Centerline:
    """A horizontal camera path as a Centerline: rotation-minimising frame turned so that
    the normal is world down (-z) (for a planar horizontal curve the vertical is itself a
    rotation-minimising direction); binormal = tangent x normal."""
    normal = rotation_minimizing_frames(points, tangents)
    binormal = np.cross(tangents, normal)
    down = np.array([0.0, 0.0, -1.0])
    turn = math.atan2(float(binormal[0] @ down), float(normal[0] @ down))
    normal = _unit(math.cos(turn) * normal + math.sin(turn) * binormal)
    return Centerline(s, points, tangents, normal, np.cross(tangents, normal))


# --- meshes -----------------------------------------------------------------------------


def _grid_faces(n_i: int, n_j: int, wrap_i: bool = False) -> np.ndarray:
    """Two triangles per cell of an (n_i, n_j) vertex grid (row-major), optionally closed
    from the last row back to the first."""
    idx = np.arange(n_i * n_j).reshape(n_i, n_j)
    if wrap_i:
        idx = np.concatenate([idx, idx[:1]], axis=0)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def _orient(faces: np.ndarray, verts: np.ndarray, norms: np.ndarray) -> np.ndarray:
    """Faces counter-clockwise seen from the side their vertices' normals point to; faces
    of zero area are dropped."""
    v32 = verts.astype(np.float32).astype(np.float64)  # as stored and rendered
    p0, p1, p2 = v32[faces[:, 0]], v32[faces[:, 1]], v32[faces[:, 2]]
    face_n = np.cross(p1 - p0, p2 - p0)
    area2 = np.linalg.norm(face_n, axis=1)
    keep = area2 > 1e-15
    faces, face_n = faces[keep].copy(), face_n[keep]
    flip = np.sum(face_n * norms[faces].sum(axis=1), axis=-1) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return faces


def _surface(verts: np.ndarray, norms: np.ndarray, uv: np.ndarray, faces: np.ndarray) -> SurfaceMesh:
    faces = _orient(faces, verts, norms)
    used = np.unique(faces)
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return SurfaceMesh(verts[used].astype(np.float32), norms[used].astype(np.float32), uv[used].astype(np.float32),
                       remap[faces].astype(np.int32))


def _grid_normals(grid: np.ndarray, hint: np.ndarray, wrap_i: bool = False) -> np.ndarray:
    """Unit normals (n_i, n_j, 3) of a displaced vertex grid, on the side of `hint`."""
    if wrap_i:
        d_i = np.roll(grid, -1, axis=0) - np.roll(grid, 1, axis=0)
    else:
        d_i = np.gradient(grid, axis=0)
    d_j = np.gradient(grid, axis=1)
    n = np.cross(d_i, d_j)
    n = np.where(np.sum(n * hint, axis=-1, keepdims=True) < 0, -n, n)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.where(norm > 1e-18, n / np.maximum(norm, 1e-30), hint)


def _frame_tangents(normals: np.ndarray, du: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """(..., 4) tangents: xyz = du projected on the tangent plane, w = handedness of dv."""
    t = du - np.sum(du * normals, axis=-1, keepdims=True) * normals
    t = _unit(t)
    w = np.sign(np.sum(np.cross(normals, t) * dv, axis=-1, keepdims=True))
    w[w == 0] = 1.0
    return np.concatenate([t, w], axis=-1)


def _foam_grid(params: ScaffoldParams, top: float, inside_fn) -> SurfaceMesh:
    """The foam top as a heightfield grid: z = top, lowered by foam_drop_m where
    `inside_fn(xy (K, 2)) -> (K,) bool` (under the tissue); faces all of whose vertices are
    inside are left out (hidden under the tissue)."""
    bx, by = params.block_m[0], params.block_m[1]
    nx = max(int(math.ceil(bx / params.foam_cell_m)), 1)
    ny = max(int(math.ceil(by / params.foam_cell_m)), 1)
    gx, gy = np.meshgrid(np.linspace(-0.5 * bx, 0.5 * bx, nx + 1), np.linspace(-0.5 * by, 0.5 * by, ny + 1),
                         indexing="ij")
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    inside = inside_fn(xy)
    z = np.where(inside, top - params.foam_drop_m, top)
    verts = np.concatenate([xy, z[:, None]], axis=1)
    faces = _grid_faces(nx + 1, ny + 1)
    faces = faces[~inside[faces].all(axis=1)]
    norms = np.tile([0.0, 0.0, 1.0], (len(verts), 1))
    return _surface(verts, norms, xy / params.foam_tile_m, faces)


def _block_sides(params: ScaffoldParams) -> SurfaceMesh:
    """The block's four vertical side faces (outward normals), two triangles each."""
    hx, hy, h = 0.5 * params.block_m[0], 0.5 * params.block_m[1], params.block_m[2]
    parts = []
    for axis, sign in ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)):
        other = 1 - axis
        half = (hx, hy)
        corners = np.zeros((4, 3))
        corners[:, axis] = sign * half[axis]
        corners[:, other] = [-half[other], half[other], half[other], -half[other]]
        corners[:, 2] = [0.0, 0.0, h, h]
        normal = np.zeros(3)
        normal[axis] = sign
        uv = np.stack([corners[:, other], corners[:, 2]], axis=1) / params.foam_tile_m
        parts.append(_surface(corners, np.tile(normal, (4, 1)), uv, np.array([[0, 1, 2], [0, 2, 3]])))
    return merge_surfaces(parts)


def _end_wall(origin: np.ndarray, lateral: np.ndarray, normal: np.ndarray, prof: _Profile,
              params: ScaffoldParams) -> SurfaceMesh:
    """A vertical foam wall closing the channel at `origin` (the axis point in the top
    plane): the region between the foam's cross-section and the top plane, facing `normal`."""
    n_c = max(int(math.ceil(2.0 * prof.c_rim / params.foam_cell_m)), 2)
    c = np.linspace(-prof.c_rim, prof.c_rim, n_c + 1)
    y, z, _, _ = prof(np.abs(c))
    y = np.sign(c) * y
    n_r = max(int(math.ceil(prof.R / params.foam_cell_m)), 1)
    f = np.linspace(0.0, 1.0, n_r + 1)[:, None]
    zz = f * z[None, :]  # rows from the top plane (f = 0) down to the profile (f = 1)
    yy = np.broadcast_to(y[None, :], zz.shape)
    verts = origin + yy[..., None] * lateral + zz[..., None] * np.array([0.0, 0.0, 1.0])
    verts = verts.reshape(-1, 3)
    uv = np.stack([yy.ravel(), zz.ravel()], axis=1) / params.foam_tile_m
    faces = _grid_faces(n_r + 1, n_c + 1)
    return _surface(verts, np.tile(normal, (len(verts), 1)), uv, faces)


def _channel_extension(origin: np.ndarray, direction: np.ndarray, lateral: np.ndarray, prof: _Profile,
                       rim_width: float, params: ScaffoldParams) -> SurfaceMesh:
    """The bare foam channel beyond a tissue end: the foam's cross-section swept from
    `origin` (the axis point of the tissue's end ring, in the top plane) along `direction`
    (away from the tissue) for channel_extension_m, starting 3 mm under the tissue, with a
    flat rim strip `rim_width` wide on each side, 0.05 mm above the top face, that covers
    the edge of the heightfield's cut-out."""
    cell = params.foam_cell_m
    length = params.channel_extension_m
    under = min(0.003, 0.5 * length)
    n_t = max(int(math.ceil((length + under) / cell)), 1)
    t = np.linspace(-under, length, n_t + 1)
    c_max = prof.c_rim + rim_width
    n_c = max(int(math.ceil(2.0 * c_max / cell)), 2)
    c = np.linspace(-c_max, c_max, n_c + 1)
    y, z, ny, nz = prof(np.abs(c))
    y, ny = np.sign(c) * y, np.sign(c) * ny
    z = z + 5e-5 * _smoothstep((np.abs(c) - prof.c_rim) / cell)
    up = np.array([0.0, 0.0, 1.0])
    verts = (origin + t[:, None, None] * direction + y[None, :, None] * lateral
             + z[None, :, None] * up).reshape(-1, 3)
    norms = np.broadcast_to(ny[None, :, None] * lateral + nz[None, :, None] * up, (n_t + 1, n_c + 1, 3)).reshape(-1, 3)
    uv = np.stack(np.meshgrid(t, c, indexing="ij"), axis=-1).reshape(-1, 2) / params.foam_tile_m
    return _surface(verts, norms, uv, _grid_faces(n_t + 1, n_c + 1))


def _free_distance(points: np.ndarray, surfaces: list[tuple[np.ndarray, np.ndarray]],
                   coarse_edge_m: float = 0.01) -> np.ndarray:
    """Exact distance (m) from each of `points` (N, 3) to the nearest triangle of the
    (vertices, faces) surfaces. Triangles with edges under `coarse_edge_m` are searched
    near the nearest vertex (every triangle within reach has a vertex within the nearest
    vertex's distance plus its longest edge / sqrt 3), the others exhaustively."""
    offsets = np.cumsum([0] + [len(v) for v, _ in surfaces[:-1]])
    verts = np.concatenate([v for v, _ in surfaces]).astype(np.float64)
    faces = np.concatenate([f + o for (_, f), o in zip(surfaces, offsets, strict=True)])
    tri = verts[faces]
    edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=-1), axis=1)
    fine = edge <= coarse_edge_m
    best = np.full(len(points), np.inf)
    coarse = np.nonzero(~fine)[0]
    if len(coarse):
        pi = np.repeat(np.arange(len(points)), len(coarse))
        fi = np.tile(coarse, len(points))
        d = np.linalg.norm(closest_point(tri[fi], points[pi]) - points[pi], axis=1)
        np.minimum.at(best, pi, d)
    fine_faces = np.nonzero(fine)[0]
    if len(fine_faces):
        reach = edge[fine_faces].max() / math.sqrt(3.0) + 1e-9
        tree = cKDTree(verts)
        d1, _ = tree.query(points)
        # vertex -> fine faces (CSR)
        flat = faces[fine_faces].ravel()
        order = np.argsort(flat, kind="stable")
        face_of = np.repeat(fine_faces, 3)[order]
        starts = np.searchsorted(flat[order], np.arange(len(verts) + 1))
        pairs_p, pairs_f = [], []
        for i, cand in enumerate(tree.query_ball_point(points, d1 + reach)):
            cand = np.asarray(cand, dtype=np.int64)
            lo, hi = starts[cand], starts[cand + 1]
            counts = hi - lo
            if counts.sum() == 0:
                continue
            idx = np.repeat(lo - np.cumsum(np.r_[0, counts[:-1]]), counts) + np.arange(counts.sum())
            f = np.unique(face_of[idx])
            pairs_p.append(np.full(len(f), i))
            pairs_f.append(f)
        if pairs_p:
            pi, fi = np.concatenate(pairs_p), np.concatenate(pairs_f)
            d = np.linalg.norm(closest_point(tri[fi], points[pi]) - points[pi], axis=1)
            np.minimum.at(best, pi, d)
    return best


# --- builders ---------------------------------------------------------------------------


def _lap_terms(c_abs: np.ndarray, prof: _Profile, lap: float, params: ScaffoldParams
               ) -> tuple[np.ndarray, np.ndarray]:
    """Tissue thickness (m) and relief gain in [0, 1] by |c| (arc length from the bottom):
    full on the wall; over the fillet and the lap the relief fades out and the thickness
    thins to the edge thickness at the cut edge."""
    t = params.tissue_thickness_m + (params.tissue_edge_thickness_m - params.tissue_thickness_m) * _smoothstep(
        (c_abs - prof.c_rim) / lap)
    gain = 1.0 - _smoothstep((c_abs - prof.c1) / (prof.c_rim - prof.c1 + lap))
    return t, gain


def _channel(organ: str, shape: str, params: ScaffoldParams, rng: np.random.Generator) -> Scaffold:
    top = params.block_m[2]
    radius_range = params.small_intestine_radius_m if organ == "small-intestine" else params.colon_radius_m
    R = _uniform(rng, radius_range, "channel radius")
    lap = _uniform(rng, params.overlap_m, "overlap_m")
    depth = _uniform(rng, params.path_depth, "path_depth") * R
    prof = _Profile(R, params.rim_fillet_m)
    half_width = prof.y_rim + lap
    s, axis_xy, tan_xy = _channel_layout(shape, half_width, params, rng)
    n_rings = len(s)
    zeros = np.zeros((n_rings, 1))
    axis = np.concatenate([axis_xy, np.full((n_rings, 1), top)], axis=1)
    tangent = np.concatenate([tan_xy, zeros], axis=1)
    path = _path(s, axis - np.array([0.0, 0.0, depth]), tangent)
    lateral = path.binormal  # horizontal, perpendicular to the path
    up = np.array([0.0, 0.0, 1.0])

    m = params.segments_across
    c_max = prof.c_rim + lap
    c = np.linspace(-c_max, c_max, m + 1)
    y, z, ny, nz = prof(np.abs(c))
    sign = np.sign(c)
    y, ny = sign * y, sign * ny
    base = axis[:, None, :] + y[None, :, None] * lateral[:, None, :] + z[None, :, None] * up
    n_base = ny[None, :, None] * lateral[:, None, :] + nz[None, :, None] * up
    thick, gain = _lap_terms(np.abs(c), prof, lap, params)
    along = np.broadcast_to(s[:, None], (n_rings, m + 1))
    across = np.broadcast_to(c[None, :], (n_rings, m + 1))
    relief = _relief(organ, params, rng, along, across, (-prof.c1, prof.c1), float(s[-1]), (along, across),
                     (along, across))
    grid = base + (thick[None, :] + gain[None, :] * relief)[..., None] * n_base

    normals = _grid_normals(grid, n_base)
    tangents = _frame_tangents(normals, np.gradient(grid, axis=0), np.gradient(grid, axis=1))
    tile_u, tile_v = params.texture_tile_m
    uv = np.stack([along / tile_u, across / tile_v], axis=-1)
    verts = grid.reshape(-1, 3)
    norms = normals.reshape(-1, 3)
    faces = _orient(_grid_faces(n_rings, m + 1), verts, norms)
    mesh = OrganMesh(
        vertices=verts.astype(np.float32), normals=norms.astype(np.float32),
        tangents=tangents.reshape(-1, 4).astype(np.float32), uv=uv.reshape(-1, 2).astype(np.float32),
        faces=faces.astype(np.int32), ring=np.repeat(np.arange(n_rings), m + 1).astype(np.int32), centerline=path,
    )

    # Foam: cut out under the tissue from just beyond the fillet (so that every foam face
    # crossing the boundary lies under the flat lap) along the channel and its bare
    # extensions, whose own rim strips cover the cut's edge there.
    cell = params.foam_cell_m
    inner = prof.y_rim + 1.5 * cell
    ext = params.channel_extension_m
    tree = cKDTree(axis_xy)

    def inside(xy: np.ndarray) -> np.ndarray:
        _, i = tree.query(xy)
        rel = xy - axis_xy[i]
        s_proj = s[i] + np.sum(rel * tan_xy[i], axis=1)
        lat = np.abs(np.sum(rel * lateral[i, :2], axis=1))
        return (lat < inner) & (s_proj >= -ext) & (s_proj <= s[-1] + ext)

    rim_width = inner - prof.y_rim + 1.5 * cell
    parts = [_foam_grid(params, top, inside)]
    for origin, out, side in ((axis[0], -tangent[0], lateral[0]), (axis[-1], tangent[-1], lateral[-1])):
        parts.append(_channel_extension(origin, out, side, prof, rim_width, params))
        parts.append(_end_wall(origin + ext * out, side, -out, prof, params))
    if params.foam_sides:
        parts.append(_block_sides(params))
    return _finish(mesh, m, merge_surfaces(parts), shape, R, top)


def _bowl(organ: str, params: ScaffoldParams, rng: np.random.Generator) -> Scaffold:
    top = params.block_m[2]
    R = _uniform(rng, params.bowl_radius_m, "bowl_radius_m")
    lap = _uniform(rng, params.overlap_m, "overlap_m")
    prof = _Profile(R, params.rim_fillet_m)
    half_width = prof.y_rim + lap
    room = np.array(params.block_m[:2]) * 0.5 - params.margin_m - half_width
    if np.any(room < 0) or R + params.margin_m > top:
        raise ValueError("ex_vivo: the block is too small for a bowl of this radius")
    centre_xy = rng.uniform(-1.0, 1.0, 2) * np.minimum(room, params.layout_jitter_m)
    centre = np.array([centre_xy[0], centre_xy[1], top])
    r_path = _uniform(rng, params.bowl_path_radius, "bowl_path_radius") * R
    depth = _uniform(rng, params.bowl_path_depth, "bowl_path_depth") * R
    arc = math.radians(_uniform(rng, params.bowl_arc_deg, "bowl_arc_deg"))
    psi0 = rng.uniform(0.0, 2.0 * np.pi)

    n_mer = max(int(math.ceil(2.0 * np.pi * half_width / params.ring_spacing_m)), 8)
    d_psi = 2.0 * np.pi / n_mer
    n_rings = min(int(round(arc / d_psi)) + 1, n_mer)
    psi = psi0 + d_psi * np.arange(n_mer)
    k = np.arange(n_rings)
    s = r_path * d_psi * k
    radial_p = np.stack([np.cos(psi[:n_rings]), np.sin(psi[:n_rings]), np.zeros(n_rings)], axis=1)
    circum_p = np.stack([-np.sin(psi[:n_rings]), np.cos(psi[:n_rings]), np.zeros(n_rings)], axis=1)
    path = _path(s, centre + r_path * radial_p - np.array([0.0, 0.0, depth]), circum_p)

    m = params.bowl_segments
    c = np.linspace(0.0, prof.c_rim + lap, m + 1)
    y, z, ny, nz = prof(c)
    radial = np.stack([np.cos(psi), np.sin(psi), np.zeros(n_mer)], axis=1)[:, None, :]
    circum = np.stack([-np.sin(psi), np.cos(psi), np.zeros(n_mer)], axis=1)[:, None, :]
    up = np.array([0.0, 0.0, 1.0])
    base = centre + y[None, :, None] * radial + z[None, :, None] * up
    n_base = ny[None, :, None] * radial + nz[None, :, None] * up
    meridian = nz[None, :, None] * radial - ny[None, :, None] * up  # d(base)/dc, unit
    thick, gain = _lap_terms(c, prof, lap, params)
    # Surface coordinates: unrolled plane (azimuthal equidistant about the pole), and for
    # folds: arc along the path's circle (seam in the middle of the arc's gap) and c.
    cos_p, sin_p = np.cos(psi)[:, None], np.sin(psi)[:, None]
    x_u, y_u = c[None, :] * cos_p, c[None, :] * sin_p
    loop = r_path * 2.0 * np.pi
    k_mid = 0.5 * (n_rings + n_mer)
    along = np.repeat((r_path * d_psi * ((np.arange(n_mer) - k_mid) % n_mer))[:, None], m + 1, axis=1)
    across = np.broadcast_to(c[None, :], (n_mer, m + 1))
    # Folds are laid along the loop: fade them out at its seam and toward the pole, where the
    # meridians meet (the relief there must not depend on the meridian).
    seam = np.minimum(along, loop - along)
    fold_gain = _smoothstep(seam / 0.01) * _smoothstep(across / 0.015)
    relief = _relief(organ, params, rng, along, across, (0.0, prof.c1), loop, (x_u, y_u), (x_u, y_u), fold_gain)
    grid = base + (thick[None, :] + gain[None, :] * relief)[..., None] * n_base

    normals = _grid_normals(grid, n_base, wrap_i=True)
    pole = _unit(normals[:, 1].mean(axis=0))
    normals[:, 0] = pole
    horiz = np.where(c > 1e-12, y / np.maximum(c, 1e-12), 1.0)[None, :, None]
    du = cos_p[..., None] * meridian - sin_p[..., None] * horiz * circum
    dv = sin_p[..., None] * meridian + cos_p[..., None] * horiz * circum
    tangents = _frame_tangents(normals, du, dv)
    tile_u, tile_v = params.texture_tile_m
    uv = np.stack([x_u / tile_u, y_u / tile_v], axis=-1)
    # Ring of each meridian: its path sample, or in the arc's gap the nearer end.
    gap = np.arange(n_rings, n_mer)
    ring_of = np.concatenate([k, np.where(gap - (n_rings - 1) <= n_mer - gap, n_rings - 1, 0)])
    verts = grid.reshape(-1, 3)
    norms = normals.reshape(-1, 3)
    faces = _orient(_grid_faces(n_mer, m + 1, wrap_i=True), verts, norms)
    mesh = OrganMesh(
        vertices=verts.astype(np.float32), normals=norms.astype(np.float32),
        tangents=tangents.reshape(-1, 4).astype(np.float32), uv=uv.reshape(-1, 2).astype(np.float32),
        faces=faces.astype(np.int32), ring=np.repeat(ring_of, m + 1).astype(np.int32), centerline=path,
    )
    inner = prof.y_rim + 1.5 * params.foam_cell_m

    def inside(xy: np.ndarray) -> np.ndarray:
        return np.linalg.norm(xy - centre_xy, axis=1) < inner

    parts = [_foam_grid(params, top, inside)]
    if params.foam_sides:
        parts.append(_block_sides(params))
    return _finish(mesh, m, merge_surfaces(parts), "O", R, top)


def _finish(mesh: OrganMesh, m: int, foam: SurfaceMesh, shape: str, R: float, top: float) -> Scaffold:
    """Per-ring radii over the path rings and the exact free radius along the path."""
    line = mesh.centerline
    n_rings = len(line.s)
    rings = mesh.vertices[: n_rings * (m + 1)].reshape(n_rings, m + 1, 3)[:, :m].astype(np.float64)
    radius = np.linalg.norm(rings - line.points[:, None, :], axis=-1)
    clear = _free_distance(np.asarray(line.points, dtype=np.float64),
                           [(mesh.vertices, mesh.faces), (foam.vertices, foam.faces)])
    return Scaffold(mesh=mesh, radius=radius.astype(np.float32), clear_radius=clear.astype(np.float32),
                    foam=foam, shape=shape, channel_radius=float(R), top_z=float(top))


def resolve_shape(organ: str, shape: str, rng: np.random.Generator) -> str:
    """The scaffold shape for `organ`: "auto" draws L or Z for the colon and the small
    intestine (one draw from `rng`) and gives O for the stomach; otherwise `shape`."""
    if organ not in ORGAN_KINDS:
        raise ValueError(f"unknown organ {organ!r}; allowed: {', '.join(ORGAN_KINDS)}")
    if shape not in SHAPES:
        raise ValueError(f"unknown ex_vivo.shape {shape!r}; allowed: {', '.join(SHAPES)}")
    if shape != "auto":
        return shape
    if organ == "stomach":
        return "O"
    return "L" if rng.random() < 0.5 else "Z"


def build_scaffold(organ: str, params: ScaffoldParams, rng: np.random.Generator) -> Scaffold:
    """Generate the bench scene for `organ` ("colon", "small-intestine", "stomach") from
    `params` with the generator `rng` (deterministic for a given seed)."""
    if params.overlap_m[0] < 3.0 * params.foam_cell_m:
        # the foam cut-out's boundary faces must lie under the tissue's flat lap
        raise ValueError("ex_vivo.overlap_m must be at least 3 x ex_vivo.foam_cell_m")
    shape = resolve_shape(organ, params.shape, rng)
    if shape == "O":
        return _bowl(organ, params, rng)
    return _channel(organ, shape, params, rng)
