"""`learn experiment CONFIG.yaml --out reports/NAME`: render the listed sequences (cached),
train the listed variants (cached), evaluate each on each test set next to the trivial
baselines, and write one report (report.md, results.json, figures under eval/)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from learn.baselines import sequence_baselines, training_depth_prior
from learn.config import TrainConfig
from learn.experiment.cache import render_cached, train_cached
from learn.experiment.report import report_markdown
from learn.experiment.spec import load_spec
from learn.health import depth_collapsed, restart_seed


def run_health(last: dict, cfg: TrainConfig) -> dict:
    """The report's training summary of a run from its last epoch's metrics."""
    spread = last.get("val/disp_spread")
    restarts = int(last.get("restart", 0))
    return {"epochs": last["epoch"] + 1, "val_disp_spread": spread, "depth_collapsed": depth_collapsed(spread),
            "restarts": restarts, "seed": restart_seed(cfg.seed, restarts)}


def run_experiment(config: str | Path, out: str | Path, progress: bool = True) -> dict:
    """Run the experiment file `config` into the report folder `out`; returns results.json's content."""
    from learn.evaluate import evaluate

    spec = load_spec(config)
    out = Path(out)
    data = out / "data"
    train_roots = {ts: [render_cached(s, data / "train" / ts if ts else data / "train", progress) for s in specs]
                   for ts, specs in spec.train_sets.items()}
    tests = {name: [render_cached(s, data / "test" / name, progress) for s in specs]
             for name, specs in spec.test_sets.items()}
    max_depth = spec.max_depth_m
    results: dict = {"name": spec.name, "config": spec.raw, "variants": {}, "baselines": {}, "training": {}}
    prior = training_depth_prior([r for roots in train_roots.values() for r in roots])
    for name, roots in tests.items():
        per = [sequence_baselines(r, max_depth, prior) for r in roots]
        results["baselines"][name] = {k: float(np.mean([p[k] for p in per])) for k in per[0]}
    for ts, variant in [(ts, variant) for ts in train_roots for variant in spec.variants]:
        key = f"{variant} [train: {ts}]" if ts else variant
        run_dir = out / "runs" / (f"{ts}_{variant}" if ts else variant)
        tcfg = TrainConfig(data=[str(r) for r in train_roots[ts]], out=str(run_dir), variant=variant,
                           **spec.train_settings(variant))
        results["training"][key] = run_health(train_cached(tcfg, config, progress), tcfg)
        results["variants"][key] = {}
        for name, roots in tests.items():
            ev = evaluate(str(run_dir / "last.pt"), [str(r) for r in roots], str(out / "eval" / run_dir.name / name),
                          max_depth=max_depth, progress=progress)
            results["variants"][key][name] = ev["mean"]
    (out / "results.json").write_text(json.dumps(results, indent=2, default=str) + "\n")
    (out / "report.md").write_text(report_markdown(results))
    return results
