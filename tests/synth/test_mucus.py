"""synth.artefacts.mucus: strands arching between wall points of a known tube, their meshes, the
GL render (label, in front of the wall, nothing else changed) and the clean twin."""

from __future__ import annotations

import numpy as np
import pytest

from synth.artefacts.classes import ARTEFACT_CLASSES
from synth.artefacts.mucus import AROUND, RINGS, MucusParams, sample_strands, strand_surface, strands_clear_of_path
from synth.errors import ConfigError
from synth.render.interface import SURFACE_MASK, SURFACE_MUCUS
from tests.synth.refusal import assert_render_refused
from tests.synth.tube_scene import R
from tests.synth.tube_scene import straight_tube as _tube


def test_strands_start_and_end_on_the_wall_and_arch_into_the_lumen():
    tube = _tube()
    params = MucusParams(enabled=True, strands_per_cm2=0.5, lift_m=(0.001, 0.003))
    strands = sample_strands(tube, params, np.random.default_rng(1))
    assert len(strands) > 20 and sample_strands(tube, MucusParams(), np.random.default_rng(1)) == []
    for s in strands:
        r = np.hypot(s.curve[:, 0], s.curve[:, 1])
        assert r[0] == pytest.approx(R, abs=2e-5) and r[-1] == pytest.approx(R, abs=2e-5)  # on the wall
        assert r.min() < R - 0.0005  # arched inward, into the lumen
        span = np.linalg.norm(s.curve[-1] - s.curve[0])
        assert span < params.span_m[1] + 0.002
        assert params.radius_m[0] <= s.radius <= params.radius_m[1]
    again = sample_strands(tube, params, np.random.default_rng(1))
    assert all(np.array_equal(a.curve, b.curve) for a, b in zip(strands, again, strict=True))


def test_the_strand_mesh_is_a_tapered_tube_around_its_curve():
    tube = _tube()
    strands = sample_strands(tube, MucusParams(enabled=True, strands_per_cm2=0.2), np.random.default_rng(2))
    surface = strand_surface(strands)
    assert len(surface.vertices) == len(strands) * RINGS * AROUND
    assert len(surface.faces) == len(strands) * (RINGS - 1) * AROUND * 2
    verts = surface.vertices.reshape(len(strands), RINGS, AROUND, 3).astype(float)
    for k, s in enumerate(strands):
        dist = np.linalg.norm(verts[k] - s.curve[:, None, :], axis=-1)  # (RINGS, AROUND)
        taper = 0.6 + 0.4 * np.abs(2 * np.linspace(0, 1, RINGS) - 1)
        np.testing.assert_allclose(dist, np.broadcast_to((s.radius * taper)[:, None], dist.shape), rtol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(surface.normals, axis=1), 1.0, atol=1e-5)
    assert strand_surface([]) is None


def test_strands_near_the_camera_path_are_dropped():
    tube = _tube()
    strands = sample_strands(tube, MucusParams(enabled=True, strands_per_cm2=0.5), np.random.default_rng(3))
    near = np.array([[0.0, -0.007, z] for z in np.linspace(0, 0.2, 80)])
    kept = strands_clear_of_path(strands, near, 0.002)
    assert 0 < len(kept) < len(strands)


def test_bad_mucus_params():
    with pytest.raises(ConfigError, match="span_m"):
        MucusParams(span_m=(0.02, 0.01))
    with pytest.raises(ConfigError, match="radius_m"):
        MucusParams(radius_m=(0.0, 0.001))


@pytest.mark.parametrize("sets, words", [
    (["artefacts.mucus.lift_m=[0.005, 0.001]"], "artefacts.mucus.lift_m"),
    (["artefacts.mucus.strands_per_cm2=20"], "artefacts.mucus.strands_per_cm2"),
])
def test_bad_mucus_ends_in_one_line_exit_2_nothing_written(tmp_path, capsys, sets, words):
    assert_render_refused(tmp_path, capsys, sets, words)


@pytest.mark.gl
def test_gl_strands_carry_their_label_lie_in_front_of_the_wall_and_change_nothing_else():
    from tests.synth.tube_scene import render_tube, side_pose

    tube = _tube()
    params = MucusParams(enabled=True, strands_per_cm2=1.0, radius_m=(0.0004, 0.0008))
    strands = sample_strands(tube, params, np.random.default_rng(4))
    pose = side_pose()
    on = render_tube(tube, pose, mucus=(strand_surface(strands), params.color, params.roughness))
    off = render_tube(tube, pose)
    mask = (on["labels"] & SURFACE_MASK) == SURFACE_MUCUS
    assert 0.01 < mask.mean() < 0.9
    np.testing.assert_array_equal(on["rgb"][~mask], off["rgb"][~mask])
    np.testing.assert_array_equal(on["depth"][~mask], off["depth"][~mask])
    assert np.mean(on["depth"][mask] < off["depth"][mask]) > 0.95


@pytest.mark.gl
def test_a_sequence_with_mucus_has_class_4_and_its_clean_twin_the_same_gains(tmp_path):
    from scipy.ndimage import binary_dilation

    from synth.io.images import read_class_png, read_rgb_png
    from tests.conftest import render_small

    extra = ["--set", "artefacts.mucus.enabled=true", "--set", "artefacts.mucus.strands_per_cm2=0.3",
             "--set", "colon.length_m=0.6", "--set", "colon.min_bend_radius_m=0.02", "--clean-twin",
             "--workers", "1"]
    assert render_small(tmp_path, frames=2, seed=6, extra=extra) == 0
    seq, twin = tmp_path / "colon_mirocam_seed0006", tmp_path / "colon_mirocam_seed0006_clean"
    assert (seq / "frames.csv").read_bytes() == (twin / "frames.csv").read_bytes()
    for i in range(2):
        strands = read_class_png(seq / "Artefacts" / f"artefact_{i:06d}.png") == ARTEFACT_CLASSES["mucus"]
        assert strands.mean() > 0.001
        a, b = (read_rgb_png(s / "Frames" / f"image_{i:06d}.png") for s in (seq, twin))
        near = binary_dilation(strands, iterations=2)
        assert np.mean(np.all(a == b, axis=-1)[~near]) > 0.997
