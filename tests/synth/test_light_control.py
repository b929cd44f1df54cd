"""Automatic light control: the tone-curve inversion, the controller's lag and overshoot,
the coarse probe plan, frames.csv, and a rendered step from a near wall to an open lumen."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from synth.config import ConfigError, load_config, parse_assignment
from synth.effects.color import LUMA
from synth.geometry.render_plan import coarse_plan, plan_render
from synth.io.camera_files import read_meta_json
from synth.io.frame_table import read_frame_table, write_frame_table
from synth.light_control import LightControlParams, control_gains, exposure_samples, sensor_luminance
from synth.resources import load_camera

BLACK = 0.015


def _encode(e: np.ndarray, gain: float = 1.0, black: float = BLACK) -> np.ndarray:
    """The shader's tone curve and 8-bit gamma encode of linear exposure e (float64)."""
    x = np.maximum(gain * e - black, 0.0) / (1.0 - black)
    y = 1.0 - np.exp(-x)
    return np.round(255.0 * y ** (1 / 2.2)).astype(np.uint8)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.05, 3.0), st.floats(0.25, 4.0))
def test_exposure_samples_invert_the_tone_curve(e, gain):
    """Luminance predicted at another gain from an 8-bit render at unit gain matches the
    render at that gain (within 8-bit quantisation)."""
    e_img = np.full((10, 3), e) * np.array([1.0, 0.6, 0.5])
    samples = exposure_samples(_encode(e_img), BLACK)
    direct = (_encode(e_img, gain).astype(np.float64) / 255.0) ** 2.2 @ LUMA.astype(np.float64)
    predicted = sensor_luminance(samples, gain, BLACK)
    assert predicted == pytest.approx(direct.mean(), rel=0.06, abs=0.004)


def _step(bright: float, dark: float, n_before: int = 8, n_after: int = 20) -> list[np.ndarray]:
    """Frames of uniform linear exposure: `bright` (a near wall) then `dark` (an open lumen)."""
    return [np.full((16, 3), bright)] * n_before + [np.full((16, 3), dark)] * n_after


def test_settled_start_reaches_the_target():
    p = LightControlParams(target=0.2)
    gains, lum = control_gains(_step(0.5, 0.5), BLACK, p)
    assert lum[0] == pytest.approx(0.2, rel=1e-6)
    assert np.allclose(lum, 0.2, rtol=1e-6)


def test_bright_to_dark_step_underexposes_for_the_lag_then_recovers():
    p = LightControlParams(target=0.2, loop_gain=0.8, lag_frames=1)
    gains, lum = control_gains(_step(1.0, 0.1), BLACK, p)
    assert lum[7] == pytest.approx(0.2, rel=1e-3)  # settled on the near wall
    assert lum[8] < 0.5 * 0.2  # the step: still the near wall's low gain
    # one frame of lag: frame 8's gain was set before frame 8 was measured
    assert gains[8] == pytest.approx(gains[7], rel=1e-9)
    assert lum[9] > 0.2  # the black level makes the dark frame look darker still: overshoot
    assert np.all(np.abs(lum[14:] / 0.2 - 1.0) < 0.01)  # and settles
    # a smaller step with a softer loop rises monotonically to the target
    gains, lum = control_gains(_step(0.3, 0.1), BLACK, dataclasses.replace(p, loop_gain=0.5))
    assert np.all(np.diff(gains[8:20]) > 0) and np.all(lum[8:] < 0.2)
    assert lum[-1] == pytest.approx(0.2, rel=0.01)


def test_dark_to_bright_step_overexposes_and_longer_lag_overshoots():
    p = LightControlParams(target=0.2, loop_gain=1.0, lag_frames=1)
    _, lum = control_gains(_step(0.1, 1.0), BLACK, p)
    assert lum[8] > 1.8 * 0.2  # over-exposed at the step
    p2 = dataclasses.replace(p, lag_frames=2)
    _, lum2 = control_gains(_step(1.0, 0.1), BLACK, p2)
    # with two frames of lag the full-gain loop over-corrects: brighter than the target after the dip
    assert lum2[8] < 0.2 and lum2[9] < 0.2
    assert lum2[10:16].max() > 1.2 * 0.2


def test_gain_limits_and_disabled_control():
    p = LightControlParams(target=0.5, max_gain=2.0, min_gain=0.5)
    gains, _ = control_gains(_step(0.01, 0.01), BLACK, p)
    assert np.all(gains == 2.0)
    off, lum = control_gains(_step(0.3, 0.1), BLACK, dataclasses.replace(p, enabled=False))
    assert np.all(off == 1.0) and lum[0] > lum[-1]


@pytest.mark.parametrize("key,value", [("target", 1.5), ("loop_gain", 0.0), ("lag_frames", 0), ("min_gain", 2.0),
                                       ("kind", "auto"), ("probe_scale", 0)])
def test_bad_light_control_values_are_config_errors(key, value):
    with pytest.raises(ConfigError, match="light_control"):
        load_config(None, [parse_assignment(f"light_control.{key}={value}")])


def test_frame_table_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    gains, lum = rng.uniform(0.05, 16.0, 7), rng.uniform(0, 1, 7)
    lum[3] = np.nan
    path = tmp_path / "frames.csv"
    write_frame_table(path, np.arange(7) / 3.0, gains, lum)
    table = read_frame_table(path)
    assert np.array_equal(table["light_gain"], gains)  # exact: the frames' own values
    assert np.isnan(table["luminance"][3]) and np.allclose(np.delete(table["luminance"], 3), np.delete(lum, 3))
    path.write_text(path.read_text().replace("\n2,", "\n5,"))
    with pytest.raises(ValueError, match="frames.csv"):
        read_frame_table(path)


