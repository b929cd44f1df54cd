"""The statistics of an experiment's results.json: per row (recipe) and metric the mean and
median with intervals, and every row against every baseline and control row, with verdicts.

Pure: analyse(results) reads only the per-sequence numbers results.json keeps ("runs",
"sequences", "real_frames.board_frames"), so anyone can recompute a report from that file.
"""

from __future__ import annotations

import numpy as np

from learn.stats import METHOD, paired_comparison, relative_difference, summarize, with_verdicts

# metric key: (label, higher is better)
METRICS: dict[str, tuple[str, bool]] = {
    "rmse": ("depth RMSE [m]", False), "abs_rel": ("depth AbsRel", False), "a1": ("depth delta<1.25", True),
    "ate_rmse": ("ATE [m]", False), "rpe_trans_mean": ("RPE-t [m]", False), "rpe_rot_mean_deg": ("RPE-r [deg]", False),
}
# baseline: {metric: key of the baseline's value in results["sequences"][test][sequence]}
BASELINES: dict[str, dict[str, str]] = {
    "fixed depth map": {"rmse": "prior_depth_rmse", "abs_rel": "prior_depth_abs_rel", "a1": "prior_depth_a1"},
    "best constant depth": {"rmse": "constant_depth_rmse", "abs_rel": "constant_depth_abs_rel",
                            "a1": "constant_depth_a1"},
    "constant velocity": {"ate_rmse": "constant_velocity_ate", "rpe_trans_mean": "constant_velocity_rpe_trans_mean",
                          "rpe_rot_mean_deg": "constant_velocity_rpe_rot_mean_deg"},
    "zero motion": {"ate_rmse": "zero_motion_ate", "rpe_trans_mean": "zero_motion_rpe_trans_mean",
                    "rpe_rot_mean_deg": "zero_motion_rpe_rot_mean_deg"},
}
# the opening table's metric per reference kind: depth references by depth RMSE, motion ones by ATE
PRIMARY = {"fixed depth map": ("rmse",), "best constant depth": ("rmse",), "constant velocity": ("ate_rmse",),
           "zero motion": ("ate_rmse",)}
CONTROL_PRIMARY = ("rmse", "ate_rmse")
REAL_METHOD = ("real checkerboard frames: per-frame AbsRel on the board (median-scaled) against the best constant "
               "depth's on the same frame, averaged over the frames per trained model, the models as the units of "
               "the t-test; Holm's correction over the real-frame comparisons as their own family")


def _ordered(values) -> list:
    return list(dict.fromkeys(values))


def _recipes(results: dict) -> dict[str, list[str]]:
    """{recipe: [run names]} in the file's order."""
    out: dict[str, list[str]] = {}
    for name, run in results["runs"].items():
        out.setdefault(run["recipe"], []).append(name)
    return out


def _values(results: dict, run: str, test: str) -> dict[str, dict]:
    """{sequence key: metrics} of `run` on every flat test set of base test set `test`."""
    out = {}
    for flat, seqs in results["runs"][run]["tests"].items():
        if results["test_sets"][flat]["test_set"] == test:
            out |= {f"{flat}/{seq}": m for seq, m in seqs.items()}
    return out


def _baseline_values(results: dict, test: str) -> dict[str, dict]:
    return {f"{flat}/{seq}": m for flat, seqs in results["sequences"].items()
            if results["test_sets"][flat]["test_set"] == test for seq, m in seqs.items()}


def _gains(per_run: dict[str, dict[str, dict]], reference: dict[str, float], metric: str
           ) -> dict[str, dict[str, float]]:
    higher = METRICS[metric][1]
    out = {}
    for run, seqs in per_run.items():
        keys = [k for k, m in seqs.items() if metric in m and k in reference and np.isfinite(reference[k])]
        if keys:
            g = relative_difference([seqs[k][metric] for k in keys], [reference[k] for k in keys], higher)
            out[run] = {k: float(v) for k, v in zip(keys, g, strict=True)}
    return out


def _comparison(row: str, reference: str, metric: str, test: str, gains: dict, rng) -> dict | None:
    if not any(np.isfinite(v) for g in gains.values() for v in g.values()):
        return None
    c = paired_comparison(row, reference, metric, gains, rng=rng)
    return {"test_set": test, "comparison": c, "gains": gains}


