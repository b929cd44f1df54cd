"""How much does an experiment's verdict depend on the one test sequence it is read on?

An experiment row "beats the fixed depth map and constant velocity" on its test set, often one
60-frame sequence. This renders more sequences like that test set (the same organ, domain,
camera, frame count and overrides; other seeds), evaluates the report's trained runs on each,
beside each sequence's own baselines (the fixed depth map from the same training sets as the
experiment's, and constant velocity), and prints, per run, the percentages and how many of the
sequences it beats both on. Nothing is trained; the runs must be finished in the report folder.

    python benchmarks/verdict_spread.py experiments/adaptation_fresh.yaml --out /work/fresh_d \\
        --test-set target_test_d --seeds 54 55 56

The extra sequences are rendered (cached) under OUT/data/spread/, the evaluations written under
OUT/eval_spread/. The last line of output is JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path


def pct(value: float, baseline: float) -> float:
    """How much lower `value` is than `baseline`, in percent (positive = better)."""
    return 100.0 * (baseline - value) / baseline


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", help="the experiment file the report was made from")
    parser.add_argument("--out", required=True, help="the experiment's report folder (runs/ and data/ inside)")
    parser.add_argument("--test-set", required=True, help="the test set whose settings the new sequences copy")
    parser.add_argument("--seeds", type=int, nargs="+", required=True, help="seeds of the new sequences")
    parser.add_argument("--runs", nargs="+", help="runs to evaluate (default: those tested on --test-set)")
    parser.add_argument("--extra", nargs="+", default=[], metavar="NAME=CHECKPOINT",
                        help="more checkpoints to score, e.g. a run trained again with another seed")
    parser.add_argument("--keep-original", action="store_true", help="also score the test set's own sequence")
    args = parser.parse_args()

    from learn.baselines import sequence_baselines, training_depth_prior
    from learn.evaluate import evaluate
    from learn.experiment.cache import render_cached
    from learn.experiment.spec import load_spec
    from synth.errors import UserError

    try:
        spec = load_spec(args.config)
        if args.test_set not in spec.test_sets or len(spec.test_sets[args.test_set]) != 1:
            raise SystemExit(f"verdict_spread: --test-set must name a one-sequence test set of {args.config}: "
                             f"{', '.join(n for n, s in spec.test_sets.items() if len(s) == 1)}")
        template = spec.test_sets[args.test_set][0]
        used = {s.seed for specs in (*spec.train_sets.values(), *spec.test_sets.values()) for s in specs}
        if used & set(args.seeds):
            raise SystemExit(f"verdict_spread: seeds {sorted(used & set(args.seeds))} are already used by "
                             f"{args.config}")
        runs = [r for r in spec.runs if (r.name in args.runs if args.runs else args.test_set in r.tests)]
        if args.runs and len(runs) != len(args.runs):
            raise SystemExit(f"verdict_spread: unknown runs {sorted(set(args.runs) - {r.name for r in runs})}")
        out = Path(args.out)
        checkpoints = {r.name: out / "runs" / r.folder / "last.pt" for r in runs}
        for item in args.extra:
            name, sep, path = item.partition("=")
            if not sep or not name or name in checkpoints:
                raise SystemExit(f"verdict_spread: --extra takes NAME=CHECKPOINT with a new name, got {item!r}")
            checkpoints[name] = Path(path)
        missing = [f"{n} ({p})" for n, p in checkpoints.items() if not p.exists()]
        if missing:
            raise SystemExit(f"verdict_spread: no checkpoint for {', '.join(missing)}")
        train_sets = spec.fixed_depth_from.get(args.test_set, tuple(spec.train_sets))
        # the report's own sequence folders, found as `learn experiment` finds them
        train_roots = [render_cached(s, out / "data" / "train" / ts, False) for ts in train_sets
                       for s in spec.train_sets[ts]]
        prior = training_depth_prior(train_roots)
        seqs = [(seed, render_cached(replace(template, seed=seed), out / "data" / "spread", False))
                for seed in args.seeds]
        if args.keep_original:
            seqs.insert(0, (template.seed, render_cached(template, out / "data" / "test" / args.test_set, False)))
        table: dict = {"test_set": args.test_set, "sequences": {}}
        for seed, root in seqs:
            base = sequence_baselines(root, spec.max_depth_m, prior)
            row = {"baselines": {k: base[k] for k in ("prior_depth_rmse", "constant_velocity_ate",
                                                       "zero_motion_ate")}, "runs": {}}
            for name, checkpoint in checkpoints.items():
                ev = evaluate(str(checkpoint), [str(root)], str(out / "eval_spread" / f"seed_{seed}" / name),
                              max_depth=spec.max_depth_m, progress=False)["mean"]
                depth, traj = pct(ev["rmse"], base["prior_depth_rmse"]), pct(ev["ate_rmse"],
                                                                              base["constant_velocity_ate"])
                row["runs"][name] = {"rmse": ev["rmse"], "ate_rmse": ev["ate_rmse"], "vs_fixed_map_pct": depth,
                                         "vs_constant_velocity_pct": traj, "beats_both": depth > 0 and traj > 0}
            table["sequences"][str(seed)] = row
    except UserError as err:
        raise SystemExit(f"verdict_spread: {err}") from None

    print(f"| run | {' | '.join(f'seed {s}' for s in table['sequences'])} | beats both |")
    print(f"|---|{'---|' * len(table['sequences'])}---|")
    for name in checkpoints:
        cells = [table["sequences"][s]["runs"][name] for s in table["sequences"]]
        text = " | ".join(f"{c['vs_fixed_map_pct']:+.1f}% / {c['vs_constant_velocity_pct']:+.1f}%" for c in cells)
        print(f"| {name} | {text} | {sum(c['beats_both'] for c in cells)} of {len(cells)} |")
    print("(depth RMSE vs the fixed map / ATE vs constant velocity; positive = better)")
    for s, row in table["sequences"].items():
        b = row["baselines"]
        print(f"seed {s}: fixed map {b['prior_depth_rmse']:.4g} m, constant velocity "
              f"{b['constant_velocity_ate']:.4g} m, zero motion {b['zero_motion_ate']:.4g} m", file=sys.stderr)
    print(json.dumps(table))


if __name__ == "__main__":
    main()
