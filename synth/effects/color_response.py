"""9. Colour response of the device's image processing: white balance, saturation, response curve.

The renderer's output is neutral for a white surface and 8-bit gamma-2.2 encoded; a capsule
camera's is not: its channel gains give a colour cast, and its response curve need not be the
plain 2.2 power. In linear light x (the chain re-encodes with gamma 2.2 afterwards), per channel c:
    1. white balance   x_c <- white_balance_c * x_c                         (the device's cast)
    2. saturation      x <- Y + saturation * (x - Y), Y = Rec. 709 luminance of x
    3. response curve  e_c = max(x_c, 0)^(1 / gamma_c)                      (device-encoded value)
                       e_c <- max(e_c - black_point, 0) / (1 - black_point) (black point: a toe)
                       x_c <- e_c^2.2                                       (so the 8-bit value is e_c)
    4. white clip      x <- x + w (1 - x), w = clip((max_c input_c - white_clip) / (1 - white_clip), 0, 1)
                       (sensor-saturated pixels render white; off when white_clip = 0)
so a white patch at linear level x becomes 255 * (white_balance_c * x)^(1 / gamma_c) in 8-bit
(black_point 0). Neutral parameters (gains 1, saturation 1, gamma 2.2, black point 0, no white clip) return
the input unchanged. Deterministic (no random draws).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from synth.effects.color import GAMMA, LUMA, channel_max
from synth.effects.context import EffectContext, fail

NEUTRAL_GAMMA: tuple[float, float, float] = (GAMMA, GAMMA, GAMMA)


@dataclass(frozen=True)
class ColorResponseParams:
    """white_balance: linear gains (R, G, B), each in (0, 10]; (1, 1, 1) is neutral.
    saturation: chroma scale about the luminance, in [0, 4]; 1 is neutral, 0 grey.
    gamma: per-channel encoding exponent (R, G, B) of the device, each in [0.2, 10]; 2.2 is
        neutral (the chain's own encoding), larger compresses the channel's highlights.
    black_point: encoded level (0..1) that the device maps to black, in [0, 0.5]; 0 is neutral.
    white_clip: where the sensor saturates: a pixel whose input (linear, max over channels)
        exceeds white_clip is blended toward white, fully white at 1 (a saturated sensor pixel
        has lost its colour, and the ISP renders it white whatever the white balance); in
        (0, 1), or 0 for off (neutral)."""

    enabled: bool = False
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    saturation: float = 1.0
    gamma: tuple[float, float, float] = NEUTRAL_GAMMA
    black_point: float = 0.0
    white_clip: float = 0.0

    def __post_init__(self) -> None:
        pre = "'effects.color_response."
        if len(self.white_balance) != 3 or not all(0.0 < g <= 10.0 for g in self.white_balance):
            fail(f"{pre}white_balance' must be 3 gains in (0, 10], got {self.white_balance!r}")
        if not 0.0 <= self.saturation <= 4.0:
            fail(f"{pre}saturation' must be in [0, 4], got {self.saturation!r}")
        if len(self.gamma) != 3 or not all(0.2 <= g <= 10.0 for g in self.gamma):
            fail(f"{pre}gamma' must be 3 exponents in [0.2, 10], got {self.gamma!r}")
        if not 0.0 <= self.black_point <= 0.5:
            fail(f"{pre}black_point' must be in [0, 0.5], got {self.black_point!r}")
        if not (self.white_clip == 0.0 or 0.0 < self.white_clip < 1.0):
            fail(f"{pre}white_clip' must be 0 (off) or in (0, 1), got {self.white_clip!r}")

    @property
    def is_neutral(self) -> bool:
        """True when the effect leaves every frame unchanged."""
        return (tuple(self.white_balance) == (1.0, 1.0, 1.0) and self.saturation == 1.0
                and tuple(self.gamma) == NEUTRAL_GAMMA and self.black_point == 0.0 and self.white_clip == 0.0)


def _pow(x: np.ndarray, exponent: float) -> np.ndarray:
    """x^exponent for x >= 0, float32, any shape (cv2.pow: ~10x faster than np.power)."""
    a = np.ascontiguousarray(x, dtype=np.float32)
    flat = a.reshape(a.shape[0], -1) if a.ndim > 1 else a.reshape(-1, 1)
    return cv2.pow(flat, float(exponent)).reshape(a.shape)


def response_curve(x: np.ndarray, gamma: float, black_point: float = 0.0) -> np.ndarray:
    """Linear light (any shape) -> the linear light whose gamma-2.2 encoding is the device's
    encoded value max(x^(1/gamma) - black_point, 0) / (1 - black_point) (step 3 above)."""
    x = np.maximum(x, np.float32(0.0))
    if black_point == 0.0:
        return _pow(x, GAMMA / gamma)
    e = _pow(x, 1.0 / gamma) - np.float32(black_point)
    return _pow(np.maximum(e, np.float32(0.0)) * np.float32(1.0 / (1.0 - black_point)), GAMMA)


def apply_color_response(lin: np.ndarray, ctx: EffectContext, p: ColorResponseParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear with the device's white balance, saturation and
    response curve (see module doc)."""
    if p.is_neutral:
        return lin
    out = lin
    if tuple(p.white_balance) != (1.0, 1.0, 1.0):
        out = out * np.asarray(p.white_balance, dtype=np.float32)
    if p.saturation != 1.0:
        y = (out @ LUMA)[..., None]
        out = y + np.float32(p.saturation) * (out - y)
    if tuple(p.gamma) != NEUTRAL_GAMMA or p.black_point != 0.0:
        planes = [out[..., c] if p.gamma[c] == GAMMA and p.black_point == 0.0
                  else response_curve(out[..., c], p.gamma[c], p.black_point) for c in range(3)]
        out = np.stack(planes, axis=-1)
    if p.white_clip > 0.0:
        w = np.clip((channel_max(lin) - np.float32(p.white_clip)) / np.float32(1.0 - p.white_clip), 0.0, 1.0)
        out = out + w[..., None] * (np.float32(1.0) - out)
    return out.astype(np.float32, copy=False)
