"""Residue and debris: particles and flakes of stool and food left on the wall.

Real geometry (in the depth): each flake is a flattened, irregular blob (a 42-vertex icosphere
scaled to semi-axes size x U(0.4, 1) x `flatness` x size, turned about the wall normal, its
vertices pushed in or out by `jitter`), lying flat on the wall with `embed` of its thickness
below the surface. Flakes come in clusters (synth.artefacts.placement: `clusters_per_cm2`,
`per_cluster`, `size_m`, `spread_m`). Each flake is one of four shades of `color` (a linear
albedo of brown-olive matter; `color_jitter` spreads the shades), shaded by the endoscope
shader's ordinary lighting as a rough, dry, untextured surface (`roughness`). Flakes nearer the
camera path than their size + `clearance_m` are dropped. Drawn from
np.random.default_rng([seed, RESIDUE_STREAM]). Their pixels carry the surface label
SURFACE_RESIDUE: the Artefacts/ stream's class `residue`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from synth.artefacts.placement import far_from_path, sample_wall_clusters, unit_normals
from synth.errors import ConfigError
from synth.organs.polyps import SurfaceMesh, plane_frame
from synth.organs.tube import OrganMesh

RESIDUE_STREAM = 7_000_005  # np.random.default_rng([seed, RESIDUE_STREAM]) places the flakes
N_SHADES = 4  # the palette: `color` times these log-normal offsets (x `color_jitter`), fixed
SHADE_OFFSETS = np.array([[0.0, 0.0, 0.0], [-0.6, -0.3, -0.8], [0.5, 0.4, 0.9], [-1.2, -1.0, -0.7]])


@dataclass(frozen=True)
class ResidueParams:
    """Config section `artefacts.residue` (metres where the key says so; colours linear RGB)."""

    enabled: bool = False
    clusters_per_cm2: float = 0.05
    per_cluster: tuple[int, int] = (5, 40)
    size_m: tuple[float, float] = (0.0002, 0.0015)
    spread_m: float = 0.004
    flatness: tuple[float, float] = (0.15, 0.4)
    jitter: float = 0.25
    embed: float = 0.3
    roughness: float = 0.8
    clearance_m: float = 0.003
    end_margin_m: float = 0.02
    color: tuple[float, float, float] = (0.3, 0.16, 0.05)
    color_jitter: float = 0.5

    def __post_init__(self) -> None:
        lo, hi = self.per_cluster
        if not 1 <= lo <= hi:
            raise ConfigError(f"'artefacts.residue.per_cluster' must be 1 <= low <= high, got {self.per_cluster!r}")
        for key in ("size_m", "flatness"):
            lo, hi = getattr(self, key)
            if not 0 < lo <= hi:
                raise ConfigError(f"'artefacts.residue.{key}' must be 0 < low <= high, got {getattr(self, key)!r}")

    def palette(self) -> np.ndarray:
        """(N_SHADES, 3) linear albedos: `color` x exp(color_jitter x SHADE_OFFSETS), clipped to [0, 1]."""
        return np.clip(np.asarray(self.color) * np.exp(self.color_jitter * SHADE_OFFSETS), 0.0, 1.0)


@dataclass(frozen=True)
class Flake:
    """One flake: centre (3,) m, semi-axes (3,) m (along the wall, across it, through it), its
    turn about the wall normal (rad), the wall vertex under it, its colour index and the seed
    of its vertex jitter."""

    centre: np.ndarray
    axes: np.ndarray
    turn: float
    wall_vertex: int
    color: int
    shape_seed: int


def sample_residue(mesh: OrganMesh, params: ResidueParams, rng: np.random.Generator) -> list[Flake]:
    """The flakes of `params` on the wall of `mesh` (normals into the lumen); [] when off."""
    if not params.enabled:
        return []

    def place(vertex: np.ndarray, normal: np.ndarray, size: float, cluster: dict) -> np.ndarray:
        return vertex  # the thickness is drawn below; the centre follows it

    items = sample_wall_clusters(mesh, params.clusters_per_cm2, params.per_cluster, params.size_m,
                                 params.spread_m, params.end_margin_m, rng, place)
    normals = unit_normals(mesh)
    flakes = []
    for item in items:
        thickness = item.size * rng.uniform(*params.flatness)
        axes = np.array([item.size, item.size * rng.uniform(0.4, 1.0), thickness])
        centre = item.centre + normals[item.wall_vertex] * thickness * (1.0 - 2.0 * params.embed)
        flakes.append(Flake(centre, axes, float(rng.uniform(0, 2 * np.pi)), item.wall_vertex,
                            int(rng.integers(N_SHADES)), int(rng.integers(2**31))))
    return flakes


def flakes_clear_of_path(flakes: list[Flake], path: np.ndarray, clearance_m: float) -> list[Flake]:
    """The flakes farther than their size + `clearance_m` from every point of `path` (N, 3) m."""
    keep = far_from_path(np.array([f.centre for f in flakes]), np.array([f.axes[0] for f in flakes]), path,
                         clearance_m)
    return [f for f, k in zip(flakes, keep, strict=True) if k]


@functools.cache
def _blob() -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=1)
    return np.asarray(ico.vertices, dtype=float), np.asarray(ico.faces, dtype=np.int64)


def _vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(B, V, 3) area-weighted vertex normals of B meshes (B, V, 3) sharing `faces` (F, 3)."""
    a, b, c = (verts[:, faces[:, k]] for k in range(3))
    face_n = np.cross(b - a, c - a)  # (B, F, 3), length = 2 x area
    out = np.zeros_like(verts)
    for k in range(3):
        np.add.at(out, (slice(None), faces[:, k]), face_n)
    return out / np.maximum(np.linalg.norm(out, axis=-1, keepdims=True), 1e-20)


def residue_surfaces(flakes: list[Flake], mesh: OrganMesh, params: ResidueParams
                     ) -> list[tuple[SurfaceMesh, tuple[float, float, float]]]:
    """One surface per colour in use, with its linear albedo; [] without flakes."""
    if not flakes:
        return []
    unit, faces = _blob()
    normals = unit_normals(mesh)
    out = []
    for color in sorted({f.color for f in flakes}):
        group = [f for f in flakes if f.color == color]
        verts = np.empty((len(group), len(unit), 3))
        for i, f in enumerate(group):
            jitter = 1.0 + params.jitter * np.random.default_rng(f.shape_seed).uniform(-1.0, 1.0, len(unit))
            n = normals[f.wall_vertex]
            e1, e2 = plane_frame(n)
            c, s = np.cos(f.turn), np.sin(f.turn)
            frame = np.stack([c * e1 + s * e2, -s * e1 + c * e2, n])  # rows: along, across, through
            verts[i] = f.centre + ((unit * jitter[:, None]) * f.axes) @ frame
        vn = _vertex_normals(verts, faces)
        n_v = len(unit)
        all_faces = (faces[None] + (np.arange(len(group)) * n_v)[:, None, None]).reshape(-1, 3)
        surface = SurfaceMesh(verts.reshape(-1, 3).astype(np.float32), vn.reshape(-1, 3).astype(np.float32),
                              np.zeros((len(group) * n_v, 2), np.float32), all_faces.astype(np.int32))
        out.append((surface, tuple(float(x) for x in params.palette()[color])))
    return out
