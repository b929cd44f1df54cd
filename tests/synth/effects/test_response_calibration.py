"""scripts/calibrate_response.py: its measurement functions on generated data with known answers,
the calibrated camera presets, and (when the reference frames are present) a run on the real frames."""

from __future__ import annotations

import importlib.util
import io
import json
import sys
from contextlib import redirect_stdout

import cv2
import numpy as np
import pytest
import yaml
from PIL import Image
from scipy import ndimage

from synth.effects import REALISTIC, ColorResponseParams, EffectContext, apply_effects, effects_params_from_dict
from synth.effects.color import to_uint8
from synth.effects.color_response import apply_color_response
from synth.effects.compression import jpeg_roundtrip
from synth.effects.params import realistic_params
from synth.geometry.board import board_coordinates, board_object_points, board_pose
from synth.resources import camera_dir, load_camera
from tests.paths import REPO

ROOT = REPO
_spec = importlib.util.spec_from_file_location("calibrate_response", ROOT / "scripts" / "calibrate_response.py")
cal = importlib.util.module_from_spec(_spec)
sys.modules["calibrate_response"] = cal
_spec.loader.exec_module(cal)

CALIBRATED = ("mirocam", "mirocam-dataset", "mirocam-fisheye", "mirocam-omni",
              "pillcam", "pillcam-cam2", "pillcam-fisheye", "pillcam-fisheye-cam2")
CALIBRATED_EFFECTS = ("vignetting", "sensor_blur", "noise", "color_response", "compression")


def textured(h: int = 96, w: int = 128, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:h, 0:w]
    base = 128 + 60 * np.sin(u / 6.0) * np.cos(v / 9.0)
    return np.clip(base[..., None] + rng.normal(0, 10, (h, w, 3)), 0, 255).astype(np.uint8)


