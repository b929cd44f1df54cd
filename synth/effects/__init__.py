"""Lens and sensor effects on rendered RGB frames (depth and masks are never changed).

`apply_effects(rgb, ctx, params)` runs the enabled effects on one (H, W, 3) uint8 frame in the
fixed order EFFECT_ORDER, in float32 linear light (gamma 2.2 undone first, re-encoded last):
  1. vignetting            radial falloff: cos^4-like (corner_factor) or a calibrated polynomial (VignettingParams)
  2. defocus               thin-lens CoC from depth and the depth of field (DefocusParams)
  3. motion_blur           streaks along the image motion of the pose change (MotionBlurParams)
  4. chromatic_aberration  R/B radial magnification 1 +- k (ChromaticAberrationParams)
  5. sensor_blur           constant Gaussian PSF of sigma_px (SensorBlurParams)
  6. noise                 shot + read noise (NoiseParams)
  7. exposure              auto-exposure gain times LED flicker (ExposureParams)
  8. specular              saturated highlights clip to white with a halo (SpecularParams)
  9. color_response        white balance, saturation, per-channel response curve (ColorResponseParams)
 10. compression           JPEG round trip on the 8-bit image (CompressionParams)
Randomness comes only from frame_rng(seed, frame_index, effect), so every frame is
reproducible and independent of render order. All effects are disabled by default;
REALISTIC is a preset dict for scenes.yaml; the capsule camera presets carry their calibrated
response in `render_defaults: {effects: ...}` (docs/calibration.md).
"""

from synth.effects.apply import apply_effects, render_effects
from synth.effects.chromatic import ChromaticAberrationParams
from synth.effects.color_response import ColorResponseParams, response_curve
from synth.effects.compression import CompressionParams
from synth.effects.context import EFFECT_IDS, EFFECT_ORDER, EffectContext, frame_rng
from synth.effects.defocus import DefocusParams, defocus_sigma
from synth.effects.exposure import ExposureParams, auto_exposure_gain, flicker_gain
from synth.effects.motion_blur import MotionBlurParams, image_motion
from synth.effects.noise import NoiseParams, noise_std
from synth.effects.params import REALISTIC, EffectsParams, effects_params_from_dict, realistic_params
from synth.effects.sensor_blur import SensorBlurParams
from synth.effects.specular import SpecularParams
from synth.effects.vignetting import VignettingParams, profile_gain, vignetting_gain, vignetting_profile_gain
from synth.geometry.device import CameraLike

__all__ = [
    "EFFECT_IDS", "EFFECT_ORDER", "REALISTIC", "CameraLike", "ChromaticAberrationParams", "ColorResponseParams",
    "CompressionParams", "DefocusParams", "EffectContext", "EffectsParams", "ExposureParams", "MotionBlurParams",
    "NoiseParams", "SensorBlurParams", "SpecularParams", "VignettingParams", "apply_effects", "auto_exposure_gain",
    "defocus_sigma", "effects_params_from_dict", "flicker_gain", "frame_rng", "image_motion", "noise_std",
    "profile_gain", "realistic_params", "render_effects", "response_curve", "vignetting_gain",
    "vignetting_profile_gain",
]
