"""Small intestine, stomach and their texture families."""

import dataclasses
import hashlib

import cv2
import numpy as np
import pytest
import trimesh

from synth.organs.colon import ColonParams, build_colon
from synth.organs.small_intestine import TRAJECTORY_OVERRIDES as SI_TRAJECTORY
from synth.organs.small_intestine import (
    SmallIntestineParams,
    build_small_intestine,
    sample_small_intestine_wall,
    self_separation,
    separation_window_m,
)
from synth.organs.stomach import TRAJECTORY_OVERRIDES as STOMACH_TRAJECTORY
from synth.organs.stomach import (
    StomachParams,
    build_stomach,
    greater_curvature_angle,
    profile_radius,
    sample_profile,
    sample_stomach_wall,
    stomach_centerline,
)
from synth.texture.families import FamilyRelief, family_defaults, family_params, gastric_areas
from synth.texture.mucosa import MucosaParams, make_mucosa
from synth.trajectory import TrajectoryParams, min_wall_distance, sample_trajectory

# sha256 of the colon texture (albedo, height, height scale) for MucosaParams(128 x 256) and
# default_rng(0), computed with make_mucosa before the texture families were added.
COLON_TEXTURE_SHA256 = "4f4190218554ff8ffc92a593f67ec49c798221363e02961228ef71180f0aabdb"


@pytest.fixture(scope="module")
def bowel():
    return build_small_intestine(SmallIntestineParams(), np.random.default_rng(0))


@pytest.fixture(scope="module")
def stomach():
    return build_stomach(StomachParams(), np.random.default_rng(0))


@pytest.fixture(scope="module")
def organs(bowel, stomach):
    return {"small-intestine": bowel, "stomach": stomach}


@pytest.fixture(scope="module")
def surfaces(organs):
    """Trimesh surfaces (their proximity trees are cached) per organ."""
    return {name: organ.mesh.to_trimesh() for name, organ in organs.items()}


# --- shared mesh properties -------------------------------------------------------------


@pytest.mark.parametrize("name", ["small-intestine", "stomach"])
def test_mesh_closed_inward_and_within_budget(organs, name):
    organ = organs[name]
    mesh = organ.mesh
    assert len(mesh.faces) <= 250_000
    assert organ.radius.shape == (len(mesh.centerline.s), organ.radius.shape[1])
    assert organ.clear_radius.shape == mesh.centerline.s.shape
    merged = mesh.to_trimesh()
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    assert merged.is_watertight
    ring = mesh.ring >= 0
    inward = mesh.centerline.points[mesh.ring[ring]] - mesh.vertices[ring]
    assert (np.sum(inward * mesh.normals[ring], axis=1) > 0).mean() > 0.99
    v = mesh.vertices[mesh.faces]
    face_n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    ok = np.linalg.norm(face_n, axis=1) > 1e-12
    assert (np.sum(face_n[ok] * mesh.normals[mesh.faces[ok]].sum(1), axis=1) > 0).all()
    np.testing.assert_allclose(np.linalg.norm(mesh.tangents[:, :3], axis=1), 1, atol=1e-5)


@pytest.mark.parametrize("name", ["small-intestine", "stomach"])
def test_clear_radius_is_free(organs, surfaces, name):
    organ = organs[name]
    line = organ.mesh.centerline
    # Never more than the smallest wall radius of its own ring ...
    assert (organ.clear_radius <= organ.radius.min(axis=1) + 1e-9).all()
    # ... nor than the distance to the surface from the ring centre, in any direction.
    _, dist, _ = trimesh.proximity.closest_point(surfaces[name], line.points[::25])
    assert (organ.clear_radius[::25] <= dist + 1e-6).all()
    # And not needlessly small: most of the lumen is free away from the ends.
    body = (line.s > 0.05) & (line.s < line.length - 0.05)
    assert np.median(organ.clear_radius[body] / organ.radius[body].mean(axis=1)) > 0.5


