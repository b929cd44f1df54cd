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
from learn.experiment.spec import RunSpec, load_spec, select_runs
from learn.health import depth_collapsed, restart_seed


def run_health(last: dict, cfg: TrainConfig) -> dict:
    """The report's training summary of a run from its last epoch's metrics."""
    spread = last.get("val/disp_spread")
    restarts = int(last.get("restart", 0))
    return {"epochs": last["epoch"] + 1, "val_disp_spread": spread, "depth_collapsed": depth_collapsed(spread),
            "restarts": restarts, "seed": restart_seed(cfg.seed, restarts)}


def _map(fn, calls: list[tuple], ray: str | None, threads: int | None) -> list:
    """fn(*args) for each call: here, one after another, or as Ray tasks (`ray`: an address,
    "local" for a Ray on this machine), each with `threads` CPUs and torch threads."""
    if ray is None:
        return [fn(*a) for a in calls]
    from synth.cluster import run_tasks

    n = threads or 1
    return run_tasks(fn, calls, None if ray == "local" else ray, cpus_per_task=n,
                     env={"OMP_NUM_THREADS": str(n), "LP_NUM_THREADS": str(n)})


def _train_task(tcfg: TrainConfig, config: str, threads: int | None) -> dict:
    """One training of the experiment (a Ray task, or in this process)."""
    if threads:
        import torch

        torch.set_num_threads(threads)
    return train_cached(tcfg, config, False)


def _waves(runs: tuple[RunSpec, ...]) -> list[list[RunSpec]]:
    """The runs in waves: the first wave starts from no other run, each later wave only from
    runs of the waves before it (the spec lists each init before the run that uses it)."""
    level: dict[str, int] = {}
    for run in runs:
        level[run.name] = level[run.init] + 1 if run.init else 0
    return [[r for r in runs if level[r.name] == k] for k in range(max(level.values()) + 1)]


def _real_frames(folder: Path, checkpoints: dict[str, str], out: Path) -> dict:
    """Each model's depth on the real frames in `folder` (figure real_frames.png) and, where the
    MiroCam checkerboard frames are there, its depth error on the boards; {"missing": folder}
    when the folder is not there."""
    from learn.checkerboard import FRAME_GLOB, evaluate_checkerboard
    from learn.real_frames import real_frame_figure

    if not folder.is_dir():
        return {"missing": str(folder)}
    result: dict = {"folder": str(folder), "frames": real_frame_figure(checkpoints, folder, out / "real_frames.png")}
    if any(folder.glob(FRAME_GLOB)):
        result["board"] = {key: evaluate_checkerboard(ckpt, str(folder), str(out / "eval" / "board" / str(i)))["mean"]
                           for i, (key, ckpt) in enumerate(checkpoints.items())}
    return result


def run_experiment(config: str | Path, out: str | Path, progress: bool = True, ray: str | None = None,
                   threads: int | None = None, only: list[str] | None = None) -> dict:
    """Run the experiment file `config` into the report folder `out`; returns results.json's content.

    only: the names of the runs to do (with the runs their weights start from and the sequences
    they need; see spec.select_runs); None: all.

    ray: None (here, one thing after another) or a Ray address ("local": a Ray on this machine)
    to render the sequences and run the trainings as Ray tasks (each with `threads` CPUs); the
    results are the same (each render and training is deterministic); evaluation runs here."""
    from learn.evaluate import evaluate

    spec = load_spec(config)
    if only is not None:
        spec = select_runs(spec, only)
    out = Path(out)
    data = out / "data"
    jobs = [(s, data / "train" / ts if ts else data / "train") for ts, specs in spec.train_sets.items() for s in specs]
    jobs += [(s, data / "test" / name) for name, specs in spec.test_sets.items() for s in specs]
    roots = iter(_map(render_cached, [(s, d, progress and ray is None) for s, d in jobs], ray, 1))
    train_roots = {ts: [next(roots) for _ in specs] for ts, specs in spec.train_sets.items()}
    tests = {name: [next(roots) for _ in specs] for name, specs in spec.test_sets.items()}
    max_depth = spec.max_depth_m
    results: dict = {"name": spec.name, "config": spec.raw, "variants": {}, "baselines": {}, "training": {}}
    priors: dict[tuple[str, ...], object] = {}
    for name, roots in tests.items():
        sets = spec.fixed_depth_from.get(name, tuple(train_roots))
        if sets not in priors:
            priors[sets] = training_depth_prior([r for ts in sets for r in train_roots[ts]])
        per = [sequence_baselines(r, max_depth, priors[sets]) for r in roots]
        results["baselines"][name] = {k: float(np.mean([p[k] for p in per])) for k in per[0]}
    runs = {}
    for run in spec.runs:
        run_dir = out / "runs" / run.folder
        init = str((runs[run.init][0] / "last.pt").resolve()) if run.init else None
        anchor = [str(r) for r in train_roots[run.anchor_set]] if run.anchor_set else []
        runs[run.name] = (run_dir, TrainConfig(data=[str(r) for r in train_roots[run.train_set]], out=str(run_dir),
                                               variant=run.variant, init=init, anchor_data=anchor, **run.train))
    lasts: dict[str, dict] = {}
    # here: in the file's order (each init before its user); Ray: in waves, each wave's runs
    # starting from weights of earlier waves only
    for wave in [list(spec.runs)] if ray is None else _waves(spec.runs):
        if ray is None:
            done = [train_cached(runs[r.name][1], config, progress) for r in wave]
        else:
            done = _map(_train_task, [(runs[r.name][1], str(config), threads) for r in wave], ray, threads)
        lasts |= {r.name: last for r, last in zip(wave, done, strict=True)}
    for run in spec.runs:
        run_dir, tcfg = runs[run.name]
        results["training"][run.name] = (run_health(lasts[run.name], tcfg) | {"train_set": run.train_set}
                                         | ({"init": run.init} if run.init else {}))
        results["variants"][run.name] = {}
        for name in run.tests:
            ev = evaluate(str(run_dir / "last.pt"), [str(r) for r in tests[name]],
                          str(out / "eval" / run_dir.name / name), max_depth=max_depth, progress=progress)
            results["variants"][run.name][name] = ev["mean"]
    if spec.real_frames is not None:
        results["real_frames"] = _real_frames(spec.real_frames, {key: str(run_dir / "last.pt")
                                                                  for key, (run_dir, _) in runs.items()}, out)
    (out / "results.json").write_text(json.dumps(results, indent=2, default=str) + "\n")
    (out / "report.md").write_text(report_markdown(results))
    return results
