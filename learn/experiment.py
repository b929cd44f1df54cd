"""`learn experiment CONFIG.yaml --out reports/NAME`: render the listed sequences (cached),
train the listed variants, evaluate each on each test set next to trivial baselines, and
write one report (report.md, results.json, figures).

Config keys: name; render.train: list of sequence specs, or {training-set name: list}
(each variant is trained on each set); render.test: {test-set name: list
of specs}; a spec is {organ, camera, seed, frames} plus optional `set: {dotted.key: value}`
scenes.yaml overrides; train: TrainConfig fields (epochs, max_steps_per_epoch, size,
batch_size, lr, lr_schedule, warmup_steps, skip, seed, device); variants: list of variant names; variant_train:
optional {variant: TrainConfig fields} overriding `train` for that variant (e.g. a shorter
run for the supervised reference); max_depth_m.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import fields
from pathlib import Path

import cv2
import numpy as np
import yaml

from learn.config import VARIANTS, TrainConfig
from learn.data.sequence import SequenceInfo, find_sequences
from learn.data.snippets import Undistorter
from learn.health import COLLAPSED_DISP_SPREAD, depth_collapsed, restart_seed
from learn.metrics import ate, constant_velocity_baseline, depth_metrics, median_depth_prior, zero_motion_baseline
from learn.report import markdown_table
from synth.errors import ExperimentError
from synth.io.images import read_depth_exr
from synth.io.poses import read_vrcaps_csv

SPEC_KEYS = {"organ", "domain", "camera", "seed", "frames", "set"}
TOP_KEYS = {"name", "render", "train", "variants", "variant_train", "max_depth_m", "description"}


def load_experiment(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ExperimentError(f"experiment config not found: {path}")
    cfg = yaml.safe_load(path.read_text()) or {}
    unknown = set(cfg) - TOP_KEYS
    if unknown:
        raise ExperimentError(f"{path}: unknown keys {sorted(unknown)}; allowed: {', '.join(sorted(TOP_KEYS))}")
    for v in cfg.get("variants", []):
        if v not in VARIANTS:
            raise ExperimentError(f"{path}: unknown variant {v!r}; allowed: {', '.join(VARIANTS)}")
    train_keys = {f.name for f in fields(TrainConfig)} - {"data", "out", "variant"}
    bad = set(cfg.get("train", {})) - train_keys
    if bad:
        raise ExperimentError(f"{path}: unknown train keys {sorted(bad)}; allowed: {', '.join(sorted(train_keys))}")
    per_variant = cfg.get("variant_train") or {}
    if not isinstance(per_variant, dict):
        raise ExperimentError(f"{path}: variant_train must map variant names to train settings")
    for v, overrides in per_variant.items():
        if v not in cfg.get("variants", []):
            raise ExperimentError(f"{path}: variant_train names {v!r}, which is not in variants "
                                  f"({', '.join(cfg.get('variants', []))})")
        if not isinstance(overrides or {}, dict):
            raise ExperimentError(f"{path}: variant_train.{v} must be a mapping of train settings")
        bad = set(overrides or {}) - train_keys
        if bad:
            raise ExperimentError(f"{path}: unknown variant_train.{v} keys {sorted(bad)}; "
                                  f"allowed: {', '.join(sorted(train_keys))}")
    train_sets = training_sets(cfg)
    specs = [spec for group in train_sets.values() for spec in group]
    for test in cfg.get("render", {}).get("test", {}).values():
        specs += test
    for spec in specs:
        if set(spec) - SPEC_KEYS:
            raise ExperimentError(f"{path}: unknown sequence keys {sorted(set(spec) - SPEC_KEYS)}")
    if not cfg.get("variants") or not all(train_sets.values()) or not train_sets or not cfg.get("render", {}).get(
            "test"):
        raise ExperimentError(f"{path}: needs variants, render.train and render.test")
    return cfg


def training_sets(cfg: dict) -> dict[str, list[dict]]:
    """render.train as {name: specs}: a list is one unnamed set (""); a mapping names
    several training sets (e.g. domain randomization off / on), each trained with every
    variant."""
    train = cfg.get("render", {}).get("train", [])
    if isinstance(train, dict):
        return {str(k): list(v or []) for k, v in train.items()}
    if not isinstance(train, list):
        raise ExperimentError("render.train must be a list of sequences or a mapping of named lists")
    return {"": train}


def variant_train_settings(cfg: dict, variant: str) -> dict:
    """TrainConfig keyword arguments of `variant`: `train`, updated by `variant_train[variant]`."""
    kw = dict(cfg.get("train") or {}) | dict((cfg.get("variant_train") or {}).get(variant) or {})
    if "size" in kw:
        kw["size"] = tuple(kw["size"])
    return kw


def _stored_train_config(run_dir: Path, current: TrainConfig) -> TrainConfig | None:
    """The TrainConfig the run in `run_dir` was trained with, its paths (data, out) taken from
    `current` (the same folders may be spelled differently); None if unreadable."""
    try:
        stored = json.loads((run_dir / "config.json").read_text())
        stored.pop("resolved_size", None)
        stored.update(data=current.data, out=current.out)
        return TrainConfig.from_dict(stored)
    except (OSError, ValueError, TypeError):
        return None


def _last_epoch_metrics(run_dir: Path) -> dict:
    """The last line of a run's metrics.jsonl (its latest finished epoch)."""
    return json.loads((run_dir / "metrics.jsonl").read_text().splitlines()[-1])