@pytest.mark.parametrize("build, params", [(build_small_intestine, SmallIntestineParams()),
                                           (build_stomach, StomachParams())])
def test_seeded_and_varied(build, params):
    a = build(params, np.random.default_rng(5))
    b = build(params, np.random.default_rng(5))
    c = build(params, np.random.default_rng(6))
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.radius, b.radius)
    np.testing.assert_array_equal(a.clear_radius, b.clear_radius)
    assert not np.allclose(a.mesh.centerline.points[:100], c.mesh.centerline.points[:100])


@pytest.mark.parametrize("name, overrides", [("small-intestine", SI_TRAJECTORY), ("stomach", STOMACH_TRAJECTORY)])
def test_long_trajectory_stays_off_the_wall(organs, surfaces, name, overrides):
    organ = organs[name]
    p = TrajectoryParams(**overrides)
    line = organ.mesh.centerline
    traj = sample_trajectory(line, organ.clear_radius, 2000, 3.0, p, np.random.default_rng(4))
    pos = traj.poses[:, :3, 3]
    assert min_wall_distance(organ.mesh.vertices, pos).min() >= 0.5 * p.clearance_m
    _, dist, _ = trimesh.proximity.closest_point(surfaces[name], pos[::40])
    assert dist.min() >= 0.5 * p.clearance_m
    if name == "stomach":
        # The camera wanders through the volume and looks at the walls.
        from scipy.spatial import cKDTree

        _, idx = cKDTree(line.points).query(pos)
        offset = np.linalg.norm(pos - line.points[idx], axis=1)
        assert offset.mean() > 0.01
        cos = np.abs(np.sum(traj.poses[:, :3, 2] * line.tangent[idx], axis=1))
        assert np.median(cos) < 0.85 and np.percentile(cos, 10) < 0.5


# --- small intestine --------------------------------------------------------------------


def test_small_intestine_path_is_tortuous_but_valid(bowel):
    p = SmallIntestineParams()
    line = bowel.mesh.centerline
    assert abs(line.length - p.length_m) < 0.005
    curvature = line.curvature()
    assert 1.0 / curvature.max() >= p.min_bend_radius_m
    colon_line = build_colon(ColonParams(), np.random.default_rng(0)).mesh.centerline
    assert 1.0 / curvature.max() < 1.0 / colon_line.curvature().max()  # tighter than the colon
    # Loopy: the segment winds through a box much smaller than its length ...
    assert np.ptp(line.points, axis=0).max() < 0.4 * p.length_m
    # ... yet never comes back within two diameters of itself.
    window = separation_window_m(p.min_separation_m)
    assert self_separation(line, window, p.min_separation_m) >= p.min_separation_m
    assert p.min_separation_m >= 2 * np.mean(p.diameter_m)


def test_small_intestine_diameter_and_partial_folds(bowel):
    p = SmallIntestineParams()
    s = bowel.mesh.centerline.s
    body = (s > 0.05) & (s < s[-1] - 0.05)
    r = bowel.radius[body]
    d_max = 2 * r.max(axis=1)  # between folds the wall is at its base diameter
    assert p.diameter_m[0] * 0.98 <= d_max.min() and d_max.max() <= p.diameter_m[1] * 1.02
    rel = r / r.max(axis=1, keepdims=True)
    dips = rel.min(axis=1) < 0.85
    assert dips.mean() > 0.2  # dense folds
    # Each fold spans part of the circumference only.
    crest = rel.min(axis=1) < 0.8
    covered = (rel[crest] < 0.9).mean(axis=1)
    assert np.percentile(covered, 95) < 0.75 and np.median(covered) > 0.25


