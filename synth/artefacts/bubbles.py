"""Bubbles: clusters of small gas bubbles in the mucus, on the wall and floating just above it.

Real geometry (so the depth, normals and flow carry them), shaded by the fragment shader's
BUBBLES block as clear films: a thin water surface that reflects the co-located LEDs (Fresnel of
water, a sharp GGX lobe: the bright spot near each bubble's centre), shows the wall through it
(the wall's own texture, slightly magnified, as a lens would) and brightens toward the rim, where
the film reflects most (grazing Fresnel) of the lit wall around it.

Placement, drawn from np.random.default_rng([seed, BUBBLE_STREAM]):
- Poisson(`clusters_per_cm2` x the wall's area) clusters, each on a wall vertex drawn with
  probability proportional to its area, away from the organ's ends (`end_margin_m`); `floating_fraction` of them float
  `float_height_m` above the wall, the others sit on it, `embed` of their diameter below its
  surface (a bubble in a mucus layer);
- per cluster U{per_cluster} bubbles, Gaussian around the cluster's vertex on its tangent plane
  (sd `spread_m`), each snapped to the nearest wall vertex, radius log-uniform in `radius_m`,
  overlapping the cluster's earlier bubbles by at most 20% of the two radii (else redrawn);
- bubbles closer than their radius + `clearance_m` to the camera path are dropped (the capsule
  would pass through them).
The surface label of their pixels is SURFACE_BUBBLE (the Artefacts/ stream's class `bubble`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from synth.artefacts.placement import far_from_path, sample_wall_clusters
from synth.errors import ConfigError
from synth.organs.polyps import SurfaceMesh
from synth.organs.tube import OrganMesh

BUBBLE_STREAM = 7_000_003  # np.random.default_rng([seed, BUBBLE_STREAM]) places the bubbles
ICO_SUBDIVISIONS, ICO_SUBDIVISIONS_FINE = 1, 2  # 80 / 320 faces per bubble
FINE_RADIUS_M = 0.001  # bubbles this large get the finer sphere (smooth rims up close)


@dataclass(frozen=True)
class BubbleParams:
    """Config section `artefacts.bubbles` (metres where the key says so)."""

    enabled: bool = False
    clusters_per_cm2: float = 0.08
    per_cluster: tuple[int, int] = (3, 25)
    radius_m: tuple[float, float] = (0.0003, 0.002)
    spread_m: float = 0.003
    embed: float = 0.3
    floating_fraction: float = 0.15
    float_height_m: tuple[float, float] = (0.0005, 0.003)
    clearance_m: float = 0.004
    end_margin_m: float = 0.02
    roughness: float = 0.1
    rim: float = 1.6
    magnification: float = 0.7

    def __post_init__(self) -> None:
        lo, hi = self.per_cluster
        if not 1 <= lo <= hi:
            raise ConfigError(f"'artefacts.bubbles.per_cluster' must be 1 <= low <= high, got {self.per_cluster!r}")
        lo, hi = self.radius_m
        if not 0 < lo <= hi:
            raise ConfigError(f"'artefacts.bubbles.radius_m' must be 0 < low <= high, got {self.radius_m!r}")
        lo, hi = self.float_height_m
        if not 0 <= lo <= hi:
            raise ConfigError("'artefacts.bubbles.float_height_m' must be 0 <= low <= high, "
                              f"got {self.float_height_m!r}")


@dataclass(frozen=True)
class Bubble:
    """One bubble: centre (3,) metres (world), radius metres, the wall vertex under it and the
    index of its cluster."""

    centre: np.ndarray
    radius: float
    wall_vertex: int
    cluster: int = 0


def sample_bubbles(mesh: OrganMesh, params: BubbleParams, rng: np.random.Generator) -> list[Bubble]:
    """The bubbles of `params` on the wall of `mesh` (normals into the lumen); [] when off."""
    if not params.enabled:
        return []

    def place(vertex: np.ndarray, normal: np.ndarray, radius: float, cluster: dict) -> np.ndarray:
        if "lift" not in cluster:  # drawn once per cluster, at its first bubble
            floating = cluster["rng"].random() < params.floating_fraction
            cluster["lift"] = cluster["rng"].uniform(*params.float_height_m) if floating else None
        lift = cluster["lift"]
        return vertex + normal * (radius * (1.0 - 2.0 * params.embed) if lift is None else lift + radius)

    items = sample_wall_clusters(mesh, params.clusters_per_cm2, params.per_cluster, params.radius_m,
                                 params.spread_m, params.end_margin_m, rng, place)
    return [Bubble(i.centre, i.size, i.wall_vertex, i.cluster) for i in items]


def clear_of_path(bubbles: list[Bubble], path: np.ndarray, clearance_m: float) -> list[Bubble]:
    """The bubbles farther than their radius + `clearance_m` from every point of `path` (N, 3)
    metres (the camera positions)."""
    keep = far_from_path(np.array([b.centre for b in bubbles]), np.array([b.radius for b in bubbles]), path,
                         clearance_m)
    return [b for b, k in zip(bubbles, keep, strict=True) if k]


@functools.cache
def _unit_sphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(ico.vertices, dtype=float), np.asarray(ico.faces, dtype=np.int64)


@dataclass(frozen=True)
class BubbleSurface:
    """The bubbles' mesh and, per vertex, the unit normal (V, 3) float32 of the wall under its bubble."""

    mesh: SurfaceMesh
    wall_normals: np.ndarray


