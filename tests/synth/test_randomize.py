"""Domain randomization and `synth render --sequences K`."""

import dataclasses

import numpy as np
import pytest

from synth.io.camera_files import camera_from_meta, read_meta_json
from synth.randomize import RandomizeParams, randomize_camera, randomize_lighting, sample_randomization
from synth.render.renderer import LightingParams
from synth.resources import load_camera
from tests.conftest import render_small


def test_disabled_randomization_changes_nothing():
    assert sample_randomization(RandomizeParams(), np.random.default_rng(0)) == {}
    cam = load_camera("mirocam")
    assert randomize_camera(cam, {}) is cam
    assert randomize_lighting(LightingParams(), {}) == LightingParams()


def test_samples_are_reproducible_and_inside_their_ranges():
    p = RandomizeParams(enabled=True, led_counts=(4, 6, 8), texture_families=("colon", "stomach"))
    a = sample_randomization(p, np.random.default_rng(3))
    assert a == sample_randomization(p, np.random.default_rng(3))
    assert a != sample_randomization(p, np.random.default_rng(4))
    draws = [sample_randomization(p, np.random.default_rng(s)) for s in range(200)]
    for key in ("vessel_density_scale", "led_intensity_scale", "exposure_scale", "effect_strength"):
        lo, hi = getattr(p, key)
        values = np.array([d[key] for d in draws])
        assert values.min() >= lo and values.max() <= hi and values.std() > 0.1 * (hi - lo)
    assert {d["led_count"] for d in draws} == {4, 6, 8}
    assert {d["texture_family"] for d in draws} == {"colon", "stomach"}
    focal = np.array([d["focal_scale"] for d in draws])
    assert abs(np.log(focal).std() - p.intrinsics_jitter) < 0.005


@pytest.mark.parametrize("name", ["mirocam", "mirocam-fisheye", "pillcam-fisheye"])
def test_focal_jitter_magnifies_the_image_about_the_principal_point(name):
    """A camera with focal scale s sees the ray of pixel c + d at pixel c' + s d."""
    cam = load_camera(name)
    s = 1.05
    sample = {"focal_scale": [s, s], "principal_point_shift_px": [2.0, -1.0], "led_count": None}
    jit = randomize_camera(cam, sample)
    uv = np.array([[cam.cx + 30.0, cam.cy - 20.0], [cam.cx - 50.0, cam.cy + 10.0]])
    rays, _ = cam.pixel_rays(uv)
    uv_j, ok = jit.project(rays)
    centre = np.array([cam.cx, cam.cy])
    expected = centre + np.array([2.0, -1.0]) + s * (uv - centre)
    assert ok.all()
    np.testing.assert_allclose(uv_j, expected, atol=1e-6)
    assert jit.image_circle == dataclasses.replace(cam.image_circle, cx=cam.image_circle.cx + 2.0,
                                                   cy=cam.image_circle.cy - 1.0)


@pytest.mark.gl
def test_sequences_renders_k_different_randomized_domains(tmp_path):
    assert render_small(tmp_path, frames=2, extra=["--sequences", "2", "--randomize", "--workers", "1"]) == 0
    metas = [read_meta_json(tmp_path / f"colon_mirocam_seed{s:04d}" / "meta.json") for s in (3, 4)]
    assert all(m["status"] == "complete" and m["randomization"] for m in metas)
    assert metas[0]["randomization"] != metas[1]["randomization"]
    assert metas[0]["camera"]["K"] != metas[1]["camera"]["K"]
    assert metas[0]["config"]["randomize"]["enabled"] is True
    for meta in metas:  # the written camera block is the (randomized) camera's meta_block, key order too
        block = camera_from_meta(meta).meta_block()
        assert list(block.items()) == list(meta["camera"].items())


def test_sequences_checks_every_target_before_writing(tmp_path, capsys):
    (tmp_path / "colon_mirocam_seed0004").mkdir()
    (tmp_path / "colon_mirocam_seed0004" / "x").write_text("occupied")
    assert render_small(tmp_path, frames=2, extra=["--sequences", "2"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert not (tmp_path / "colon_mirocam_seed0003").exists()


def test_randomized_domain_is_drawn_per_seed_with_its_defaults():
    from synth.config import ConfigError, load_config, parse_assignment

    sets = [parse_assignment("randomize.enabled=true"), parse_assignment("randomize.domains=[in-vivo, ex-vivo]")]
    cfgs = [load_config(None, [*sets, {"seed": s}]) for s in range(12)]
    assert {c.domain for c in cfgs} == {"in-vivo", "ex-vivo"}
    again = [load_config(None, [*sets, {"seed": s}]).domain for s in range(12)]
    assert again == [c.domain for c in cfgs]  # a function of the seed
    for c in cfgs:  # the drawn domain's defaults apply (scenes.yaml domain_defaults)
        assert c.trajectory.clearance_m == (0.002 if c.domain == "ex-vivo" else 0.004)
        assert c.sequence_name.startswith("colon-ex-vivo_" if c.domain == "ex-vivo" else "colon_")
    # randomization off: the configured domain
    assert load_config(None, [sets[1], {"seed": 2}]).domain == "in-vivo"
    with pytest.raises(ConfigError, match="randomize.domains"):
        load_config(None, [sets[0], parse_assignment("randomize.domains=[mars]")])
