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

Instead of `variants` (every variant on every training set), `runs` lists the trainings by
name, for experiments where one run starts from another's weights (domain adaptation):
{run name: {variant, train_set (a render.train name), train: {overrides of `train`}, init: the
name of another run whose last.pt starts this one (`learn train --init`), test: [test-set
names] (default: all), anchor_set: a render.train set whose supervised loss each step of this
self-supervised run adds (`learn train --anchor-data`, learn.anchor)}}.
fixed_depth_from: optional {test-set name: [training-set names]}: the training sets whose
ground-truth median depth map is that test set's fixed-depth-map baseline (default: all
training sets).

Every problem is an ExperimentError with a one-line message naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from learn.config import VARIANTS, TrainConfig
from synth.errors import ConfigError, ExperimentError
from synth.resources import load_yaml, read_config_text

SPEC_KEYS = {"organ", "domain", "camera", "seed", "frames", "set"}
TOP_KEYS = {"name", "render", "train", "variants", "variant_train", "runs", "fixed_depth_from", "max_depth_m",
            "description", "real_frames", "replicates", "controls"}
RUN_KEYS = {"variant", "train_set", "train", "init", "test", "anchor_set"}
# TrainConfig fields an experiment may set (data, out and variant are the experiment's own).
TRAIN_KEYS = {f.name for f in fields(TrainConfig)} - {"data", "out", "variant", "anchor_data"}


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
class RunSpec:
    """One training of an experiment and the test sets it is evaluated on.

    name: the report's row name; folder: its folder under runs/; init: the name of the run whose
    last.pt starts this one (None: the seed's random / ImageNet initialisation)."""

    name: str
    folder: str
    variant: str
    train_set: str  # a key of ExperimentSpec.train_sets ("" names the one unnamed set)
    train: dict[str, Any]  # TrainConfig keyword arguments (the shared block with this run's overrides)
    tests: tuple[str, ...]
    init: str | None = None
    anchor_set: str | None = None  # a render.train set whose supervised loss each step adds (learn.anchor)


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
    runs: tuple[RunSpec, ...] = ()  # every training, in the file's order but each init before its user
    fixed_depth_from: dict[str, tuple[str, ...]] = field(default_factory=dict)  # test set -> training sets
    # {run name: {recipe, replicate, train_seed}}: which recipe (a row of the report) each run replicates
    run_labels: dict[str, dict] = field(default_factory=dict)
    # {test set name: {test_set, replicate}}: the replicate form's per-replicate test sets
    test_labels: dict[str, dict] = field(default_factory=dict)
    controls: tuple[str, ...] = ()  # recipes every other row is compared with, as with a baseline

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
    if "replicates" in cfg:
        from learn.experiment.replicates import expand_replicates

        flat, run_labels, test_labels = expand_replicates(cfg, path)
        spec = _parse_flat({k: v for k, v in flat.items() if k != "controls"}, path)
        return replace(spec, raw=cfg, run_labels=run_labels, test_labels=test_labels,
                       controls=_controls(path, cfg.get("controls"), {v["recipe"] for v in run_labels.values()}))
    spec = _parse_flat({k: v for k, v in cfg.items() if k != "controls"}, path)
    labels = {r.name: {"recipe": r.name, "replicate": "", "train_seed": int(r.train.get("seed", 0))} for r in spec.runs}
    return replace(spec, raw=cfg, run_labels=labels, test_labels={t: {"test_set": t, "replicate": ""}
                                                                  for t in spec.test_sets},
                   controls=_controls(path, cfg.get("controls"), set(labels)))


def _controls(path: Path, value: object, recipes: set[str]) -> tuple[str, ...]:
    """controls: the recipes (runs) every other row is compared with."""
    if value is None:
        return ()
    return _names(path, "controls", value, recipes, "run")


