"""9 + encoding fused: the colour response and the 8-bit gamma-2.2 encoding by lookup table.

`encode_response(lin, p)` returns exactly `to_uint8(apply_color_response(lin, ctx, p))` (the
float path is the definition), about 4x faster: with saturation 1 the colour response is a
function of each channel alone except the white clip, so each channel's 8-bit code is looked
up from the bits of its float32 value (the exponent and 12 mantissa bits: bins of relative width
2^-12). A bin whose two ends give different codes is ambiguous, and its pixels are computed
by the float path, as are pixels the white clip reaches and values above TABLE_MAX; so the
result equals the float path's (tests/synth/test_effects_encode.py checks it on real frames).
"""

from __future__ import annotations

import functools

import numpy as np

from synth.effects.color import channel_max, to_uint8
from synth.effects.color_response import ColorResponseParams, apply_color_response
from synth.effects.context import EffectContext

SHIFT = 11  # float32 bits dropped: 23 - 11 = 12 mantissa bits per bin
TABLE_MAX = np.float32(4.0)  # linear values above it (4x over-exposed) take the float path
TABLE_MIN = np.float32(2.0**-24)  # values below it share the first bin (with 0), so that the tables
# stay small (320 KB each: 80% of the float32 bit patterns below 4 lie under 2^-24)
_LOW = np.uint32(int(np.array(TABLE_MIN, np.float32).view(np.uint32)) >> SHIFT)
_N_BINS = (int(np.array(TABLE_MAX, np.float32).view(np.uint32)) >> SHIFT) + 1 - int(_LOW)
_CTX = EffectContext()


def _float_path(lin: np.ndarray, p: ColorResponseParams | None) -> np.ndarray:
    """The definition: (..., 3) float32 linear -> uint8 codes."""
    return to_uint8(lin if p is None else apply_color_response(lin, _CTX, p))


@functools.lru_cache(maxsize=8)
def _tables(p: ColorResponseParams | None) -> tuple[np.ndarray, np.ndarray]:
    """(3 * bins,) uint8 code of each channel's bin (its low end) and (3 * bins,) bool: the bin's
    ends give different codes. Bins are float32 bit patterns >> SHIFT from TABLE_MIN's to
    TABLE_MAX's; the first one reaches down to 0."""
    lo_bits = ((np.arange(_N_BINS, dtype=np.uint32) + _LOW) << np.uint32(SHIFT))
    hi_bits = lo_bits | np.uint32((1 << SHIFT) - 1)
    lo_bits[0] = 0
    no_clip = None if p is None else ColorResponseParams(
        enabled=True, white_balance=p.white_balance, saturation=p.saturation, gamma=p.gamma,
        black_point=p.black_point, white_clip=0.0)
    ends = []
    for bits in (lo_bits, hi_bits):
        x = np.minimum(bits.view(np.float32), TABLE_MAX)
        ends.append(_float_path(np.repeat(x[:, None, None], 3, axis=2), no_clip)[:, 0, :])  # (bins, 3)
    lo, hi = ends
    return np.ascontiguousarray(lo.T).ravel(), np.ascontiguousarray((lo != hi).T).ravel()


@functools.lru_cache(maxsize=4)
def _channel_offsets(shape: tuple[int, ...]) -> np.ndarray:
    """(H, W, 3) uint32: each channel's first table index (a full array: adding it is 5x faster
    than broadcasting over the last axis)."""
    offsets = np.arange(3, dtype=np.int64) * _N_BINS - int(_LOW)  # idx >= _LOW: no wrap-around
    return np.ascontiguousarray(np.broadcast_to(offsets.astype(np.uint32), shape))


def lut_applies(p: ColorResponseParams | None) -> bool:
    """True when `encode_response` uses the tables (per-channel curves: saturation 1)."""
    return p is None or p.is_neutral or p.saturation == 1.0


def encode_response(lin: np.ndarray, p: ColorResponseParams | None) -> np.ndarray:
    """(H, W, 3) float32 linear -> (H, W, 3) uint8: the colour response `p` (None or neutral:
    none) then the gamma-2.2 encoding; equal to the float path (module doc)."""
    if p is not None and p.is_neutral:
        p = None
    if not lut_applies(p):
        return _float_path(lin, p)
    codes, ambiguous = _tables(p)
    x = np.clip(lin, np.float32(0.0), TABLE_MAX, dtype=np.float32)
    idx = x.view(np.uint32) >> np.uint32(SHIFT)
    np.maximum(idx, _LOW, out=idx)
    idx += _channel_offsets(lin.shape)
    out = np.take(codes, idx)
    amb = np.take(ambiguous, idx)
    exact = amb[..., 0] | amb[..., 1] | amb[..., 2]
    top = channel_max(lin)
    exact |= top > (np.float32(p.white_clip) if p is not None and p.white_clip > 0.0 else TABLE_MAX)
    rows, cols = np.nonzero(exact)
    if len(rows):
        out[rows, cols] = _float_path(np.ascontiguousarray(lin[rows, cols])[:, None, :], p)[:, 0, :]
    return out