def _render(spec: dict, out: Path, progress: bool) -> Path:
    from synth.config import default_sequence_name, load_config, parse_assignment
    from synth.pipeline import render_sequence, sequence_state

    overrides = [parse_assignment(f"{k}={v}") for k, v in spec.get("set", {}).items()]
    name = default_sequence_name(spec.get("organ", "colon"), spec.get("camera", "mirocam"), spec.get("seed", 0),
                                 spec.get("domain", "in-vivo"))
    if spec.get("set"):  # different overrides: a different cached sequence
        digest = hashlib.sha1(json.dumps(spec["set"], sort_keys=True).encode()).hexdigest()[:8]
        name += f"_{digest}"
    overrides.append({k: spec[k] for k in ("organ", "domain", "camera", "seed", "frames") if k in spec} | {
        "out": str(out), "name": name})
    cfg = load_config(None, overrides)
    root = out / name
    state = sequence_state(cfg)
    if state == "complete":
        return root
    # a partial render of these settings is resumed; one of other settings or another format replaced
    return render_sequence(cfg, resume=state == "partial", overwrite=state == "stale", progress=progress)


def _gt_depths(seq: SequenceInfo, max_frames: int | None = None) -> np.ndarray:
    """(N, H, W) ground-truth depth (m) of a sequence as the evaluation sees it (fisheye
    frames resampled to the training pinhole); `max_frames` evenly spaced frames at most."""
    und = Undistorter.needed_for(seq.camera)
    paths = list(seq.depths)
    if max_frames is not None and len(paths) > max_frames:
        paths = [paths[i] for i in np.linspace(0, len(paths) - 1, max_frames).astype(int)]
    return np.stack([und.depth(d) if und is not None else d for d in map(read_depth_exr, paths)])


def training_depth_prior(train_roots: list[Path], max_frames_per_sequence: int = 200) -> np.ndarray | None:
    """The fixed-depth-map baseline's map: `median_depth_prior` of the training sequences'
    ground truth (sequences of another size are resized to the first one's); None when a
    training sequence has no depth."""
    seqs = find_sequences(train_roots)
    if any(seq.depths is None for seq in seqs):
        return None
    stacks = [_gt_depths(seq, max_frames_per_sequence) for seq in seqs]
    h, w = stacks[0].shape[1:]
    stacks = [s if s.shape[1:] == (h, w) else np.stack([cv2.resize(d, (w, h), interpolation=cv2.INTER_NEAREST)
                                                        for d in s]) for s in stacks]
    return median_depth_prior(np.concatenate(stacks))


def baselines(seq_root: Path, max_depth: float | None, prior: np.ndarray | None = None) -> dict[str, float]:
    """Best constant depth (one value per image, i.e. the per-image median after median
    scaling), the fixed depth map `prior` (resized to the frames; median scaling), and
    zero-motion / constant-velocity trajectories."""
    seq = find_sequences([seq_root])[0]
    gts = _gt_depths(seq)
    const = depth_metrics(np.ones_like(gts), gts, max_depth=max_depth, scaling="median")
    _, gt_poses = read_vrcaps_csv(seq.poses_csv)
    out = {
        "constant_depth_rmse": const["rmse"], "constant_depth_abs_rel": const["abs_rel"],
        "zero_motion_ate": ate(gt_poses, zero_motion_baseline(gt_poses))["rmse"],
        "constant_velocity_ate": ate(gt_poses, constant_velocity_baseline(gt_poses))["rmse"],
    }
    if prior is not None:
        h, w = gts.shape[1:]
        fixed = prior if prior.shape == (h, w) else cv2.resize(prior.astype(np.float32), (w, h),
                                                                interpolation=cv2.INTER_LINEAR)
        m = depth_metrics(np.broadcast_to(fixed, gts.shape), gts, max_depth=max_depth, scaling="median")
        out.update(prior_depth_rmse=m["rmse"], prior_depth_abs_rel=m["abs_rel"])
    return out


