"""Ex-vivo bench scaffold (synth.organs.scaffold) and the foam texture (synth.texture.foam)."""

import dataclasses
import typing

import numpy as np
import pytest
from scipy.spatial import cKDTree

from synth.organs.polyps import PolypParams, sample_polyps
from synth.organs.scaffold import Scaffold, ScaffoldParams, build_scaffold, resolve_shape
from synth.texture.foam import (
    FOAM_HEIGHT_SCALE_M,
    FOAM_ROUGHNESS,
    make_foam_material,
    make_foam_texture,
)
from synth.trajectory import TrajectoryParams, min_wall_distance, sample_trajectory

CASES = [("colon", "L", 0), ("colon", "Z", 1), ("small-intestine", "L", 2), ("small-intestine", "Z", 3),
         ("stomach", "O", 4)]
PARAMS = ScaffoldParams()


@pytest.fixture(scope="module")
def scaffolds() -> dict[tuple[str, str], Scaffold]:
    return {(organ, shape): build_scaffold(organ, dataclasses.replace(PARAMS, shape=shape), np.random.default_rng(seed))
            for organ, shape, seed in CASES}


@pytest.fixture(params=[(o, s) for o, s, _ in CASES], ids=[f"{o}-{s}" for o, s, _ in CASES])
def scaffold(request, scaffolds) -> Scaffold:
    return scaffolds[request.param]


def _surface_vertices(sc: Scaffold) -> np.ndarray:
    return np.concatenate([sc.mesh.vertices, sc.foam.vertices]).astype(np.float64)


def _segments(sc: Scaffold) -> int:
    return PARAMS.bowl_segments if sc.shape == "O" else PARAMS.segments_across


# --- structure --------------------------------------------------------------------------


def test_shapes_and_dtypes(scaffold):
    mesh, n = scaffold.mesh, len(scaffold.mesh.centerline.s)
    v = len(mesh.vertices)
    for name, cols in (("vertices", 3), ("normals", 3), ("tangents", 4), ("uv", 2)):
        arr = getattr(mesh, name)
        assert arr.dtype == np.float32 and arr.shape == (v, cols), name
        assert np.all(np.isfinite(arr)), name
    assert mesh.faces.dtype == np.int32 and mesh.faces.shape[1] == 3
    assert mesh.ring.dtype == np.int32 and mesh.ring.shape == (v,)
    assert mesh.faces.min() >= 0 and mesh.faces.max() < v
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-4)
    assert np.allclose(np.linalg.norm(mesh.tangents[:, :3], axis=1), 1.0, atol=1e-4)
    assert set(np.unique(mesh.tangents[:, 3])) <= {-1.0, 1.0}
    assert scaffold.radius.dtype == np.float32 and scaffold.radius.shape == (n, _segments(scaffold))
    assert scaffold.clear_radius.dtype == np.float32 and scaffold.clear_radius.shape == (n,)
    foam = scaffold.foam
    assert foam.vertices.dtype == np.float32 and foam.normals.dtype == np.float32 and foam.uv.dtype == np.float32
    assert foam.faces.dtype == np.int32 and foam.faces.max() < len(foam.vertices)
    assert np.allclose(np.linalg.norm(foam.normals, axis=1), 1.0, atol=1e-4)
    # Triangle budgets.
    assert len(foam.faces) <= 150_000
    assert len(mesh.faces) <= 250_000


def test_each_shape_builds(scaffolds):
    assert {sc.shape for sc in scaffolds.values()} == {"L", "Z", "O"}
    for (_, shape), sc in scaffolds.items():
        assert sc.shape == shape


def test_auto_shape():
    colon = {resolve_shape("colon", "auto", np.random.default_rng(seed)) for seed in range(20)}
    assert colon == {"L", "Z"}
    assert {resolve_shape("small-intestine", "auto", np.random.default_rng(s)) for s in range(20)} == {"L", "Z"}
    assert resolve_shape("stomach", "auto", np.random.default_rng(0)) == "O"
    assert resolve_shape("colon", "O", np.random.default_rng(0)) == "O"
    assert build_scaffold("stomach", PARAMS, np.random.default_rng(0)).shape == "O"


