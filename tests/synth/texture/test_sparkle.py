"""Wet sparkle: the droplet lattice's density and cap normals (NumPy twin), the shader's droplets
where the twin puts them, the film leaving depth alone, and bad parameters refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from synth.errors import ConfigError
from synth.texture.sparkle import SparkleParams, droplet_field, max_density_per_cm2, pcg3d, shader_defines
from tests.synth.refusal import assert_render_refused


def _plane_points(rng: np.random.Generator, side_m: float, step_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Points of a randomly oriented and placed square (side_m) on a grid of step_m, its normal."""
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    t = np.arange(0.0, side_m, step_m)
    a, b = np.meshgrid(t, t, indexing="ij")
    origin = rng.uniform(-0.05, 0.05, 3)
    pts = origin + a.reshape(-1, 1) * e1 + b.reshape(-1, 1) * e2
    return pts, np.broadcast_to(n, pts.shape).copy(), side_m * side_m


def test_pcg3d_matches_the_reference_values():
    # PCG3D of (0, 0, 0) and (1, 2, 3), computed by hand from Jarzynski and Olano's code
    def ref(x, y, z):
        m = 0xFFFFFFFF
        v = [(c * 1664525 + 1013904223) & m for c in (x, y, z)]
        for r in range(2):
            v[0] = (v[0] + v[1] * v[2]) & m
            v[1] = (v[1] + v[2] * v[0]) & m
            v[2] = (v[2] + v[0] * v[1]) & m
            if r == 0:
                v = [c ^ (c >> 16) for c in v]
        return v

    got = pcg3d(np.array([[0, 0, 0], [1, 2, 3], [0xFFFFFFFF, 7, 99]], np.uint32))
    assert got.tolist() == [ref(0, 0, 0), ref(1, 2, 3), ref(0xFFFFFFFF, 7, 99)]


def test_droplets_per_area_match_the_declared_density():
    rng = np.random.default_rng(0)
    params = SparkleParams(enabled=True, density_per_cm2=30.0, radius_mm=0.4)
    counts, area = 0, 0.0
    for _ in range(4):
        pts, normals, a = _plane_points(rng, 0.03, 0.00005)
        inside, _ = droplet_field(params, pts, normals)
        cells = np.unique(np.floor(pts[inside] / params.cell_m).astype(np.int64), axis=0)
        counts += len(cells)
        area += a
    per_cm2 = counts / (area * 1e4)
    assert per_cm2 == pytest.approx(30.0, rel=0.2)
    # and a tenth of the density gives about a tenth of the droplets
    sparse = SparkleParams(enabled=True, density_per_cm2=3.0, radius_mm=0.4)
    pts, normals, a = _plane_points(np.random.default_rng(1), 0.03, 0.00005)
    few = len(np.unique(np.floor(pts[droplet_field(sparse, pts, normals)[0]] / sparse.cell_m).astype(np.int64),
                        axis=0))
    assert few / (a * 1e4) < 0.3 * per_cm2


def test_cap_normals_tilt_outward_by_at_most_the_contact_angle():
    rng = np.random.default_rng(2)
    params = SparkleParams(enabled=True, density_per_cm2=30.0, radius_mm=0.4, contact_angle_deg=40.0)
    pts, normals, _ = _plane_points(rng, 0.02, 0.00005)
    inside, film = droplet_field(params, pts, normals)
    assert inside.mean() > 0.05
    np.testing.assert_allclose(np.linalg.norm(film, axis=1), 1.0, atol=1e-9)
    np.testing.assert_array_equal(film[~inside], normals[~inside])  # the wall's normal outside
    tilt = np.degrees(np.arccos(np.clip(np.sum(film * normals, axis=1), -1, 1)))
    assert tilt[inside].max() <= 40.0 + 1e-6
    assert np.percentile(tilt[inside], 99) > 15.0  # the caps are curved, not flat
    # outward: the tilt points away from the droplet's centre (the cap is convex)
    cell = np.floor(pts / params.cell_m)
    for c in np.unique(cell[inside], axis=0)[:20]:
        sel = inside & np.all(cell == c, axis=1)
        if sel.sum() < 20:
            continue
        centre = pts[sel].mean(axis=0)
        radial = pts[sel] - centre
        tangential = film[sel] - np.sum(film[sel] * normals[sel], axis=1, keepdims=True) * normals[sel]
        far = np.linalg.norm(radial, axis=1) > 0.5 * np.linalg.norm(radial, axis=1).max()
        assert np.all(np.sum(tangential[far] * radial[far], axis=1) > 0)


