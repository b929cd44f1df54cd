"""The render configuration: scenes.yaml defaults, CLI overrides, strict validation.

Every key is checked against its entry in synth.config_schema (type, unit, bounds, choices),
then the checks between keys and, for a render, the memory estimate: unknown keys, wrong
types and values outside the allowed set raise ConfigError with a one-line message naming the
key, what is allowed and the value (`synth render --help-config` lists every key).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from synth.artefacts.apply import ArtefactsParams
from synth.config_checks import check_memory, check_relations
from synth.config_schema import (
    DOMAINS,
    MAX_FRAMES,
    MAX_NAME_LENGTH,
    MAX_TEXTURE_PIXELS,
    MAX_TEXTURE_PX,
    SCHEMA,
    validate,
)
from synth.deform.peristalsis import PeristalsisParams
from synth.effects.params import EffectsParams
from synth.errors import ConfigError, short
from synth.light_control import LightControlParams
from synth.motion.frame_rate import FrameRateParams
from synth.organs.colon import ColonParams
from synth.organs.polyps import PolypParams
from synth.organs.registry import ORGAN_SPECS
from synth.organs.scaffold import ScaffoldParams
from synth.organs.small_intestine import SmallIntestineParams
from synth.organs.stomach import StomachParams
from synth.randomize import RandomizeParams, sample_artefacts, sample_domain, with_artefacts
from synth.render.lighting import LightingParams
from synth.resources import camera_render_defaults, default_scenes_path, load_yaml, read_config_text
from synth.texture.mucosa import MucosaParams
from synth.texture.sparkle import SparkleParams
from synth.trajectory import TrajectoryParams

__all__ = ["DOMAINS", "MAX_FRAMES", "MAX_NAME_LENGTH", "MAX_TEXTURE_PIXELS", "MAX_TEXTURE_PX", "ORGANS",
           "ORGAN_SECTIONS", "ConfigError", "RenderConfig", "config_from_dict", "default_sequence_name",
           "load_config", "parse_assignment", "resolve_organ_defaults"]

# The organs (synth.organs.registry, in its order) and each one's config section.
ORGANS: tuple[str, ...] = tuple(ORGAN_SPECS)
# DOMAINS (from synth.config_schema): in-vivo, the closed lumen of a patient; ex-vivo, the
# EndoSLAM bench (opened porcine organs on foam scaffolds in a dark room).
# Config section holding each organ's shape parameters (RenderConfig has one field per organ).
ORGAN_SECTIONS: dict[str, str] = {name: spec.section for name, spec in ORGAN_SPECS.items()}


@dataclass(frozen=True)
class RenderQuality:
    """Pinhole render sizing (see synth.geometry.camera.plan_pinhole_render), clip planes,
    and the length of the organ chunks culled against the view frustum."""

    oversample: float = 1.0
    density_quantile: float = 0.9
    znear_m: float = 0.0005
    zfar_m: float = 2.0
    chunk_length_m: float = 0.08
    effects_backend: str = "auto"


@dataclass(frozen=True)
class OutputParams:
    """Output encodings."""

    depth_png_unit_m: float = 1.0e-5
    write_exr: bool = True
    write_normals: bool = False  # Normals/normal_NNNNNN.png (16-bit, from the depth map)
    write_flow: bool = False  # Flow/flow_NNNNNN.png (KITTI 16-bit, frame i -> i + 1)
    write_scene_flow: bool = False  # SceneFlow/scene_flow_NNNNNN.exr (float32 XYZ m, frame i -> i + 1)


@dataclass(frozen=True)
class RenderConfig:
    """Everything that determines a rendered sequence."""

    organ: str = "colon"
    domain: str = "in-vivo"
    camera: str = "mirocam"
    frames: int = 300
    seed: int = 0
    gl: str = "egl"
    out: str = "synth/out"
    name: str | None = None
    texture_family: str | None = None  # None: the organ's own (colon, small-intestine, stomach)
    colon: ColonParams = field(default_factory=ColonParams)
    small_intestine: SmallIntestineParams = field(default_factory=SmallIntestineParams)
    stomach: StomachParams = field(default_factory=StomachParams)
    ex_vivo: ScaffoldParams = field(default_factory=ScaffoldParams)  # the bench scene (domain ex-vivo)
    polyps: PolypParams = field(default_factory=PolypParams)
    texture: MucosaParams = field(default_factory=MucosaParams)
    sparkle: SparkleParams = field(default_factory=SparkleParams)  # the wet film's glints
    lighting: LightingParams = field(default_factory=LightingParams)
    light_control: LightControlParams = field(default_factory=LightControlParams)
    trajectory: TrajectoryParams = field(default_factory=TrajectoryParams)
    frame_rate: FrameRateParams = field(default_factory=FrameRateParams)
    peristalsis: PeristalsisParams = field(default_factory=PeristalsisParams)
    render: RenderQuality = field(default_factory=RenderQuality)
    output: OutputParams = field(default_factory=OutputParams)
    effects: EffectsParams = field(default_factory=EffectsParams)
    artefacts: ArtefactsParams = field(default_factory=ArtefactsParams)  # clinical artefacts (synth.artefacts)
    randomize: RandomizeParams = field(default_factory=RandomizeParams)

    @property
    def sequence_name(self) -> str:
        return self.name or default_sequence_name(self.organ, self.camera, self.seed, self.domain)

    def to_dict(self) -> dict[str, Any]:
        return _to_plain(dataclasses.asdict(self))


def default_sequence_name(organ: str, camera: str, seed: int, domain: str = "in-vivo") -> str:
    """<organ>_<camera>_seed<NNNN>, with the organ written <organ>-ex-vivo in the ex-vivo domain."""
    where = organ if domain == "in-vivo" else f"{organ}-{domain}"
    return f"{where}_{camera}_seed{int(seed):04d}"


def _to_plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_plain(v) for v in value]
    return value


# Every key's type, unit, bounds and meaning, the checks between keys and the memory estimate
# live in synth.config_schema, the one place the config is validated. The string keys' choices
# by dotted key, as this module used to hold them:
_CHOICES = {name: key.choices for name, key in SCHEMA.items() if key.choices is not None}


@functools.cache
def _fields(cls: type) -> dict[str, Any]:
    """The type hints of dataclass `cls`'s fields, by name, in field order (computed once)."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _build(cls: type, data: Any, prefix: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{(prefix[:-1] or 'config')!r} must be a mapping, got {short(data)}")
    fields = _fields(cls)
    kwargs = {}
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if key not in fields:
            raise ConfigError(
                f"unknown key {short(dotted)}; allowed: {', '.join(fields)}"
            )
        tp = fields[key]
        if dataclasses.is_dataclass(tp):
            kwargs[key] = _build(tp, value, f"{dotted}.")
            continue
        kwargs[key] = validate(dotted, value)
    return cls(**kwargs)


