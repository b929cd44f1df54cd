"""synth.artefacts.bubbles: placement on a known tube, the sphere meshes, the GL render (depth on
the spheres, the label, nothing else changed) and the sequence with its clean twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from synth.artefacts.apply import ArtefactsParams, render_artefacts
from synth.artefacts.bubbles import BubbleParams, bubble_shader_defines, bubble_surface, clear_of_path, sample_bubbles
from synth.artefacts.classes import ARTEFACT_CLASSES
from synth.artefacts.lens_fouling import LensFoulingParams
from synth.errors import ConfigError
from synth.render.interface import FLUID_BIT, SURFACE_BUBBLE, SURFACE_POLYP
from tests.synth.refusal import assert_render_refused
from tests.synth.tube_scene import R
from tests.synth.tube_scene import straight_tube as _tube


def test_off_gives_no_bubbles_and_no_shader_block():
    assert sample_bubbles(_tube(), BubbleParams(), np.random.default_rng(0)) == []
    assert bubble_shader_defines(BubbleParams()) == {} and bubble_surface([], _tube(), BubbleParams()) is None


def test_wall_bubbles_sit_on_the_wall_embedded_as_set_and_floating_ones_above_it():
    tube = _tube()
    params = BubbleParams(enabled=True, clusters_per_cm2=0.5, floating_fraction=0.0, embed=0.3)
    bubbles = sample_bubbles(tube, params, np.random.default_rng(1))
    assert len(bubbles) > 50
    for b in bubbles:
        axis_distance = math.hypot(b.centre[0], b.centre[1])
        # a vertex of the (polygonal) tube, then inward by r (1 - 2 embed)
        assert axis_distance == pytest.approx(R - b.radius * (1 - 2 * 0.3), abs=2e-5)
        assert params.radius_m[0] <= b.radius <= params.radius_m[1]
    floating = sample_bubbles(tube, BubbleParams(enabled=True, clusters_per_cm2=0.5, floating_fraction=1.0,
                                                 float_height_m=(0.001, 0.002)), np.random.default_rng(1))
    heights = np.array([R - math.hypot(b.centre[0], b.centre[1]) - b.radius for b in floating])
    assert heights.min() > 0.001 - 2e-5 and heights.max() < 0.002 + 2e-5


def test_bubbles_of_a_cluster_overlap_little_and_the_draw_is_seeded():
    tube = _tube()
    params = BubbleParams(enabled=True, clusters_per_cm2=0.2, per_cluster=(10, 20))
    a = sample_bubbles(tube, params, np.random.default_rng(2))
    b = sample_bubbles(tube, params, np.random.default_rng(2))
    c = sample_bubbles(tube, params, np.random.default_rng(3))
    assert [x.radius for x in a] == [x.radius for x in b] and [x.radius for x in a] != [x.radius for x in c]
    centres = np.array([x.centre for x in a])
    radii = np.array([x.radius for x in a])
    d = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    same = np.array([x.cluster for x in a])[:, None] == np.array([x.cluster for x in a])[None]
    np.fill_diagonal(same, False)
    # bubbles of one cluster keep apart (bubbles of different clusters may meet)
    assert np.all(d[same] > 0.8 * (radii[:, None] + radii[None])[same])


def test_the_cluster_count_follows_the_density_over_the_wall_area():
    tube = _tube()
    params = BubbleParams(enabled=True, clusters_per_cm2=0.3, per_cluster=(1, 1), end_margin_m=0.0)
    area_cm2 = 2 * math.pi * R * float(tube.centerline.s[-1]) * 1e4
    counts = [len(sample_bubbles(tube, params, np.random.default_rng(s))) for s in range(5)]
    mean = 0.3 * area_cm2
    assert abs(np.mean(counts) - mean) < 4 * math.sqrt(mean / 5), (counts, mean)


def test_bubbles_near_the_camera_path_are_dropped():
    tube = _tube()
    bubbles = sample_bubbles(tube, BubbleParams(enabled=True, clusters_per_cm2=0.5, floating_fraction=0.0),
                             np.random.default_rng(4))
    path = np.array([[0.0, 0.0, z] for z in np.linspace(0, 0.2, 50)])
    assert len(clear_of_path(bubbles, path, 0.004)) == len(bubbles)  # the axis is 10 mm from the wall
    near = path + np.array([0.0, -0.007, 0.0])
    kept = clear_of_path(bubbles, near, 0.004)
    assert 0 < len(kept) < len(bubbles)
    for b in kept:
        assert np.min(np.linalg.norm(near - b.centre, axis=1)) > b.radius + 0.004


def test_the_bubble_surface_is_spheres_with_the_wall_normal_and_uv_of_the_wall_behind():
    tube = _tube()
    params = BubbleParams(enabled=True, clusters_per_cm2=0.2)
    bubbles = sample_bubbles(tube, params, np.random.default_rng(5))
    surface = bubble_surface(bubbles, tube, params)
    big = sum(b.radius >= 0.001 for b in bubbles)
    assert len(surface.mesh.faces) == 80 * (len(bubbles) - big) + 320 * big
    assert surface.mesh.vertices.shape == surface.mesh.normals.shape == surface.wall_normals.shape
    np.testing.assert_allclose(np.linalg.norm(surface.mesh.normals, axis=1), 1.0, atol=1e-5)
    # the wall normal points into the lumen: from the bubble's wall vertex toward the axis
    order = [b for b in bubbles if b.radius < 0.001] + [b for b in bubbles if b.radius >= 0.001]
    base = np.concatenate([np.repeat(tube.vertices[[b.wall_vertex]], 42 if b.radius < 0.001 else 162, axis=0)
                           for b in order])
    radial = -base[:, :2] / np.linalg.norm(base[:, :2], axis=1, keepdims=True)
    assert np.min(np.sum(surface.wall_normals[:, :2] * radial, axis=1)) > 0.99
    assert np.all(np.isfinite(surface.mesh.uv))


def test_bad_bubble_params():
    with pytest.raises(ConfigError, match="radius_m"):
        BubbleParams(radius_m=(0.002, 0.001))
    with pytest.raises(ConfigError, match="per_cluster"):
        BubbleParams(per_cluster=(5, 2))


@pytest.mark.parametrize("sets, words", [
    (["artefacts.bubbles.radius_m=[0.002, 0.001]"], "artefacts.bubbles.radius_m"),
    (["artefacts.bubbles.clusters_per_cm2=-1"], "artefacts.bubbles.clusters_per_cm2"),
    (["artefacts.bubbles.per_cluster=[0, 3]"], "artefacts.bubbles.per_cluster"),
])
def test_bad_bubbles_end_in_one_line_exit_2_nothing_written(tmp_path, capsys, sets, words):
    assert_render_refused(tmp_path, capsys, sets, words)


def test_the_class_map_marks_bubble_labels_and_lens_fouling_wins_over_them():
    rng = np.random.default_rng(6)
    rgb = rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)
    valid = np.ones((64, 64), bool)
    labels = np.zeros((64, 64), np.uint8)
    labels[10:30, 10:30] = SURFACE_BUBBLE
    labels[40:50, 40:50] = SURFACE_POLYP
    out = render_artefacts(rgb, valid, ArtefactsParams(bubbles=BubbleParams(enabled=True)), 0, labels=labels)
    assert np.array_equal(out["artefacts"] == ARTEFACT_CLASSES["bubble"], labels == SURFACE_BUBBLE)
    assert np.array_equal(out["rgb"], rgb)  # the bubbles are in the render already
    both = ArtefactsParams(bubbles=BubbleParams(enabled=True),
                           lens_fouling=LensFoulingParams(enabled=True, count=20, radius_frac=(0.5, 0.8)))
    classes = render_artefacts(rgb, valid, both, 0, labels=labels)["artefacts"]
    assert (classes == ARTEFACT_CLASSES["lens_fouling"]).any()
    fouled_bubble = (classes == ARTEFACT_CLASSES["lens_fouling"]) & (labels == SURFACE_BUBBLE)
    assert fouled_bubble.any()  # the dome is in front of the bubbles
    # the fluid lies in front of the surface: a bubble seen through fluid is fluid
    wet = labels.copy()
    wet[20:40, 20:40] |= FLUID_BIT
    bubbles_on = ArtefactsParams(bubbles=BubbleParams(enabled=True))
    classes = render_artefacts(rgb, valid, bubbles_on, 0, labels=wet)["artefacts"]
    assert np.all(classes[20:40, 20:40] == ARTEFACT_CLASSES["fluid"])
    assert np.all(classes[10:20, 10:30] == ARTEFACT_CLASSES["bubble"])


@pytest.mark.gl
def test_gl_bubbles_are_spheres_in_the_depth_with_their_label_and_change_nothing_else():
    """A camera on a straight tube's axis looks at its wall with and without bubbles: the bubble
    pixels' depth lies on the spheres and in front of the wall; every other pixel is unchanged."""
    from tests.synth.tube_scene import render_tube, side_pose, straight_tube, unproject

    tube = straight_tube()
    params = BubbleParams(enabled=True, clusters_per_cm2=1.0, radius_m=(0.0005, 0.0015), floating_fraction=0.2)
    bubbles = sample_bubbles(tube, params, np.random.default_rng(7))
    pose = side_pose()
    on = render_tube(tube, pose, sparkle_defines=bubble_shader_defines(params),
                     bubbles=bubble_surface(bubbles, tube, params))
    off = render_tube(tube, pose)
    mask = on["labels"] == SURFACE_BUBBLE
    assert 0.02 < mask.mean() < 0.9 and not (off["labels"] == SURFACE_BUBBLE).any()
    np.testing.assert_array_equal(on["depth"][~mask], off["depth"][~mask])
    np.testing.assert_array_equal(on["rgb"][~mask], off["rgb"][~mask])
    assert np.all(on["depth"][mask] < off["depth"][mask] + 1e-6)
    # the bubble pixels unproject onto a sphere: within the 80/320-face meshes' facet error
    world = unproject(on["depth"], pose, mask)
    centres = np.array([b.centre for b in bubbles])
    radii = np.array([b.radius for b in bubbles])
    gap = np.abs(np.linalg.norm(world[:, None] - centres[None], axis=-1) - radii[None])
    rel = gap.min(axis=1) / radii[gap.argmin(axis=1)]
    # the coarser sphere's faces lie up to 6.6% of the radius inside it (at their centroids)
    from synth.artefacts.bubbles import ICO_SUBDIVISIONS, _unit_sphere

    unit, faces = _unit_sphere(ICO_SUBDIVISIONS)
    sag = 1 - np.linalg.norm(unit[faces].mean(axis=1), axis=1).min()
    assert np.median(rel) < 0.5 * sag and np.quantile(rel, 0.99) < sag + 0.01, (np.median(rel), sag)
    # the film's LED reflections are the brightest pixels of a bubble
    assert on["rgb"][mask].max() > on["rgb"][~mask].max() - 5