def test_deterministic():
    a = build_scaffold("colon", PARAMS, np.random.default_rng(7))
    b = build_scaffold("colon", PARAMS, np.random.default_rng(7))
    for name in ("vertices", "normals", "tangents", "uv", "faces", "ring"):
        assert np.array_equal(getattr(a.mesh, name), getattr(b.mesh, name)), name
    assert np.array_equal(a.mesh.centerline.points, b.mesh.centerline.points)
    assert np.array_equal(a.radius, b.radius) and np.array_equal(a.clear_radius, b.clear_radius)
    for name in ("vertices", "normals", "uv", "faces"):
        assert np.array_equal(getattr(a.foam, name), getattr(b.foam, name)), name
    c = build_scaffold("colon", dataclasses.replace(PARAMS, shape=a.shape), np.random.default_rng(8))
    assert c.mesh.vertices.shape != a.mesh.vertices.shape or not np.array_equal(c.mesh.vertices, a.mesh.vertices)


def test_rings_valid(scaffold):
    mesh = scaffold.mesh
    n = len(mesh.centerline.s)
    m = _segments(scaffold)
    assert mesh.ring.min() >= 0 and mesh.ring.max() < n
    assert np.array_equal(mesh.ring[: n * (m + 1)], np.repeat(np.arange(n), m + 1))
    face_ring = mesh.ring[mesh.faces].max(axis=1)
    assert face_ring.min() >= 0 and face_ring.max() < n
    # radius is the distance from each path sample to its ring's vertices (tube_mesh layout).
    grid = mesh.vertices[: n * (m + 1)].reshape(n, m + 1, 3)[:, :m].astype(np.float64)
    expect = np.linalg.norm(grid - mesh.centerline.points[:, None], axis=-1)
    assert np.allclose(scaffold.radius, expect, atol=1e-6)


def test_config_compatible_fields():
    allowed = {float, int, str, bool, tuple[float, float], tuple[float, float, float]}
    hints = typing.get_type_hints(ScaffoldParams)
    for f in dataclasses.fields(ScaffoldParams):
        assert hints[f.name] in allowed, f.name
    assert PARAMS.shape == "auto" and PARAMS.block_m == (0.30, 0.30, 0.17)


def test_invalid_parameters():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="shape"):
        build_scaffold("colon", dataclasses.replace(PARAMS, shape="S"), rng)
    with pytest.raises(ValueError, match="organ"):
        build_scaffold("liver", PARAMS, rng)
    with pytest.raises(ValueError, match="overlap_m"):
        build_scaffold("colon", dataclasses.replace(PARAMS, overlap_m=(0.001, 0.002)), rng)
    with pytest.raises(ValueError, match="too small"):
        build_scaffold("colon", dataclasses.replace(PARAMS, shape="Z", block_m=(0.12, 0.12, 0.17)), rng)


# --- geometry ---------------------------------------------------------------------------


def test_path_inside_block_below_top(scaffold):
    bx, by, bz = PARAMS.block_m
    line = scaffold.mesh.centerline
    pts = line.points
    assert np.all(np.abs(pts[:, 0]) < 0.5 * bx - PARAMS.margin_m)
    assert np.all(np.abs(pts[:, 1]) < 0.5 * by - PARAMS.margin_m)
    assert np.all(pts[:, 2] < bz - 1e-3) and np.all(pts[:, 2] > 0.0)
    assert scaffold.top_z == pytest.approx(bz)
    # A consistent, horizontal frame: unit, orthogonal, normal pointing down, s = arc length.
    assert np.allclose(np.linalg.norm(line.tangent, axis=1), 1.0)
    assert np.allclose(np.sum(line.tangent * line.normal, axis=1), 0.0, atol=1e-9)
    assert np.allclose(np.cross(line.tangent, line.normal), line.binormal, atol=1e-9)
    assert np.allclose(line.normal, [0.0, 0.0, -1.0], atol=1e-9)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.allclose(np.diff(line.s), seg, rtol=1e-3)
    assert 0.0002 <= np.median(seg) <= 0.0015  # O: meridians 0.6 mm apart at the rim, closer at the path
    if scaffold.shape == "O":
        centre = pts.mean(axis=0)
        r = np.linalg.norm((pts - centre)[:, :2], axis=1)
        arc = np.degrees(line.length / r.mean())
        assert 270.0 <= arc <= 320.0 + 1.0


