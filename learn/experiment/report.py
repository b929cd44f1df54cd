"""The experiment report (report.md). Results with per-sequence numbers (every file since the
replicate form) open with one table, rows x references, each cell the mean gain
[95% interval] and a verdict word; then each row's metrics with intervals, every comparison,
the figures and notes on collapsed or restarted runs. Older results.json files (means only)
keep their per-test-set tables."""

from __future__ import annotations

from pathlib import Path

from learn.experiment.analysis import CONTROL_PRIMARY, METRICS, PRIMARY, analyse, interval
from learn.health import COLLAPSED_DISP_SPREAD
from learn.report import markdown_table
from learn.stats import NEAR

MIN_SEQUENCES = 10  # test sequences per test set below which the report says the verdicts rest on few draws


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


NEAR_MARK = "†"
NEAR_NOTE = (f"{NEAR_MARK}: Holm p between {NEAR[0]} and {NEAR[1]}, near the threshold: a retrain (another seed or "
             "thread count) can move this verdict.")


def _cell(c, bold: bool = True) -> str:
    """'+12.3% [+8.1, +15.0] better (27/30, 6 models)': the mean gain, its t interval, the
    verdict (marked where near the threshold), the wins over sequences and the models tested."""
    verdict = f"**{c.verdict}**" if bold and c.verdict != "no difference shown" else c.verdict
    mark = NEAR_MARK if c.near else ""
    return (f"{100 * c.effect:+.1f}% {interval(c.effect_low, c.effect_high, 100, '+.1f')} {verdict}{mark} "
            f"({c.wins}/{c.n}, {c.n_models} models)")


def environment_lines(results: dict) -> list[str]:
    """What a re-run reproduces, from results.json's environment record."""
    env = results.get("environment")
    if not env:
        return []
    made = (f"Made with torch {env['torch']} on {', '.join(env['devices'])} (torch threads: {env['torch_threads']}, "
            f"{env['processors']} processors, Python {env['python']}, commit {env.get('commit') or 'unknown'}). ")
    if env.get("torch_threads") == 1 and env["devices"] == ["cpu"]:  # one thread, as --deterministic trains
        return [made + "A re-run reproduces the rendered sequences exactly on any machine, and the trainings (on one "
                "torch thread, as `--deterministic` trains) on any core count with the same torch version and CPU "
                "kind; the training-seed replicates carry the seeds' variance.\n"]
    return [made + "A re-run reproduces the rendered sequences exactly on any machine, and the trainings only with the "
            "same thread count, torch version and device: CPU training is not bit-reproducible across thread counts "
            "(the order of floating-point reductions changes), so the training-seed replicates carry that variance.\n"]


def opening_table(analysis: dict, test: str) -> list[str]:
    """rows x references: each cell the primary metric's comparison."""
    refs = [(b, m) for b, ms in PRIMARY.items() for m in ms]
    refs += [(c, m) for c in analysis["controls"] for m in CONTROL_PRIMARY]
    by = {(i["comparison"].row, i["comparison"].reference, i["comparison"].metric): i["comparison"]
          for i in analysis["comparisons"] if i["test_set"] == test}
    real = {i["comparison"].row: i["comparison"] for i in (analysis.get("real") or {}).get("comparisons", [])}
    refs = [r for r in refs if any((row, *r) in by for row in analysis["recipes"])]
    head = ["row"] + [f"vs {ref} ({METRICS[m][0]})" for ref, m in refs] + (["real boards: AbsRel vs constant depth"]
                                                                           if real else [])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in analysis["recipes"]:
        if row not in analysis["rows"] or test not in analysis["rows"][row]:
            continue
        cells = [_cell(by[(row, *r)]) if (row, *r) in by else "-" for r in refs]
        cells += [_cell(real[row]) if row in real else "-"] if real else []
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return lines + [""]


def _summary_table(rows: dict, test: str) -> list[str]:
    lines = ["| row | metric | runs | values | mean [95% CI] | median [95% CI] |", "|---|---|---|---|---|---|"]
    for row, per_test in rows.items():
        for metric, s in per_test.get(test, {}).items():
            lines.append(f"| {row} | {METRICS[metric][0]} | {s['n_runs']} | {s['n_values']} | {s['mean']:.4g} "
                         f"{interval(s['mean_low'], s['mean_high'])} | {s['median']:.4g} "
                         f"{interval(s['median_low'], s['median_high'])} |")
    return lines + [""]