@pytest.mark.gl
def test_a_sequence_with_bubbles_has_class_1_and_its_clean_twin_the_same_gains_and_wall(tmp_path):
    from synth.io.images import read_class_png, read_depth_png16, read_rgb_png
    from tests.conftest import render_small

    # a short colon: fewer bubbles to draw
    extra = ["--set", "artefacts.bubbles.enabled=true", "--set", "artefacts.bubbles.clusters_per_cm2=1.5",
             "--set", "colon.length_m=0.6", "--set", "colon.min_bend_radius_m=0.02", "--clean-twin",
             "--workers", "1"]
    assert render_small(tmp_path, frames=2, seed=6, extra=extra) == 0
    seq, twin = tmp_path / "colon_mirocam_seed0006", tmp_path / "colon_mirocam_seed0006_clean"
    for f in ("frames.csv", "Poses/trajectory_tum.txt"):
        assert (seq / f).read_bytes() == (twin / f).read_bytes(), f
    unit = 1e-5
    for i in range(2):
        classes = read_class_png(seq / "Artefacts" / f"artefact_{i:06d}.png")
        bubble = classes == ARTEFACT_CLASSES["bubble"]
        assert bubble.mean() > 0.005
        a, b = (read_rgb_png(s / "Frames" / f"image_{i:06d}.png") for s in (seq, twin))
        da, db = (read_depth_png16(s / "Pixelwise Depths" / f"aov_image_{i:06d}.png", unit) for s in (seq, twin))
        from scipy.ndimage import binary_dilation

        near = binary_dilation(bubble, iterations=2)  # the distortion's resampling blends the rims
        # (measured: 7 of 48,000 pixels outside differ, at rims the label's nearest sample missed)
        assert np.mean(np.all(a == b, axis=-1)[~near]) > 0.999 and np.mean((da == db)[~near]) > 0.999
        inside = bubble & (db > 0)
        assert np.mean(da[inside] < db[inside]) > 0.95  # the bubbles are in front of the wall
