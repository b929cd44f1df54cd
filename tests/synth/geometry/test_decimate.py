"""synth.geometry.decimate: vertex clustering on known meshes."""

from __future__ import annotations

import numpy as np
import pytest

from synth.geometry.decimate import cluster_vertices, coarse_surface, decimate


def grid(n: int, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An n x n vertex grid in the z = 0 plane (vertices, uv, faces)."""
    j, i = np.mgrid[0:n, 0:n]
    vertices = np.stack([i.ravel() * step, j.ravel() * step, np.zeros(n * n)], axis=1)
    uv = np.stack([i.ravel() / (n - 1), j.ravel() / (n - 1)], axis=1)
    q = (j[:-1, :-1] * n + i[:-1, :-1]).ravel()
    faces = np.concatenate([np.stack([q, q + 1, q + n + 1], 1), np.stack([q, q + n + 1, q + n], 1)])
    return vertices, uv, faces


def test_a_cell_smaller_than_the_spacing_keeps_the_mesh():
    v, uv, f = grid(6, 0.01)
    out_v, out_f, attr, source = decimate(v, f, 0.001, {"uv": uv})
    assert np.allclose(out_v, v) and np.array_equal(out_f, f) and np.array_equal(source, np.arange(len(f)))
    assert np.allclose(attr["uv"], uv)


def test_clusters_merge_to_their_mean_and_drop_degenerate_faces():
    v, uv, f = grid(9, 0.001)  # 8 x 8 mm
    group, n = cluster_vertices(v + 1e-6, 0.004)
    assert n == 9  # cells [0, 4), [4, 8), [8, 12) mm in x and y
    out_v, out_f, attr, source = decimate(v + 1e-6, f, 0.004, {"uv": uv})
    assert len(out_v) == 9 and 0 < len(out_f) < len(f)
    for g in range(n):
        assert np.allclose(out_v[g], (v + 1e-6)[group == g].mean(axis=0), atol=1e-7)
    assert np.all(out_f[:, 0] != out_f[:, 1]) and np.all(out_f[:, 1] != out_f[:, 2])
    assert np.array_equal(group[f[source]], out_f)  # each kept face is its source face's groups
    canon = {tuple(np.roll(t, -int(np.argmin(t)))) for t in out_f.tolist()}
    assert len(canon) == len(out_f)  # no face twice
    normals = np.cross(out_v[out_f[:, 1]] - out_v[out_f[:, 0]], out_v[out_f[:, 2]] - out_v[out_f[:, 0]])
    assert np.all(normals[:, 2] > 0)  # the winding is kept (the grid faces +z)


def test_texture_seams_stay_apart():
    v, uv, f = grid(9, 0.001)
    uv = uv * 0.1  # one texture chart (charts are 1/4 wide) ...
    uv[v[:, 0] > 0.0045, 0] += 0.5  # ... but for a seam in the middle of the one cell
    assert cluster_vertices(v, 0.01)[1] == 1
    out_v, _, out_uv, out_f, _ = coarse_surface(v, np.tile([0.0, 0.0, 1.0], (len(v), 1)), uv, f, 0.01)
    assert len(out_v) == 2  # one merged vertex on each side of the seam


def test_bad_cell_is_refused():
    with pytest.raises(ValueError, match="positive"):
        cluster_vertices(np.zeros((3, 3)), 0.0)
