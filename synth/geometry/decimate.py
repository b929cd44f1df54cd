"""Vertex-clustering decimation: a coarse copy of a triangle mesh for low-resolution renders.

`cluster_vertices(vertices, cell_m)` groups the vertices by the cell of a regular grid they
fall in; `decimate(vertices, faces, cell_m, attributes)` merges each group into one vertex
(the mean position and the mean of every per-vertex attribute) and keeps the faces whose three
corners land in three different groups. Used for the light control's probe render (40 x 40
pixels), where the full mesh's triangles cost more than its pixels.
"""

from __future__ import annotations

import numpy as np

PROBE_CELL_M = 0.002  # the probe meshes' cell (benchmarks/probe_lod.py measures its error and speed)
UV_CHART = 4.0  # texture coordinates are kept apart across every 1/UV_CHART (seams stay seams)


def coarse_surface(vertices: np.ndarray, normals: np.ndarray, uv: np.ndarray, faces: np.ndarray,
                   cell_m: float = PROBE_CELL_M
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A textured surface decimated for the probe: (vertices, unit normals, uv, faces, the
    source face of each face)."""
    v, f, attr, source = decimate(vertices, faces, cell_m, {"normals": normals, "uv": uv},
                          apart=np.floor(np.asarray(uv, dtype=np.float64) * UV_CHART))
    n = attr["normals"]
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return v, n.astype(np.float32), attr["uv"], f, source


def cluster_vertices(vertices: np.ndarray, cell_m: float, apart: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """(V, 3) positions (m) -> ((V,) int64 group of each vertex, number of groups): vertices in
    the same cube of side `cell_m` share a group, unless their rows of `apart` ((V, K) int, e.g.
    the texture chart) differ; groups are numbered in order of first vertex."""
    if not cell_m > 0:
        raise ValueError(f"cell_m must be positive, got {cell_m!r}")
    cells = np.floor(np.asarray(vertices, dtype=np.float64) / cell_m).astype(np.int64)
    if apart is not None:
        cells = np.concatenate([cells, np.asarray(apart, dtype=np.int64).reshape(len(cells), -1)], axis=1)
    _, first, group = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # renumber by first occurrence (stable, deterministic)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[group.ravel()], len(first)


def decimate(vertices: np.ndarray, faces: np.ndarray, cell_m: float,
             attributes: dict[str, np.ndarray] | None = None, apart: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """The mesh with its vertices merged per grid cell (module doc).

    vertices (V, 3), faces (F, 3) int, attributes: name -> (V, ...) per-vertex arrays (normals,
    uv, ...), averaged per group (callers renormalise directions); apart: see
    `cluster_vertices`. Returns (vertices (G, 3)
    float32, faces (F', 3) int32, attributes (G, ...) float32, (F',) int64 the index in `faces`
    of each kept face's source); every kept face's corners are three different groups, and a
    face kept twice (same corners) is kept once (its first source)."""
    group, n = cluster_vertices(vertices, cell_m, apart)
    counts = np.bincount(group, minlength=n).astype(np.float64)

    def mean(values: np.ndarray) -> np.ndarray:
        flat = np.asarray(values, dtype=np.float64).reshape(len(group), -1)
        sums = np.zeros((n, flat.shape[1]))
        np.add.at(sums, group, flat)
        return (sums / counts[:, None]).reshape((n, *np.shape(values)[1:])).astype(np.float32)

    out_faces = group[np.asarray(faces)]
    a, b, c = out_faces.T
    source = np.nonzero((a != b) & (b != c) & (a != c))[0]
    out_faces = out_faces[source]
    if len(out_faces):
        # the same three corners in the same winding, once: rotate each face to start at its smallest index
        rot = np.argmin(out_faces, axis=1)
        canon = np.stack([out_faces[np.arange(len(out_faces)), (rot + k) % 3] for k in range(3)], axis=1)
        _, keep = np.unique(canon, axis=0, return_index=True)
        keep = np.sort(keep)
        out_faces, source = out_faces[keep], source[keep]
    return (mean(vertices), out_faces.astype(np.int32),
            {name: mean(values) for name, values in (attributes or {}).items()}, source)
