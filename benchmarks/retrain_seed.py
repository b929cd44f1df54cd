"""Training variance: train a finished run again with another seed, everything else as it was.

The run's own config.json gives the settings (data, init checkpoint, every loss weight); only
the seed (initialisation of untouched weights, batch order, train/validation split) and the
output folder change. Evaluate the new run beside the old with `learn eval`, or on many test
sequences with `benchmarks/verdict_spread.py --extra NAME=NEW/last.pt`.

    python benchmarks/retrain_seed.py /work/fresh_d/runs/target_pose_prior_long_d --seed 1 \\
        --out /work/fresh_d/runs_seed1/target_pose_prior_long_d --threads 1
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="a finished run folder (config.json inside)")
    parser.add_argument("--seed", type=int, required=True, help="the new training seed")
    parser.add_argument("--out", required=True, help="the new run folder (must not hold a run)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    args = parser.parse_args()

    import torch

    from learn.config import TrainConfig
    from learn.train import train

    stored = json.loads((Path(args.run) / "config.json").read_text())
    stored.pop("resolved_size", None)
    cfg = TrainConfig.from_dict(stored)
    if args.seed == cfg.seed:
        raise SystemExit(f"retrain_seed: {args.run} was trained with seed {cfg.seed} already")
    if (Path(args.out) / "last.pt").exists():
        raise SystemExit(f"retrain_seed: {args.out} already holds a run")
    torch.set_num_threads(args.threads)
    last = train(replace(cfg, seed=args.seed, out=args.out), progress=False)
    print(json.dumps({"run": args.run, "seed": args.seed, "out": args.out, "epochs": last.get("epoch", -1) + 1}))


if __name__ == "__main__":
    main()
