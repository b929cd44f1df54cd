"""How often does learn.stats' two-stage bootstrap interval cover the true mean?

Simulates experiments of the transfer design (G training runs x n test sequences; a run effect
of sd `run_sd`, a per-sequence noise of sd 1, true mean 0) and prints, per design, the share of
95% intervals that cover 0. The last line is JSON.

    python benchmarks/bootstrap_coverage.py --sims 1000
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from learn.stats import hierarchical_bootstrap

DESIGNS = [  # (runs, sequences per run, run-effect sd)
    (6, 10, 0.0), (6, 10, 0.25), (6, 10, 0.35), (6, 10, 0.5), (6, 10, 1.0), (3, 10, 0.0), (3, 10, 0.5), (30, 1, 0.0),
    (20, 10, 0.5),
]


def coverage(runs: int, n: int, run_sd: float, sims: int, statistic: str, rng: np.random.Generator) -> float:
    hits = 0
    for _ in range(sims):
        groups = [rng.normal(0, run_sd) + rng.normal(0, 1, n) for _ in range(runs)]
        _, low, high = hierarchical_bootstrap(groups, statistic, n_boot=1000, rng=rng)
        hits += low <= 0 <= high
    return hits / sims


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sims", type=int, default=1000, help="simulated experiments per design")
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    print("| runs | sequences per run | run-effect sd / sequence sd | mean: coverage | median: coverage |")
    print("|---|---|---|---|---|")
    for runs, n, sd in DESIGNS:
        mean = coverage(runs, n, sd, args.sims, "mean", rng)
        median = coverage(runs, n, sd, args.sims, "median", rng)
        rows.append({"runs": runs, "n": n, "run_sd": sd, "mean": mean, "median": median})
        print(f"| {runs} | {n} | {sd} | {mean:.3f} | {median:.3f} |", flush=True)
    print(json.dumps({"sims": args.sims, "seed": args.seed, "designs": rows}))


if __name__ == "__main__":
    main()