def _parse_flat(cfg: dict, path: Path) -> ExperimentSpec:
    """Validate an experiment mapping in the flat form (every run and sequence written out)."""
    if "variants" in cfg and "runs" in cfg:
        raise ExperimentError(f"{path}: give either variants (each on every training set) or runs, not both")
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
    if not (variants or "runs" in cfg) or not train_raw or not all(train_raw.values()) or not test_raw:
        raise ExperimentError(f"{path}: needs variants (or runs), render.train and render.test")
    max_depth = cfg.get("max_depth_m")
    if max_depth is not None and (isinstance(max_depth, bool) or not isinstance(max_depth, (int, float))
                                  or max_depth <= 0):
        raise ExperimentError(f"{path}: max_depth_m must be a positive number of metres, got {max_depth!r}")
    if variants:
        runs = tuple(RunSpec(name=f"{v} [train: {ts}]" if ts else v, folder=f"{ts}_{v}" if ts else v, variant=v,
                             train_set=ts, train=_train_settings(train, variant_train.get(v)), tests=tuple(test_raw))
                     for ts in train_raw for v in variants)
    else:
        runs = _parse_runs(path, cfg.get("runs"), train, set(train_raw), list(test_raw))
    for run in runs:
        try:
            TrainConfig(variant=run.variant, init=run.init and f"<last.pt of {run.init}>", **run.train)
        except (ConfigError, TypeError) as exc:
            raise ExperimentError(f"{path}: train settings of {run.name}: {exc}") from None
    return ExperimentSpec(
        name=str(cfg.get("name", path.stem)),
        train_sets={k: parsed[f"render.train.{k}" if k else "render.train"] for k in train_raw},
        test_sets={k: parsed[f"render.test.{k}"] for k in test_raw},
        variants=list(variants), train=train, variant_train=variant_train, max_depth_m=max_depth, raw=cfg,
        real_frames=_real_frames(path, cfg.get("real_frames")), runs=runs,
        fixed_depth_from=_fixed_depth_from(path, cfg.get("fixed_depth_from"), set(train_raw), set(test_raw)))


def _names(path: Path, where: str, value: object, allowed: set[str], what: str) -> tuple[str, ...]:
    """A list of names, each one of `allowed` (an ExperimentError naming `where` otherwise)."""
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ExperimentError(f"{path}: {where} must be a non-empty list of {what} names")
    for v in value:
        if v not in allowed:
            raise ExperimentError(f"{path}: {where} names {v!r}, which is not a {what}; allowed: "
                                  f"{', '.join(sorted(allowed))}")
    return tuple(value)


