"""Scale-out benchmark: sequences per hour rendered as Ray tasks against the Ray CPUs given.

Renders the same K sequences (default 4 x 60 MiroCam frames, default look) on a local Ray with
1, 2, ... CPUs (one task per sequence, one CPU per task) and prints, per CPU count, the wall
time, sequences per hour and frames per second; the last line of output is JSON.
Distributed training (DDP) is not measured yet: `learn train` has no DDP path so far.

    python benchmarks/scale.py                      # 4 sequences x 60 frames on 1 and 2 Ray CPUs
    python benchmarks/scale.py --sequences 8 --frames 300 --cpus 1 2
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def _run(cpus: int, sequences: int, frames: int, out: Path) -> float:
    """Wall seconds of one Ray render of `sequences` sequences with `cpus` Ray CPUs, in a fresh
    process (Ray is started and stopped inside it; the start-up is not counted)."""
    code = f"""
import os, time, ray
os.environ.setdefault("OMP_NUM_THREADS", "1")
ray.init(num_cpus={cpus}, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
from synth.config import load_config
from synth.cluster import render_on_ray
cfgs = [load_config(None, [{{"frames": {frames}, "seed": s, "out": {str(out)!r}}}]) for s in range({sequences})]
t0 = time.perf_counter()
render_on_ray(cfgs, progress=False)
print(time.perf_counter() - t0)
ray.shutdown()
"""
    env = {**os.environ, "LP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if res.returncode != 0:
        raise SystemExit(f"scale benchmark failed: {res.stderr.strip().splitlines()[-1:]}")
    return float(res.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=4)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--cpus", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    rows = []
    for cpus in args.cpus:
        with tempfile.TemporaryDirectory() as tmp:
            wall = _run(cpus, args.sequences, args.frames, Path(tmp))
        row = {"ray_cpus": cpus, "sequences": args.sequences, "frames_per_sequence": args.frames,
               "wall_s": round(wall, 2), "sequences_per_hour": round(3600 * args.sequences / wall, 1),
               "frames_per_s": round(args.sequences * args.frames / wall, 2)}
        rows.append(row)
        print(f"{cpus} Ray CPUs: {wall:.1f} s, {row['sequences_per_hour']} sequences/h, "
              f"{row['frames_per_s']} frames/s", flush=True)
    base = rows[0]["wall_s"]
    print(json.dumps({"ray": rows, "speedup": [round(base / r["wall_s"], 2) for r in rows],
                      "cpu_count": os.cpu_count()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
