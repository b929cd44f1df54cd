"""Splitting surfaces into chunks and tiles for frustum and occlusion culling (pure numpy)."""

from __future__ import annotations

import numpy as np

from synth.organs.tube import OrganMesh

BACKDROP_TILE_M = 0.05  # backdrop surfaces are frustum-culled in square tiles of this size


def tile_faces(vertices: np.ndarray, faces: np.ndarray, tile_m: float) -> list[np.ndarray]:
    """Split `faces` (F, 3) into square tiles of `tile_m` metres in x and y (by each face's
    first vertex), for frustum culling; returns the non-empty tiles' face arrays."""
    xy = vertices[faces[:, 0], :2].astype(np.float64)
    cell = np.floor((xy - xy.min(axis=0)) / tile_m).astype(np.int64)
    key = cell[:, 0] * (int(cell[:, 1].max()) + 1) + cell[:, 1]
    order = np.argsort(key, kind="stable")
    _, starts = np.unique(key[order], return_index=True)
    return [faces[idx] for idx in np.split(order, starts[1:])]


def chunk_faces(mesh: OrganMesh, chunk_length_m: float) -> list[np.ndarray]:
    """Split the faces of a tube mesh into chunks of about `chunk_length_m` along the
    centerline (by the ring of each face's first vertex); returns face-index arrays."""
    ring = mesh.ring[mesh.faces].max(axis=1)  # cap fans (ring -1) join the end chunks
    s = mesh.centerline.s
    s_face = s[np.clip(ring, 0, len(s) - 1)]
    n_chunks = max(int(np.ceil(s[-1] / chunk_length_m)), 1)
    which = np.minimum((s_face / s[-1] * n_chunks).astype(int), n_chunks - 1)
    return [np.nonzero(which == k)[0] for k in range(n_chunks) if np.any(which == k)]
