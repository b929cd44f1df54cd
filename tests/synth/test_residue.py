"""synth.artefacts.residue: flakes lying flat on a known tube, their meshes, the GL render (label,
depth in front of the wall, nothing else changed) and a sequence with its clean twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from synth.artefacts.classes import ARTEFACT_CLASSES
from synth.artefacts.residue import N_SHADES, ResidueParams, flakes_clear_of_path, residue_surfaces, sample_residue
from synth.errors import ConfigError
from synth.render.interface import SURFACE_MASK, SURFACE_RESIDUE
from tests.synth.refusal import assert_render_refused
from tests.synth.tube_scene import R
from tests.synth.tube_scene import straight_tube as _tube


def test_flakes_lie_flat_on_the_wall_with_their_sizes_shades_and_seed():
    tube = _tube()
    params = ResidueParams(enabled=True, clusters_per_cm2=0.3, embed=0.3)
    flakes = sample_residue(tube, params, np.random.default_rng(1))
    assert len(flakes) > 50 and sample_residue(tube, ResidueParams(), np.random.default_rng(1)) == []
    for f in flakes:
        lo, hi = params.size_m
        assert lo <= f.axes[0] <= hi and 0.4 * f.axes[0] <= f.axes[1] <= f.axes[0]
        assert params.flatness[0] * f.axes[0] <= f.axes[2] <= params.flatness[1] * f.axes[0]
        # its centre: inward from a wall vertex by (1 - 2 embed) of its half thickness
        assert math.hypot(f.centre[0], f.centre[1]) == pytest.approx(R - f.axes[2] * 0.4, abs=2e-5)
        assert 0 <= f.color < N_SHADES
    again = sample_residue(tube, params, np.random.default_rng(1))
    assert [f.shape_seed for f in again] == [f.shape_seed for f in flakes]
    palette = params.palette()
    assert palette.shape == (N_SHADES, 3) and np.all((palette >= 0) & (palette <= 1))


def test_flake_meshes_are_thin_closed_blobs_around_their_centres():
    tube = _tube()
    params = ResidueParams(enabled=True, clusters_per_cm2=0.2)
    flakes = sample_residue(tube, params, np.random.default_rng(2))
    surfaces = residue_surfaces(flakes, tube, params)
    assert sum(len(s.faces) for s, _ in surfaces) == 80 * len(flakes)
    for surface, rgb in surfaces:
        np.testing.assert_allclose(np.linalg.norm(surface.normals, axis=1), 1.0, atol=1e-5)
        assert len(rgb) == 3
    # every vertex within (1 + jitter) x the semi-axes of its flake: the radial extent from the
    # axis stays within the flake's thickness band around the wall
    verts = np.concatenate([s.vertices for s, _ in surfaces]).astype(float)
    radial = np.hypot(verts[:, 0], verts[:, 1])
    thickest = max(f.axes[2] for f in flakes) * (1 + params.jitter)
    assert radial.max() < R + thickest + 1e-4 and radial.min() > R - 2 * thickest - 1e-3


def test_flakes_near_the_camera_path_are_dropped():
    tube = _tube()
    flakes = sample_residue(tube, ResidueParams(enabled=True, clusters_per_cm2=0.3), np.random.default_rng(3))
    near = np.array([[0.0, -0.007, z] for z in np.linspace(0, 0.2, 60)])
    kept = flakes_clear_of_path(flakes, near, 0.003)
    assert 0 < len(kept) < len(flakes)
    assert all(np.min(np.linalg.norm(near - f.centre, axis=1)) > f.axes[0] + 0.003 for f in kept)


def test_bad_residue_params():
    with pytest.raises(ConfigError, match="size_m"):
        ResidueParams(size_m=(0.002, 0.001))
    with pytest.raises(ConfigError, match="per_cluster"):
        ResidueParams(per_cluster=(9, 3))


@pytest.mark.parametrize("sets, words", [
    (["artefacts.residue.flatness=[0.5, 0.1]"], "artefacts.residue.flatness"),
    (["artefacts.residue.color=[2, 0, 0]"], "artefacts.residue.color"),
])
def test_bad_residue_ends_in_one_line_exit_2_nothing_written(tmp_path, capsys, sets, words):
    assert_render_refused(tmp_path, capsys, sets, words)


@pytest.mark.gl
def test_gl_flakes_carry_their_label_lie_in_front_of_the_wall_and_change_nothing_else():
    from tests.synth.tube_scene import render_tube, side_pose

    tube = _tube()
    params = ResidueParams(enabled=True, clusters_per_cm2=1.0, size_m=(0.0005, 0.002))
    flakes = sample_residue(tube, params, np.random.default_rng(4))
    pose = side_pose()
    on, off = render_tube(tube, pose, residue=residue_surfaces(flakes, tube, params)), render_tube(tube, pose)
    mask = (on["labels"] & SURFACE_MASK) == SURFACE_RESIDUE
    assert 0.02 < mask.mean() < 0.9
    np.testing.assert_array_equal(on["rgb"][~mask], off["rgb"][~mask])
    np.testing.assert_array_equal(on["depth"][~mask], off["depth"][~mask])
    assert np.all(on["depth"][mask] <= off["depth"][mask] + 1e-6)
    assert np.mean(on["depth"][mask] < off["depth"][mask]) > 0.9  # they stand on the wall
    # brown-olive matter: less blue than the pink wall around it
    rgb = on["rgb"].astype(float)
    assert (rgb[mask][:, 2] / (rgb[mask][:, 0] + 1)).mean() < (rgb[~mask][:, 2] / (rgb[~mask][:, 0] + 1)).mean()


@pytest.mark.gl
def test_a_sequence_with_residue_has_class_3_and_its_clean_twin_the_same_gains(tmp_path):
    from scipy.ndimage import binary_dilation

    from synth.io.images import read_class_png, read_rgb_png
    from tests.conftest import render_small

    extra = ["--set", "artefacts.residue.enabled=true", "--set", "artefacts.residue.clusters_per_cm2=0.5",
             "--set", "colon.length_m=0.6", "--set", "colon.min_bend_radius_m=0.02", "--clean-twin",
             "--workers", "1"]
    assert render_small(tmp_path, frames=2, seed=6, extra=extra) == 0
    seq, twin = tmp_path / "colon_mirocam_seed0006", tmp_path / "colon_mirocam_seed0006_clean"
    assert (seq / "frames.csv").read_bytes() == (twin / "frames.csv").read_bytes()
    for i in range(2):
        classes = read_class_png(seq / "Artefacts" / f"artefact_{i:06d}.png")
        flakes = classes == ARTEFACT_CLASSES["residue"]
        assert flakes.mean() > 0.002
        a, b = (read_rgb_png(s / "Frames" / f"image_{i:06d}.png") for s in (seq, twin))
        near = binary_dilation(flakes, iterations=2)
        # (measured 0.9988: sub-pixel flakes far down the lumen that the label's nearest sample misses)
        assert np.mean(np.all(a == b, axis=-1)[~near]) > 0.997
