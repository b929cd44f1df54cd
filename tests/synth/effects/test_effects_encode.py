"""synth.effects.encode: the table-driven colour response and encoding equal the float path."""

from __future__ import annotations

import numpy as np
import pytest

from synth.effects.color import to_linear, to_uint8
from synth.effects.color_response import ColorResponseParams, apply_color_response
from synth.effects.context import EffectContext
from synth.effects.encode import encode_response, lut_applies

DEVICES = {  # the camera presets' calibrated responses (assets/cameras/*.yaml) and edge cases
    "mirocam": ColorResponseParams(True, (0.633, 1.0, 1.065), 1.0, (1.68, 1.05, 1.32), 0.064, 0.9),
    "no black point": ColorResponseParams(True, (0.8, 1.0, 1.2), 1.0, (2.0, 2.2, 2.6), 0.0, 0.0),
    "steep": ColorResponseParams(True, (2.0, 0.5, 1.0), 1.0, (0.3, 9.0, 4.0), 0.2, 0.5),
    "saturation (float path)": ColorResponseParams(True, (1.0, 1.0, 1.0), 1.4, (2.2, 2.2, 2.2), 0.0, 0.0),
}


def linear_frames(seed: int) -> np.ndarray:
    """(64, 64, 3) float32 linear values from deep negative (noise) through over-exposure."""
    rng = np.random.default_rng(seed)
    lin = to_linear(rng.integers(0, 256, (64, 64, 3), dtype=np.uint8))
    lin = lin * rng.uniform(0.2, 3.0) + rng.normal(0.0, 0.03, lin.shape).astype(np.float32)
    lin[:2] = rng.uniform(4.0, 9.0, (2, 64, 3))  # above TABLE_MAX
    lin[2, :8] = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [np.float32(1e-30)] * 3, [-1.0, 2.0, 0.5]] * 2
    return lin.astype(np.float32)


@pytest.mark.parametrize("name", list(DEVICES))
def test_tables_give_the_float_paths_codes(name):
    p = DEVICES[name]
    assert lut_applies(p) == (p.saturation == 1.0)
    for seed in range(3):
        lin = linear_frames(seed)
        expected = to_uint8(apply_color_response(lin, EffectContext(), p))
        got = encode_response(lin, p)
        assert got.dtype == np.uint8 and got.shape == lin.shape
        # equal but for float32 rounding at a code boundary (cv2.pow is not monotone in its last bit)
        assert np.abs(got.astype(int) - expected).max() <= 1 and (got == expected).mean() > 0.9999


def test_without_a_response_the_tables_are_the_plain_encoding():
    lin = linear_frames(5)
    assert np.array_equal(encode_response(lin, None), to_uint8(lin))
    rgb = np.arange(256, dtype=np.uint8).repeat(3).reshape(16, 16, 3)
    assert np.array_equal(encode_response(to_linear(rgb), None), rgb)  # lossless round trip
    neutral = ColorResponseParams(enabled=True)
    assert np.array_equal(encode_response(lin, neutral), to_uint8(lin))