def _merge(base: dict, override: dict) -> dict:
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_assignment(text: str) -> dict[str, Any]:
    """'a.b.c=value' -> {'a': {'b': {'c': value}}}, value parsed as YAML."""
    if "=" not in text:
        raise ConfigError(f"--set expects KEY=VALUE (e.g. trajectory.clearance_m=0.005), got {short(text)}")
    key, raw = text.split("=", 1)
    parts = key.strip().split(".")
    if not all(parts):
        raise ConfigError(f"--set expects KEY=VALUE with KEY a dotted scenes.yaml key (e.g. "
                          f"trajectory.clearance_m), got {short(key)}")
    value = load_yaml(raw, f"--set {short(key, 60)}") if raw.strip() else ""
    out: dict[str, Any] = {}
    node = out
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return out


def load_config(path: str | Path | None = None, overrides: list[dict] | None = None, *,
                max_memory_bytes: float | None = None, workers: int = 1) -> RenderConfig:
    """Read scenes.yaml (or `path`), apply override dicts in order, validate: every key
    (synth.config_schema), the checks between keys, and the memory a render of it with
    `workers` processes needs against `max_memory_bytes` (None: half the physical memory;
    math.inf: no memory check)."""
    path = Path(path) if path is not None else default_scenes_path()
    data = load_yaml(read_config_text(path), short(str(path), 200)) or {}
    overrides = list(overrides or [])
    cfg = config_from_dict(resolve_organ_defaults(data, overrides))
    domains = cfg.randomize.domains if cfg.randomize.enabled else ()
    if domains and (drawn := sample_domain(domains, cfg.seed)) != cfg.domain:
        # the drawn domain's defaults (domain_defaults) apply as if it had been chosen
        cfg = config_from_dict(resolve_organ_defaults(data, [*overrides, {"domain": drawn}]))
    if cfg.randomize.enabled and cfg.randomize.artefacts:
        cfg = with_artefacts(cfg, sample_artefacts(cfg.randomize.artefacts, cfg.randomize.artefact_probability,
                                                   cfg.seed))
    if max_memory_bytes != math.inf:
        check_memory(cfg, max_memory_bytes, workers)
    return cfg


def resolve_organ_defaults(data: dict, overrides: list[dict]) -> dict:
    """scenes.yaml data with the defaults that the final organ, domain and camera imply
    merged in, in this order: the organ's `organ_defaults` block, the domain's
    `domain_defaults` block, the camera preset's `render_defaults` (its calibrated response
    and light control); then the overrides (CLI flags, --set) on top of everything."""
    if not isinstance(data, dict):
        raise ConfigError(f"config must be a mapping, got {short(data)}")
    data = dict(data)
    organ_defaults = data.pop("organ_defaults", None) or {}
    if not isinstance(organ_defaults, dict) or set(organ_defaults) - set(ORGANS):
        raise ConfigError(f"'organ_defaults' must map organ names ({', '.join(ORGANS)}) to config blocks")
    domain_defaults = data.pop("domain_defaults", None) or {}
    if not isinstance(domain_defaults, dict) or set(domain_defaults) - set(DOMAINS):
        raise ConfigError(f"'domain_defaults' must map domain names ({', '.join(DOMAINS)}) to config blocks")
    final = data
    for override in overrides:
        final = _merge(final, override)
    try:
        camera_block = camera_render_defaults(final.get("camera", "mirocam"))
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    for block in (organ_defaults.get(final.get("organ", "colon")), domain_defaults.get(final.get("domain", DOMAINS[0])),
                  camera_block):
        if block:
            if not isinstance(block, dict):
                raise ConfigError(f"a defaults block must be a mapping of config sections, got {short(block)}")
            data = _merge(data, block)
    for override in overrides:
        data = _merge(data, override)
    return data


def config_from_dict(data: dict) -> RenderConfig:
    """Validate a plain dict (e.g. the 'config' block of a sequence's meta.json): every key and
    the checks between keys (no memory estimate)."""
    cfg = _build(RenderConfig, data, "")
    check_relations(cfg)
    return cfg