@pytest.mark.parametrize("camera", ["mirocam", "mirocam-fisheye"])
@pytest.mark.parametrize("scale", [1, 3, 8])
def test_coarse_plan_samples_the_same_rays(camera, scale):
    """Every coarse output pixel samples the point of the coarse render that the full plan's
    map samples at that output pixel (pixel centres at integers in both)."""
    plan = plan_render(load_camera(camera))
    coarse = coarse_plan(plan, scale)
    rows = slice(scale // 2, None, scale)
    valid = coarse.maps.valid
    assert np.array_equal(valid, plan.maps.valid[rows, rows])
    fx, fy = plan.maps.map_x[rows, rows][valid], plan.maps.map_y[rows, rows][valid]
    cx, cy = coarse.maps.map_x[valid], coarse.maps.map_y[valid]
    assert np.allclose((cx + 0.5) * scale - 0.5, fx, atol=1e-3)
    for full, small in zip(plan.views, coarse.views, strict=True):
        in_view = (fy >= full.row_offset - 0.5) & (fy < full.row_offset + full.pinhole.height - 0.5)
        back = (cy[in_view] - small.row_offset + 0.5) * scale - 0.5 + full.row_offset
        assert np.allclose(back, fy[in_view], atol=1e-3)
        assert small.pinhole.f == pytest.approx(full.pinhole.f / scale)
        assert small.pinhole.width * scale >= full.pinhole.width


@pytest.mark.gl
def test_rendered_step_from_a_near_wall_to_the_open_lumen(tmp_path):
    """A real render: the camera looks at the wall from 5 mm, then down the lumen. The gains
    written for the sequence follow the controller: settled on the wall, one under-exposed
    frame after the step, then the drive rises until the open lumen reaches the target."""
    from synth.light_pass import with_light_control
    from synth.render.frames import make_renderer
    from synth.scene import build_scene
    from synth.sequence import SequenceLayout
    from synth.trajectory import Trajectory

    cfg = load_config(None, [parse_assignment(a) for a in (
        "frames=3", "texture.height_px=256", "texture.width_px=512", "texture.texel_size_m=0.00064")])
    scene = build_scene(cfg)
    line = scene.organ.mesh.centerline
    k = len(line.s) // 2
    down_lumen = np.eye(4)
    down_lumen[:3, :3] = np.stack([line.normal[k], np.cross(line.tangent[k], line.normal[k]), line.tangent[k]], 1)
    down_lumen[:3, 3] = line.points[k]
    wall_dir = line.normal[k]
    radius = float(scene.organ.radius[k].min())
    at_wall = np.eye(4)
    at_wall[:3, :3] = np.stack([line.tangent[k], np.cross(wall_dir, line.tangent[k]), wall_dir], 1)
    at_wall[:3, 3] = line.points[k] + wall_dir * (radius - 0.005)
    poses = np.stack([at_wall] * 5 + [down_lumen] * 8)
    scene = dataclasses.replace(scene, trajectory=Trajectory(np.arange(len(poses)) / 3.0, poses))
    renderer = make_renderer(scene, probe=True)
    try:
        lit = with_light_control(scene, renderer, SequenceLayout(tmp_path / "none", "colon"))
        target = cfg.light_control.target
        assert lit.light_luminance[4] == pytest.approx(target, rel=0.02)
        assert lit.light_luminance[5] < 0.6 * target  # the lag: the wall's gain on the dark lumen
        assert lit.light_gains[6] > 3 * lit.light_gains[5]  # the drive opens up after the step
        assert lit.light_luminance[-1] == pytest.approx(target, rel=0.05)
        # the frames are rendered with those gains: brighter drive, brighter frame
        dark = renderer.render(poses[5], float(lit.light_gains[5]))["rgb"]
        bright = renderer.render(poses[5], float(lit.light_gains[-1]))["rgb"]
        assert bright.mean() > 1.3 * dark.mean()
    finally:
        renderer.close()


@pytest.mark.gl
def test_default_device_response_and_light_control_are_deterministic(tmp_path):
    """The default MiroCam render (light control, calibrated response: noise, blur, JPEG):
    1 vs 2 workers and an interrupted then resumed run write identical bytes."""
    import filecmp

    from synth.cli import main as synth_main

    def render(out, *extra):
        return synth_main(["render", "--frames", "5", "--seed", "5", "--out", str(out), "--no-progress",
                           "--set", "texture.height_px=256", "--set", "texture.width_px=512", *extra])

    assert render(tmp_path / "one", "--workers", "1") == 0
    assert render(tmp_path / "two", "--workers", "2") == 0
    one, two = tmp_path / "one" / "colon_mirocam_seed0005", tmp_path / "two" / "colon_mirocam_seed0005"
    (two / "Frames" / "image_000003.png").unlink()
    (two / "frames.csv").unlink()  # the gains are estimated again, identically
    assert render(tmp_path / "two", "--workers", "2", "--resume") == 0
    files = sorted(p.relative_to(one) for p in one.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(two) for p in two.rglob("*") if p.is_file())
    assert all(filecmp.cmp(one / f, two / f, shallow=False) for f in files)
    meta = read_meta_json(one / "meta.json")
    assert meta["light_control"]["file"] == "frames.csv" and meta["config"]["effects"]["compression"]["enabled"]
