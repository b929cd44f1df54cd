"""The render configuration: scenes.yaml defaults, CLI overrides, strict validation.

Every key is checked: unknown keys, wrong types and values outside the allowed set raise
ConfigError with a one-line message naming the key and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from synth.effects.params import EffectsParams
from synth.errors import ConfigError, short
from synth.light_control import LightControlParams
from synth.organs.colon import ColonParams
from synth.organs.polyps import PolypParams
from synth.organs.registry import ORGAN_SPECS
from synth.organs.scaffold import SHAPES as SCAFFOLD_SHAPES
from synth.organs.scaffold import ScaffoldParams
from synth.organs.small_intestine import SmallIntestineParams
from synth.organs.stomach import StomachParams
from synth.randomize import RandomizeParams, sample_domain
from synth.render.gl_platform import PLATFORMS
from synth.render.lighting import LightingParams
from synth.resources import camera_names, camera_render_defaults, default_scenes_path, load_yaml, read_config_text
from synth.texture.families import FAMILIES
from synth.texture.mucosa import MucosaParams
from synth.trajectory import TrajectoryParams

# The organs (synth.organs.registry, in its order) and each one's config section.
ORGANS: tuple[str, ...] = tuple(ORGAN_SPECS)
# in-vivo: the closed lumen of a patient; ex-vivo: the EndoSLAM bench (opened porcine organs
# on foam scaffolds in a dark room).
DOMAINS = ("in-vivo", "ex-vivo")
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


@dataclass(frozen=True)
class OutputParams:
    """Output encodings."""

    depth_png_unit_m: float = 1.0e-5
    write_exr: bool = True
    write_normals: bool = False  # Normals/normal_NNNNNN.png (16-bit, from the depth map)
    write_flow: bool = False  # Flow/flow_NNNNNN.png (KITTI 16-bit, frame i -> i + 1)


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
    lighting: LightingParams = field(default_factory=LightingParams)
    light_control: LightControlParams = field(default_factory=LightControlParams)
    trajectory: TrajectoryParams = field(default_factory=TrajectoryParams)
    render: RenderQuality = field(default_factory=RenderQuality)
    output: OutputParams = field(default_factory=OutputParams)
    effects: EffectsParams = field(default_factory=EffectsParams)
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


# Values that must be positive (> 0) or non-negative (>= 0), by dotted key.
_POSITIVE = {
    "frames", "colon.length_m", "colon.ring_spacing_m", "colon.haustra_spacing_m",
    "colon.fold_width_m", "colon.texture_tile_m", "texture.texel_size_m",
    "render.oversample", "render.znear_m", "render.zfar_m", "render.chunk_length_m", "output.depth_png_unit_m",
    "trajectory.speed_median_mm_s", "trajectory.sim_rate_hz", "trajectory.turn_time_s",
    "trajectory.speed_tau_s", "trajectory.jitter_tau_s", "trajectory.lateral_tau_s",
    "trajectory.yaw_pitch_tau_s", "trajectory.roll_tau_s", "lighting.exposure",
}
_MINIMUM = {"colon.segments_around": 8, "texture.height_px": 16, "texture.width_px": 16, "polyps.count": 0,
            "trajectory.clearance_m": 0}
# Upper bounds that protect the machine (memory, disk, render time); documented in scenes.yaml.
MAX_FRAMES = 100_000  # bounds the trajectory held in memory (simulated at sim_rate_hz) and the disk use
MAX_TEXTURE_PX = 8192  # per side of the procedural mucosa texture (the GL texture size limit of many drivers)
# and in all: 16.8 Mpx (8x the default 2048x1024) takes ~2.5 GB of memory to generate, per render process
MAX_TEXTURE_PIXELS = 4096 * 4096
_MAXIMUM = {"frames": MAX_FRAMES, "texture.height_px": MAX_TEXTURE_PX, "texture.width_px": MAX_TEXTURE_PX,
            "trajectory.sim_rate_hz": 1000}
# Closed ranges [lo, hi] by dotted key.
_RANGE = {"render.oversample": (0.25, 4.0), "render.density_quantile": (0.01, 1.0),
          "trajectory.view_tilt_deg": (0.0, 80.0)}
# The sequence folder name is one path component under `out`: no separators, no control characters.
_NAME_FORBIDDEN = re.compile(r"[/\\\x00-\x1f\x7f]")
MAX_NAME_LENGTH = 200
_CHOICES = {"organ": lambda: ORGANS, "domain": lambda: DOMAINS, "ex_vivo.shape": lambda: SCAFFOLD_SHAPES,
            "camera": camera_names, "gl": lambda: PLATFORMS,
            "texture_family": lambda: FAMILIES}


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_type_name(args[0]).split(' ', 1)[-1]}s"
        return f"a list of {len(args)} numbers"
    return {int: "an integer", float: "a number", str: "a string", bool: "true/false",
            type(None): "null"}.get(tp, str(tp))


def _coerce(key: str, value: Any, tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(tp):
            try:
                return _coerce(key, value, arg)
            except ConfigError:
                continue
        raise ConfigError(f"{key!r} must be {_type_name(tp)}, got {short(value)}")
    if tp is type(None):
        if value is None:
            return None
    elif tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ConfigError(f"{key!r} must be a finite number, got {short(value)}")
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    elif origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis and isinstance(value, (list, tuple)):
            return tuple(_coerce(f"{key}[{i}]", v, args[0]) for i, v in enumerate(value))
        if isinstance(value, (list, tuple)) and len(value) == len(args):
            return tuple(_coerce(f"{key}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args, strict=True)))
    raise ConfigError(f"{key!r} must be {_type_name(tp)}, got {short(value)}")


def _build(cls: type, data: Any, prefix: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{(prefix[:-1] or 'config')!r} must be a mapping, got {short(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if key not in fields:
            raise ConfigError(
                f"unknown key {short(dotted)}; allowed: {', '.join(fields)}"
            )
        tp = hints[key]
        if dataclasses.is_dataclass(tp):
            kwargs[key] = _build(tp, value, f"{dotted}.")
            continue
        coerced = _coerce(dotted, value, tp)
        _check_value(dotted, coerced)
        kwargs[key] = coerced
    cfg = cls(**kwargs)
    if cls is RenderQuality and not cfg.znear_m < cfg.zfar_m:
        raise ConfigError(f"'{prefix}znear_m' must be smaller than '{prefix}zfar_m', got znear_m {cfg.znear_m!r} "
                          f"and zfar_m {cfg.zfar_m!r}")
    if cls is MucosaParams and cfg.width_px * cfg.height_px > MAX_TEXTURE_PIXELS:
        raise ConfigError(f"'{prefix}width_px' x '{prefix}height_px' must be at most {MAX_TEXTURE_PIXELS} pixels "
                          f"(e.g. 4096 x 4096 or 8192 x 2048: a bound that protects the machine, see scenes.yaml), "
                          f"got {cfg.width_px} x {cfg.height_px}")
    return cfg


def _check_value(dotted: str, value: Any) -> None:
    """The per-key checks of a coerced value: choices, sign, bounds, path safety."""
    if dotted in _CHOICES and value is not None:
        allowed = _CHOICES[dotted]()
        if value not in allowed:
            raise ConfigError(f"unknown {dotted} {short(value)}; allowed: {', '.join(allowed)}")
    if dotted in _POSITIVE and not value > 0:
        raise ConfigError(f"{dotted!r} must be positive, got {value!r}")
    if dotted in _MINIMUM and value < _MINIMUM[dotted]:
        raise ConfigError(f"{dotted!r} must be at least {_MINIMUM[dotted]}, got {value!r}")
    if dotted in _MAXIMUM and value > _MAXIMUM[dotted]:
        raise ConfigError(f"{dotted!r} must be at most {_MAXIMUM[dotted]} (a bound that protects the machine, "
                          f"see scenes.yaml), got {value!r}")
    if dotted in _RANGE and not _RANGE[dotted][0] <= value <= _RANGE[dotted][1]:
        lo, hi = _RANGE[dotted]
        raise ConfigError(f"{dotted!r} must be in [{lo:g}, {hi:g}], got {value!r}")
    if dotted == "seed" and value < 0:
        raise ConfigError(f"'seed' must be a non-negative integer, got {value!r}")
    if dotted == "out":
        _check_out(value)
    if dotted == "name" and value:
        _check_name(value)


def _check_out(out: str) -> None:
    if not out.strip():
        raise ConfigError("'out' must be a folder path, got an empty string (use --out . for the current folder)")
    if "\0" in out:
        raise ConfigError(f"'out' must be a folder path without NUL characters, got {short(out)}")


def _check_name(name: str) -> None:
    """The sequence name is one folder inside `out`: no path separators, not '.' or '..'
    ('' is the default name, as null)."""
    if not name.strip() or name in (".", "..") or _NAME_FORBIDDEN.search(name) or len(name) > MAX_NAME_LENGTH:
        raise ConfigError(f"'name' must be one folder name inside --out (no '/', '\\' or control characters, "
                          f"not '.' or '..', at most {MAX_NAME_LENGTH} characters), got {short(name)}")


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


def load_config(path: str | Path | None = None, overrides: list[dict] | None = None) -> RenderConfig:
    """Read scenes.yaml (or `path`), apply override dicts in order, validate."""
    path = Path(path) if path is not None else default_scenes_path()
    data = load_yaml(read_config_text(path), short(str(path), 200)) or {}
    overrides = list(overrides or [])
    cfg = _build(RenderConfig, resolve_organ_defaults(data, overrides), "")
    domains = cfg.randomize.domains if cfg.randomize.enabled else ()
    if bad := [d for d in domains if d not in DOMAINS]:
        raise ConfigError(f"unknown randomize.domains {short(bad[0])}; allowed: {', '.join(DOMAINS)}")
    if domains and (drawn := sample_domain(domains, cfg.seed)) != cfg.domain:
        # the drawn domain's defaults (domain_defaults) apply as if it had been chosen
        cfg = _build(RenderConfig, resolve_organ_defaults(data, [*overrides, {"domain": drawn}]), "")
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
    """Validate a plain dict (e.g. the 'config' block of a sequence's meta.json)."""
    return _build(RenderConfig, data, "")