def test_footprint_fits_block(scaffold):
    bx, by, bz = PARAMS.block_m
    tissue = scaffold.mesh.vertices
    assert np.all(np.abs(tissue[:, 0]) <= 0.5 * bx - PARAMS.margin_m + 1e-4)
    assert np.all(np.abs(tissue[:, 1]) <= 0.5 * by - PARAMS.margin_m + 1e-4)
    assert tissue[:, 2].min() > 0.0 and tissue[:, 2].max() < bz + 0.01
    foam = scaffold.foam.vertices
    assert np.all(np.abs(foam[:, 0]) <= 0.5 * bx + 1e-6) and np.all(np.abs(foam[:, 1]) <= 0.5 * by + 1e-6)
    assert foam[:, 2].min() >= -1e-6 and foam[:, 2].max() <= bz + 1e-4
    # The tissue laps onto the top face, and below it lines a channel of about radius R.
    assert tissue[:, 2].max() > bz
    depth = bz - tissue[:, 2].min()
    assert 0.8 * scaffold.channel_radius < depth <= scaffold.channel_radius + 1e-3
    radius_range = {"colon": PARAMS.colon_radius_m, "small-intestine": PARAMS.small_intestine_radius_m}
    if scaffold.shape == "O":
        lo, hi = PARAMS.bowl_radius_m
    else:
        organ = "small-intestine" if scaffold.channel_radius < PARAMS.colon_radius_m[0] else "colon"
        lo, hi = radius_range[organ]
    assert lo <= scaffold.channel_radius <= hi


def test_clear_radius_is_free(scaffold):
    clear = scaffold.clear_radius.astype(np.float64)
    assert np.all(clear > 0.002)
    dist, _ = cKDTree(_surface_vertices(scaffold)).query(scaffold.mesh.centerline.points)
    assert np.all(dist >= clear - 1e-6)
    # ... and it is the distance to the surface, not a loose bound (vertices are ~1.5 mm apart).
    assert np.all(dist - clear < 0.002)


def test_trajectory_keeps_clearance(scaffold):
    params = TrajectoryParams(clearance_m=0.004, end_margin_m=0.03)
    traj = sample_trajectory(scaffold.mesh.centerline, scaffold.clear_radius, 120, 10.0, params,
                             np.random.default_rng(0))
    dist = min_wall_distance(_surface_vertices(scaffold), traj.poses[:, :3, 3])
    assert dist.min() >= 0.5 * params.clearance_m  # as for the in-vivo organs (jitter, interpolation)


def test_normals_face_path(scaffold):
    mesh = scaffold.mesh
    v = mesh.vertices.astype(np.float64)
    to_path = mesh.centerline.points[mesh.ring] - v
    dots = np.sum(mesh.normals * to_path, axis=1)
    below = v[:, 2] < scaffold.top_z - 0.001  # inside the channel / bowl
    assert below.mean() > 0.5
    assert np.mean(dots[below] > 0) > 0.97
    # The lap on the foam top faces up.
    lap = v[:, 2] > scaffold.top_z
    assert np.mean(mesh.normals[lap, 2] > 0.5) > 0.97


def test_faces_counter_clockwise_from_normal_side(scaffold):
    for verts, norms, faces in ((scaffold.mesh.vertices, scaffold.mesh.normals, scaffold.mesh.faces),
                                (scaffold.foam.vertices, scaffold.foam.normals, scaffold.foam.faces)):
        p = verts[faces].astype(np.float64)
        face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        assert np.all(np.sum(face_n * norms[faces].sum(axis=1), axis=1) > 0)