def median_sequence(per_run: dict[str, dict[str, dict]], metric: str = "ate_rmse") -> dict | None:
    """{run, sequence key} of the first run's sequence whose `metric` is the median one (the lower
    middle for an even count)."""
    for run, seqs in per_run.items():
        keyed = sorted((m[metric], k) for k, m in seqs.items() if metric in m and np.isfinite(m[metric]))
        if keyed:
            return {"run": run, "sequence": keyed[(len(keyed) - 1) // 2][1], metric: keyed[(len(keyed) - 1) // 2][0]}
    return None


def analyse(results: dict, seed: int = 0) -> dict | None:
    """Summaries and comparisons of a results.json content; None for results without
    per-sequence numbers (written before the replicate form)."""
    if "runs" not in results or "sequences" not in results:
        return None
    rng = np.random.default_rng(seed)
    recipes = _recipes(results)
    controls = [c for c in results.get("controls", []) if c in recipes]
    tests = _ordered(results["test_sets"][flat]["test_set"]
                     for run in results["runs"].values() for flat in run["tests"])
    rows: dict[str, dict] = {}
    comparisons: list[dict] = []
    medians: dict[str, dict] = {}
    for test in tests:
        base = _baseline_values(results, test)
        per_recipe = {r: {run: _values(results, run, test) for run in names} for r, names in recipes.items()}
        per_recipe = {r: {run: v for run, v in runs.items() if v} for r, runs in per_recipe.items()}
        for recipe, per_run in per_recipe.items():
            if not per_run:
                continue
            rows.setdefault(recipe, {})[test] = {
                metric: summarize([[m[metric] for m in seqs.values() if metric in m] for seqs in per_run.values()],
                                  rng=rng).to_dict()
                for metric in METRICS if any(metric in m for seqs in per_run.values() for m in seqs.values())}
            medians.setdefault(recipe, {})[test] = median_sequence(per_run)
            for baseline, keys in BASELINES.items():
                for metric, key in keys.items():
                    reference = {k: m[key] for k, m in base.items() if key in m}
                    c = _comparison(recipe, baseline, metric, test, _gains(per_run, reference, metric), rng)
                    comparisons += [c] if c else []
            for control in controls:
                if control == recipe or not per_recipe.get(control):
                    continue
                for metric in METRICS:
                    reference = _control_reference(per_recipe[control], metric)
                    c = _comparison(recipe, control, metric, test, _gains(per_run, reference, metric), rng)
                    comparisons += [c] if c else []
    judged = with_verdicts([c["comparison"] for c in comparisons])
    for c, j in zip(comparisons, judged, strict=True):
        c["comparison"] = j
    return {"method": METHOD, "recipes": recipes, "controls": controls, "tests": tests, "rows": rows,
            "comparisons": comparisons, "medians": medians, "real": _real(results, recipes, rng)}


def _control_reference(per_run: dict[str, dict[str, dict]], metric: str) -> dict[str, float]:
    """The control row's value per sequence: the mean over its training seeds on that sequence."""
    pooled: dict[str, list[float]] = {}
    for seqs in per_run.values():
        for k, m in seqs.items():
            if metric in m:
                pooled.setdefault(k, []).append(m[metric])
    return {k: float(np.mean(v)) for k, v in pooled.items()}


def _real(results: dict, recipes: dict[str, list[str]], rng) -> dict | None:
    """Each recipe's AbsRel on the real checkerboard frames (summary) and against the constant depth."""
    frames = (results.get("real_frames") or {}).get("board_frames")
    if not frames:
        return None
    rows, comparisons = {}, []
    for recipe, runs in recipes.items():
        per_run = {run: frames[run] for run in runs if run in frames}
        if not per_run:
            continue
        rows[recipe] = {m: summarize([[f[m] for f in fr.values()] for fr in per_run.values()], rng=rng).to_dict()
                        for m in ("abs_rel", "constant_abs_rel")}
        gains = {run: {k: float(relative_difference(f["abs_rel"], f["constant_abs_rel"])) for k, f in fr.items()}
                 for run, fr in per_run.items()}
        comparisons.append({"test_set": "real checkerboards",
                            "comparison": paired_comparison(recipe, "best constant depth", "abs_rel", gains, rng=rng),
                            "gains": gains})
    judged = with_verdicts([c["comparison"] for c in comparisons])
    for c, j in zip(comparisons, judged, strict=True):
        c["comparison"] = j
    return {"method": REAL_METHOD, "rows": rows, "comparisons": comparisons}


def interval(low: float, high: float, scale: float = 1.0, fmt: str = ".4g") -> str:
    """'[low, high]' (scaled), or '[-]' where there is none (one value)."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return "[-]"
    return f"[{low * scale:{fmt}}, {high * scale:{fmt}}]"
