"""apply_effects / render_effects: the whole chain on one frame, in the fixed order EFFECT_ORDER."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from synth.effects.chromatic import apply_chromatic_aberration
from synth.effects.color import to_linear
from synth.effects.color_response import apply_color_response
from synth.effects.compression import jpeg_roundtrip
from synth.effects.context import EffectContext
from synth.effects.defocus import apply_defocus
from synth.effects.encode import encode_response
from synth.effects.exposure import apply_exposure
from synth.effects.motion_blur import apply_motion_blur
from synth.effects.noise import apply_noise
from synth.effects.params import EffectsParams
from synth.effects.sensor_blur import apply_sensor_blur
from synth.effects.specular import apply_specular
from synth.effects.vignetting import apply_vignetting

# The effects that work on float32 linear light, in order (compression works on the 8-bit image).
LINEAR_EFFECTS: dict[str, Callable] = {
    "vignetting": apply_vignetting,
    "defocus": apply_defocus,
    "motion_blur": apply_motion_blur,
    "chromatic_aberration": apply_chromatic_aberration,
    "sensor_blur": apply_sensor_blur,
    "noise": apply_noise,
    "exposure": apply_exposure,
    "specular": apply_specular,
    "color_response": apply_color_response,
}
# Effects that read pixels outside the content mask (resampling), and effects that may write
# there: the chain zeroes the outside before a reader only when a writer ran since, and once at
# the end, which gives the same frame as zeroing after every effect (the other effects keep
# zeros at zero or read only inside the mask).
READS_OUTSIDE = frozenset({"defocus", "motion_blur", "chromatic_aberration"})
WRITES_OUTSIDE = frozenset({"defocus", "motion_blur", "chromatic_aberration", "noise"})


def _check(rgb: np.ndarray, ctx: EffectContext) -> None:
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"RGB frame must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    for name in ("depth", "mask"):
        a = getattr(ctx, name)
        if a is not None and np.shape(a) != rgb.shape[:2]:
            raise ValueError(f"EffectContext.{name} has shape {np.shape(a)}, the frame is {rgb.shape[:2]}")


def apply_linear_effects(rgb: np.ndarray, ctx: EffectContext, params: EffectsParams) -> np.ndarray:
    """Effects 1-9 that are on, then the 8-bit encoding: (H, W, 3) uint8 -> uint8 (no JPEG).
    The colour response and the encoding run fused (synth.effects.encode, the same values)."""
    mask = None if ctx.mask is None else np.asarray(ctx.mask, dtype=bool)
    outside = None if mask is None else ~mask
    lin = to_linear(rgb)
    dirty = outside is not None and bool(rgb[outside].any())
    for name in (n for n in params.enabled if n in LINEAR_EFFECTS and n != "color_response"):
        if dirty and name in READS_OUTSIDE:
            lin[outside] = 0.0
            dirty = False
        lin = LINEAR_EFFECTS[name](lin, ctx, getattr(params, name))
        dirty = dirty or (outside is not None and name in WRITES_OUTSIDE)
    if dirty:
        lin[outside] = 0.0
    out = encode_response(lin, params.color_response if params.color_response.enabled else None)
    if outside is not None:
        out[outside] = 0
    return out


def apply_effects(rgb: np.ndarray, ctx: EffectContext, params: EffectsParams) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W, 3) uint8 RGB with the enabled effects applied in
    EFFECT_ORDER: gamma-2.2 decode to linear light, effects 1-9, re-encode, JPEG (10).
    Pixels outside ctx.mask are 0 after every effect. Depth and masks are never changed.
    With no effect enabled the input is returned unchanged (a copy)."""
    _check(rgb, ctx)
    enabled = params.enabled
    if not enabled:
        return rgb.copy()
    out = apply_linear_effects(rgb, ctx, params) if any(n in LINEAR_EFFECTS for n in enabled) else rgb
    return finish_effects(out, ctx, params)


def finish_effects(rgb: np.ndarray, ctx: EffectContext, params: EffectsParams) -> np.ndarray:
    """The 8-bit end of the chain: the JPEG round trip (10) if on, and zero outside ctx.mask."""
    out = rgb
    if params.compression.enabled:
        out = jpeg_roundtrip(out, params.compression.quality)
    if ctx.mask is not None:
        out = out.copy() if out is rgb else out
        out[~np.asarray(ctx.mask, dtype=bool)] = 0
    return out


def render_effects(rgb: np.ndarray, ctx: EffectContext, params: EffectsParams) -> dict[str, np.ndarray]:
    """The effect chain as frame layers: {"rgb": the frame after `apply_effects`}, plus any
    auxiliary layer an effect produces (none of the current effects does: an effect that
    yields one, e.g. a specular-highlight mask, adds it here under its layer name and a stream
    in synth.sequence.streams writes it). The renderer's depth and labels are never changed."""
    return {"rgb": apply_effects(rgb, ctx, params)}
