"""CPU-scale learning benchmark: render small train/test sets, train Endo-SfMLearner and
SC-SfMLearner for a fixed budget, and print depth RMSE (median-scaled) and ATE on a held-out
sequence next to the best-constant-depth and zero-motion / constant-velocity baselines.
Runs experiments/smoke.yaml (or --config) through `learn experiment` with its variants
replaced by `--variants` (default: endosfm, sc-sfmlearner and the supervised reference);
JSON on the last line.

    python benchmarks/learning.py --out /tmp/learning_bench [--variants endosfm sc-sfmlearner]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import yaml

from learn.experiment import load_experiment, run_experiment


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(Path(__file__).parents[1] / "experiments" / "smoke.yaml"))
    parser.add_argument("--out", default="reports/learning_benchmark")
    parser.add_argument("--variants", nargs="+", default=["endosfm", "sc-sfmlearner", "supervised"])
    args = parser.parse_args()
    cfg = load_experiment(args.config)
    cfg["variants"] = args.variants
    cfg["variant_train"] = {v: t for v, t in (cfg.get("variant_train") or {}).items() if v in args.variants}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = out / "benchmark_config.yaml"
    config.write_text(yaml.safe_dump(cfg, sort_keys=False))
    start = time.perf_counter()
    results = run_experiment(config, out, progress=False)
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
