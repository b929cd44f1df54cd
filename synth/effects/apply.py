"""apply_effects / render_effects: the whole chain on one frame, in the fixed order EFFECT_ORDER."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from synth.effects.chromatic import apply_chromatic_aberration
from synth.effects.color import to_linear, to_uint8
from synth.effects.color_response import apply_color_response
from synth.effects.compression import jpeg_roundtrip
from synth.effects.context import EffectContext
from synth.effects.defocus import apply_defocus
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


def _check(rgb: np.ndarray, ctx: EffectContext) -> None:
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"RGB frame must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    for name in ("depth", "mask"):
        a = getattr(ctx, name)
        if a is not None and np.shape(a) != rgb.shape[:2]:
            raise ValueError(f"EffectContext.{name} has shape {np.shape(a)}, the frame is {rgb.shape[:2]}")


def apply_effects(rgb: np.ndarray, ctx: EffectContext, params: EffectsParams) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W, 3) uint8 RGB with the enabled effects applied in
    EFFECT_ORDER: gamma-2.2 decode to linear light, effects 1-9, re-encode, JPEG (10).
    Pixels outside ctx.mask are 0 after every effect. Depth and masks are never changed.
    With no effect enabled the input is returned unchanged (a copy)."""
    _check(rgb, ctx)
    enabled = params.enabled
    if not enabled:
        return rgb.copy()
    mask = None if ctx.mask is None else np.asarray(ctx.mask, dtype=bool)
    out = rgb
    linear = [name for name in enabled if name in LINEAR_EFFECTS]
    if linear:
        lin = to_linear(rgb)
        if mask is not None:
            lin[~mask] = 0.0
        for name in linear:
            lin = LINEAR_EFFECTS[name](lin, ctx, getattr(params, name))
            if mask is not None:
                lin[~mask] = 0.0
        out = to_uint8(lin)
    if "compression" in enabled:
        out = jpeg_roundtrip(out, params.compression.quality)
    if mask is not None:
        out = out.copy() if out is rgb else out
        out[~mask] = 0
    return out


def render_effects(rgb: np.ndarray, ctx: EffectContext, params: EffectsParams) -> dict[str, np.ndarray]:
    """The effect chain as frame layers: {"rgb": the frame after `apply_effects`}, plus any
    auxiliary layer an effect produces (none of the current effects does: an effect that
    yields one, e.g. a specular-highlight mask, adds it here under its layer name and a stream
    in synth.sequence.streams writes it). The renderer's depth and labels are never changed."""
    return {"rgb": apply_effects(rgb, ctx, params)}