def bubble_surface(bubbles: list[Bubble], mesh: OrganMesh, params: BubbleParams) -> BubbleSurface | None:
    """One renderable surface of every bubble (icospheres: 80 faces below FINE_RADIUS_M, 320 above),
    or None when there is none. Each vertex's uv is the wall's under it, displaced along the wall by
    `magnification` x its offset from the bubble's axis (the wall seen through the bubble,
    magnified), inverse-distance weighted over the three nearest wall vertices (the nearest one's
    where they straddle the uv seam)."""
    if not bubbles:
        return None
    from scipy.spatial import cKDTree

    tree = cKDTree(mesh.vertices)
    parts_v, parts_n, parts_uv, parts_f, parts_w, offset = [], [], [], [], [], 0
    for fine in (False, True):
        group = [b for b in bubbles if (b.radius >= FINE_RADIUS_M) == fine]
        if not group:
            continue
        unit, faces = _unit_sphere(ICO_SUBDIVISIONS_FINE if fine else ICO_SUBDIVISIONS)
        centres = np.array([b.centre for b in group])  # (B, 3)
        radii = np.array([b.radius for b in group])[:, None, None]
        wall_normals = mesh.normals[[b.wall_vertex for b in group]].astype(float)
        wall_normals /= np.linalg.norm(wall_normals, axis=1, keepdims=True)
        verts = centres[:, None, :] + radii * unit[None]  # (B, V, 3)
        along = np.einsum("vk,bk->bv", unit, wall_normals)  # (B, V) component along the wall normal
        radial = unit[None] - along[..., None] * wall_normals[:, None, :]  # offset from the bubble's axis
        bases = mesh.vertices[[b.wall_vertex for b in group]].astype(float)
        seen = bases[:, None, :] + params.magnification * radii * radial  # the wall point seen through a vertex
        dist, idx = tree.query(seen.reshape(-1, 3), k=3)
        w = 1.0 / np.maximum(dist, 1e-9)
        uvs = mesh.uv[idx].astype(float)  # (N, 3, 2)
        uv = np.einsum("nk,nkc->nc", w, uvs) / w.sum(axis=1, keepdims=True)
        seam = np.ptp(uvs, axis=1).max(axis=1) > 0.25
        uv[seam] = uvs[seam, 0]
        n_v = unit.shape[0]
        parts_f.append((faces[None] + (offset + np.arange(len(group)) * n_v)[:, None, None]).reshape(-1, 3))
        parts_v.append(verts.reshape(-1, 3))
        parts_n.append(np.broadcast_to(unit, verts.shape).reshape(-1, 3))
        parts_uv.append(uv)
        parts_w.append(np.repeat(wall_normals, n_v, axis=0))
        offset += len(group) * n_v
    surface = SurfaceMesh(np.concatenate(parts_v).astype(np.float32), np.concatenate(parts_n).astype(np.float32),
                          np.concatenate(parts_uv).astype(np.float32), np.concatenate(parts_f).astype(np.int32))
    return BubbleSurface(surface, np.concatenate(parts_w).astype(np.float32))


def bubble_shader_defines(params: BubbleParams) -> dict[str, str]:
    """The BUBBLES block's compile-time constants (empty when off)."""
    if not params.enabled:
        return {}
    return {"BUBBLES": "1", "BUBBLE_ALPHA2": repr(float(params.roughness ** 4)), "BUBBLE_RIM": repr(float(params.rim))}
