"""The experiment file: YAML parsed into typed, validated dataclasses.

Keys: name; description; render.train: list of sequence specs, or {training-set name: list}
(each variant is trained on each set); render.test: {test-set name: list of specs}; a spec is
{organ, domain, camera, seed, frames} plus optional `set: {dotted.key: value}` scenes.yaml
overrides; train: TrainConfig fields (epochs, max_steps_per_epoch, size, batch_size, lr,
lr_schedule, warmup_steps, skip, seed, device, ...); variants: list of variant names;
variant_train: optional {variant: TrainConfig fields} overriding `train` for that variant
(e.g. a shorter run for the supervised reference); max_depth_m (metres); real_frames: optional
folder of real reference frames (relative to the file's folder): each model's depth on them
appears in the report as a picture, and its depth error on the MiroCam checkerboards.

Every problem is an ExperimentError with a one-line message naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from learn.config import VARIANTS, TrainConfig
from synth.errors import ConfigError, ExperimentError
from synth.resources import load_yaml, read_config_text

SPEC_KEYS = {"organ", "domain", "camera", "seed", "frames", "set"}
TOP_KEYS = {"name", "render", "train", "variants", "variant_train", "max_depth_m", "description", "real_frames"}
# TrainConfig fields an experiment may set (data, out and variant are the experiment's own).
TRAIN_KEYS = {f.name for f in fields(TrainConfig)} - {"data", "out", "variant"}


@dataclass(frozen=True)
class SequenceSpec:
    """One sequence to render; None leaves a setting at its scenes.yaml default."""

    organ: str | None = None
    domain: str | None = None
    camera: str | None = None
    seed: int | None = None
    frames: int | None = None
    overrides: dict[str, Any] = field(default_factory=dict)  # `set`: {dotted.key: value}

    @classmethod
    def parse(cls, raw: object, where: str) -> SequenceSpec:
        """A spec from its YAML mapping; `where` prefixes the error messages."""
        if not isinstance(raw, dict):
            raise ExperimentError(f"{where}: a sequence must be a mapping of {', '.join(sorted(SPEC_KEYS))}")
        if set(raw) - SPEC_KEYS:
            raise ExperimentError(f"{where}: unknown sequence keys {sorted(set(raw) - SPEC_KEYS)}")
        overrides = raw.get("set") or {}
        if not isinstance(overrides, dict):
            raise ExperimentError(f"{where}: a sequence's `set` must map dotted scenes.yaml keys to values")
        return cls(**{k: raw[k] for k in ("organ", "domain", "camera", "seed", "frames") if k in raw},
                   overrides=dict(overrides))

    def settings(self) -> dict[str, Any]:
        """The render settings this spec gives (organ, domain, camera, seed, frames)."""
        return {k: getattr(self, k) for k in ("organ", "domain", "camera", "seed", "frames")
                if getattr(self, k) is not None}


@dataclass(frozen=True)
class ExperimentSpec:
    """A validated experiment file. `raw` is the YAML mapping as read (written to results.json)."""

    name: str
    train_sets: dict[str, list[SequenceSpec]]  # "" names the one unnamed training set
    test_sets: dict[str, list[SequenceSpec]]
    variants: list[str]
    train: dict[str, Any]
    variant_train: dict[str, dict[str, Any]]
    max_depth_m: float | None
    raw: dict
    real_frames: Path | None = None  # folder of real reference frames (relative paths: to the file's folder)

    def train_settings(self, variant: str) -> dict[str, Any]:
        """TrainConfig keyword arguments of `variant`: `train`, updated by `variant_train[variant]`."""
        return _train_settings(self.train, self.variant_train.get(variant))


def _train_settings(shared: dict | None, override: dict | None) -> dict[str, Any]:
    kw = dict(shared or {}) | dict(override or {})
    if "size" in kw:
        kw["size"] = tuple(kw["size"])
    return kw


def training_sets(cfg: dict) -> dict[str, list[dict]]:
    """render.train of an experiment mapping as {name: specs}: a list is one unnamed set
    (""); a mapping names several training sets (e.g. domain randomization off / on), each
    trained with every variant."""
    train = (cfg.get("render") or {}).get("train", [])
    if isinstance(train, dict):
        return {str(k): list(v or []) for k, v in train.items()}
    if not isinstance(train, list):
        raise ExperimentError("render.train must be a list of sequences or a mapping of named lists")
    return {"": train}


def variant_train_settings(cfg: dict, variant: str) -> dict[str, Any]:
    """TrainConfig keyword arguments of `variant` in an experiment mapping: `train`, updated by
    `variant_train[variant]` (size as a tuple); `cfg` is not modified."""
    return _train_settings(cfg.get("train"), (cfg.get("variant_train") or {}).get(variant))


def _check_train_keys(path: Path, what: str, settings: object) -> dict:
    if not isinstance(settings or {}, dict):
        raise ExperimentError(f"{path}: {what} must be a mapping of train settings")
    bad = set(settings or {}) - TRAIN_KEYS
    if bad:
        raise ExperimentError(f"{path}: unknown {what} keys {sorted(bad)}; allowed: {', '.join(sorted(TRAIN_KEYS))}")
    return dict(settings or {})


def parse_experiment(cfg: dict, path: str | Path) -> ExperimentSpec:
    """Validate an experiment mapping read from `path` (named in the messages)."""
    path = Path(path)
    if not isinstance(cfg, dict):
        raise ExperimentError(f"{path}: an experiment file must be a YAML mapping")
    unknown = set(cfg) - TOP_KEYS
    if unknown:
        raise ExperimentError(f"{path}: unknown keys {sorted(unknown)}; allowed: {', '.join(sorted(TOP_KEYS))}")
    variants = cfg.get("variants") or []
    if not isinstance(variants, list):
        raise ExperimentError(f"{path}: variants must be a list of variant names")
    for v in variants:
        if v not in VARIANTS:
            raise ExperimentError(f"{path}: unknown variant {v!r}; allowed: {', '.join(VARIANTS)}")
    train = _check_train_keys(path, "train", cfg.get("train"))
    per_variant = cfg.get("variant_train") or {}
    if not isinstance(per_variant, dict):
        raise ExperimentError(f"{path}: variant_train must map variant names to train settings")
    for v in per_variant:
        if v not in variants:
            raise ExperimentError(f"{path}: variant_train names {v!r}, which is not in variants "
                                  f"({', '.join(variants)})")
    variant_train = {v: _check_train_keys(path, f"variant_train.{v}", s) for v, s in per_variant.items()}
    render = cfg.get("render") or {}
    if not isinstance(render, dict):
        raise ExperimentError(f"{path}: render must be a mapping with train and test")
    try:
        train_raw = training_sets(cfg)
    except ExperimentError as exc:
        raise ExperimentError(f"{path}: {exc}") from None
    test_raw = render.get("test") or {}
    if not isinstance(test_raw, dict):
        raise ExperimentError(f"{path}: render.test must map test-set names to lists of sequences")
    groups = {f"render.train.{k}" if k else "render.train": v for k, v in train_raw.items()}
    groups |= {f"render.test.{k}": v for k, v in test_raw.items()}
    for where, group in groups.items():
        if not isinstance(group, list):
            raise ExperimentError(f"{path}: {where} must be a list of sequences")
    parsed = {where: [SequenceSpec.parse(s, f"{path}: {where}") for s in group] for where, group in groups.items()}
    if not variants or not train_raw or not all(train_raw.values()) or not test_raw:
        raise ExperimentError(f"{path}: needs variants, render.train and render.test")
    max_depth = cfg.get("max_depth_m")
    if max_depth is not None and (isinstance(max_depth, bool) or not isinstance(max_depth, (int, float))
                                  or max_depth <= 0):
        raise ExperimentError(f"{path}: max_depth_m must be a positive number of metres, got {max_depth!r}")
    for v in variants:
        try:
            TrainConfig(variant=v, **_train_settings(train, variant_train.get(v)))
        except (ConfigError, TypeError) as exc:
            raise ExperimentError(f"{path}: train settings of {v}: {exc}") from None
    return ExperimentSpec(
        name=str(cfg.get("name", path.stem)),
        train_sets={k: parsed[f"render.train.{k}" if k else "render.train"] for k in train_raw},
        test_sets={k: parsed[f"render.test.{k}"] for k in test_raw},
        variants=list(variants), train=train, variant_train=variant_train, max_depth_m=max_depth, raw=cfg,
        real_frames=_real_frames(path, cfg.get("real_frames")))


def _real_frames(path: Path, value: object) -> Path | None:
    """The real-frames folder of an experiment file (relative to the file's folder), or None."""
    if value is None:
        return None
    if not isinstance(value, str) or not value.strip():
        raise ExperimentError(f"{path}: real_frames must be a folder path, got {value!r}")
    folder = Path(value)
    return folder if folder.is_absolute() else path.parent / folder


def _read(path: str | Path) -> tuple[Path, dict]:
    path = Path(path)
    if not path.is_file():
        raise ExperimentError(f"experiment config not found: {path}")
    try:
        cfg = load_yaml(read_config_text(path), str(path)) or {}
    except ConfigError as exc:  # invalid YAML, a key given twice, not UTF-8, ...
        raise ExperimentError(str(exc)) from None
    return path, cfg


def load_spec(path: str | Path) -> ExperimentSpec:
    """Read and validate an experiment file."""
    path, cfg = _read(path)
    return parse_experiment(cfg, path)


def load_experiment(path: str | Path) -> dict:
    """Read and validate an experiment file; returns its mapping as read (see load_spec for
    the typed form)."""
    return load_spec(path).raw