def test_small_intestine_folds_are_3mm_and_densest_proximally():
    p = SmallIntestineParams()
    wall = sample_small_intestine_wall(p, p.length_m, np.random.default_rng(1))
    gaps = np.diff(wall.fold_centres)
    n = len(gaps)
    assert gaps[: n // 5].mean() < 0.8 * gaps[-n // 5 :].mean()
    assert p.fold_spacing_m[0] * 0.7 < gaps.mean() < p.fold_spacing_m[1] * 1.3
    # One isolated fold: its thickness (full width at half height along s) is fold_width_m.
    one = dataclasses.replace(
        wall, fold_centres=np.array([0.4]), fold_heights=np.array([0.3]), fold_phases=np.array([1.0]),
        fold_spans=np.array([0.6]), wave_phases=np.array([0.0]),
    )
    s = np.linspace(0.39, 0.41, 4001)
    theta = np.array([1.0])
    depth = 1.0 - one.radius(s, theta)[:, 0] / one.base_radius(s)
    above = s[depth >= depth.max() / 2]
    assert abs((above[-1] - above[0]) - p.fold_width_m) < 0.0003
    # ... it spans 50-67 % of the circumference (half height), not the whole ring.
    theta = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    peak = s[np.argmax(depth)]
    ring = 1.0 - one.radius(np.array([peak]), theta)[0] / one.base_radius(np.array([peak]))
    half = (ring >= 0.5 * ring.max()).mean()
    assert 0.35 < half < 0.67


# --- stomach ----------------------------------------------------------------------------


def test_stomach_profile_volume_and_closed_ends(stomach):
    p = StomachParams()
    line = stomach.mesh.centerline
    s, r = line.s, stomach.radius
    assert abs(line.length - p.length_m) < 0.003
    frac = s / line.length
    fundus = r[(frac > 0.15) & (frac < 0.3)].max()
    assert p.fundus_diameter_m[0] * 0.95 <= 2 * fundus <= p.fundus_diameter_m[1]
    body = r[(frac > 0.4) & (frac < 0.5)].max()
    assert 2 * body > 0.07
    antrum = r[(frac > 0.7) & (frac < 0.75)].max()
    assert antrum < 0.75 * body
    assert r[frac > 0.97].max() < 0.01  # closes at the pylorus
    assert r[0].max() < 0.002 and r[-1].max() < 0.001  # domed ends, tiny closing fans
    # Much more open volume than the colon: cross-sections and inscribed spheres.
    colon = build_colon(ColonParams(), np.random.default_rng(0))
    tm = stomach.mesh.to_trimesh()
    tm.merge_vertices(merge_tex=True, merge_norm=True)
    assert 0.7e-3 < abs(tm.volume) < 2.0e-3  # 0.7-2 litres

    def area(organ):
        return 0.5 * np.mean(organ.radius**2, axis=1) * 2 * np.pi

    assert np.percentile(area(stomach), 75) > 2.0 * np.percentile(area(colon), 75)
    assert stomach.clear_radius.max() > 1.5 * np.percentile(colon.clear_radius, 90)
    # Smooth domes: near the poles the wall faces along the axis (no flat cap seam).
    mesh = stomach.mesh
    first = mesh.ring == 1
    assert np.abs(mesh.normals[first] @ line.tangent[0]).min() > 0.9


def test_stomach_j_shape_without_ring_overlap(stomach):
    p = StomachParams()
    line = stomach.mesh.centerline
    curvature = line.curvature()
    assert 1.0 / curvature.max() >= p.min_bend_radius_m
    assert (curvature * stomach.radius.max(axis=1)).max() <= p.max_bend_ratio + 0.02
    # J: the pylorus end turns back up, the total turn is well over 90 degrees.
    t0, t1 = line.tangent[len(line.s) // 5], line.tangent[-1]
    assert t0 @ t1 < -0.2


def test_rugae_longitudinal_3_to_5mm_strongest_at_antrum_and_greater_curvature():
    p = StomachParams()
    rng = np.random.default_rng(2)
    knots = sample_profile(p, rng)
    line = stomach_centerline(p, knots, rng)
    wall = sample_stomach_wall(p, knots, line, rng)
    n_t = 1440
    theta = 2 * np.pi * np.arange(n_t) / n_t
    s = np.linspace(0.0, line.length, 561)
    fold = wall.rugae(s, theta)
    frac = s / line.length
    body = (frac > 0.3) & (frac < 0.5)
    antrum = (frac > 0.7) & (frac < 0.85)
    assert fold[antrum].mean() > 1.5 * fold[body].mean()
    theta_g = greater_curvature_angle(line, s)
    rel = (theta[None, :] - theta_g[:, None] + np.pi) % (2 * np.pi) - np.pi
    greater, lesser = np.abs(rel) < np.pi / 4, np.abs(rel) > 3 * np.pi / 4
    sel = (frac > 0.3) & (frac < 0.85)
    assert fold[sel][greater[sel]].mean() > 1.5 * fold[sel][lesser[sel]].mean()
    # Mostly longitudinal: the relief changes much faster around than along the wall.
    base = profile_radius(knots, line.length, s)[:, None]
    d_around = np.abs(np.diff(fold, axis=1)) / (base[:, :1] * 2 * np.pi / n_t)
    d_along = np.abs(np.diff(fold, axis=0)) / np.diff(s)[:, None]
    assert d_around[sel].mean() > 2.5 * d_along[sel[1:] & sel[:-1]].mean()
    # One isolated ruga is 3-5 mm thick (full width at half height, across the wall).
    one = dataclasses.replace(
        wall, rugae_phase=wall.rugae_phase[:1], rugae_start=np.array([0.0]), rugae_end=np.array([line.length]),
        rugae_height=np.array([0.004]), rugae_width=wall.rugae_width[:1], rugae_drift=np.array([0.0]),
        rugae_wave_phase=wall.rugae_wave_phase[:1],
    )
    s0 = np.array([0.6 * line.length])
    profile = one.rugae(s0, theta)[0]
    arc = (profile >= profile.max() / 2).sum() * profile_radius(knots, line.length, s0)[0] * 2 * np.pi / n_t
    assert 0.0028 < arc < 0.0053
    assert abs(arc - wall.rugae_width[0]) < 0.0005


# --- texture families -------------------------------------------------------------------

SMALL = MucosaParams(height_px=256, width_px=512)


def _sha(tex):
    data = tex.albedo.tobytes() + tex.height.tobytes() + np.float64(tex.height_scale_m).tobytes()
    return hashlib.sha256(data).hexdigest()


# the texture code's output is pinned on the colours of its first version (the defaults until
# issue 36's paler in-vivo look), so that the hash says the code is unchanged
LEGACY_COLOURS = {"base_color": (0.90, 0.50, 0.42), "dark_color": (0.78, 0.30, 0.26),
                  "pale_color": (0.95, 0.68, 0.56), "vessel_color": (0.55, 0.12, 0.14), "vessel_density": 1.0,
                  "vessel_width_px": 5.0, "vessel_opacity": 0.5}


def test_colon_family_is_the_original_texture():
    params = MucosaParams(height_px=128, width_px=256, **LEGACY_COLOURS)
    assert _sha(make_mucosa(params, np.random.default_rng(0))) == COLON_TEXTURE_SHA256
    assert _sha(make_mucosa(params, np.random.default_rng(0), family="colon")) == COLON_TEXTURE_SHA256
    assert family_params("colon", params) == params


def test_unknown_family():
    with pytest.raises(ValueError, match="allowed: colon, small-intestine, stomach"):
        make_mucosa(SMALL, np.random.default_rng(0), family="liver")


def _texture(family, seed=0):
    return make_mucosa(family_params(family, SMALL), np.random.default_rng(seed), family=family)


def _height_m(tex):
    return tex.height.astype(np.float64) / 255.0 * tex.height_scale_m


def _band_amplitude(tex, texel_m, lo_m=0.0004, hi_m=0.001):
    """RMS relief amplitude (spectral) at wavelengths lo_m-hi_m: the villi's band."""
    h = _height_m(tex)
    power = np.abs(np.fft.fft2(h - h.mean())) ** 2
    f = np.hypot(np.fft.fftfreq(h.shape[0])[:, None], np.fft.fftfreq(h.shape[1])[None, :]) / texel_m
    band = (f > 1.0 / hi_m) & (f < 1.0 / lo_m)
    return float(np.sqrt(power[band].sum()))


def _vessel_fraction(tex):
    g = tex.albedo[..., 1]
    return float((g.astype(int) < cv2.medianBlur(g, 15).astype(int) - 10).mean())


def test_villi_add_fine_relief_and_yellower_colour():
    colon, bowel = _texture("colon"), _texture("small-intestine")
    params = family_params("small-intestine", SMALL)
    same_base = make_mucosa(params, np.random.default_rng(0))
    texel = params.texel_size_m
    assert _band_amplitude(bowel, texel) > 1.6 * _band_amplitude(same_base, texel)
    c_rgb = colon.albedo.reshape(-1, 3).mean(0)
    b_rgb = bowel.albedo.reshape(-1, 3).mean(0)
    assert b_rgb[1] / b_rgb[0] > c_rgb[1] / c_rgb[0] + 0.05  # yellower
    assert b_rgb.mean() > c_rgb.mean()  # brighter
    assert _vessel_fraction(bowel) < 0.6 * _vessel_fraction(colon)
    # Seeded.
    np.testing.assert_array_equal(bowel.albedo, _texture("small-intestine").albedo)
    assert not np.array_equal(bowel.height, _texture("small-intestine", seed=1).height)


def test_stomach_areas_paler_orange_and_few_vessels():
    colon, stomach = _texture("colon"), _texture("stomach")
    c_rgb = colon.albedo.reshape(-1, 3).mean(0)
    s_rgb = stomach.albedo.reshape(-1, 3).mean(0)
    assert s_rgb.mean() > c_rgb.mean() and s_rgb[0] > s_rgb[1] > s_rgb[2]
    assert _vessel_fraction(stomach) < 0.5 * _vessel_fraction(colon)
    # The areae gastricae: the relief's dominant wavelength is 2-5 mm.
    texel = family_defaults("stomach")["texel_size_m"]
    relief, _ = gastric_areas(np.random.default_rng(0), (256, 512), texel, FamilyRelief())
    power = np.abs(np.fft.fft2(relief - relief.mean())) ** 2
    f = np.hypot(np.fft.fftfreq(256)[:, None], np.fft.fftfreq(512)[None, :])
    bins = np.linspace(0.0, 0.5, 101)
    which = np.digitize(f.ravel(), bins)
    radial = np.bincount(which, power.ravel(), 102)[1:101] / np.maximum(np.bincount(which, None, 102)[1:101], 1)
    peak = 0.5 * (bins[1:] + bins[:-1])[np.argmax(radial[2:]) + 2]
    assert 0.002 < texel / peak < 0.005


@pytest.mark.parametrize("organ", ["small-intestine", "stomach"])
def test_every_organ_exports_its_mesh_with_polyps(organ, tmp_path):
    import trimesh

    from synth.config import load_config
    from synth.scene import build_scene, export_organ_mesh

    cfg = load_config(None, [{"organ": organ, "frames": 2, "polyps": {"count": 3},
                              "texture": {"height_px": 64, "width_px": 128}}])
    scene = build_scene(cfg)
    path = tmp_path / f"{organ}.ply"
    export_organ_mesh(scene, path)
    mesh = trimesh.load(path, process=False)
    n_polyp = sum(len(p.mesh.vertices) for p in scene.polyps)
    assert len(scene.polyps) == 3
    assert len(mesh.vertices) == len(scene.organ.mesh.vertices) + n_polyp
