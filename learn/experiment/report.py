"""The experiment report (report.md): per test set a table of every variant next to the
baselines, the relative depth gains, and notes on collapsed or restarted runs."""

from __future__ import annotations

from learn.health import COLLAPSED_DISP_SPREAD
from learn.report import markdown_table


def _pct(value: float | None, reference: float | None) -> str:
    """`value`'s gain over `reference` in percent (positive = lower = better), or '-'."""
    return "-" if value is None or not reference else f"{100 * (1 - value / reference):+.1f}%"


def own_pair_summary(results: dict) -> list[str]:
    """Report lines of the runs trained on each test set's own training set (the one set its
    `fixed_depth_from` names), one row per run, beside the baselines. Only for the comparison
    form, where runs are tested on several paired test sets (the other pairs' sets are extra);
    none where each run is tested on one (the adaptation form: its tables say it all)."""
    pairs = {test: sets[0] for test, sets in ((results.get("config") or {}).get("fixed_depth_from") or {}).items()
             if len(sets) == 1 and test in results["baselines"]}
    training = results.get("training", {})
    own = {test: [v for v, r in results["variants"].items() if test in r and training.get(v, {}).get("train_set") == ts]
           for test, ts in pairs.items()}
    crossed = any(sum(test in r for test in pairs) > 1 for r in results["variants"].values())
    if not crossed or not any(own.values()):
        return []
    lines = ["## Each training set on its own pair's test set\n",
             "| test set | run | depth RMSE | vs fixed map | ATE | vs const. velocity | rotation RPE vs zero motion |",
             "|---|---|---|---|---|---|---|"]
    for test, runs in own.items():
        base = results["baselines"][test]
        for v in runs:
            r = results["variants"][v][test]
            ate = r.get("ate_rmse")
            lines.append(f"| {test} | {v} | {r['rmse']:.4g} | {_pct(r['rmse'], base.get('prior_depth_rmse'))} | "
                         f"{'-' if ate is None else f'{ate:.4g}'} | {_pct(ate, base.get('constant_velocity_ate'))} | "
                         f"{_pct(r.get('rpe_rot_mean_deg'), base.get('zero_motion_rpe_rot_mean_deg'))} |")
    lines.append("\nPositive = better than the baseline. The full tables per test set follow.\n")
    return lines


def report_markdown(results: dict) -> str:
    """report.md of an experiment's results (the content of results.json)."""
    lines = [f"# Experiment: {results['name']}\n"]
    lines += own_pair_summary(results)
    cols = ["rmse", "abs_rel", "a1", "ate_rmse", "rpe_trans_mean", "rpe_rot_mean_deg"]
    for test, base in results["baselines"].items():
        evaluated = {v: r[test] for v, r in results["variants"].items() if test in r}
        rows = dict(evaluated)
        rows["baseline: best constant depth"] = {"rmse": base["constant_depth_rmse"],
                                                 "abs_rel": base["constant_depth_abs_rel"]}
        if "prior_depth_rmse" in base:
            rows["baseline: fixed depth map (training median)"] = {"rmse": base["prior_depth_rmse"],
                                                                   "abs_rel": base["prior_depth_abs_rel"]}
        for label, key in (("zero motion", "zero_motion"), ("constant velocity", "constant_velocity")):
            row = {"ate_rmse": base[f"{key}_ate"]}
            row.update({c: base[f"{key}_{c}"] for c in ("rpe_trans_mean", "rpe_rot_mean_deg") if f"{key}_{c}" in base})
            rows[f"baseline: {label}"] = row
        lines.append(f"## Test set `{test}`\n")
        lines.append(markdown_table(rows, cols))
        for v, r in evaluated.items():
            line = f"- {v}: depth RMSE {_pct(r['rmse'], base['constant_depth_rmse'])} vs the constant baseline"
            if "prior_depth_rmse" in base:
                line += f", {_pct(r['rmse'], base['prior_depth_rmse'])} vs the fixed depth map"
            if r.get("ate_rmse") is not None:
                line += f"; ATE {_pct(r['ate_rmse'], base['constant_velocity_ate'])} vs constant velocity"
            zero_rot = base.get("zero_motion_rpe_rot_mean_deg")
            if r.get("rpe_rot_mean_deg") is not None and zero_rot:
                line += f"; rotation RPE {_pct(r['rpe_rot_mean_deg'], zero_rot)} vs zero motion"
            lines.append(line + " (positive = better)")
        lines.append("")
    inits = {v: h["init"] for v, h in results.get("training", {}).items() if h.get("init")}
    if inits:
        lines.append("Initialisation: " + "; ".join(f"{v} started from {i}'s last weights" for v, i in inits.items())
                     + " (weights only; its own optimiser and schedule).\n")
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
    real = results.get("real_frames")
    if real is not None:
        lines.append("## Real frames (no ground truth but the checkerboards)\n")
        if "missing" in real:
            lines.append(f"The real-frames folder `{real['missing']}` is not there: no picture.\n")
        else:
            if real["frames"]:
                lines.append("Each model's depth on real frames (near = bright), resized as they are "
                             "(their distortion not removed): a picture, not a measurement.\n")
                lines.append("![real frames](real_frames.png)\n")
            if real.get("board"):
                lines.append("Depth error on the board of the ten real MiroCam checkerboard frames (median-scaled "
                             "per frame; board pose by PnP, see `learn eval --layout checkerboard`):\n")
                lines.append(markdown_table(real["board"], ["abs_rel", "constant_abs_rel", "rmse",
                                                            "board_distance_mm"]))
    lines.append("Depth: per-image median scaling; trajectories: Sim(3) alignment. Figures under `eval/`.\n")
    return "\n".join(lines)


def write_report_files(results: dict, out) -> None:
    """report.md of `results` in the report folder `out`."""
    from pathlib import Path

    (Path(out) / "report.md").write_text(report_markdown(results))
