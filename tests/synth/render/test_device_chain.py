"""synth.render.device_chain: the GL device chain against the NumPy reference chain.

Tolerances (llvmpipe; measured on rendered colon frames by the same comparison: 100% identical
for the default MiroCam chain, 98.5-99% identical and the rest within 1 level with exposure and
chromatic aberration):
- every pixel within 1 8-bit level of `apply_effects` with the GL chain's noise
  (`hash_normals`) injected;
- without exposure and chromatic aberration at least 99.9% of the pixels identical; with them
  at least 97% (the auto-exposure gain is measured before the blur and noise, cv2.remap rounds
  bilinear weights to 1/32 px).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from synth.effects import EffectContext, apply_effects
from synth.effects.noise import gl_noise_key, hash_normals
from synth.effects.params import EffectsParams, effects_params_from_dict
from synth.render.device_chain import GLDeviceChain, gl_supported
from synth.render.frames import effects_backend_used, software_gl

H, W = 72, 96
MIROCAM = {  # the MiroCam preset's calibrated response (assets/cameras/mirocam.yaml), JPEG off
    "vignetting": {"enabled": True, "profile": [-0.9206, 2.2892, -1.8442], "radius_px": 50.0},
    "sensor_blur": {"enabled": True, "sigma_px": 1.15},
    "noise": {"enabled": True, "gain": 1.4e-05, "read_std": 0.024},
    "color_response": {"enabled": True, "white_balance": [0.633, 1.0, 1.065], "gamma": [1.68, 1.05, 1.32],
                       "black_point": 0.064, "white_clip": 0.9},
}
EVERYTHING = {  # every effect the GL chain has, strong enough to matter
    "vignetting": {"enabled": True, "corner_factor": 0.6},
    "chromatic_aberration": {"enabled": True, "k": 0.01},
    "sensor_blur": {"enabled": True, "sigma_px": 0.8},
    "noise": {"enabled": True, "gain": 3e-4, "read_std": 0.004},
    "exposure": {"enabled": True, "target_mean": 0.12},
    "specular": {"enabled": True, "threshold": 0.5, "softness": 0.1, "halo_sigma_px": 2.0, "halo_strength": 0.3},
    "color_response": {"enabled": True, "white_balance": [0.9, 1.0, 1.1], "saturation": 1.3,
                       "gamma": [2.0, 2.2, 2.5], "black_point": 0.0, "white_clip": 0.8},
}


@pytest.fixture(scope="module")
def context():
    """A GL context (pyrender's off-screen renderer) whose make_current the chain uses."""
    from synth.render.gl_platform import open_context

    def make():
        import pyrender

        return pyrender.OffscreenRenderer(8, 8)

    renderer = open_context("egl", make)
    yield renderer._platform.make_current
    renderer.delete()


def frame(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A smooth textured frame with bright spots, black outside an image circle, and the circle."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:H, 0:W].astype(np.float32)
    base = 0.5 + 0.3 * np.sin(u / 7.0 + seed)[..., None] * np.cos(v / 5.0)[..., None] * np.array([1.0, 0.8, 0.6])
    base = base + rng.normal(0, 0.05, (H, W, 3))
    for _ in range(6):  # highlights
        cx, cy = rng.uniform(10, W - 10), rng.uniform(10, H - 10)
        base += 0.8 * np.exp(-((u - cx) ** 2 + (v - cy) ** 2) / 4.0)[..., None]
    valid = (u - (W - 1) / 2) ** 2 + (v - (H - 1) / 2) ** 2 <= (0.55 * W) ** 2
    rgb = np.clip(base * 255, 0, 255).astype(np.uint8)
    rgb[~valid] = 0
    return rgb, valid


def compare(context, params: EffectsParams, seeds=(0, 1, 2)) -> tuple[int, float]:
    """(max abs difference, share of identical values) between the GL chain and the reference."""
    rgb0, valid = frame(0)
    chain = GLDeviceChain(context, params, valid, camera=None)
    try:
        worst, same = 0, []
        for s in seeds:
            rgb, _ = frame(s)
            ctx = EffectContext(frame_index=s, time_s=0.3 * s, seed=11, mask=valid)
            gl = chain.apply(rgb, ctx)
            ref = apply_effects(rgb, dataclasses.replace(ctx, normals=hash_normals(H, W, gl_noise_key(11, s))), params)
            d = np.abs(gl.astype(int) - ref.astype(int))
            worst, same = max(worst, int(d.max())), [*same, float((d == 0).mean())]
            assert not gl[~valid].any()
        return worst, min(same)
    finally:
        chain.close()


@pytest.mark.gl
def test_the_mirocam_chain_matches_the_reference(context):
    worst, same = compare(context, effects_params_from_dict(MIROCAM))
    assert worst <= 1 and same >= 0.999


@pytest.mark.gl
@pytest.mark.parametrize("name", list(EVERYTHING))
def test_each_effect_alone_matches_the_reference(context, name):
    worst, same = compare(context, effects_params_from_dict({name: EVERYTHING[name]}), seeds=(0, 1))
    assert worst <= 1
    assert same >= (0.97 if name in ("exposure", "chromatic_aberration") else 0.999)


@pytest.mark.gl
def test_every_effect_together_matches_the_reference(context):
    worst, same = compare(context, effects_params_from_dict(EVERYTHING))
    assert worst <= 1 and same >= 0.97


@pytest.mark.gl
def test_the_chain_is_deterministic_and_its_noise_changes_per_frame(context):
    rgb, valid = frame(0)
    params = effects_params_from_dict(MIROCAM)
    chain = GLDeviceChain(context, params, valid, camera=None)
    try:
        a = chain.apply(rgb, EffectContext(frame_index=4, seed=2, mask=valid))
        b = chain.apply(rgb, EffectContext(frame_index=4, seed=2, mask=valid))
        c = chain.apply(rgb, EffectContext(frame_index=5, seed=2, mask=valid))
    finally:
        chain.close()
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    with pytest.raises(ValueError, match="uint8"):
        chain.apply(rgb.astype(np.float32), EffectContext(mask=valid))


def test_hash_normals_are_standard_normal_and_independent():
    n = hash_normals(256, 256, gl_noise_key(0, 0))
    m = hash_normals(256, 256, gl_noise_key(0, 1))
    assert n.shape == (256, 256, 3) and n.dtype == np.float32
    assert abs(float(n.mean())) < 0.01 and abs(float(n.std()) - 1.0) < 0.01
    for a, b in ((n[..., 0], n[..., 1]), (n[:, :-1, 0], n[:, 1:, 0]), (n[:-1, :, 2], n[1:, :, 2]), (n, m)):
        assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.01
    # tails of a normal: P(|z| > 3) = 0.0027
    assert 0.002 < float((np.abs(n) > 3).mean()) < 0.0035
    assert np.array_equal(n, hash_normals(256, 256, gl_noise_key(0, 0)))


def test_defocus_and_motion_blur_keep_the_chain_in_numpy():
    mirocam = effects_params_from_dict(MIROCAM)
    assert gl_supported(mirocam)
    for name in ("defocus", "motion_blur"):
        p = dataclasses.replace(mirocam, **{name: dataclasses.replace(getattr(mirocam, name), enabled=True)})
        assert not gl_supported(p)
        with pytest.raises(ValueError, match="cannot run"):
            GLDeviceChain(lambda: None, p, np.ones((4, 4), bool), None)
    assert not gl_supported(effects_params_from_dict({"compression": {"enabled": True}}))  # nothing for GL to do


def test_the_backend_choice():
    mirocam = effects_params_from_dict(MIROCAM)
    llvmpipe = {"renderer": "llvmpipe (LLVM 15.0.6, 256 bits)"}
    nvidia = {"renderer": "NVIDIA H100 80GB HBM3/PCIe/SSE2"}
    assert software_gl(llvmpipe) and not software_gl(nvidia)
    assert effects_backend_used("auto", mirocam, llvmpipe) == "numpy"
    assert effects_backend_used("auto", mirocam, nvidia) == "gl"
    assert effects_backend_used("gl", mirocam, llvmpipe) == "gl"
    assert effects_backend_used("numpy", mirocam, nvidia) == "numpy"
    assert effects_backend_used("gl", mirocam, nvidia, has_gl=False) == "numpy"
    assert effects_backend_used("gl", EffectsParams(), nvidia) is None

