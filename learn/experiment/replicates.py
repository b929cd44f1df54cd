"""The replicate form of an experiment file: recipes declared once, run on several seed triples
and training seeds.

    render:
      train: {source: [{organ: colon, camera: mirocam, frames: 480}], target: [{...}]}  # no seeds
      test:  {target_test: [{organ: colon, domain: ex-vivo, camera: pillcam, frames: 60}]}
    replicates:
      seeds:                       # one seed triple per replicate, declared before any run
        a: {source: 101, target: 102, target_test: 110}   # a test set: a base seed or a list
        b: {source: 201, target: 202, target_test: [210, 213, 215]}
      test_count: 10               # sequences per test set from a base seed: base, base+1, ...
      train_seeds: [0, 1]          # default training seeds of every run
    runs:
      source: {variant: supervised, train_set: source, train_seeds: [0]}
      adapted: {variant: endosfm, train_set: target, init: source}

expand_replicates turns it into the flat form (spec.parse_experiment's): training set `source@a`,
test set `target_test@a` (test_count sequences), run `adapted@a.s1` (training seed 1, started
from `source@a.s1`, or from the init run's first seed where it has no seed 1). The returned
labels say which recipe, replicate and training seed each flat run is, and which test set and
replicate each flat test set is.
"""

from __future__ import annotations

import copy
from pathlib import Path

from synth.errors import ExperimentError

REPLICATE_KEYS = {"seeds", "test_count", "train_seeds"}
DEFAULT_TEST_COUNT = 10
MAX_TEST_COUNT = 1000
MAX_REPLICATES = 100


def flat_name(name: str, replicate: str) -> str:
    """A training or test set's flat name in one replicate."""
    return f"{name}@{replicate}"


def flat_run(recipe: str, replicate: str, seed: int) -> str:
    """A run's flat name (also its folder under runs/)."""
    return f"{recipe}@{replicate}.s{seed}"


def _seed_list(path: Path, where: str, value: object) -> list[int]:
    if not isinstance(value, list) or not value or not all(isinstance(s, int) and not isinstance(s, bool)
                                                           and 0 <= s < 2**31 for s in value):
        raise ExperimentError(f"{path}: {where} must be a non-empty list of seeds (integers 0 to 2^31-1), "
                              f"got {value!r}")
    if len(set(value)) < len(value):
        raise ExperimentError(f"{path}: {where} lists a seed twice: {value!r}")
    return list(value)