def jpeg_bytes(rgb: np.ndarray, quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes()


# --- JPEG ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("quality", [30, 50, 75, 90, 97])
def test_jpeg_quality_from_quantisation_tables(quality):
    data = jpeg_bytes(textured(), quality)
    tables = cal.jpeg_quant_tables(data)
    assert cal.ijg_quality(tables[0]) == (quality, 0.0)  # exact: the table is IJG's at that quality
    # the DQT parser agrees with Pillow's reading of the same file (natural order)
    pil = Image.open(io.BytesIO(data)).quantization
    assert np.array_equal(tables[0].ravel(), np.array(pil[0]))
    assert cal.jpeg_sampling(data) == "4:2:0"
    assert np.array_equal(cal.ijg_table(50), cal.STD_LUMA_TABLE)


def test_recompression_dip_and_blockiness_find_a_decoded_jpeg():
    img = textured(128, 128)
    decoded = jpeg_roundtrip(img, 75)  # e.g. a JPEG saved again as PNG
    assert cal.recompression_dip(decoded) in (74, 75, 76)
    assert cal.recompression_dip(img) is None  # never JPEG-compressed
    y = cv2.cvtColor(decoded, cv2.COLOR_RGB2YCrCb)[..., 0]
    assert cal.blockiness(y) > 1.1
    assert abs(cal.blockiness(cv2.cvtColor(img, cv2.COLOR_RGB2YCrCb)[..., 0]) - 1.0) < 0.05
    q, ratios = cal.blockiness_quality(jpeg_roundtrip(cv2.GaussianBlur(img, (0, 0), 1.2), 80))
    assert 70 <= q <= 90 and ratios["luma"] > 1.0


# --- blur --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sigma", [0.7, 1.2, 2.0, 2.8])
def test_edge_sigma_of_a_blurred_checkerboard(sigma):
    img, corners = cal.synthetic_checkerboard(160, 20.0, 9.0, sigma, 0.6, 0.03, (5, 4))
    got = cal.edge_sigma(img, corners, (5, 4))
    assert got["sigma_px"] == pytest.approx(sigma, rel=0.1)
    assert got["edges"] >= 25
    assert cal.mtf50_gaussian(sigma) == pytest.approx(np.sqrt(np.log(2) / 2) / (np.pi * sigma))


def test_edge_sigma_survives_8bit_noise_and_jpeg():
    img, corners = cal.synthetic_checkerboard(160, 20.0, 21.0, 1.5, 0.6, 0.03, (5, 4))
    rng = np.random.default_rng(3)
    rgb = to_uint8(np.clip(img[..., None] + rng.normal(0, 0.01, img.shape + (3,)), 0, 1).astype(np.float32))
    lin = cal.device_decode(jpeg_roundtrip(rgb, 90)[..., 1], 1.0, 2.2)
    assert cal.edge_sigma(lin, corners, (5, 4))["sigma_px"] == pytest.approx(1.5, rel=0.1)
    mapped = cal.jpeg_sigma_map(75, np.array([1.0, 2.0]), 0.6, 0.03)
    assert np.all(np.abs(mapped - [1.0, 2.0]) < 0.2)  # q75 changes the edge width only a little


def test_effect_sigma_inverts_the_discrete_kernel():
    assert cal.kernel_sigma(2.0) == pytest.approx(2.0, rel=0.02)
    assert cal.kernel_sigma(0.4) < 0.4  # OpenCV's sampled kernel is narrower than asked for small sigma
    s = cal.effect_sigma(1.2)
    assert cal.kernel_sigma(s) ** 2 == pytest.approx(1.2**2 - 1.0 / 12.0, rel=0.02)
    assert cal.effect_sigma(0.2) == 0.0


# --- noise -------------------------------------------------------------------------------------------


def _levels(n: int = 40) -> np.ndarray:
    g = np.linspace(20, 230, n)
    return np.stack([g, g, g], axis=1)


def test_noise_fit_recovers_gain_and_read_std_on_flat_patches():
    neutral = ColorResponseParams(enabled=True)
    levels = _levels()
    for gain, read in ((1e-3, 4e-3), (2e-4, 1e-2)):
        measured = cal.simulate_patch_std(levels, gain, read, neutral, None, size=24, seed=99)  # other noise draw
        fit = cal.fit_noise(levels, measured, neutral, None)
        assert fit["gain"] == pytest.approx(gain, rel=0.3)
        assert fit["read_std"] == pytest.approx(read, rel=0.3)


def test_noise_fit_through_jpeg_and_a_noise_free_twin():
    """The chain (noise, JPEG q75) on a synthetic board; the twin of the measured frame gives back
    the noise it was made with."""
    img, _ = cal.synthetic_checkerboard(192, 24.0, 6.0, 1.0, 0.7, 0.05, (6, 5))
    v, u = np.mgrid[0:192, 0:192]
    lin = (img * (1.0 - 0.4 * ((u - 96) ** 2 + (v - 96) ** 2) / 96**2))[..., None].repeat(3, axis=2)
    lin = lin.astype(np.float32)
    gain, read = 5e-4, 6e-3
    rng = np.random.default_rng(5)
    noisy = lin + np.sqrt(gain * lin + read**2) * rng.standard_normal(lin.shape, dtype=np.float32)
    frame = jpeg_roundtrip(to_uint8(noisy), 75)
    # cells: the squares of the synthetic board, 4 px from their edges
    q = (np.stack([u - 95.5, v - 95.5], -1) @ cal_rotation(6.0)) / 24.0 + np.array([2.5, 2.0])
    cell = (np.floor(q[..., 0]).astype(int) + 10) * 100 + np.floor(q[..., 1]).astype(int) + 10
    interior = (ndimage.minimum_filter(cell, 9) == cell) & (ndimage.maximum_filter(cell, 9) == cell)
    neutral = ColorResponseParams(enabled=True)
    geometry = cal.cell_geometry(cell, interior)
    twin = cal.make_twin(frame, geometry, neutral)
    means, stds = cal.measure_cells(frame, geometry)
    keep = np.where(means[:, 1] > 8, stds[:, 1], np.nan)
    fit = cal.fit_noise_grid(keep, lambda g, r: cal.simulate_twin_std([twin], g, r, neutral, 75)[:, 1])
    assert np.sqrt(fit["gain"] * 0.3 + fit["read_std"] ** 2) == pytest.approx(np.sqrt(gain * 0.3 + read**2),
                                                                              rel=0.25)
    assert fit["read_std"] < 3 * read and fit["gain"] < 3 * gain


def cal_rotation(angle_deg: float) -> np.ndarray:
    a = np.radians(angle_deg)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def test_detrended_std_ignores_smooth_gradients():
    rng = np.random.default_rng(0)
    v, u = np.mgrid[0:30, 0:30].astype(float)
    values = 50 + 2 * u - 0.05 * v * v + 0.03 * u * v + rng.normal(0, 1.5, u.shape)
    assert cal.detrended_std(values.ravel(), u.ravel(), v.ravel()) == pytest.approx(1.5, rel=0.1)


# --- response and vignetting ----------------------------------------------------------------------


def test_color_response_fit_recovers_gains_and_gammas():
    wb, gamma = (0.55, 1.0, 1.2), (1.9, 2.2, 2.6)
    p = ColorResponseParams(enabled=True, white_balance=wb, gamma=gamma)
    x = np.linspace(0.02, 0.75, 4000, dtype=np.float32)
    lin = np.repeat(x[:, None, None], 3, axis=2).reshape(-1, 1, 3)
    white = to_uint8(apply_color_response(lin, EffectContext(), p)).reshape(-1, 3).astype(float)
    white = white[(white.max(1) < cal.SATURATED) & (white.min(1) > cal.DARK)]
    fit = cal.fit_color_response(white)
    np.testing.assert_allclose(fit["white_balance"], wb, rtol=0.05)
    np.testing.assert_allclose(fit["gamma"], gamma, rtol=0.05)
    assert fit["rms_dn"] < 1.0


def test_device_encode_matches_the_effect_and_inverts():
    p = ColorResponseParams(enabled=True, white_balance=(0.7, 1.0, 1.1), gamma=(1.6, 1.05, 1.3), black_point=0.06)
    x = np.linspace(0.0, 0.9, 50, dtype=np.float32)
    out = to_uint8(apply_color_response(np.repeat(x[:, None, None], 3, 2), EffectContext(), p))[:, 0, :]
    for c in range(3):
        expected = cal.device_encode(x, p.white_balance[c], p.gamma[c], p.black_point)
        assert np.abs(out[:, c] - expected).max() <= 0.6  # the same curve, up to 8-bit rounding
    v = np.array([10.0, 100.0, 200.0])
    assert np.allclose(cal.device_encode(cal.device_decode(v, 0.7, 1.6, 0.06), 0.7, 1.6, 0.06), v)


def test_tone_curve_fit_recovers_gamma_and_black_point():
    rng = np.random.default_rng(1)
    gamma, bp, rho, coeffs, rn = 1.3, 0.05, 0.08, np.array([-0.3]), 170.0
    white, black = [], []
    for f, scale in enumerate((0.3, 0.45, 0.6, 0.8)):
        r = rng.uniform(0, 150, 80)
        e = rng.uniform(0.3, 2.0, 80)
        lin = scale * cal.polynomial_gain(r / rn, coeffs) * e
        w = cal.device_encode(lin, 1.0, gamma, bp) + rng.normal(0, 0.5, 80)
        b = cal.device_encode(rho * lin, 1.0, gamma, bp) + rng.normal(0, 0.5, 80)
        ok = w < 250
        white.append(np.stack([np.full(ok.sum(), f), r[ok], e[ok], w[ok]], 1))
        black.append(np.stack([np.full(80, f), r, e, np.clip(b, 0, 255)], 1))
    fit = cal.fit_tone_curve(np.concatenate(white), np.concatenate(black), rn, n_terms=1)
    assert fit["gamma"] == pytest.approx(gamma, abs=0.05)
    assert fit["black_point"] == pytest.approx(bp, abs=0.01)
    assert fit["ink_reflectance"] == pytest.approx(rho, rel=0.15)
    assert not fit["at_bound"]


def test_vignetting_fit_recovers_a_known_profile():
    rng = np.random.default_rng(2)
    coeffs, rn = np.array([-0.9, 2.2, -1.8]), 178.0
    frames, radii, values = [], [], []
    for f, scale in enumerate((0.2, 0.35, 0.5, 0.7, 0.9)):
        r = np.linspace(2, 175, 60) + rng.uniform(-1, 1, 60)
        frames.append(np.full(60, f))
        radii.append(r)
        values.append(scale * cal.polynomial_gain(r / rn, coeffs) * (1 + rng.normal(0, 0.01, 60)))
    f, r, v = (np.concatenate(a) for a in (frames, radii, values))
    got, scales, rms = cal.fit_vignetting(f, r, v, rn, 3)
    rho = np.linspace(0, 0.98, 50)
    np.testing.assert_allclose(cal.polynomial_gain(rho, got), cal.polynomial_gain(rho, coeffs), atol=0.02)
    np.testing.assert_allclose(scales, (0.2, 0.35, 0.5, 0.7, 0.9), rtol=0.02)
    assert rms < 0.02
    cf, _ = cal.fit_cos4(f, r, 0.6 / (1 + 1.5 * (r / rn) ** 2) ** 2 * np.ones_like(v), rn)
    assert cf == pytest.approx(1 / 2.5**2, rel=0.01)


def test_board_pose_and_led_irradiance():
    camera = load_camera("mirocam-dataset")
    R = cv2.Rodrigues(np.array([0.15, -0.1, 0.05]))[0]
    t = np.array([-0.006, -0.005, 0.015])
    obj = board_object_points((7, 6), 0.002)
    corners = camera.project(obj @ R.T + t)[0]
    R2, t2, rms = board_pose(camera, corners, (7, 6), 0.002)
    assert rms < 1e-3 and np.allclose(R2, R, atol=1e-5) and np.allclose(t2, t, atol=1e-7)
    points, q, valid = board_coordinates(camera, R, t, 0.002)
    v, u = np.round(corners[9][::-1]).astype(int)
    assert valid[v, u] and np.allclose(q[v, u], [2, 1], atol=0.6)
    # LEDs: on the axis of a frontal plane, the irradiance falls ~ 1 / d^2 far from the ring
    pts = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, 0.10]])
    e = cal.led_irradiance(pts, np.array([0.0, 0.0, 1.0]), 6)
    assert e[0] / e[1] == pytest.approx(4.0, rel=0.02)
    off = cal.led_irradiance(np.array([[0.01, 0.0, 0.01]]), np.array([0.0, 0.0, 1.0]), 6)
    assert off[0] < cal.led_irradiance(np.array([[0.0, 0.0, 0.01]]), np.array([0.0, 0.0, 1.0]), 6)[0]