def test_foam_top_and_uv(scaffold):
    foam = scaffold.foam
    level = np.abs(foam.vertices[:, 2] - scaffold.top_z) < 1e-5
    top = level & (foam.normals[:, 2] > 0.99)  # the heightfield (not the tops of the walls and sides)
    assert top.mean() > 0.5 and top.sum() > 0.95 * level.sum()
    # uv in metres / foam_tile_m: the mapping keeps edge lengths (apart from the few faces that
    # step down under the tissue's lap).
    a, b = foam.faces[:, 0], foam.faces[:, 1]
    ratio = (np.linalg.norm(foam.uv[a] - foam.uv[b], axis=1) * PARAMS.foam_tile_m
             / np.linalg.norm(foam.vertices[a] - foam.vertices[b], axis=1))
    assert np.mean(np.abs(ratio - 1.0) < 0.02) > 0.95
    # The foam top has the channel cut out (nothing at full height over the channel axis).
    path_xy = scaffold.mesh.centerline.points[:, :2]
    near, _ = cKDTree(foam.vertices[top, :2]).query(path_xy)
    assert near.min() > 0.5 * scaffold.channel_radius * (0.5 if scaffold.shape == "O" else 1.0)


def _circle_centre(xy: np.ndarray) -> np.ndarray:
    """Least-squares centre of points on a circle, (2,)."""
    a = np.c_[2.0 * xy, np.ones(len(xy))]
    sol, *_ = np.linalg.lstsq(a, np.sum(xy * xy, axis=1), rcond=None)
    return sol[:2]


def test_foam_hidden_under_tissue(scaffold):
    """No foam surface inside the channel (or bowl) that the tissue lines, and under the tissue's
    lap on the top face the foam stays at or below the top plane (the tissue lies above it)."""
    line = scaffold.mesh.centerline
    tri = scaffold.foam.vertices[scaffold.foam.faces].astype(np.float64)
    w = np.random.default_rng(0).dirichlet([1.0, 1.0, 1.0], size=(len(tri), 3))
    pts = np.einsum("fkv,fvd->fkd", w, tri).reshape(-1, 3)
    tissue = scaffold.mesh.vertices.astype(np.float64)
    if scaffold.shape == "O":
        centre = _circle_centre(line.points[:, :2])
        lateral = np.linalg.norm(pts[:, :2] - centre, axis=1)
        along_ok = np.ones(len(pts), bool)
        half_width = np.linalg.norm(tissue[:, :2] - centre, axis=1).max()
    else:
        _, i = cKDTree(line.points[:, :2]).query(pts[:, :2])
        rel = pts[:, :2] - line.points[i, :2]
        s_proj = line.s[i] + np.sum(rel * line.tangent[i, :2], axis=1)
        lateral = np.abs(np.sum(rel * line.binormal[i, :2], axis=1))
        # (the bare channel beyond each end starts 3 mm under the tissue)
        along_ok = (s_proj > 0.0035) & (s_proj < line.length - 0.0035)
        n, m = len(line.s), _segments(scaffold)
        edge = tissue[: n * (m + 1)].reshape(n, m + 1, 3)[:, [0, -1]]
        half_width = np.linalg.norm((edge - line.points[:, None])[..., :2], axis=-1).min()
    assert not np.any(along_ok & (lateral < scaffold.channel_radius))
    under_lap = along_ok & (lateral < half_width - 0.002)
    assert under_lap.sum() > 100
    assert pts[under_lap, 2].max() <= scaffold.top_z + 1e-6
    assert tissue[:, 2].max() > scaffold.top_z + PARAMS.tissue_edge_thickness_m * 0.5


def test_uv_in_metres(scaffold):
    mesh = scaffold.mesh
    if scaffold.shape == "O":
        return
    n, m = len(mesh.centerline.s), _segments(scaffold)
    u = mesh.uv[:, 0].reshape(n, m + 1)
    assert np.allclose(u[:, 0] * PARAMS.texture_tile_m[0], mesh.centerline.s, atol=1e-5)


def test_polyps_can_be_placed(scaffolds):
    sc = scaffolds[("colon", "L")]
    polyps = sample_polyps(sc.mesh, sc.radius, PolypParams(count=4, end_margin_m=0.03), np.random.default_rng(0))
    assert len(polyps) == 4
    verts = sc.mesh.vertices.astype(np.float64)
    for p in polyps:
        assert np.min(np.linalg.norm(verts - p.base, axis=1)) < 1e-6