def run_experiment(config: str | Path, out: str | Path, progress: bool = True) -> dict:
    from learn.evaluate import evaluate
    from learn.train import train

    cfg = load_experiment(config)
    out = Path(out)
    data = out / "data"
    train_roots = {ts: [_render(s, data / "train" / ts if ts else data / "train", progress) for s in specs]
                   for ts, specs in training_sets(cfg).items()}
    tests = {name: [_render(s, data / "test" / name, progress) for s in specs]
             for name, specs in cfg["render"]["test"].items()}
    max_depth = cfg.get("max_depth_m")
    results: dict = {"name": cfg.get("name", Path(config).stem), "config": cfg, "variants": {}, "baselines": {},
                     "training": {}}
    prior = training_depth_prior([r for roots in train_roots.values() for r in roots])
    for name, roots in tests.items():
        per = [baselines(r, max_depth, prior) for r in roots]
        results["baselines"][name] = {k: float(np.mean([p[k] for p in per])) for k in per[0]}
    runs = [(ts, variant) for ts in train_roots for variant in cfg["variants"]]
    for ts, variant in runs:
        key = f"{variant} [train: {ts}]" if ts else variant
        run_dir = out / "runs" / (f"{ts}_{variant}" if ts else variant)
        tcfg = TrainConfig(data=[str(r) for r in train_roots[ts]], out=str(run_dir), variant=variant,
                           **variant_train_settings(cfg, variant))
        if not (run_dir / "last.pt").exists():
            train(tcfg, progress=progress)
        elif _stored_train_config(run_dir, tcfg) != tcfg:
            raise ExperimentError(f"{run_dir} holds a run trained with other settings than {config} asks for; "
                                  "use another --out or delete that run")
        elif _last_epoch_metrics(run_dir)["epoch"] + 1 < tcfg.epochs:
            train(tcfg, resume=True, progress=progress)
        last = _last_epoch_metrics(run_dir)
        spread = last.get("val/disp_spread")
        restarts = int(last.get("restart", 0))
        results["training"][key] = {"epochs": last["epoch"] + 1, "val_disp_spread": spread,
                                    "depth_collapsed": depth_collapsed(spread),
                                    "restarts": restarts, "seed": restart_seed(tcfg.seed, restarts)}
        results["variants"][key] = {}
        for name, roots in tests.items():
            ev = evaluate(str(run_dir / "last.pt"), [str(r) for r in roots], str(out / "eval" / run_dir.name / name),
                          max_depth=max_depth, progress=progress)
            results["variants"][key][name] = ev["mean"]
    (out / "results.json").write_text(json.dumps(results, indent=2, default=str) + "\n")
    (out / "report.md").write_text(_report(results))
    return results


def _report(results: dict) -> str:
    lines = [f"# Experiment: {results['name']}\n"]
    cols = ["rmse", "abs_rel", "a1", "ate_rmse", "rpe_trans_mean", "rpe_rot_mean_deg"]
    for test, base in results["baselines"].items():
        rows = {v: r[test] for v, r in results["variants"].items()}
        rows["baseline: best constant depth"] = {"rmse": base["constant_depth_rmse"],
                                                 "abs_rel": base["constant_depth_abs_rel"]}
        if "prior_depth_rmse" in base:
            rows["baseline: fixed depth map (training median)"] = {"rmse": base["prior_depth_rmse"],
                                                                   "abs_rel": base["prior_depth_abs_rel"]}
        rows["baseline: zero motion"] = {"ate_rmse": base["zero_motion_ate"]}
        rows["baseline: constant velocity"] = {"ate_rmse": base["constant_velocity_ate"]}
        lines.append(f"## Test set `{test}`\n")
        lines.append(markdown_table(rows, cols))
        for v, r in results["variants"].items():
            gain = 1 - r[test]["rmse"] / base["constant_depth_rmse"]
            line = f"- {v}: depth RMSE {100 * gain:+.1f}% vs the constant baseline"
            if "prior_depth_rmse" in base:
                line += f", {100 * (1 - r[test]['rmse'] / base['prior_depth_rmse']):+.1f}% vs the fixed depth map"
            lines.append(line + " (positive = better)")
        lines.append("")
    for v, health in results.get("training", {}).items():
        if health.get("restarts"):
            lines.append(f"Note: {v}'s depth network collapsed to a constant depth {health['restarts']} time(s) "
                         f"early in training; the run started again each time, and its final attempt (seed "
                         f"{health['seed']}) is the one reported.\n")
        if not health.get("depth_collapsed"):
            continue
        spread = health["val_disp_spread"]
        lines.append(f"**Warning: {v}'s depth network collapsed to a constant depth** (validation disparity "
                     f"spread {spread:.2e} < {COLLAPSED_DISP_SPREAD:g} after its last epoch): its depth errors "
                     "equal the constant baseline's by construction; retrain it with another seed.\n")
    lines.append("Depth: per-image median scaling; trajectories: Sim(3) alignment. Figures under `eval/`.\n")
    return "\n".join(lines)