# --- the calibrated presets ----------------------------------------------------------------------


def _render_defaults(name: str) -> dict:
    return yaml.safe_load((camera_dir() / f"{name}.yaml").read_text())["render_defaults"]


@pytest.mark.parametrize("name", CALIBRATED)
def test_camera_presets_carry_a_valid_calibrated_response(name):
    block = _render_defaults(name)
    params = effects_params_from_dict(block["effects"])
    # PillCam's sensor also blooms (specular, calibrated on the ex-vivo glint statistics: docs/look.md)
    extra = {"specular"} if name.startswith("pillcam") else set()
    assert set(params.enabled) == set(CALIBRATED_EFFECTS) | extra
    assert not params.exposure.enabled and not params.defocus.enabled
    assert params.vignetting.profile and params.vignetting.radius_px > 0
    assert params.color_response.white_balance[1] == 1.0  # green is the reference
    # `--effects realistic` on top of the preset renders exactly the REALISTIC look, `--effects none` nothing
    realistic = {k: {**block["effects"].get(k, {}), **v} for k, v in REALISTIC.items()}
    assert effects_params_from_dict(realistic) == realistic_params()
    none = {k: {**block["effects"].get(k, {}), "enabled": False} for k in REALISTIC}
    assert effects_params_from_dict(none).enabled == ()
    # the preset's frame: content stays inside the image circle, the chain runs
    camera = load_camera(name)
    rgb = np.full((camera.height, camera.width, 3), 150, np.uint8)
    mask = camera.valid_pixels()
    out = apply_effects(rgb, EffectContext(camera=camera, mask=mask), params)
    assert out.shape == rgb.shape and not out[~mask].any() and out[mask].any()


