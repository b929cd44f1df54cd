"""`learn experiment CONFIG.yaml --out reports/NAME`: render the listed sequences (cached),
train the listed variants (cached), evaluate each on each test set next to the trivial
baselines, and write one report (report.md, results.json, figures/; evaluations under eval/)."""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

import numpy as np

from learn.baselines import sequence_baselines, training_depth_prior
from learn.config import TrainConfig
from learn.experiment.cache import render_cached, train_cached
from learn.experiment.spec import ExperimentSpec, RunSpec, load_spec, select_runs
from learn.health import depth_collapsed, restart_seed
from learn.outdir import missing_folders, remove_empty_folders
from synth.errors import ExperimentError
from synth.sequence.lock import SequenceLock, SequenceLockedError, lock_holder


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


def _real_frames(folder: Path, checkpoints: dict[str, str], figure: dict[str, str], out: Path) -> dict:
    """Each model's depth on the real frames in `folder` (figure real_frames.png: the `figure`
    checkpoints, one per recipe) and, where the MiroCam checkerboard frames are there, every
    model's depth error on the boards, per frame ({"board_frames": {run: {frame: metrics}}});
    {"missing": folder} when the folder is not there."""
    from learn.checkerboard import FRAME_GLOB, evaluate_checkerboard
    from learn.real_frames import real_frame_figure

    if not folder.is_dir():
        return {"missing": str(folder)}
    result: dict = {"folder": str(folder), "frames": real_frame_figure(figure, folder, out / "real_frames.png")}
    if any(folder.glob(FRAME_GLOB)):
        boards = {key: evaluate_checkerboard(ckpt, str(folder), str(out / "eval" / "board" / key))
                  for key, ckpt in checkpoints.items()}
        result["board"] = {key: b["mean"] for key, b in boards.items()}
        result["board_frames"] = {key: b["frames"] for key, b in boards.items()}
    return result


def _eval_key(checkpoint: Path, roots: list[Path], max_depth: float | None) -> dict:
    """What an evaluation's numbers depend on: the checkpoint file (size, time) and the sequences."""
    st = checkpoint.stat()
    return {"checkpoint_size": st.st_size, "checkpoint_mtime_ns": st.st_mtime_ns,
            "sequences": [r.name for r in roots], "max_depth_m": max_depth}


def evaluate_cached(checkpoint: Path, roots: list[Path], out: Path, max_depth: float | None, progress: bool) -> dict:
    """learn eval of `checkpoint` on `roots` into `out`, or the earlier result there when it was
    made from the same checkpoint file and sequences (eval_key.json, written after metrics.json)."""
    from learn.evaluate import evaluate

    key = _eval_key(checkpoint, roots, max_depth)
    with contextlib.suppress(OSError, ValueError):  # no earlier result, or an unreadable one
        if json.loads((out / "eval_key.json").read_text()) == key:
            return json.loads((out / "metrics.json").read_text())
    (out / "eval_key.json").unlink(missing_ok=True)
    ev = evaluate(str(checkpoint), [str(r) for r in roots], str(out), max_depth=max_depth, progress=progress)
    (out / "eval_key.json").write_text(json.dumps(key) + "\n")
    return ev


def environment(spec: ExperimentSpec) -> dict:
    """What a re-run needs to reproduce the trainings: torch version and threads, devices, the commit."""
    import platform
    import subprocess

    import torch

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10,
                                cwd=Path(__file__).parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {"torch": torch.__version__, "torch_threads": torch.get_num_threads(), "python": platform.python_version(),
            "machine": platform.machine(), "processors": os.cpu_count(),
            "devices": sorted({str(r.train.get("device", "cpu")) for r in spec.runs}), "commit": commit}


def select_replicates(spec: ExperimentSpec, names: list[str]) -> list[str]:
    """The runs of the replicates `names` (an ExperimentError naming the declared ones otherwise)."""
    declared = sorted({lab["replicate"] for lab in spec.run_labels.values() if lab["replicate"]})
    unknown = [n for n in names if n not in declared]
    if unknown or not names:
        raise ExperimentError(f"--replicate names {', '.join(map(repr, unknown)) or 'none'}; "
                              f"declared: {', '.join(declared) or '(the file has no replicates block)'}")
    return [r.name for r in spec.runs if spec.run_labels[r.name]["replicate"] in names]