def test_build_is_fast():
    import time

    start = time.perf_counter()
    build_scaffold("colon", dataclasses.replace(PARAMS, shape="L"), np.random.default_rng(11))
    assert time.perf_counter() - start < 6.0  # about 0.4 s on an idle core


# --- foam texture -----------------------------------------------------------------------


def test_foam_texture():
    tex = make_foam_texture(np.random.default_rng(0), size_px=256)
    assert tex.shape == (256, 256, 4) and tex.dtype == np.uint8
    rgb = tex[..., :3].astype(float)
    assert rgb.mean() > 200
    assert np.mean(rgb.mean(axis=-1) > 180) > 0.9
    assert np.all(np.abs(rgb[..., 0] - rgb[..., 2]) < 40)  # white, not coloured
    alpha = tex[..., 3]
    assert alpha.min() == 0 and alpha.max() == 255 and alpha.mean() > 150  # mostly surface, some pores
    assert np.array_equal(tex, make_foam_texture(np.random.default_rng(0), size_px=256))
    # Tileable: the jump across the wrap is like any step between neighbouring texels.
    a = tex[..., 3].astype(float)
    inner = np.abs(np.diff(a, axis=1)).mean()
    wrap = np.abs(a[:, 0] - a[:, -1]).mean()
    assert wrap < 2.0 * inner


def test_foam_material():
    mat = make_foam_material(np.random.default_rng(1), size_px=64)
    assert mat.rgba.shape == (64, 64, 4)
    assert mat.roughness == FOAM_ROUGHNESS >= 0.7
    assert mat.height_scale_m == FOAM_HEIGHT_SCALE_M and 0 < FOAM_HEIGHT_SCALE_M < 0.002


# --- crumpled micro-folds -------------------------------------------------------------------


def test_crumple_is_a_bounded_crest_network():
    from synth.organs.scaffold.relief import crumple

    t = np.arange(0.0, 0.08, 0.0002)
    p, q = np.meshgrid(t, t, indexing="ij")
    h = crumple(np.random.default_rng(0), p, q, 0.001, (0.006, 0.014), 2.0)
    assert h.min() >= 0.0 and h.max() <= 0.001
    assert h.max() > 0.8 * 0.001  # crests reach the set height
    # crests are narrow lines: few points near the top, most in the valleys between them
    assert np.mean(h > 0.5 * 0.001) < 0.35 and np.mean(h < 0.2 * h.max()) > 0.3
    # about a quarter of the wavelength between crests: count crossings of half height per metre
    row = h[200] > 0.5 * h[200].max()
    crossings = np.count_nonzero(np.diff(row.astype(int)) == 1) / 0.08
    assert 1 / 0.014 < crossings < 4 / 0.006
    np.testing.assert_array_equal(h, crumple(np.random.default_rng(0), p, q, 0.001, (0.006, 0.014), 2.0))


def test_crumpled_tissue_is_rougher_and_the_foam_unchanged():
    flat = dataclasses.replace(PARAMS, shape="L", crumple_height_m=0.0)
    a = build_scaffold("colon", flat, np.random.default_rng(3))
    b = build_scaffold("colon", dataclasses.replace(flat, crumple_height_m=0.0012), np.random.default_rng(3))
    assert a.mesh.vertices.shape == b.mesh.vertices.shape
    moved = np.linalg.norm(b.mesh.vertices.astype(np.float64) - a.mesh.vertices, axis=1)
    assert moved.max() <= 0.0012 + 1e-6 and np.percentile(moved, 90) > 3e-4  # crests; valleys barely move
    for name in ("vertices", "faces"):
        assert np.array_equal(getattr(a.foam, name), getattr(b.foam, name)), name

    def normal_turn(sc: Scaffold) -> float:  # mean angle between neighbouring normals along a ring
        m = PARAMS.segments_across + 1
        n = sc.mesh.normals[: (len(sc.mesh.normals) // m) * m].reshape(-1, m, 3).astype(np.float64)
        return float(np.degrees(np.arccos(np.clip(np.sum(n[:, 1:] * n[:, :-1], axis=-1), -1, 1))).mean())

    assert normal_turn(b) > 2.0 * normal_turn(a)