def _comparison_table(items: list[dict]) -> list[str]:
    lines = ["| row | reference | metric | models | mean gain [95% CI] | p (nested t) | test unit (df) | p (Holm) | "
             "verdict | sequences | wins | median gain [95% CI] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for item in items:
        c = item["comparison"]
        lines.append(f"| {c.row} | {c.reference} | {METRICS[c.metric][0]} | {c.n_models} | {100 * c.effect:+.1f}% "
                     f"{interval(c.effect_low, c.effect_high, 100, '+.1f')} | {c.p:.3g} | {c.unit} ({c.df:.3g}) | "
                     f"{c.p_holm:.3g} | "
                     f"{c.verdict}{NEAR_MARK if c.near else ''} | {c.n} | {c.wins} | {100 * c.median:+.1f}% "
                     f"{interval(c.low, c.high, 100, '+.1f')} |")
    return lines + [""]


def _replicate_lines(results: dict, analysis: dict) -> list[str]:
    runs = results["runs"]
    reps = sorted({r["replicate"] for r in runs.values()})
    seeds = {row: sorted({runs[n]["train_seed"] for n in names}) for row, names in analysis["recipes"].items()}
    n_seq = {t: sum(len(s) for flat, s in results["sequences"].items() if results["test_sets"][flat]["test_set"] == t)
             for t in analysis["tests"]}
    seq_text = ", ".join(f"`{t}`: {n} sequences" for t, n in n_seq.items())
    seed_text = "; ".join(f"{row} {', '.join(map(str, s))}" for row, s in seeds.items())
    lines = [f"Replicates (seed triples): {', '.join(r or '(one)' for r in reps)}; test sets: {seq_text}; training "
             f"seeds per row: {seed_text}.\n"]
    few = [t for t, n in n_seq.items() if n < MIN_SEQUENCES]
    if few:
        lines.append(f"**Few test sequences** in {', '.join(f'`{t}`' for t in few)} (fewer than {MIN_SEQUENCES}): "
                     "these verdicts rest on single draws and can rarely show a difference; declare a replicates "
                     "block (docs/statistics.md).\n")
    return lines


def statistics_markdown(results: dict, analysis: dict, figures: dict[str, dict[str, str]] | None = None) -> list[str]:
    """The statistics part of report.md (also the body of docs/results.md per report)."""
    lines = _replicate_lines(results, analysis) + environment_lines(results)
    for test in analysis["tests"]:
        lines.append(f"## Verdicts on `{test}`\n")
        lines.append("Each cell: the row's mean gain over the reference (seed triples weighted equally; positive = "
                     "better), its 95% interval, the verdict, the sequences won (k/n) and the trained models.\n")
        lines += opening_table(analysis, test)
        lines.append(NEAR_NOTE + "\n")
    lines.append(f"Method: {analysis['method']}.\n")
    if analysis.get("real"):
        lines.append(f"Real frames: {analysis['real']['method']}.\n")
    for test in analysis["tests"]:
        lines.append(f"## Every row on `{test}`: mean and median with 95% intervals\n")
        lines += _summary_table(analysis["rows"], test)
    lines.append("## Every comparison\n")
    lines += _comparison_table(analysis["comparisons"])
    if analysis.get("real"):
        lines.append("## Real checkerboard frames\n")
        real_rows = {row: {"abs_rel": v["abs_rel"]} for row, v in analysis["real"]["rows"].items()}
        lines += _summary_table({r: {"real": v} for r, v in real_rows.items()}, "real")
        lines += _comparison_table(analysis["real"]["comparisons"])
    if figures:
        lines.append("## Figures\n")
        for row, fig in figures.items():
            if "paired" in fig:
                lines.append(f"{row}: paired plot (per-sequence gains, grey: each training seed, blue: their mean; "
                             f"orange: the mean gain and its interval)\n\n![{row} paired]({fig['paired']})\n")
            for kind in ("depth", "trajectory"):
                if kind in fig:
                    lines.append(f"{row}: {kind} of its median sequence (by ATE)\n\n![{row} {kind}]({fig[kind]})\n")
    return lines


def report_markdown(results: dict, analysis: dict | None = None, figures: dict[str, dict[str, str]] | None = None
                    ) -> str:
    """report.md of an experiment's results (the content of results.json)."""
    lines = [f"# Experiment: {results['name']}\n"]
    description = (results.get("config") or {}).get("description")
    if description:
        lines.append(f"{description}\n")
    analysis = analyse(results) if analysis is None else analysis
    if analysis is not None:
        lines += statistics_markdown(results, analysis, figures)
        lines += init_lines(results)
        lines += health_lines(results)
        lines += real_frame_picture(results)
        return "\n".join(lines)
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
    lines += init_lines(results)
    lines += health_lines(results)
    lines += real_frame_picture(results, board_table=True)
    lines.append("Depth: per-image median scaling; trajectories: Sim(3) alignment. Figures under `eval/`.\n")
    return "\n".join(lines)


def init_lines(results: dict) -> list[str]:
    """Which row started from which row's weights (per recipe where the runs have recipes)."""
    runs = results.get("runs") or {}

    def recipe(name: str) -> str:
        return runs.get(name, {}).get("recipe", name)

    inits = {recipe(v): recipe(h["init"]) for v, h in results.get("training", {}).items() if h.get("init")}
    if not inits:
        return []
    return ["Initialisation: " + "; ".join(f"{v} started from {i}'s last weights" for v, i in inits.items())
            + " (weights only; its own optimiser and schedule; the same training seed where it has one).\n"]


def health_lines(results: dict) -> list[str]:
    """Notes on restarted and collapsed depth networks."""
    lines = []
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
    return lines


def real_frame_picture(results: dict, board_table: bool = False) -> list[str]:
    """The real-frames section: the picture, and (older reports) the board table of means."""
    lines = []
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
            if real.get("board") and board_table:
                lines.append("Depth error on the board of the ten real MiroCam checkerboard frames (median-scaled "
                             "per frame; board pose by PnP, see `learn eval --layout checkerboard`):\n")
                lines.append(markdown_table(real["board"], ["abs_rel", "constant_abs_rel", "rmse",
                                                            "board_distance_mm"]))
    return lines


def write_report_files(results: dict, out: str | Path) -> None:
    """report.md of `results` and its figures in the report folder `out`."""
    from learn.experiment.figures import comparison_figures

    out = Path(out)
    analysis = analyse(results)
    figures = comparison_figures(analysis, results, out) if analysis is not None else None
    (out / "report.md").write_text(report_markdown(results, analysis, figures))


def results_document(reports: list[tuple[Path, dict]], out: Path, command: str) -> str:
    """docs/results.md: each report's statistics from its results.json (figures linked where the
    report folder has them), made by `command`; nothing in it is typed by hand."""
    from learn.experiment.figures import expected_figures

    lines = ["# Results\n", f"Generated from the reports' results.json by `{command}`: do not edit by hand; run it "
             "again after a report changes (a test checks that this page matches the committed results).\n"]
    for folder, results in reports:
        analysis = analyse(results)
        lines.append(f"# `{folder.name}`: {results['name']}\n")
        description = (results.get("config") or {}).get("description")
        if description:
            lines.append(f"{description}\n")
        if analysis is None:
            lines.append("(results.json from before the replicate form: means only, no statistics; see its "
                         "report.md.)\n")
            continue
        rel = Path(_relative(folder, out.parent))
        figures = {row: {k: (rel / v).as_posix() for k, v in fig.items()}
                   for row, fig in expected_figures(analysis, folder).items()}
        body = statistics_markdown(results, analysis, figures)
        lines += [line.replace("## ", "### ", 1) if line.startswith("## ") else line for line in body]
    return "\n".join(lines)


def _relative(path: Path, start: Path) -> str:
    import os

    return os.path.relpath(path.resolve(), start.resolve())


def write_results_document(reports: list[str], out: str, command: str) -> None:
    """Read each report folder's results.json and write results_document to `out` (atomically);
    a missing or unreadable results.json is a ConfigError naming it."""
    import json
    import os

    from synth.errors import ConfigError

    loaded = []
    for folder in map(Path, reports):
        try:
            loaded.append((folder, json.loads((folder / "results.json").read_text())))
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{folder}: no readable results.json ({exc})") from None
        if not isinstance(loaded[-1][1], dict) or "name" not in loaded[-1][1]:
            raise ConfigError(f"{folder}/results.json: not the results of learn experiment")
    path = Path(out)
    if path.is_dir():
        raise ConfigError(f"--out {out}: is a folder; give a Markdown file, e.g. docs/results.md")
    text = results_document(loaded, path, command)
    tmp = path.with_name(f".{path.name}.partial-{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ConfigError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