EXPERIMENT_LOCK_FILE = ".learn-experiment.lock"  # one learn experiment per report folder


def run_experiment(config: str | Path, out: str | Path, progress: bool = True, ray: str | None = None,
                   threads: int | None = None, only: list[str] | None = None,
                   replicates: list[str] | None = None) -> dict:
    """Run the experiment file `config` into the report folder `out` (see _run_experiment),
    holding the folder's lock (the render lock's mechanism): a second learn experiment into the
    same folder is refused in one line (ExperimentError) naming the holder."""
    out = Path(out)
    created = missing_folders(out)  # removed again if nothing else is written into them
    lock = SequenceLock(out, EXPERIMENT_LOCK_FILE)
    try:
        lock.acquire()
    except SequenceLockedError:
        holder = lock_holder(out, EXPERIMENT_LOCK_FILE) or "pid unknown"
        raise ExperimentError(f"report folder {str(out)!r} is in use by another learn experiment ({holder}); "
                              f"wait for it to finish") from None
    try:
        return _run_experiment(config, out, progress, ray, threads, only, replicates)
    finally:
        lock.release()
        remove_empty_folders(created)


def _run_experiment(config: str | Path, out: str | Path, progress: bool = True, ray: str | None = None,
                    threads: int | None = None, only: list[str] | None = None,
                    replicates: list[str] | None = None) -> dict:
    """Run the experiment file `config` into the report folder `out`; returns results.json's content.

    only: the names of the runs to do (with the runs their weights start from and the sequences
    they need; see spec.select_runs); replicates: the replicates to do (their runs); None: all.
    Renders, trainings and evaluations already in `out` are reused, so a file can be run one
    replicate at a time and the whole report made at the end.

    ray: None (here, one thing after another) or a Ray address ("local": a Ray on this machine)
    to render the sequences and run the trainings as Ray tasks (each with `threads` CPUs); the
    results are the same (each render and training is deterministic); evaluation runs here."""
    spec = load_spec(config)
    if replicates is not None:
        only = sorted(set(only or []) | set(select_replicates(spec, replicates)))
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
    results: dict = {"name": spec.name, "config": spec.raw, "format": 2, "variants": {},
                     "baselines": {}, "training": {}, "sequences": {}, "runs": {},
                     "test_sets": {t: spec.test_labels.get(t, {"test_set": t, "replicate": ""}) for t in tests},
                     "controls": list(spec.controls)}
    priors: dict[tuple[str, ...], object] = {}
    for name, roots in tests.items():
        sets = spec.fixed_depth_from.get(name, tuple(train_roots))
        if sets not in priors:
            priors[sets] = training_depth_prior([r for ts in sets for r in train_roots[ts]])
        per = {r.name: sequence_baselines(r, max_depth, priors[sets]) for r in roots}
        results["sequences"][name] = per
        results["baselines"][name] = {k: float(np.mean([p[k] for p in per.values()])) for k in next(iter(per.values()))}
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
    results["environment"] = environment(spec)
    for run in spec.runs:
        run_dir, tcfg = runs[run.name]
        results["training"][run.name] = (run_health(lasts[run.name], tcfg) | {"train_set": run.train_set}
                                         | ({"init": run.init} if run.init else {}))
        results["variants"][run.name] = {}
        results["runs"][run.name] = dict(spec.run_labels[run.name]) | {"tests": {}}
        for name in run.tests:
            ev = evaluate_cached(run_dir / "last.pt", tests[name], out / "eval" / run_dir.name / name, max_depth,
                                 progress)
            results["variants"][run.name][name] = ev["mean"]
            results["runs"][run.name]["tests"][name] = ev["sequences"]
    if spec.real_frames is not None:
        figure: dict[str, str] = {}
        for key, (run_dir, _) in runs.items():
            figure.setdefault(spec.run_labels[key]["recipe"], str(run_dir / "last.pt"))
        results["real_frames"] = _real_frames(spec.real_frames, {key: str(run_dir / "last.pt")
                                                                  for key, (run_dir, _) in runs.items()}, figure, out)
    write_report(results, out)
    return results


def write_report(results: dict, out: Path) -> None:
    """results.json, then report.md and its figures, in the report folder `out`."""
    from learn.experiment.report import write_report_files

    (out / "results.json").write_text(json.dumps(results, indent=2, default=str) + "\n")
    write_report_files(results, out)
