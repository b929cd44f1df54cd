"""Clusters of small things on an organ's wall (bubbles, residue flakes): where they go.

Poisson(`clusters_per_cm2` x the wall's area) clusters, each seeded on a wall vertex drawn with
probability proportional to its area, away from the organ's ends (`end_margin_m`); per cluster
U{per_cluster} items, Gaussian around the seed vertex on its tangent plane (sd `spread_m`), each
snapped to the nearest wall vertex, size log-uniform in `size_m`; an item that comes nearer than
0.8 x the two sizes to an earlier item of its cluster is redrawn (up to 4 x the count of tries).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from synth.organs.polyps import plane_frame
from synth.organs.tube import OrganMesh


@dataclass(frozen=True)
class WallItem:
    """One placed item: centre (3,) m, size (radius) m, the wall vertex under it, its cluster."""

    centre: np.ndarray
    size: float
    wall_vertex: int
    cluster: int


def vertex_areas(mesh: OrganMesh) -> np.ndarray:
    """(V,) m^2: a third of the area of every face around each vertex."""
    v = mesh.vertices.astype(float)
    f = mesh.faces
    face_area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return np.bincount(f.ravel(), weights=np.repeat(face_area / 3.0, 3), minlength=len(v))


def unit_normals(mesh: OrganMesh) -> np.ndarray:
    """(V, 3) float64 unit vertex normals (into the lumen)."""
    n = mesh.normals.astype(float)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def wall_candidates(mesh: OrganMesh, end_margin_m: float) -> np.ndarray:
    """Indices of the wall vertices farther than `end_margin_m` (along the centerline) from the
    organ's ends (cap centres excluded)."""
    line = mesh.centerline
    s = np.where(mesh.ring >= 0, line.s[np.clip(mesh.ring, 0, None)], -1.0)
    return np.nonzero((mesh.ring >= 0) & (s > end_margin_m) & (s < line.s[-1] - end_margin_m))[0]


def far_from_path(points: np.ndarray, reach: np.ndarray, path: np.ndarray, clearance_m: float) -> np.ndarray:
    """(N,) bool: whether each of N items, given by its points (N, 3) or (N, K, 3) m and its reach
    (N,) m (its radius), keeps more than reach + `clearance_m` from every point of `path` (M, 3)."""
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=float)
    if not len(points):
        return np.zeros(0, bool)
    dist, _ = cKDTree(np.asarray(path, dtype=float)).query(points.reshape(-1, 3))
    nearest = dist.reshape(points.shape[:-1])
    nearest = nearest.min(axis=1) if nearest.ndim == 2 else nearest
    return nearest > np.asarray(reach, dtype=float) + clearance_m


def sample_wall_clusters(mesh: OrganMesh, clusters_per_cm2: float, per_cluster: tuple[int, int],
                         size_m: tuple[float, float], spread_m: float, end_margin_m: float,
                         rng: np.random.Generator,
                         place: Callable[[np.ndarray, np.ndarray, float, dict], np.ndarray]) -> list[WallItem]:
    """The items on the wall of `mesh`. `place(vertex_position, unit_normal, size, cluster_state)`
    gives an item's centre; `cluster_state` is a dict per cluster that `place` may fill on its
    first call (e.g. whether the cluster floats); it is drawn from nothing but `rng` in order."""
    from scipy.spatial import cKDTree

    candidates = wall_candidates(mesh, end_margin_m)
    if not len(candidates):
        return []
    area = vertex_areas(mesh)[candidates]
    tree = cKDTree(mesh.vertices)
    normals = unit_normals(mesh)
    log_size = np.log(np.asarray(size_m, dtype=float))
    items: list[WallItem] = []
    for k in range(int(rng.poisson(clusters_per_cm2 * 1e4 * float(area.sum())))):
        seed_vertex = int(rng.choice(candidates, p=area / area.sum()))
        base = mesh.vertices[seed_vertex].astype(float)
        e1, e2 = plane_frame(normals[seed_vertex])
        state: dict = {"rng": rng}
        count = int(rng.integers(per_cluster[0], per_cluster[1] + 1))
        cluster: list[WallItem] = []
        for _try in range(4 * count):
            if len(cluster) == count:
                break
            offset = rng.normal(0.0, spread_m, 2)
            size = float(np.exp(rng.uniform(*log_size)))
            _, v = tree.query(base + offset[0] * e1 + offset[1] * e2)
            centre = place(mesh.vertices[v].astype(float), normals[v], size, state)
            if all(np.linalg.norm(centre - b.centre) > 0.8 * (size + b.size) for b in cluster):
                cluster.append(WallItem(centre, size, int(v), k))
        items += cluster
    return items
