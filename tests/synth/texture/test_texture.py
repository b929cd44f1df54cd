import dataclasses

import cv2
import numpy as np

from synth.texture.mucosa import MucosaParams, make_mucosa
from synth.texture.noise import periodic_noise

SMALL = MucosaParams(height_px=256, width_px=512)


def test_noise_tiles_seamlessly():
    n = periodic_noise(np.random.default_rng(0), (128, 256), beta=2.0, min_wavelength_px=4)
    inner = np.abs(np.diff(n, axis=1)).mean()
    seam = np.abs(n[:, 0] - n[:, -1]).mean()
    assert seam < 2 * inner
    assert abs(n.mean()) < 1e-9 and abs(n.std() - 1) < 1e-9


def test_mucosa_is_pink_red_with_vessels():
    tex = make_mucosa(SMALL, np.random.default_rng(0))
    rgb = tex.albedo.astype(float)
    assert tex.albedo.dtype == np.uint8 and tex.albedo.shape == (256, 512, 3)
    assert (rgb[..., 0] > rgb[..., 1]).mean() > 0.99 and (rgb[..., 0] > rgb[..., 2]).mean() > 0.99
    # Vessels: thin lines whose green drops well below the local background.
    def vessel_fraction(t):
        g = t.albedo[..., 1]
        return (g.astype(int) < cv2.medianBlur(g, 15).astype(int) - 10).mean()

    no_vessels = make_mucosa(dataclasses.replace(SMALL, vessel_opacity=0.0), np.random.default_rng(0))
    assert 0.005 < vessel_fraction(tex) < 0.3
    assert vessel_fraction(no_vessels) < 0.2 * vessel_fraction(tex)
    n = tex.normal_map(SMALL.texel_size_m)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1, atol=0.02)
    assert (n[..., 2] > 0.5).all()


def test_mucosa_seeded():
    a = make_mucosa(SMALL, np.random.default_rng(1))
    b = make_mucosa(SMALL, np.random.default_rng(1))
    c = make_mucosa(SMALL, np.random.default_rng(2))
    np.testing.assert_array_equal(a.albedo, b.albedo)
    assert not np.array_equal(a.albedo, c.albedo)
