"""CPU-scale learning benchmark: render small train/test sets, train Endo-SfMLearner and
SC-SfMLearner for a fixed budget, and print depth RMSE (median-scaled) and ATE on a held-out
sequence next to the best-constant-depth and zero-motion / constant-velocity baselines.
Runs experiments/smoke.yaml (or --config) through `learn experiment`; JSON on the last line.

    python benchmarks/learning.py --out /tmp/learning_bench
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from learn.experiment import run_experiment


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(Path(__file__).parents[1] / "experiments" / "smoke.yaml"))
    parser.add_argument("--out", default="reports/learning_benchmark")
    args = parser.parse_args()
    start = time.perf_counter()
    results = run_experiment(args.config, args.out, progress=False)
    summary = {"wall_s": round(time.perf_counter() - start, 1), "tests": {}}
    for test, base in results["baselines"].items():
        summary["tests"][test] = {
            "baselines": base,
            "variants": {v: {k: r[test][k] for k in ("rmse", "abs_rel", "ate_rmse") if k in r[test]}
                         for v, r in results["variants"].items()},
        }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
