"""Scale-out benchmark: sequences per hour rendered as Ray tasks against the Ray CPUs given,
and training images per second against DDP processes.

Rendering: the same K sequences (default 4 x 60 MiroCam frames, default look) on a local Ray
with 1, 2, ... CPUs (one task per sequence, one CPU per task): wall time, sequences per hour,
frames per second. Training: `learn train --nproc N` (gloo, CPU threads split evenly over the
processes) on one rendered sequence at the same global batch (default 4 snippets of 3 frames,
128 x 128): training images per second of the last epoch (start-up and the first epoch's
warm-up not counted). The last line of output is JSON.

    python benchmarks/scale.py                      # Ray CPUs 1 2 and DDP processes 1 2
    python benchmarks/scale.py --sequences 8 --frames 300 --cpus 1 2 --procs 1 2 --threads 2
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


def _train(procs: int, threads: int, data: Path, out: Path, steps: int, size: int, batch: int) -> float:
    """Training images per second of the last of two epochs of `learn train --nproc procs`."""
    env = {**os.environ, "OMP_NUM_THREADS": str(max(1, threads // procs))}
    cmd = [sys.executable, "-m", "learn", "train", "--data", str(data), "--out", str(out), "--epochs", "2",
           "--steps-per-epoch", str(steps), "--batch-size", str(batch), "--size", str(size), str(size),
           "--no-progress", "--nproc", str(procs), "--threads", str(max(1, threads // procs))]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode != 0:
        raise SystemExit(f"DDP benchmark failed: {res.stderr.strip().splitlines()[-1:]}")
    last = json.loads((out / "metrics.jsonl").read_text().splitlines()[-1])
    return float(last["train/images_per_s"])


def _train_rows(args: argparse.Namespace) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        res = subprocess.run([sys.executable, "-m", "synth", "render", "--frames", str(args.train_frames), "--seed",
                              "7", "--out", str(data), "--no-progress"], capture_output=True, text=True)
        if res.returncode != 0:
            raise SystemExit(f"rendering the training data failed: {res.stderr.strip().splitlines()[-1:]}")
        for procs in args.procs:
            ips = _train(procs, args.threads, data, Path(tmp) / f"run{procs}", args.steps, args.size, args.batch)
            rows.append({"processes": procs, "threads_per_process": max(1, args.threads // procs),
                         "global_batch": args.batch, "size": args.size, "images_per_s": round(ips, 2)})
            print(f"{procs} DDP process(es): {ips:.2f} training images/s", flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=4)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--cpus", type=int, nargs="*", default=[1, 2], help="Ray CPU counts (none: skip)")
    ap.add_argument("--procs", type=int, nargs="*", default=[1, 2], help="DDP process counts (none: skip)")
    ap.add_argument("--threads", type=int, default=2, help="CPU threads shared by the DDP processes")
    ap.add_argument("--steps", type=int, default=8, help="training steps per epoch")
    ap.add_argument("--size", type=int, default=128, help="training size (square, multiple of 32)")
    ap.add_argument("--batch", type=int, default=4, help="global batch (snippets per step)")
    ap.add_argument("--train-frames", type=int, default=60, help="frames of the training sequence")
    args = ap.parse_args(argv)
    rows = []
    for cpus in args.cpus or []:
        with tempfile.TemporaryDirectory() as tmp:
            wall = _run(cpus, args.sequences, args.frames, Path(tmp))
        row = {"ray_cpus": cpus, "sequences": args.sequences, "frames_per_sequence": args.frames,
               "wall_s": round(wall, 2), "sequences_per_hour": round(3600 * args.sequences / wall, 1),
               "frames_per_s": round(args.sequences * args.frames / wall, 2)}
        rows.append(row)
        print(f"{cpus} Ray CPUs: {wall:.1f} s, {row['sequences_per_hour']} sequences/h, "
              f"{row['frames_per_s']} frames/s", flush=True)
    train_rows = _train_rows(args) if args.procs else []
    print(json.dumps({"ray": rows, "speedup": [round(rows[0]["wall_s"] / r["wall_s"], 2) for r in rows],
                      "ddp": train_rows,
                      "ddp_speedup": [round(r["images_per_s"] / train_rows[0]["images_per_s"], 2) for r in train_rows],
                      "cpu_count": os.cpu_count()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
