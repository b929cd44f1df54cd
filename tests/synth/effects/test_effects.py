"""Lens and sensor effects (synth.effects): each effect measured on tiny synthetic frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from synth.config import ConfigError
from synth.effects import (
    EFFECT_IDS,
    EFFECT_ORDER,
    REALISTIC,
    ChromaticAberrationParams,
    ColorResponseParams,
    CompressionParams,
    DefocusParams,
    EffectContext,
    EffectsParams,
    ExposureParams,
    MotionBlurParams,
    NoiseParams,
    SensorBlurParams,
    SpecularParams,
    VignettingParams,
    apply_effects,
    auto_exposure_gain,
    defocus_sigma,
    effects_params_from_dict,
    flicker_gain,
    frame_rng,
    image_motion,
    noise_std,
    profile_gain,
    realistic_params,
    response_curve,
    vignetting_gain,
    vignetting_profile_gain,
)
from synth.effects.apply import LINEAR_EFFECTS
from synth.effects.color import to_linear, to_uint8
from synth.geometry.camera import CameraModel, Distortion
from synth.geometry.transforms import make_pose

DOF = (0.007, 0.020)


def only(**kw) -> EffectsParams:
    """EffectsParams with the given effects enabled (others disabled)."""
    out = {}
    for name, values in kw.items():
        cls = type(getattr(EffectsParams(), name))
        out[name] = cls(enabled=True, **values)
    return EffectsParams(**out)


def flat(value: int, h: int = 64, w: int = 64) -> np.ndarray:
    return np.full((h, w, 3), value, np.uint8)


def pinhole(size: int = 64, f: float = 50.0, k1: float = 0.0) -> CameraModel:
    c = (size - 1) / 2
    return CameraModel("test", size, size, f, f, c, c, distortion=Distortion(k1=k1))


def lin(img: np.ndarray) -> np.ndarray:
    return to_linear(img).astype(np.float64)


def test_order_constant_and_defaults():
    assert EFFECT_ORDER == ("vignetting", "defocus", "motion_blur", "chromatic_aberration", "sensor_blur", "noise",
                            "exposure", "specular", "color_response", "compression")
    assert tuple(f.name for f in dataclasses.fields(EffectsParams)) == EFFECT_ORDER
    assert tuple(LINEAR_EFFECTS) == EFFECT_ORDER[:-1]
    assert EffectsParams().enabled == ()
    assert realistic_params().enabled == EFFECT_ORDER


def test_disabled_is_exact_identity():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    ctx = EffectContext(3, 1.0, 7, depth=np.full((48, 64), 0.01, np.float32),
                        T_prev_from_cur=make_pose(np.eye(3), [0.01, 0, 0]), depth_of_field_m=DOF)
    out = apply_effects(rgb, ctx, EffectsParams())
    assert out is not rgb and np.array_equal(out, rgb)
    # enabled but neutral settings also leave the frame bit-exact (linear round trip is lossless)
    neutral = only(vignetting={"corner_factor": 1.0}, chromatic_aberration={"k": 0.0},
                   noise={"gain": 0.0, "read_std": 0.0})
    assert np.array_equal(apply_effects(rgb, ctx, neutral), rgb)
    assert np.array_equal(to_uint8(to_linear(rgb)), rgb)


def test_vignetting_drops_to_corner_factor():
    assert np.isclose(vignetting_gain((65, 65), (32.0, 32.0), 0.5)[0, 0], 0.5, atol=1e-6)
    out = apply_effects(flat(200, 65, 65), EffectContext(), only(vignetting={"corner_factor": 0.5}))
    x = lin(out)
    assert np.array_equal(out[32, 32], [200, 200, 200])
    assert x[0, 0, 0] / x[32, 32, 0] == pytest.approx(0.5, rel=0.02)
    assert x[0, 32, 0] > x[0, 0, 0] and x[16, 16, 0] > x[0, 0, 0]  # radial, monotonic
    # with a mask the reference radius is the farthest content pixel
    mask = np.zeros((65, 65), bool)
    mask[22:43, 22:43] = True
    out = apply_effects(flat(200, 65, 65), EffectContext(mask=mask), only(vignetting={"corner_factor": 0.5}))
    assert lin(out)[22, 22, 0] / lin(out)[32, 32, 0] == pytest.approx(0.5, rel=0.02)
    assert not out[~mask].any()


def test_defocus_sharp_in_focus_blurred_outside():
    p = DefocusParams(enabled=True)
    d = np.array([0.007, 0.012, 0.020, 0.005, 0.003, 0.05, 0.2, 0.0], np.float32)
    s = defocus_sigma(d, DOF, p)
    assert np.all(s[:3] == 0)  # inside the depth of field: exactly sharp
    assert 0 < s[3] < s[4] <= p.max_sigma_px and 0 < s[5] < s[6]
    assert s[7] == p.max_sigma_px  # no surface: maximum blur
    edge = flat(40)
    edge[:, 32:] = 220
    sharp = apply_effects(edge, EffectContext(depth=np.full((64, 64), 0.012, np.float32), depth_of_field_m=DOF),
                          only(defocus={}))
    assert np.array_equal(sharp, edge)
    near = apply_effects(edge, EffectContext(depth=np.full((64, 64), 0.002, np.float32), depth_of_field_m=DOF),
                         only(defocus={}))
    row = near[32, :, 0].astype(int)
    assert ((row > 45) & (row < 215)).sum() >= 6  # the edge spreads over several pixels
    assert np.array_equal(near[:, :, 0], near[:, :, 1])  # grey stays grey
    # depth-dependent: sharp where in focus, blurred where too close, in one frame
    depth = np.full((64, 64), 0.012, np.float32)
    depth[32:] = 0.002
    mixed = apply_effects(edge, EffectContext(depth=depth, depth_of_field_m=DOF), only(defocus={}))
    assert np.array_equal(mixed[:20], edge[:20]) and not np.array_equal(mixed[44:], edge[44:])


def _stripes(axis: int) -> np.ndarray:
    img = flat(30)
    idx = np.arange(64) // 4 % 2 == 0
    if axis == 1:
        img[:, idx] = 220
    else:
        img[idx, :] = 220
    return img


def test_motion_blur_zero_motion_identity_and_axis():
    cam = pinhole()
    depth = np.full((64, 64), 0.02, np.float32)
    p = only(motion_blur={"exposure_fraction": 1.0})
    still = EffectContext(depth=depth, camera=cam, T_prev_from_cur=np.eye(4))
    img = _stripes(axis=1)
    assert np.array_equal(apply_effects(img, still, p), img)
    assert np.array_equal(apply_effects(img, EffectContext(depth=depth, camera=cam), p), img)  # frame 0
    # the camera moved +2 mm along its x axis since the previous frame: image motion -f*tx/z = -5 px in u
    moved = EffectContext(depth=depth, camera=cam, T_prev_from_cur=make_pose(np.eye(3), [0.002, 0.0, 0.0]))
    flow = image_motion(moved)
    np.testing.assert_allclose(flow[..., 0], -5.0, atol=1e-4)
    np.testing.assert_allclose(flow[..., 1], 0.0, atol=1e-4)
    vertical_stripes = apply_effects(img, moved, p)  # varies along u: blurred
    horizontal_stripes = apply_effects(_stripes(axis=0), moved, p)  # varies along v only: unchanged
    assert np.abs(vertical_stripes.astype(int) - img).mean() > 40
    assert np.abs(horizontal_stripes.astype(int) - _stripes(axis=0)).max() <= 1
    # a distorted camera: the same machinery through project/unproject
    moved_d = dataclasses.replace(moved, camera=pinhole(k1=-0.1))
    assert np.abs(apply_effects(img, moved_d, p).astype(int) - img).mean() > 30


def _edge_position(profile: np.ndarray) -> float:
    """Sub-pixel position of the bright-to-dark 50 % crossing of a 1-D linear profile."""
    half = 0.5 * (profile.max() + profile.min())
    i = int(np.nonzero((profile[:-1] >= half) & (profile[1:] < half))[0][0])
    return i + (profile[i] - half) / (profile[i] - profile[i + 1])


def test_chromatic_aberration_shifts_red_out_blue_in():
    img = flat(20, 129, 129)
    img[:, :104] = 200  # edge between columns 103 and 104: 39.5 px right of the centre (64, 64)
    k = 0.05
    out = lin(apply_effects(img, EffectContext(), only(chromatic_aberration={"k": k})))
    r, g, b = (_edge_position(out[64, :, c]) for c in range(3))
    assert g == pytest.approx(103.5, abs=0.01)
    assert r - g == pytest.approx(39.5 * k, abs=0.15)  # red magnified: outward
    assert g - b == pytest.approx(39.5 * k, abs=0.15)  # blue shrunk: inward
    # on the other side of the centre the red edge moves the other way (radial, not a shift)
    img2 = flat(200, 129, 129)
    img2[:, :25] = 20  # dark-to-bright at 24.5 (39.5 px left of the centre)
    out2 = lin(apply_effects(img2, EffectContext(), only(chromatic_aberration={"k": k})))
    r2, g2 = (_edge_position(out2[64, ::-1, c]) for c in (0, 1))  # reversed: bright-to-dark
    assert r2 - g2 == pytest.approx(39.5 * k, abs=0.15)


def test_noise_matches_model_and_is_reproducible():
    p = NoiseParams(enabled=True, gain=1e-3, read_std=0.01)
    img = flat(128, 96, 96)
    x = float(lin(img)[0, 0, 0])
    ctx = EffectContext(frame_index=5, seed=11)
    out = apply_effects(img, ctx, EffectsParams(noise=p))
    noisy = lin(out)
    expected = float(noise_std(np.float32(x), p))
    assert expected == pytest.approx(np.sqrt(1e-3 * x + 1e-4), rel=1e-5)
    assert noisy.std() == pytest.approx(expected, rel=0.08)
    assert noisy.mean() == pytest.approx(x, abs=0.002)
    assert np.array_equal(out, apply_effects(img, ctx, EffectsParams(noise=p)))
    assert not np.array_equal(out, apply_effects(img, dataclasses.replace(ctx, frame_index=6), EffectsParams(noise=p)))
    # shot noise grows with the signal
    bright = lin(apply_effects(flat(230, 96, 96), ctx, EffectsParams(noise=p)))
    assert bright.std() > noisy.std()


def test_flicker_and_auto_exposure_reproducible_and_order_independent():
    p = ExposureParams(enabled=True, ae_strength=1.0, target_mean=0.2, flicker_amplitude=0.1, flicker_jitter=0.03)
    gains = [flicker_gain(i / 3.0, i, 4, p) for i in range(12)]
    assert gains == [flicker_gain(i / 3.0, i, 4, p) for i in reversed(range(12))][::-1]
    assert gains != [flicker_gain(i / 3.0, i, 5, p) for i in range(12)]
    assert np.std(gains) > 0.01 and all(0.8 < g < 1.2 for g in gains)
    dark = flat(100)
    assert auto_exposure_gain(lin(dark).astype(np.float32), None, p) * lin(dark).mean() == pytest.approx(0.2, rel=1e-4)
    weak = dataclasses.replace(p, ae_strength=0.0)
    assert auto_exposure_gain(lin(dark).astype(np.float32), None, weak) == 1.0
    clipped = dataclasses.replace(p, max_gain=1.5)
    assert auto_exposure_gain(lin(dark).astype(np.float32), None, clipped) == 1.5
    params = EffectsParams(exposure=p)
    frames = {i: flat(90 + 12 * i) for i in range(6)}
    forward = {i: apply_effects(frames[i], EffectContext(i, i / 3.0, 9), params) for i in range(6)}
    backward = {i: apply_effects(frames[i], EffectContext(i, i / 3.0, 9), params) for i in (5, 3, 1, 0, 2, 4)}
    assert all(np.array_equal(forward[i], backward[i]) for i in range(6))
    # AE brings differently exposed frames close to the same mean, flicker keeps them slightly apart
    means = [lin(forward[i]).mean() for i in range(6)]
    assert max(means) / min(means) < 1.3 and lin(frames[5]).mean() / lin(frames[0]).mean() > 2


def test_specular_highlights_saturate_with_halo():
    img = flat(150, 33, 33)
    img[16, 16] = (250, 245, 240)  # linear ~0.9+: above the threshold
    p = only(specular={"threshold": 0.8, "softness": 0.05, "halo_sigma_px": 2.0, "halo_strength": 1.0})
    out = apply_effects(img, EffectContext(), p)
    assert np.array_equal(out[16, 16], [255, 255, 255])
    assert np.all(out[16, 18] > img[16, 18])  # halo around the highlight
    assert np.array_equal(out[0, 0], img[0, 0])  # far away: unchanged
    below = flat(150, 33, 33)
    assert np.array_equal(apply_effects(below, EffectContext(), p), below)


def test_jpeg_lowers_psnr_at_lower_quality():
    rng = np.random.default_rng(1)
    v, u = np.mgrid[0:64, 0:64]
    base = 120 + 60 * np.sin(u / 5.0) * np.cos(v / 7.0)
    img = np.clip(base[..., None] + rng.normal(0, 12, (64, 64, 3)), 0, 255).astype(np.uint8)

    def psnr(q: int) -> float:
        out = apply_effects(img, EffectContext(), EffectsParams(compression=CompressionParams(True, q)))
        return float(10 * np.log10(255.0**2 / np.mean((out.astype(float) - img) ** 2)))

    p95, p50, p10 = psnr(95), psnr(50), psnr(10)
    assert np.isfinite(p95) and p95 > p50 > p10


def test_mask_keeps_outside_black_after_every_effect():
    rng = np.random.default_rng(2)
    img = rng.integers(50, 256, (64, 64, 3), dtype=np.uint8)
    v, u = np.mgrid[0:64, 0:64]
    mask = np.hypot(u - 31.5, v - 31.5) < 28
    depth = np.where(mask, 0.004, 0.0).astype(np.float32)
    ctx = EffectContext(2, 0.5, 1, depth=depth, camera=pinhole(), mask=mask, depth_of_field_m=DOF,
                        T_prev_from_cur=make_pose(np.eye(3), [0.001, 0.0005, 0.001]))
    for name in EFFECT_ORDER:
        out = apply_effects(img, ctx, EffectsParams(**{name: dataclasses.replace(getattr(realistic_params(), name))}))
        assert not out[~mask].any(), name
        assert out[mask].any(), name
    full = apply_effects(img, ctx, realistic_params())
    assert full.dtype == np.uint8 and full.shape == img.shape and not full[~mask].any()
    assert np.array_equal(apply_effects(img, ctx, realistic_params()), full)  # deterministic


def test_params_build_and_validate():
    assert effects_params_from_dict(REALISTIC) == realistic_params()
    assert effects_params_from_dict(realistic_params().to_dict()) == realistic_params()
    assert effects_params_from_dict({}) == EffectsParams()
    assert realistic_params().exposure.flicker_frequencies_hz == (0.23, 0.71, 1.9)
    bad = [
        {"noise": {"gain": -1.0}},
        {"noise": {"colour": 1.0}},
        {"sharpen": {}},
        {"vignetting": {"corner_factor": 1.5}},
        {"compression": {"quality": 0}},
        {"compression": {"quality": 50.5}},
        {"exposure": {"min_gain": 2.0, "max_gain": 1.0}},
        {"exposure": {"flicker_frequencies_hz": [1.0, 2.0]}},
        {"defocus": {"enabled": "yes"}},
        {"motion_blur": {"exposure_fraction": 2.0}},
    ]
    for data in bad:
        with pytest.raises(ConfigError) as err:
            effects_params_from_dict(data)
        assert "\n" not in str(err.value) and "effects." in str(err.value)
    with pytest.raises(ConfigError):
        SpecularParams(threshold=0.0)
    with pytest.raises(ConfigError):
        ChromaticAberrationParams(k=0.5)
    with pytest.raises(ConfigError):
        VignettingParams(corner_factor=0.0)
    with pytest.raises(ConfigError):
        MotionBlurParams(samples=1)


def test_context_errors_are_clear():
    img = flat(100)
    with pytest.raises(ValueError, match="depth_of_field"):
        apply_effects(img, EffectContext(depth=np.ones((64, 64), np.float32)), only(defocus={}))
    with pytest.raises(ValueError, match="shape"):
        apply_effects(img, EffectContext(mask=np.ones((8, 8), bool)), only(noise={}))
    with pytest.raises(ValueError, match="uint8"):
        apply_effects(img.astype(np.float32), EffectContext(), EffectsParams())


def test_effect_order_is_the_params_field_order_and_the_apply_order():
    import dataclasses

    from synth.effects.apply import LINEAR_EFFECTS
    from synth.effects.context import EFFECT_ORDER
    from synth.effects.params import EffectsParams

    assert tuple(f.name for f in dataclasses.fields(EffectsParams)) == EFFECT_ORDER
    assert tuple(LINEAR_EFFECTS) + ("compression",) == EFFECT_ORDER


# --- sensor blur, colour response, polynomial vignetting -----------------------------------------


def test_random_stream_ids_are_stable():
    # the ids of the original effects never move when effects are added (same draws as before)
    assert EFFECT_IDS == {"vignetting": 1, "defocus": 2, "motion_blur": 3, "chromatic_aberration": 4, "noise": 5,
                          "exposure": 6, "specular": 7, "compression": 8, "sensor_blur": 9, "color_response": 10}
    a = frame_rng(3, 4, "noise").standard_normal(5)
    assert np.array_equal(a, np.random.default_rng([3, 4, 5]).standard_normal(5))


def test_new_effects_disabled_or_neutral_keep_frames_unchanged():
    rng = np.random.default_rng(4)
    rgb = rng.integers(0, 256, (56, 56, 3), dtype=np.uint8)
    ctx = EffectContext(1, 0.5, 2)
    neutral = only(sensor_blur={"sigma_px": 0.0}, color_response={}, vignetting={"profile": (), "corner_factor": 1.0})
    assert np.array_equal(apply_effects(rgb, ctx, neutral), rgb)
    assert EffectsParams().sensor_blur.enabled is False and EffectsParams().color_response.enabled is False
    # REALISTIC has the new effects on but neutral: the same frame as without them
    base = dataclasses.replace(realistic_params(), sensor_blur=SensorBlurParams(),
                               color_response=ColorResponseParams())
    depth = np.full((56, 56), 0.012, np.float32)
    full = EffectContext(3, 1.0, 7, depth=depth, camera=pinhole(56), depth_of_field_m=DOF,
                         T_prev_from_cur=make_pose(np.eye(3), [0.001, 0, 0]))
    assert np.array_equal(apply_effects(rgb, full, realistic_params()), apply_effects(rgb, full, base))


def test_sensor_blur_keeps_flat_and_mean_and_widens_edges():
    p = only(sensor_blur={"sigma_px": 1.5})
    flat_img = flat(137, 48, 48)
    out = apply_effects(flat_img, EffectContext(), p)
    assert out.dtype == np.uint8 and out.shape == flat_img.shape
    assert np.array_equal(out, flat_img)  # a flat frame stays flat
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    blurred = apply_effects(img, EffectContext(), p)
    assert lin(blurred).mean() == pytest.approx(lin(img).mean(), rel=0.01)  # the PSF keeps the mean
    assert lin(blurred).std() < 0.5 * lin(img).std()
    assert np.array_equal(blurred, apply_effects(img, EffectContext(), p))  # deterministic
    edge = flat(30)
    edge[:, 32:] = 220
    widths = []
    for sigma in (0.8, 2.0):
        row = lin(apply_effects(edge, EffectContext(), only(sensor_blur={"sigma_px": sigma})))[32, :, 1]
        lo, hi = row.min(), row.max()
        widths.append(((row > lo + 0.1 * (hi - lo)) & (row < hi - 0.1 * (hi - lo))).sum())
    assert widths[0] < widths[1]
    # equals a Gaussian of that sigma: the 10-90 % width of an erf edge is 2.56 sigma
    row = lin(apply_effects(edge, EffectContext(), only(sensor_blur={"sigma_px": 3.0})))[32, :, 1]
    t = (row - row.min()) / (row.max() - row.min())
    x = np.arange(64)
    width = np.interp(0.9, t, x) - np.interp(0.1, t, x)
    assert width == pytest.approx(2.563 * 3.0, rel=0.05)


def test_sensor_blur_respects_the_mask():
    mask = np.zeros((48, 48), bool)
    mask[8:40, 8:40] = True
    out = apply_effects(flat(180, 48, 48), EffectContext(mask=mask), only(sensor_blur={"sigma_px": 2.0}))
    assert not out[~mask].any()
    assert np.all(out[mask] == 180)  # the black outside does not darken the rim


def test_color_response_white_patch_gets_the_white_balance_gains():
    gains = (0.6, 1.0, 1.25)
    img = flat(150, 16, 16)
    x = float(lin(img)[0, 0, 0])
    out = apply_effects(img, EffectContext(), only(color_response={"white_balance": gains}))
    expected = to_uint8(np.array([[[x * g for g in gains]]], np.float32))[0, 0]
    assert np.array_equal(out[0, 0], expected) and np.all(out == out[0, 0])
    assert lin(out)[0, 0, 0] / lin(out)[0, 0, 1] == pytest.approx(0.6, rel=0.02)
    assert lin(out)[0, 0, 2] / lin(out)[0, 0, 1] == pytest.approx(1.25, rel=0.02)


def test_color_response_white_clip_renders_saturated_pixels_white():
    params = {"white_balance": (0.6, 1.0, 1.1), "gamma": (1.7, 1.1, 1.3), "white_clip": 0.9}
    out = apply_effects(flat(255, 8, 8), EffectContext(), only(color_response=params))
    assert np.all(out == 255)  # a saturated sensor pixel has lost its colour: white
    dim = flat(150, 8, 8)  # far below the clip: exactly as without it
    no_clip = apply_effects(dim, EffectContext(), only(color_response={**params, "white_clip": 0.0}))
    assert np.array_equal(apply_effects(dim, EffectContext(), only(color_response=params)), no_clip)
    with pytest.raises(ConfigError, match="white_clip"):
        only(color_response={"white_clip": 1.0})


def test_color_response_curve_gamma_and_black_point():
    x = np.linspace(0.0, 1.0, 11, dtype=np.float32)
    assert np.allclose(response_curve(x, 2.2), x, atol=1e-6)  # 2.2: the chain's own encoding
    # gamma 1: the 8-bit value becomes linear in light
    enc = to_uint8(np.repeat(response_curve(x, 1.0)[:, None, None], 3, 2))[:, 0, 0]
    assert np.abs(enc.astype(int) - 255 * x).max() <= 0.5 + 1e-3
    # black point: encoded levels <= b map to 0, 1 stays 1, in between linear in the encoded value
    b = 0.1
    e = np.array([0.05, 0.1, 0.55, 1.0], np.float32)
    got = response_curve(e**2.2, 2.2, b) ** (1 / 2.2)
    np.testing.assert_allclose(got, [0.0, 0.0, 0.5, 1.0], atol=1e-5)
    # per-channel gamma through the chain: a grey becomes 255 * x^(1 / gamma_c)
    p = only(color_response={"gamma": (1.5, 2.2, 3.0)})
    out = apply_effects(flat(100, 8, 8), EffectContext(), p)[0, 0].astype(int)
    xg = (100 / 255) ** 2.2
    assert np.abs(out - 255 * xg ** (1 / np.array([1.5, 2.2, 3.0]))).max() <= 1


def test_color_response_saturation():
    img = flat(90, 8, 8)
    img[..., 0] = 200
    grey = apply_effects(img, EffectContext(), only(color_response={"saturation": 0.0}))
    assert np.abs(grey[..., 0].astype(int) - grey[..., 1]).max() <= 1  # saturation 0: grey
    y = float(lin(img)[0, 0] @ np.array([0.2126, 0.7152, 0.0722]))
    assert lin(grey)[0, 0, 0] == pytest.approx(y, rel=0.02)  # at the luminance
    vivid = lin(apply_effects(img, EffectContext(), only(color_response={"saturation": 1.5})))
    assert vivid[0, 0, 0] - vivid[0, 0, 1] > lin(img)[0, 0, 0] - lin(img)[0, 0, 1]
    neutral_grey = flat(120, 8, 8)
    assert np.array_equal(apply_effects(neutral_grey, EffectContext(), only(color_response={"saturation": 2.0})),
                          neutral_grey)  # grey stays grey


def test_vignetting_polynomial_profile():
    coeffs = (-0.9, 2.2, -1.8)
    rho = np.array([0.0, 0.3, 0.6, 0.9, 1.2])
    expected = np.maximum(1 + coeffs[0] * rho**2 + coeffs[1] * rho**4 + coeffs[2] * rho**6, 0)
    np.testing.assert_allclose(profile_gain(rho, coeffs), expected, atol=1e-6)
    g = vignetting_profile_gain((81, 81), (40.0, 40.0), coeffs, radius_px=40.0)
    assert g[40, 40] == 1.0
    assert g[40, 76] == pytest.approx(float(profile_gain(np.array([0.9]), coeffs)[0]), abs=1e-5)
    assert g[0, 0] == 0.0  # rho 1.41: clamped at 0, never negative
    p = only(vignetting={"profile": coeffs, "radius_px": 40.0})
    out = lin(apply_effects(flat(200, 81, 81), EffectContext(), p))
    assert out[40, 76, 0] / out[40, 40, 0] == pytest.approx(float(g[40, 76]), rel=0.02)
    assert np.array_equal(out[..., 0], out[..., 2])
    # radius_px 0: rho relative to the farthest content pixel, like the cos^4 profile
    g0 = vignetting_profile_gain((81, 81), (40.0, 40.0), (-0.5,), radius_px=0.0)
    assert g0[0, 0] == pytest.approx(0.5, abs=1e-6)
    # an empty profile is the cos^4 path, whatever radius_px says
    cos4 = apply_effects(flat(200, 33, 33), EffectContext(), only(vignetting={"corner_factor": 0.5}))
    same = apply_effects(flat(200, 33, 33), EffectContext(),
                         only(vignetting={"corner_factor": 0.5, "profile": (), "radius_px": 10.0}))
    assert np.array_equal(cos4, same)


def test_new_params_build_and_validate():
    p = effects_params_from_dict({
        "vignetting": {"enabled": True, "profile": [-0.5, 0.1], "radius_px": 178},
        "sensor_blur": {"enabled": True, "sigma_px": 1},
        "color_response": {"enabled": True, "white_balance": [0.6, 1, 1.1], "gamma": [1.7, 1.05, 1.3],
                           "black_point": 0.06},
    })
    assert p.vignetting.profile == (-0.5, 0.1) and p.vignetting.radius_px == 178.0
    assert p.sensor_blur.sigma_px == 1.0 and p.color_response.gamma == (1.7, 1.05, 1.3)
    assert p.enabled == ("vignetting", "sensor_blur", "color_response")
    assert effects_params_from_dict(p.to_dict()) == p
    bad = [
        {"sensor_blur": {"sigma_px": -0.1}},
        {"sensor_blur": {"sigma_px": 50.0}},
        {"color_response": {"white_balance": [1.0, 1.0]}},
        {"color_response": {"white_balance": [0.0, 1.0, 1.0]}},
        {"color_response": {"gamma": [2.2, 0.1, 2.2]}},
        {"color_response": {"saturation": -1.0}},
        {"color_response": {"black_point": 0.7}},
        {"color_response": {"tint": 1.0}},
        {"vignetting": {"profile": [0.1] * 9}},
        {"vignetting": {"profile": "steep"}},
        {"vignetting": {"radius_px": -1.0}},
    ]
    for data in bad:
        with pytest.raises(ConfigError) as err:
            effects_params_from_dict(data)
        assert "\n" not in str(err.value) and "effects." in str(err.value)
    with pytest.raises(ConfigError):
        VignettingParams(profile=(float("nan"),))


def test_new_effects_keep_depth_and_mask_and_are_deterministic():
    rng = np.random.default_rng(7)
    img = rng.integers(40, 256, (64, 64, 3), dtype=np.uint8)
    v, u = np.mgrid[0:64, 0:64]
    mask = np.hypot(u - 31.5, v - 31.5) < 28
    depth = np.where(mask, 0.01, 0.0).astype(np.float32)
    depth_before = depth.copy()
    mask_before = mask.copy()
    ctx = EffectContext(4, 1.0, 3, depth=depth, camera=pinhole(), mask=mask)
    p = only(vignetting={"profile": (-0.4,), "radius_px": 30.0}, sensor_blur={"sigma_px": 1.2},
             noise={"gain": 1e-4, "read_std": 0.01},
             color_response={"white_balance": (0.63, 1.0, 1.07), "gamma": (1.7, 1.05, 1.3), "black_point": 0.06},
             compression={"quality": 75})
    out = apply_effects(img, ctx, p)
    assert out.dtype == np.uint8 and out.shape == img.shape
    assert not out[~mask].any() and out[mask].any()
    assert np.array_equal(out, apply_effects(img, ctx, p))
    assert np.array_equal(depth, depth_before) and np.array_equal(mask, mask_before)
