import numpy as np
import pytest
import trimesh

from synth.organs.colon import ColonParams, build_colon


@pytest.fixture(scope="module")
def colon():
    return build_colon(ColonParams(), np.random.default_rng(0))


def test_length_and_bends(colon):
    line = colon.mesh.centerline
    assert abs(line.length - 1.5) < 0.01
    assert 1.0 / line.curvature().max() >= ColonParams().min_bend_radius_m
    # Frames are orthonormal and the normal does not twist (rotation-minimising).
    np.testing.assert_allclose(np.sum(line.tangent * line.normal, 1), 0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(line.normal, axis=1), 1, atol=1e-9)


def test_diameter_in_anatomical_range(colon):
    p = ColonParams()
    s = colon.mesh.centerline.s
    body = (s > 0.15) & (s < s[-1] - 0.15)
    r = colon.radius[body]
    # Haustral sacs bulge out, folds and taeniae pull in; the median stays in range.
    median_d = 2 * np.median(r, axis=1)
    assert p.diameter_m[0] * 0.9 < np.median(median_d) < p.diameter_m[1] * 1.1
    assert 2 * colon.radius.max() < 0.09  # cecum under 9 cm


def test_three_taeniae_and_partial_folds(colon):
    s = colon.mesh.centerline.s
    body = (s > 0.2) & (s < 1.2)
    r = colon.radius[body]
    rel = r / r.mean(axis=1, keepdims=True)
    # Folds: rings where part of the circumference is pulled in by > 15% ...
    dips = rel.min(axis=1) < 0.85
    assert dips.mean() > 0.05
    # ... but never the whole circumference (folds span part of it).
    assert (rel[dips] > 0.95).mean(axis=1).min() > 0.2
    # Three taeniae: without folds, the angular profile is dominated by harmonic 3.
    no_folds = build_colon(ColonParams(fold_height=0.0), np.random.default_rng(0)).radius[body]
    calm = no_folds / no_folds.mean(axis=1, keepdims=True)
    spectrum = np.abs(np.fft.rfft(calm - calm.mean(axis=1, keepdims=True), axis=1)).mean(axis=0)
    assert np.argmax(spectrum[1:12]) + 1 == 3


def test_mesh_normals_point_into_lumen_and_faces_agree(colon):
    mesh = colon.mesh
    line = mesh.centerline
    ring = mesh.ring >= 0
    centre = line.points[mesh.ring[ring]]
    inward = centre - mesh.vertices[ring]
    assert (np.sum(inward * mesh.normals[ring], axis=1) > 0).mean() > 0.99
    v = mesh.vertices[mesh.faces]
    face_n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    area = np.linalg.norm(face_n, axis=1)
    ok = area > 1e-12
    agree = np.sum(face_n[ok] * mesh.normals[mesh.faces[ok]].sum(1), axis=1) > 0
    assert agree.all()
    np.testing.assert_allclose(np.linalg.norm(mesh.tangents[:, :3], axis=1), 1, atol=1e-5)


def test_closed_ends(colon):
    merged = colon.mesh.to_trimesh()
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    assert merged.is_watertight


def test_seeded_and_varied():
    a = build_colon(ColonParams(), np.random.default_rng(5))
    b = build_colon(ColonParams(), np.random.default_rng(5))
    c = build_colon(ColonParams(), np.random.default_rng(6))
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    assert not np.allclose(a.radius, c.radius)


@pytest.mark.parametrize("suffix", [".ply", ".obj"])
def test_export_round_trip(colon, tmp_path, suffix):
    path = tmp_path / f"colon{suffix}"
    colon.mesh.to_trimesh().export(path)
    back = trimesh.load(path, process=False, force="mesh")
    assert len(back.faces) == len(colon.mesh.faces)
    assert np.abs(np.asarray(back.bounds) - colon.mesh.to_trimesh().bounds).max() < 1e-5