def _seed(path: Path, where: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**31:
        raise ExperimentError(f"{path}: {where} must be a seed (an integer 0 to 2^31-1), got {value!r}")
    return value


def _template(path: Path, where: str, group: object) -> dict:
    """The one sequence template of a render set in the replicate form (a mapping, or a list of one)."""
    if isinstance(group, list) and len(group) == 1:
        group = group[0]
    if not isinstance(group, dict):
        raise ExperimentError(f"{path}: {where}: in the replicate form each set is one sequence template "
                              "(its seed comes from replicates.seeds)")
    if "seed" in group:
        raise ExperimentError(f"{path}: {where}: leave the seed out; replicates.seeds gives it per replicate")
    return group


def expand_replicates(cfg: dict, path: Path) -> tuple[dict, dict[str, dict], dict[str, dict]]:
    """(flat experiment mapping, {flat run: {recipe, replicate, train_seed}}, {flat test set:
    {test_set, replicate}}) of an experiment mapping in the replicate form; an ExperimentError
    with a one-line message for any problem."""
    rep = cfg["replicates"]
    if not isinstance(rep, dict) or set(rep) - REPLICATE_KEYS or "seeds" not in rep:
        raise ExperimentError(f"{path}: replicates must be a mapping with seeds and optional test_count, "
                              f"train_seeds; allowed keys: {', '.join(sorted(REPLICATE_KEYS))}")
    if "runs" not in cfg or "variants" in cfg:
        raise ExperimentError(f"{path}: the replicate form needs runs (not variants)")
    render = cfg.get("render") or {}
    train_sets, test_sets = render.get("train"), render.get("test")
    if not isinstance(train_sets, dict) or not train_sets or not isinstance(test_sets, dict) or not test_sets:
        raise ExperimentError(f"{path}: the replicate form needs named render.train and render.test sets")
    templates = {k: _template(path, f"render.train.{k}", v) for k, v in train_sets.items()}
    tests = {k: _template(path, f"render.test.{k}", v) for k, v in test_sets.items()}
    if set(templates) & set(tests):
        shared = sorted(set(templates) & set(tests))
        raise ExperimentError(f"{path}: render.train and render.test share set names {shared}")
    count = rep.get("test_count", DEFAULT_TEST_COUNT)
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_TEST_COUNT:
        raise ExperimentError(f"{path}: replicates.test_count must be an integer 1-{MAX_TEST_COUNT}, got {count!r}")
    default_seeds = _seed_list(path, "replicates.train_seeds", rep.get("train_seeds", [0]))
    seeds = rep["seeds"]
    if not isinstance(seeds, dict) or not seeds or len(seeds) > MAX_REPLICATES:
        raise ExperimentError(f"{path}: replicates.seeds must map 1-{MAX_REPLICATES} replicate names to seed "
                              f"triples {{{', '.join([*templates, *tests])}: seed}}")
    need = set(templates) | set(tests)
    flat_train: dict[str, list] = {}
    flat_test: dict[str, list] = {}
    test_labels: dict[str, dict] = {}
    used: dict[int, str] = {}
    for name, triple in seeds.items():
        name = str(name)
        if not name or any(c in name for c in "/\\\0@. "):
            raise ExperimentError(f"{path}: replicate name {name!r} cannot be used (no / \\ @ . or spaces)")
        if not isinstance(triple, dict) or set(triple) != need:
            raise ExperimentError(f"{path}: replicates.seeds.{name} must give a seed for each of "
                                  f"{', '.join(sorted(need))}")
        for ts, template in templates.items():
            seed = _seed(path, f"replicates.seeds.{name}.{ts}", triple[ts])
            flat_train[flat_name(ts, name)] = [copy.deepcopy(template) | {"seed": seed}]
            _unique(path, used, [seed], f"{name}.{ts}")
        for t, template in tests.items():
            value = triple[t]
            where = f"replicates.seeds.{name}.{t}"
            test_seeds = (_seed_list(path, where, value) if isinstance(value, list)
                          else list(range(_seed(path, where, value), _seed(path, where, value) + count)))
            flat_test[flat_name(t, name)] = [copy.deepcopy(template) | {"seed": s} for s in test_seeds]
            test_labels[flat_name(t, name)] = {"test_set": t, "replicate": name}
            _unique(path, used, test_seeds, f"{name}.{t}")
    runs_raw = cfg["runs"]
    if not isinstance(runs_raw, dict) or not runs_raw:
        raise ExperimentError(f"{path}: runs must map run names to their settings")
    run_seeds: dict[str, list[int]] = {}
    for recipe, run in runs_raw.items():
        if not isinstance(run, dict):
            raise ExperimentError(f"{path}: runs.{recipe} must be a mapping")
        if any(c in str(recipe) for c in "@."):
            raise ExperimentError(f"{path}: run name {recipe!r}: leave out @ and . (they join replicate names)")
        run_seeds[recipe] = (_seed_list(path, f"runs.{recipe}.train_seeds", run["train_seeds"])
                             if "train_seeds" in run else default_seeds)
    flat_runs: dict[str, dict] = {}
    run_labels: dict[str, dict] = {}
    for name in map(str, seeds):
        for recipe, run in runs_raw.items():
            for s in run_seeds[recipe]:
                flat = {k: copy.deepcopy(v) for k, v in run.items() if k != "train_seeds"}
                flat["train"] = dict(flat.get("train") or {}) | {"seed": s}
                for key in ("train_set", "anchor_set"):
                    if isinstance(flat.get(key), str):
                        flat[key] = flat_name(flat[key], name)
                if isinstance(flat.get("test"), list):
                    flat["test"] = [flat_name(t, name) if isinstance(t, str) else t for t in flat["test"]]
                elif "test" not in flat:  # every test set of its own replicate
                    flat["test"] = [flat_name(t, name) for t in tests]
                init = flat.get("init")
                if isinstance(init, str) and init in run_seeds:
                    flat["init"] = flat_run(init, name, s if s in run_seeds[init] else run_seeds[init][0])
                flat_runs[flat_run(recipe, name, s)] = flat
                run_labels[flat_run(recipe, name, s)] = {"recipe": str(recipe), "replicate": name, "train_seed": s}
    flat_cfg = {k: v for k, v in cfg.items() if k not in ("replicates", "runs", "render", "fixed_depth_from")}
    flat_cfg["render"] = {"train": flat_train, "test": flat_test}
    flat_cfg["runs"] = flat_runs
    fixed = cfg.get("fixed_depth_from")
    if fixed is not None:
        if not isinstance(fixed, dict) or not all(isinstance(v, list) for v in fixed.values()):
            raise ExperimentError(f"{path}: fixed_depth_from must map test-set names to lists of training-set names")
        flat_cfg["fixed_depth_from"] = {flat_name(str(t), name): [flat_name(str(s), name) for s in sets]
                                        for name in map(str, seeds) for t, sets in fixed.items()}
    return flat_cfg, run_labels, test_labels


def _unique(path: Path, used: dict[int, str], seeds: list[int], where: str) -> None:
    """Every rendered sequence of one organ family gets its own seed: a seed used twice would
    put one sequence in two roles (e.g. training and test)."""
    for s in seeds:
        if s in used:
            raise ExperimentError(f"{path}: seed {s} is used by replicates.seeds.{used[s]} and {where}; "
                                  "give every sequence its own seed")
        used[s] = where
