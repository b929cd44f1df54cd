"""synth.artefacts.fluid: the path through a pool against hand-computed cases and its properties,
the pools' placement, the GL medium against its NumPy twin, and a sequence with its clean twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from synth.artefacts.classes import ARTEFACT_CLASSES
from synth.artefacts.fluid import MAX_POOLS, FluidParams, Pool, fluid_shader_defines, path_in_fluid, sample_pools
from synth.errors import ConfigError
from synth.render.interface import FLUID_BIT
from tests.synth.refusal import assert_render_refused

UP = np.array([0.0, 1.0, 0.0])
# a pool around the origin: |z| <= 1, |x| <= 1, |y| <= 1 across, surface at y = 0
UNIT_POOL = Pool(np.zeros(3), np.array([0.0, 0.0, 1.0]), 1.0, 0.0,
                 (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])), 1.0)


def test_the_path_through_a_pool_matches_hand_computed_cases():
    # y from 0.5 to -0.5 (below the surface for t >= 0.5), z from -2 to 2 (in the slab for t in [0.25, 0.75])
    a, b = np.array([0.0, 0.5, -2.0]), np.array([0.0, -0.5, 2.0])
    assert path_in_fluid(a, b, [UNIT_POOL], UP) == pytest.approx(0.25 * math.sqrt(1 + 16))
    assert path_in_fluid(np.array([0.0, 0.5, 0.0]), np.array([0.0, 0.2, 0.5]), [UNIT_POOL], UP) == 0  # above
    inside = path_in_fluid(np.array([0.1, -0.2, -0.5]), np.array([-0.3, -0.7, 0.4]), [UNIT_POOL], UP)
    assert inside == pytest.approx(np.linalg.norm([0.4, 0.5, 0.9]))  # wholly under water
    # across the slab's side: x from -3 to 3 at y = -0.5, in the pool for |x| <= 1
    assert path_in_fluid(np.array([-3.0, -0.5, 0.0]), np.array([3.0, -0.5, 0.0]), [UNIT_POOL], UP) == pytest.approx(2)


def test_the_path_is_symmetric_and_additive():
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-2, 2, (200, 3)), rng.uniform(-2, 2, (200, 3))
    m = a + rng.uniform(0, 1, (200, 1)) * (b - a)
    pools = [UNIT_POOL]
    np.testing.assert_allclose(path_in_fluid(a, b, pools, UP), path_in_fluid(b, a, pools, UP), atol=1e-12)
    np.testing.assert_allclose(path_in_fluid(a, b, pools, UP),
                               path_in_fluid(a, m, pools, UP) + path_in_fluid(m, b, pools, UP), atol=1e-12)
    assert np.all(path_in_fluid(a, b, pools, UP) <= np.linalg.norm(b - a, axis=1) + 1e-12)


def _line():
    from synth.geometry.centerline import centerline_from_control_points

    return centerline_from_control_points(np.array([[0, 0, z] for z in np.linspace(0, 0.6, 7)]), 0.0005)


def test_pools_lie_on_the_centerline_within_the_margins_with_their_levels():
    line = _line()
    params = FluidParams(enabled=True, pools_per_m=8.0, level=(-0.5, 0.1), end_margin_m=0.05)
    pools = sample_pools(line, np.full(len(line.s), 0.02), params, np.random.default_rng(1))
    assert 0 < len(pools) <= MAX_POOLS
    for p in pools:
        assert abs(p.centre[0]) < 1e-9 and abs(p.centre[1]) < 1e-9 and 0.05 <= p.centre[2] <= 0.55
        assert -0.5 * 0.02 - 1e-12 <= p.level_m <= 0.1 * 0.02 + 1e-12
        assert params.length_m[0] / 2 <= p.half_length <= params.length_m[1] / 2
        assert p.half_width == pytest.approx(1.5 * 0.02)
    many = sample_pools(line, np.full(len(line.s), 0.02), FluidParams(enabled=True, pools_per_m=200.0),
                        np.random.default_rng(1))
    assert len(many) == MAX_POOLS  # the shader's bound
    assert sample_pools(line, np.full(len(line.s), 0.02), FluidParams(), np.random.default_rng(1)) == []
    assert fluid_shader_defines([], params) == {}


def test_bad_fluid_params():
    with pytest.raises(ConfigError, match="length_m"):
        FluidParams(length_m=(0.1, 0.01))
    with pytest.raises(ConfigError, match="up"):
        FluidParams(up=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("sets, words", [
    (["artefacts.fluid.level=[0.5, -0.5]"], "artefacts.fluid.level"),
    (["artefacts.fluid.extinction_per_m=[-1, 0, 0]"], "artefacts.fluid.extinction_per_m"),
])
def test_bad_fluid_end_in_one_line_exit_2_nothing_written(tmp_path, capsys, sets, words):
    assert_render_refused(tmp_path, capsys, sets, words)


@pytest.mark.gl
def test_gl_fluid_marks_and_tints_the_pixels_whose_ray_crosses_the_pool_and_keeps_depth():
    """A camera on a straight tube's axis looks down at a pool in its lower half: the fluid bit is
    set where the NumPy twin's path from the camera to the unprojected surface point is long enough,
    the light there loses more blue than red, and depth and every other pixel are unchanged."""
    from synth.texture.mucosa import MucosaParams, make_mucosa
    from tests.synth.tube_scene import render_tube, straight_tube, unproject

    tube = straight_tube()
    pool = Pool(np.array([0.0, 0.0, 0.08]), np.array([0.0, 0.0, 1.0]), 0.04, -0.003,
                (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])), 0.015)
    params = FluidParams(enabled=True, extinction_per_m=(40.0, 30.0, 150.0))
    texture = make_mucosa(MucosaParams(height_px=16, width_px=32, color_variation=0.0, vessel_density=0.0,
                                       bump_height_m=0.0), np.random.default_rng(0))
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    pose = np.eye(4)  # looking along +z, pitched 30 degrees toward -y (world up is +y; OpenCV y points down)
    pose[:3, :3] = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    pose[:3, 3] = [0.0, 0.0, 0.04]
    on = render_tube(tube, pose, texture, sparkle_defines=fluid_shader_defines([pool], params))
    off = render_tube(tube, pose, texture)
    np.testing.assert_array_equal(on["depth"], off["depth"])
    valid = off["depth"] > 0
    world = unproject(off["depth"], pose, valid)
    path = path_in_fluid(np.broadcast_to(pose[:3, 3], world.shape), world, [pool], UP)
    wet = (on["labels"][valid] & FLUID_BIT) > 0
    want = path >= params.mask_min_path_m
    assert 0.05 < want.mean() < 0.9
    assert np.mean(wet == want) > 0.98, np.mean(wet == want)  # float32 in the shader, the mesh's facets
    rgb_on, rgb_off = on["rgb"][valid].astype(float), off["rgb"][valid].astype(float)
    dry = path == 0
    assert np.array_equal(rgb_on[dry], rgb_off[dry])
    deep = path > 0.005
    ratio = (rgb_on[deep] + 1) / (rgb_off[deep] + 1)
    assert ratio[:, 2].mean() < ratio[:, 0].mean()  # green-yellow: blue absorbed most


@pytest.mark.gl
def test_a_sequence_with_fluid_has_class_2_and_its_clean_twin_the_same_gains_and_dry_pixels(tmp_path):
    from synth.cli import main as synth_main
    from synth.io.images import read_class_png, read_depth_png16, read_rgb_png

    args = ["render", "--domain", "ex-vivo", "--camera", "pillcam", "--seed", "3", "--frames", "2", "--effects",
            "none", "--no-progress", "--workers", "1", "--out", str(tmp_path), "--name", "seq", "--clean-twin",
            "--set", "texture.height_px=256", "--set", "texture.width_px=512", "--set", "texture.texel_size_m=0.00064",
            "--set", "artefacts.fluid.enabled=true", "--set", "artefacts.fluid.pools_per_m=10",
            "--set", "artefacts.fluid.length_m=[0.05, 0.15]"]
    assert synth_main(args) == 0
    seq, twin = tmp_path / "seq", tmp_path / "seq_clean"
    for f in ("frames.csv", "Poses/trajectory_tum.txt"):
        assert (seq / f).read_bytes() == (twin / f).read_bytes(), f
    for i in range(2):
        classes = read_class_png(seq / "Artefacts" / f"artefact_{i:06d}.png")
        wet = classes == ARTEFACT_CLASSES["fluid"]
        assert 0.02 < wet.mean() < 0.9
        a, b = (read_rgb_png(s / "Frames" / f"image_{i:06d}.png") for s in (seq, twin))
        depth = [(s / "Pixelwise Depths" / f"aov_image_{i:06d}.png").read_bytes() for s in (seq, twin)]
        assert depth[0] == depth[1]  # the fluid is not geometry
        from scipy.ndimage import binary_dilation

        near = binary_dilation(wet, iterations=2)
        # outside the mask the frames agree but for the pool's thin edge, where the ray runs less than
        # mask_min_path_m through fluid (a level or two)
        assert np.mean(np.all(a == b, axis=-1)[~near]) > 0.995
        assert np.abs(a.astype(int) - b)[~near].max() <= 4
        assert np.mean(np.any(a != b, axis=-1)[wet]) > 0.5
        assert read_depth_png16(seq / "Pixelwise Depths" / f"aov_image_{i:06d}.png", 1e-5)[wet].min() > 0