def test_both_devices_presets_agree_with_their_camera_1():
    for a, b in (("mirocam", "mirocam-dataset"), ("mirocam", "mirocam-fisheye"), ("mirocam", "mirocam-omni"),
                 ("pillcam", "pillcam-cam2"), ("pillcam", "pillcam-fisheye"), ("pillcam", "pillcam-fisheye-cam2")):
        assert _render_defaults(a) == _render_defaults(b), (a, b)


# --- the real frames -----------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.skipif(not (cal.REFERENCE_DIR / "mirocam_checkerboard_1.jpg").is_file()
                    or not (cal.REFERENCE_DIR / "pillcam_cam1_checkerboard.png").is_file(),
                    reason="reference frames not available")
def test_script_runs_on_the_real_frames():
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert cal.main(["--fast", "--max-frames", "2"]) == 0
    lines = buf.getvalue().strip().splitlines()
    result = json.loads(lines[-1])
    miro, pill = result["mirocam"], result["pillcam"]
    assert miro["jpeg"]["quality"] == 75 and miro["jpeg"]["exact"] and miro["jpeg"]["sampling"] == "4:2:0"
    assert max(miro["pose"]["rms_px"]) < 1.5 and pill["pose"]["rms_px"][0] < 1.0
    assert 40 <= pill["jpeg"]["quality"] <= 100
    for dev in (miro, pill):
        params = effects_params_from_dict(dev["render_defaults"]["effects"])
        assert set(params.enabled) == set(CALIBRATED_EFFECTS)
        assert 0.2 < dev["blur"]["sigma_px_measured"] < 3.0
        assert dev["color_response"]["white_balance"][2] > dev["color_response"]["white_balance"][0]  # bluish
    assert any(line.startswith("mirocam: JPEG quality 75") for line in lines)
