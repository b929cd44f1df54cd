"""EffectsParams (one nested dataclass per effect, in application order) and presets."""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any

from synth.effects.chromatic import ChromaticAberrationParams
from synth.effects.color_response import ColorResponseParams
from synth.effects.compression import CompressionParams
from synth.effects.context import EFFECT_ORDER, fail
from synth.effects.defocus import DefocusParams
from synth.effects.exposure import ExposureParams
from synth.effects.motion_blur import MotionBlurParams
from synth.effects.noise import NoiseParams
from synth.effects.sensor_blur import SensorBlurParams
from synth.effects.specular import SpecularParams
from synth.effects.vignetting import VignettingParams
from synth.errors import short


@dataclass(frozen=True)
class EffectsParams:
    """All lens and sensor effects; the field order is the application order (EFFECT_ORDER).
    Every effect is disabled by default, so the defaults leave frames unchanged."""

    vignetting: VignettingParams = field(default_factory=VignettingParams)
    defocus: DefocusParams = field(default_factory=DefocusParams)
    motion_blur: MotionBlurParams = field(default_factory=MotionBlurParams)
    chromatic_aberration: ChromaticAberrationParams = field(default_factory=ChromaticAberrationParams)
    sensor_blur: SensorBlurParams = field(default_factory=SensorBlurParams)
    noise: NoiseParams = field(default_factory=NoiseParams)
    exposure: ExposureParams = field(default_factory=ExposureParams)
    specular: SpecularParams = field(default_factory=SpecularParams)
    color_response: ColorResponseParams = field(default_factory=ColorResponseParams)
    compression: CompressionParams = field(default_factory=CompressionParams)

    @property
    def enabled(self) -> tuple[str, ...]:
        """Names of the enabled effects, in application order."""
        return tuple(name for name in EFFECT_ORDER if getattr(self, name).enabled)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict (tuples as lists), e.g. for meta.json."""
        return {k: {f: list(v) if isinstance(v, tuple) else v for f, v in d.items()}
                for k, d in dataclasses.asdict(self).items()}



# A plausible capsule-camera look (MiroCam-like 320x320 sensor, LED lighting, JPEG link).
# Plain YAML-able values: the `effects:` section of scenes.yaml can hold exactly this.
# It predates the calibrated device responses (the camera presets' render_defaults, see
# docs/calibration.md): sensor_blur and color_response are on but neutral, and vignetting names
# its cos^4 profile explicitly, so this preset renders exactly as before whatever camera is chosen.
REALISTIC: dict[str, dict[str, Any]] = {
    "vignetting": {"enabled": True, "corner_factor": 0.7, "profile": [], "radius_px": 0.0},
    "defocus": {"enabled": True, "coc_at_limits_px": 2.0, "max_sigma_px": 5.0, "layers": 6},
    "motion_blur": {"enabled": True, "exposure_fraction": 0.05, "samples": 9, "max_length_px": 40.0},
    "chromatic_aberration": {"enabled": True, "k": 0.004},
    "sensor_blur": {"enabled": True, "sigma_px": 0.0},
    "noise": {"enabled": True, "gain": 3.0e-4, "read_std": 0.004},
    "exposure": {"enabled": True, "ae_strength": 0.7, "target_mean": 0.12, "min_gain": 0.25, "max_gain": 4.0,
                 "flicker_amplitude": 0.05, "flicker_frequencies_hz": [0.23, 0.71, 1.9], "flicker_jitter": 0.02},
    "specular": {"enabled": True, "threshold": 0.9, "softness": 0.1, "halo_sigma_px": 2.0, "halo_strength": 0.3},
    "color_response": {"enabled": True, "white_balance": [1.0, 1.0, 1.0], "saturation": 1.0,
                       "gamma": [2.2, 2.2, 2.2], "black_point": 0.0, "white_clip": 0.0},
    "compression": {"enabled": True, "quality": 85},
}


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _value(key: str, value: Any, tp: Any) -> Any:
    if typing.get_origin(tp) is tuple and typing.get_args(tp)[-1] is Ellipsis:  # tuple[float, ...]
        if isinstance(value, (list, tuple)) and all(_number(v) for v in value):
            return tuple(_finite(f"{key}[{i}]", v) for i, v in enumerate(value))
        fail(f"{key!r} must be a list of numbers, got {short(value)}")
    if typing.get_origin(tp) is tuple:
        n = len(typing.get_args(tp))
        if isinstance(value, (list, tuple)) and len(value) == n and all(_number(v) for v in value):
            return tuple(_finite(f"{key}[{i}]", v) for i, v in enumerate(value))
        fail(f"{key!r} must be a list of {n} numbers, got {short(value)}")
    if tp is bool and isinstance(value, bool):
        return value
    if tp is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if tp is float and _number(value):
        return _finite(key, value)
    fail(f"{key!r} must be {tp.__name__}, got {short(value)}")


def _finite(key: str, value: int | float) -> float:
    """float(value); NaN and infinities are refused (no effect has a use for them)."""
    if not math.isfinite(value):
        fail(f"{key!r} must be a finite number, got {short(value)}")
    return float(value)


def effects_params_from_dict(data: dict[str, Any] | None) -> EffectsParams:
    """Strictly build EffectsParams from a plain nested dict (unknown keys, wrong types and
    out-of-range values raise synth.config.ConfigError). Missing keys keep their defaults."""
    data = data or {}
    if not isinstance(data, dict):
        fail(f"'effects' must be a mapping, got {short(data)}")
    hints = typing.get_type_hints(EffectsParams)
    kwargs = {}
    for name, sub in data.items():
        if name not in hints:
            fail(f"unknown key {short('effects.' + str(name))}; allowed: {', '.join(EFFECT_ORDER)}")
        cls = hints[name]
        if not isinstance(sub, dict):
            fail(f"'effects.{name}' must be a mapping, got {short(sub)}")
        sub_hints = typing.get_type_hints(cls)
        values = {}
        for key, value in sub.items():
            if key not in sub_hints:
                fail(f"unknown key {short(f'effects.{name}.{key}')}; allowed: {', '.join(sub_hints)}")
            values[key] = _value(f"effects.{name}.{key}", value, sub_hints[key])
        kwargs[name] = cls(**values)
    return EffectsParams(**kwargs)


def realistic_params() -> EffectsParams:
    """EffectsParams of the REALISTIC preset."""
    return effects_params_from_dict(REALISTIC)