def _parse_runs(path: Path, raw: object, shared: dict, train_sets: set[str], tests: list[str]) -> tuple[RunSpec, ...]:
    """The `runs` mapping: each run's variant, training set, settings, init (an earlier run) and tests."""
    if not isinstance(raw, dict) or not raw:
        raise ExperimentError(f"{path}: runs must map run names to {{variant, train_set, train, init, test, "
                              "anchor_set}}")
    runs: dict[str, RunSpec] = {}
    for name, run in raw.items():
        where = f"runs.{name}"
        if not isinstance(run, dict):
            raise ExperimentError(f"{path}: {where} must be a mapping of {', '.join(sorted(RUN_KEYS))}")
        if set(run) - RUN_KEYS:
            raise ExperimentError(f"{path}: unknown {where} keys {sorted(set(run) - RUN_KEYS)}; allowed: "
                                  f"{', '.join(sorted(RUN_KEYS))}")
        variant = run.get("variant")
        if variant not in VARIANTS:
            raise ExperimentError(f"{path}: {where}.variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
        train_set = run.get("train_set", "" if train_sets == {""} else None)
        if train_set not in train_sets:
            names = ", ".join(sorted(t for t in train_sets if t)) or "(render.train is one unnamed list: leave it out)"
            raise ExperimentError(f"{path}: {where}.train_set must name a render.train set: {names}; "
                                  f"got {train_set!r}")
        init = run.get("init")
        if init is not None and (init not in raw or init == name):
            raise ExperimentError(f"{path}: {where}.init must name another run ({', '.join(map(str, raw))}), "
                                  f"got {init!r}")
        anchor_set = run.get("anchor_set")
        if anchor_set is not None and (anchor_set not in train_sets or not anchor_set):
            raise ExperimentError(f"{path}: {where}.anchor_set must name a render.train set: "
                                  f"{', '.join(sorted(t for t in train_sets if t)) or '(none named)'}; "
                                  f"got {anchor_set!r}")
        if anchor_set is not None and VARIANTS[variant].objective == "supervised":
            raise ExperimentError(f"{path}: {where}.anchor_set adds a supervised term to a self-supervised "
                                  f"variant; {variant!r} is supervised already")
        settings = _check_train_keys(path, f"{where}.train", run.get("train"))
        if "init" in settings:
            raise ExperimentError(f"{path}: {where}: give init as the run's init (a run name), not in train")
        folder = str(name)
        if not folder or folder in {".", ".."} or any(c in folder for c in "/\\\0"):
            raise ExperimentError(f"{path}: run name {name!r} cannot be a folder name")
        runs[folder] = RunSpec(name=folder, folder=folder, variant=variant, train_set=train_set,
                               train=_train_settings(shared, settings), init=init, anchor_set=anchor_set,
                               tests=_names(path, f"{where}.test", run["test"], set(tests), "render.test set")
                               if "test" in run else tuple(tests))
    return _initialised_first(path, runs)


def _initialised_first(path: Path, runs: dict[str, RunSpec]) -> tuple[RunSpec, ...]:
    """The runs in the file's order, except that each run comes after the run it starts from;
    an ExperimentError for a cycle of inits."""
    ordered: dict[str, RunSpec] = {}
    for run in runs.values():
        chain = [run]
        while chain[-1].init is not None and chain[-1].init not in ordered:
            chain.append(runs[chain[-1].init])
            if chain[-1] is run or len(chain) > len(runs):
                cycle = " -> ".join(r.name for r in chain)
                raise ExperimentError(f"{path}: runs start from each other in a cycle: {cycle}")
        for r in reversed(chain):
            ordered.setdefault(r.name, r)
    return tuple(ordered.values())


def _fixed_depth_from(path: Path, raw: object, train_sets: set[str], tests: set[str]) -> dict[str, tuple[str, ...]]:
    """fixed_depth_from: {test set: [training sets]} (validated)."""
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ExperimentError(f"{path}: fixed_depth_from must map test-set names to lists of training-set names")
    for test in raw:
        if test not in tests:
            raise ExperimentError(f"{path}: fixed_depth_from names {test!r}, which is not a render.test set; "
                                  f"allowed: {', '.join(sorted(tests))}")
    return {t: _names(path, f"fixed_depth_from.{t}", v, train_sets, "render.train set") for t, v in raw.items()}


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


def select_runs(spec: ExperimentSpec, names: list[str]) -> ExperimentSpec:
    """The part of `spec` that the runs `names` need: those runs, the runs their weights start
    from (transitively), their training and test sets and the training sets behind those test
    sets' fixed-depth-map baselines. An unknown name is an ExperimentError naming the allowed ones."""
    by_name = {r.name: r for r in spec.runs}
    unknown = [n for n in names if n not in by_name]
    if unknown or not names:
        raise ExperimentError(f"--runs names {', '.join(map(repr, unknown)) or 'no run'}; "
                              f"allowed: {', '.join(by_name)}")
    keep: set[str] = set()
    todo = list(names)
    while todo:
        name = todo.pop()
        if name not in keep:
            keep.add(name)
            todo += [by_name[name].init] if by_name[name].init else []
    runs = tuple(r for r in spec.runs if r.name in keep)
    tests = {t for r in runs for t in r.tests}
    fixed = {t: sets for t, sets in spec.fixed_depth_from.items() if t in tests}
    train_sets = ({r.train_set for r in runs} | {r.anchor_set for r in runs if r.anchor_set}
                  | {ts for sets in fixed.values() for ts in sets})
    return replace(spec, runs=runs, fixed_depth_from=fixed,
                   train_sets={k: v for k, v in spec.train_sets.items() if k in train_sets},
                   test_sets={k: v for k, v in spec.test_sets.items() if k in tests})


def load_experiment(path: str | Path) -> dict:
    """Read and validate an experiment file; returns its mapping as read (see load_spec for
    the typed form)."""
    return load_spec(path).raw
