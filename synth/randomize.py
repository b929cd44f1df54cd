"""Domain randomization: per-sequence variation of appearance and camera drawn from the seed.

`sample_randomization` draws one set of values (a plain dict, recorded in meta.json) from
its own stream of the sequence seed; `apply_randomization` turns it into the randomized
render config and camera. With `enabled: false` nothing changes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from synth.geometry.device import CameraDevice

COLOR_KEYS = ("base_color", "dark_color", "pale_color", "vessel_color", "deep_vessel_color")


@dataclass(frozen=True)
class RandomizeParams:
    """Ranges of the randomized quantities ([lo, hi] uniform unless stated).

    domains: scene domains (in-vivo, ex-vivo) to draw each sequence's domain from, uniformly
    with its own stream of the seed (empty: keep the configured domain); the drawn domain's
    defaults apply as if it had been chosen.
    artefacts: the artefacts (synth.artefacts) a sequence may draw, each switched on with
    `artefact_probability` from its own stream of the seed, with its configured parameters.
    texture_families: families to draw the organ's texture family from (empty: keep the
    organ's own). color_jitter: std of a per-channel multiplicative factor (log-normal) on
    every texture colour, shared hue shift across colours plus per-colour noise.
    *_scale: multipliers of the configured value. led_counts: LED counts to draw from (empty:
    the preset's). intrinsics_jitter: relative std of the focal lengths; principal_point_jitter_px:
    std of the principal point shift. effect_strength: multiplier on the lens/sensor effects'
    strengths (only effects that are enabled).
    """

    enabled: bool = False
    domains: tuple[str, ...] = ()
    artefacts: tuple[str, ...] = ("lens_fouling", "bubbles", "fluid", "residue", "mucus")
    artefact_probability: float = 0.3
    texture_families: tuple[str, ...] = ()
    color_jitter: float = 0.08
    vessel_density_scale: tuple[float, float] = (0.5, 1.6)
    bump_scale: tuple[float, float] = (0.6, 1.5)
    roughness_scale: tuple[float, float] = (0.7, 1.5)
    led_intensity_scale: tuple[float, float] = (0.6, 1.6)
    exposure_scale: tuple[float, float] = (0.75, 1.35)
    led_counts: tuple[int, ...] = ()
    intrinsics_jitter: float = 0.02
    principal_point_jitter_px: float = 3.0
    effect_strength: tuple[float, float] = (0.5, 1.5)


DOMAIN_STREAM = 7_000_001  # np.random.default_rng([seed, DOMAIN_STREAM]) draws the domain
ARTEFACT_STREAM = 7_000_002  # ... and [seed, ARTEFACT_STREAM] the artefacts that are on


def sample_artefacts(names: tuple[str, ...], probability: float, seed: int) -> tuple[str, ...]:
    """The artefacts of `names` that are on in sequence `seed`: each with `probability`, from
    its own random stream (one draw per name, in the order given)."""
    rng = np.random.default_rng([int(seed), ARTEFACT_STREAM])
    return tuple(name for name in names if rng.random() < probability)


def with_artefacts(cfg: Any, names: tuple[str, ...]) -> Any:
    """`cfg` (a RenderConfig) with the artefacts `names` switched on."""
    blocks = {name: dataclasses.replace(getattr(cfg.artefacts, name), enabled=True) for name in names}
    return dataclasses.replace(cfg, artefacts=dataclasses.replace(cfg.artefacts, **blocks)) if blocks else cfg


def sample_domain(domains: tuple[str, ...], seed: int) -> str:
    """The domain of sequence `seed`, drawn uniformly from `domains` (its own random stream,
    so adding it changes none of the other draws)."""
    return str(domains[int(np.random.default_rng([int(seed), DOMAIN_STREAM]).integers(len(domains)))])


def sample_randomization(params: RandomizeParams, rng: np.random.Generator) -> dict[str, Any]:
    """One draw of every randomized quantity (JSON-serialisable); {} when disabled."""
    if not params.enabled:
        return {}
    shared = rng.normal(0.0, params.color_jitter, 3)
    colors = {k: np.exp(shared + rng.normal(0.0, 0.5 * params.color_jitter, 3)).round(6).tolist()
              for k in COLOR_KEYS}
    out: dict[str, Any] = {
        "texture_family": str(rng.choice(params.texture_families)) if params.texture_families else None,
        "color_factors": colors,
        "vessel_density_scale": float(rng.uniform(*params.vessel_density_scale)),
        "bump_scale": float(rng.uniform(*params.bump_scale)),
        "roughness_scale": float(rng.uniform(*params.roughness_scale)),
        "led_intensity_scale": float(rng.uniform(*params.led_intensity_scale)),
        "exposure_scale": float(rng.uniform(*params.exposure_scale)),
        "led_count": int(rng.choice(params.led_counts)) if params.led_counts else None,
        "focal_scale": [float(v) for v in np.exp(rng.normal(0.0, params.intrinsics_jitter, 2))],
        "principal_point_shift_px": [float(v) for v in rng.normal(0.0, params.principal_point_jitter_px, 2)],
        "effect_strength": float(rng.uniform(*params.effect_strength)),
    }
    return out


def _scale_color(color: tuple[float, ...], factor: list[float]) -> tuple[float, float, float]:
    return tuple(float(np.clip(c * f, 0.0, 1.0)) for c, f in zip(color, factor, strict=True))


def randomize_texture(texture, sample: dict[str, Any]):
    """MucosaParams with the sampled colours, vessel density, relief and roughness."""
    if not sample:
        return texture
    changes = {k: _scale_color(getattr(texture, k), sample["color_factors"][k]) for k in COLOR_KEYS}
    return dataclasses.replace(
        texture, **changes,
        vessel_density=texture.vessel_density * sample["vessel_density_scale"],
        bump_height_m=texture.bump_height_m * sample["bump_scale"],
        roughness=float(np.clip(texture.roughness * sample["roughness_scale"], 0.02, 1.0)),
    )


def randomize_lighting(lighting, sample: dict[str, Any]):
    """LightingParams with the sampled LED intensity and exposure."""
    if not sample:
        return lighting
    return dataclasses.replace(lighting, intensity=lighting.intensity * sample["led_intensity_scale"],
                               exposure=lighting.exposure * sample["exposure_scale"])


def randomize_camera(camera: CameraDevice, sample: dict[str, Any]) -> CameraDevice:
    """The camera with jittered focal lengths (its model's `focal_scaled`: fx, fy for OpenCV
    and Kannala-Brandt, the polynomial for Scaramuzza), principal point (px) and image
    circle shifted, and the sampled LED count."""
    if not sample:
        return camera
    sx, sy = sample["focal_scale"]
    du, dv = sample["principal_point_shift_px"]
    changes: dict[str, Any] = {"cx": camera.cx + du, "cy": camera.cy + dv}
    if sample["led_count"] is not None:
        changes["leds"] = sample["led_count"]
    if camera.image_circle is not None:
        changes["image_circle"] = dataclasses.replace(camera.image_circle, cx=camera.image_circle.cx + du,
                                                      cy=camera.image_circle.cy + dv)
    return dataclasses.replace(camera.focal_scaled(sx, sy), **changes)


def randomize_effects(effects, sample: dict[str, Any]):
    """EffectsParams with the strengths of the enabled effects multiplied by the sampled
    `effect_strength` (vignetting depth, defocus blur, motion-blur shutter, chromatic
    aberration, noise, flicker)."""
    if not sample:
        return effects
    s = sample["effect_strength"]
    rep = dataclasses.replace
    return rep(
        effects,
        vignetting=rep(effects.vignetting, corner_factor=float(np.clip(1.0 - (1.0 - effects.vignetting.corner_factor)
                                                                       * s, 0.05, 1.0))),
        defocus=rep(effects.defocus, coc_at_limits_px=effects.defocus.coc_at_limits_px * s),
        motion_blur=rep(effects.motion_blur, exposure_fraction=float(min(effects.motion_blur.exposure_fraction * s,
                                                                         1.0))),
        chromatic_aberration=rep(effects.chromatic_aberration, k=effects.chromatic_aberration.k * s),
        noise=rep(effects.noise, gain=effects.noise.gain * s, read_std=effects.noise.read_std * s),
        exposure=rep(effects.exposure, flicker_amplitude=effects.exposure.flicker_amplitude * s,
                     flicker_jitter=effects.exposure.flicker_jitter * s),
    )