def test_the_seed_moves_the_droplets():
    params = SparkleParams(enabled=True, density_per_cm2=20.0, radius_mm=0.4)
    pts, normals, _ = _plane_points(np.random.default_rng(3), 0.01, 0.00005)
    a = droplet_field(params, pts, normals, sequence_seed=0)[0]
    b = droplet_field(params, pts, normals, sequence_seed=1)[0]
    c = droplet_field(SparkleParams(enabled=True, density_per_cm2=20.0, radius_mm=0.4, seed=1), pts, normals)[0]
    assert (a != b).mean() > 0.05
    np.testing.assert_array_equal(b, c)  # the offset adds to the sequence seed


def test_params_are_checked_and_the_packing_limit_is_named():
    assert shader_defines(SparkleParams(), 0) == {}
    defines = shader_defines(SparkleParams(enabled=True), 7)
    assert defines["WET_SPARKLE"] == "1" and defines["DROPLET_SEED"] == "7u"
    top = max_density_per_cm2(0.4)
    SparkleParams(enabled=True, density_per_cm2=0.99 * top, radius_mm=0.4)
    with pytest.raises(ConfigError, match=f"at most {top:.4g} per cm"):
        SparkleParams(enabled=True, density_per_cm2=1.01 * top, radius_mm=0.4)
    for kwargs, key in [({"radius_mm": 0.0}, "radius_mm"), ({"contact_angle_deg": 95.0}, "contact_angle_deg"),
                        ({"roughness": 0.0}, "roughness"), ({"gain": -1.0}, "gain")]:
        with pytest.raises(ConfigError, match=key):
            SparkleParams(enabled=True, **kwargs)


@pytest.mark.parametrize("sets, words", [
    (["sparkle.enabled=true", "sparkle.density_per_cm2=300", "sparkle.radius_mm=1"], "at most"),
    (["sparkle.contact_angle_deg=0"], "sparkle.contact_angle_deg"),
    (["sparkle.gain=0"], "sparkle.gain"),
])
def test_bad_sparkle_ends_in_one_line_exit_2_nothing_written(tmp_path, capsys, sets, words):
    assert_render_refused(tmp_path, capsys, sets, words)


@pytest.mark.gl
def test_the_shader_puts_droplets_where_the_numpy_twin_does_and_leaves_depth_alone():
    """A camera on a straight tube's axis looks at its wall: the pixels the film changes are the
    pixels whose wall point (unprojected from the depth) lies in a droplet of the twin."""
    from synth.geometry.camera import PinholeRender
    from synth.geometry.centerline import centerline_from_control_points
    from synth.geometry.render_plan import PinholeView
    from synth.organs.tube import tube_mesh
    from synth.render.lighting import LightingParams
    from synth.render.renderer import PyrenderEndoscopeRenderer
    from synth.texture.mucosa import MucosaParams, make_mucosa

    radius = 0.01
    line = centerline_from_control_points(np.array([[0, 0, z] for z in np.linspace(-0.05, 0.2, 6)]), 0.0005)
    tube = tube_mesh(line, np.full((len(line.s), 256), radius), 0.02)
    size, f = 96, 40.0
    view = PinholeView("front", np.eye(3), PinholeRender(size, size, f, (size - 1) / 2, (size - 1) / 2))
    # a flat texture: only the film changes the shading
    texture = make_mucosa(MucosaParams(height_px=16, width_px=32, color_variation=0.0, vessel_density=0.0,
                                       bump_height_m=0.0), np.random.default_rng(0))
    params = SparkleParams(enabled=True, density_per_cm2=20.0, radius_mm=0.5, contact_angle_deg=60.0,
                           roughness=1.0, gain=50.0)
    # look sideways at the wall, 30 degrees off the axis
    c, s = math.cos(math.radians(60)), math.sin(math.radians(60))
    pose = np.eye(4)
    pose[:3, :3] = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.diag([1.0, 1.0, 1.0])

    def render(defines):
        r = PyrenderEndoscopeRenderer(tube, texture, [view], LightingParams(), 4, zfar=1.0, occlusion_culling=False,
                                      sparkle_defines=defines)
        try:
            return r.render(pose)
        finally:
            r.close()

    on, off = render(shader_defines(params, 5)), render({})
    np.testing.assert_array_equal(on["depth"], off["depth"])
    depth = off["depth"]
    v, u = np.mgrid[0:size, 0:size]
    valid = depth > 0
    cam = np.stack([(u - (size - 1) / 2) / f * depth, (v - (size - 1) / 2) / f * depth, depth], axis=-1)
    world = cam[valid] @ pose[:3, :3].T + pose[:3, 3]
    normals = -world * np.array([1.0, 1.0, 0.0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    inside, _ = droplet_field(params, world, normals, sequence_seed=5)
    changed = np.any(on["rgb"] != off["rgb"], axis=-1)[valid]
    assert inside.mean() > 0.05
    # the twin and the shader agree except on droplet rims (float32 there, the mesh's facets off
    # the exact cylinder): 0.999 measured; the twin with another seed agrees on 0.89 only
    agree = np.mean(changed == inside)
    assert agree > 0.98, agree
    assert np.mean(changed[inside]) > 0.9
