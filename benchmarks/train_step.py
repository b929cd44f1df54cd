"""Training-step benchmark: images/s and peak memory of the default Endo-SfMLearner model
(DispNet + Attention PoseNet, 3-frame snippets, both warp directions, batch 4) on random
data at 320x320 and 128x128. The last line of output is JSON.

    python benchmarks/train_step.py [--device cpu] [--steps 5] [--sizes 320 128] [--threads 2]
    python benchmarks/train_step.py --sizes 128 --profile     # also: where a step's time goes
    python benchmarks/train_step.py --sizes 128 --plain       # the plain path (nn.Conv2d attention projections)
    python benchmarks/train_step.py --sizes 128 --channels-last --compile [--amp]   # the faster paths

Each run also reports the step's floating-point work (torch's FlopCounterMode: convolutions and
matrix products, forward and backward) and the rate achieved: at 128 x 128, batch 4, a step is
136 GFLOP, so 0.63 s per step needs 216 GFLOP/s, more than the 157 GFLOP/s peak of two AVX2
cores at 2.45 GHz (2 cores x 2 FMA units x 8 lanes x 2 flops x 2.45e9). `matmul_gflop_per_s`
is the best rate of a 2048 x 2048 float32 matrix product on the same threads: the practical
ceiling of a step that is almost all convolutions.

`--profile` prints, per size, torch.profiler's table of the operators with the most CPU time
in one step (self time, so the rows add up), then the share of the step by part: the depth
network, the pose network, the losses, the backward pass and the optimiser.
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import torch

from learn.config import TrainConfig
from learn.train import build_models, build_optimizer, snippet_losses


def profile_step(step, parts: dict) -> None:
    """Print the operator table and the per-part shares of one profiled call of `step`."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        step()
    events = prof.key_averages()
    print(events.table(sort_by="self_cpu_time_total", row_limit=15))
    total = sum(parts.values())
    print("step by part: " + ", ".join(f"{k} {100 * v / total:.0f}% ({1000 * v:.0f} ms)" for k, v in parts.items()))


def matmul_rate(device: str, n: int = 2048, repeats: int = 5) -> float:
    """The best GFLOP/s of an n x n float32 matrix product on `device` (of `repeats`): what
    this machine's BLAS reaches, the practical ceiling of a convolution-bound step."""
    a, b = torch.rand(n, n, device=device), torch.rand(n, n, device=device)
    best = float("inf")
    for _ in range(repeats + 1):
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        torch.mm(a, b)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        best = min(best, time.perf_counter() - t0)
    return 2 * n**3 / best / 1e9


def step_flops(step) -> float:
    """Floating-point operations of one call of `step` (torch's FlopCounterMode)."""
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter:
        step()
    return float(counter.get_total_flops())


def bench(size: int, steps: int, device: str, batch: int, show_profile: bool = False, plain: bool = False,
          depth_lr_scale: float = 1.0, channels_last: bool = False, compile_nets: bool = False,
          amp: bool = False) -> dict:
    cfg = TrainConfig(device=device, batch_size=batch, size=(size, size), depth_lr_scale=depth_lr_scale)
    disp_net, pose_net = build_models(cfg)
    if channels_last:
        disp_net, pose_net = disp_net.to(memory_format=torch.channels_last), pose_net.to(
            memory_format=torch.channels_last)
    if plain:  # the attention's 1x1 projections as nn.Conv2d (the fast path: one matrix product)
        from learn.models.attention import SpatialAttention

        for module in pose_net.modules():
            if isinstance(module, SpatialAttention):
                module.projection = "conv"
    opt = build_optimizer(disp_net, pose_net, cfg)
    if compile_nets:
        disp_net, pose_net = torch.compile(disp_net), torch.compile(pose_net)
    K = torch.tensor([[0.5 * size, 0, size / 2 - 0.5], [0, 0.5 * size, size / 2 - 0.5], [0, 0, 1.0]])
    data = {
        "tgt": torch.rand(batch, 3, size, size), "refs": torch.rand(batch, 2, 3, size, size),
        "mask": torch.ones(batch, 1, size, size), "ref_masks": torch.ones(batch, 2, 1, size, size),
        "K": K.repeat(batch, 1, 1),
    }
    if channels_last:
        data = {k: v.contiguous(memory_format=torch.channels_last) if v.dim() == 4 else v for k, v in data.items()}
    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()

    parts = dict.fromkeys(("depth network", "pose network", "losses", "backward", "optimiser"), 0.0)

    def timed_net(name: str, net):
        def run(*args):
            t0 = time.perf_counter()
            out = net(*args)
            parts[name] += time.perf_counter() - t0
            return out
        return run

    autocast = torch.autocast(device_type="cuda" if device.startswith("cuda") else "cpu", dtype=torch.bfloat16,
                              enabled=amp)

    def step() -> None:
        t0 = time.perf_counter()
        with autocast:
            loss = snippet_losses(timed_net("depth network", disp_net), timed_net("pose network", pose_net), data,
                                  cfg)["total"]
        t1 = time.perf_counter()
        parts["losses"] += t1 - t0
        opt.zero_grad(set_to_none=True)
        loss.backward()
        t2 = time.perf_counter()
        opt.step()
        t3 = time.perf_counter()
        parts["backward"] += t2 - t1
        parts["optimiser"] += t3 - t2

    compile_start = time.perf_counter()
    step()  # the warm-up (and the compilation)
    warm_s = time.perf_counter() - compile_start
    flops = step_flops(step)
    for k in parts:
        parts[k] = 0.0
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    sec = (time.perf_counter() - start) / steps
    if show_profile:
        for k in parts:
            parts[k] /= steps
        parts["losses"] -= parts["depth network"] + parts["pose network"]  # the networks ran inside
        profile_step(step, dict(parts))
    out = {"size": size, "batch": batch, "seconds_per_step": round(sec, 3), "images_per_s": round(batch / sec, 2),
           "gflop_per_step": round(flops / 1e9, 1), "gflop_per_s": round(flops / 1e9 / sec, 1), "plain": plain,
           "depth_lr_scale": depth_lr_scale, "channels_last": channels_last, "compiled": compile_nets,
           "amp_bf16": amp,
           "warm_up_s": round(warm_s, 1),
           "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    if device.startswith("cuda"):
        out["peak_gpu_mb"] = round(torch.cuda.max_memory_allocated() / 2**20, 1)
    return out


def paired(size: int, batch: int, rounds: int, steps: int, device: str, compile_nets: bool) -> dict:
    """Eager vs channels_last (and channels_last compiled) in one process, their steps alternated
    round by round with a matmul-rate measurement in each round, so that a noisy machine's drift
    hits every variant alike; medians over the rounds."""
    import statistics

    variants = {"eager": {}, "channels_last": {"channels_last": True}}
    if compile_nets:
        variants["channels_last+compile"] = {"channels_last": True, "compile_nets": True}
    steppers = {name: make_step(size, batch, device, **kw) for name, kw in variants.items()}
    warm = {}
    for name, (step, _) in steppers.items():
        t0 = time.perf_counter()
        step()
        warm[name] = round(time.perf_counter() - t0, 1)
    times: dict[str, list[float]] = {name: [] for name in steppers}
    peaks = []
    for _ in range(rounds):
        peaks.append(matmul_rate(device, repeats=2))
        for name, (step, _) in steppers.items():
            t0 = time.perf_counter()
            for _ in range(steps):
                step()
            times[name].append((time.perf_counter() - t0) / steps)
    flops = steppers["eager"][1]
    peak = statistics.median(peaks)
    out = {"size": size, "batch": batch, "rounds": rounds, "steps_per_round": steps,
           "matmul_gflop_per_s": round(peak, 1), "gflop_per_step": round(flops / 1e9, 1), "warm_up_s": warm,
           "variants": {}}
    for name, ts in times.items():
        sec = statistics.median(ts)
        out["variants"][name] = {"seconds_per_step": round(sec, 3), "all": [round(t, 3) for t in ts],
                                 "share_of_matmul_peak": round(flops / sec / 1e9 / peak, 3)}
    return out


def make_step(size: int, batch: int, device: str, channels_last: bool = False, compile_nets: bool = False):
    """(one training step of the default model on random data, the step's flops)."""
    cfg = TrainConfig(device=device, batch_size=batch, size=(size, size))
    disp_net, pose_net = build_models(cfg)
    if channels_last:
        disp_net = disp_net.to(memory_format=torch.channels_last)
        pose_net = pose_net.to(memory_format=torch.channels_last)
    opt = build_optimizer(disp_net, pose_net, cfg)
    nets = (torch.compile(disp_net), torch.compile(pose_net)) if compile_nets else (disp_net, pose_net)
    K = torch.tensor([[0.5 * size, 0, size / 2 - 0.5], [0, 0.5 * size, size / 2 - 0.5], [0, 0, 1.0]])
    g = torch.Generator().manual_seed(0)
    data = {"tgt": torch.rand(batch, 3, size, size, generator=g),
            "refs": torch.rand(batch, 2, 3, size, size, generator=g), "mask": torch.ones(batch, 1, size, size),
            "ref_masks": torch.ones(batch, 2, 1, size, size),
            "K": K.repeat(batch, 1, 1)}
    if channels_last:
        data = {k: v.contiguous(memory_format=torch.channels_last) if v.dim() == 4 else v for k, v in data.items()}

    def step() -> None:
        loss = snippet_losses(nets[0], nets[1], data, cfg)["total"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    eager = (disp_net, pose_net)

    def eager_step() -> None:
        loss = snippet_losses(eager[0], eager[1], data, cfg)["total"]
        opt.zero_grad(set_to_none=True)
        loss.backward()

    return step, step_flops(eager_step)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 320])
    parser.add_argument("--threads", type=int, help="torch CPU threads (default: torch's)")
    parser.add_argument("--profile", action="store_true", help="print where one step's time goes")
    parser.add_argument("--plain", action="store_true", help="the plain path: nn.Conv2d attention projections")
    parser.add_argument("--depth-lr-scale", type=float, default=1.0,
                        help="as `learn train --depth-lr-scale` (0: the depth network frozen, its backward skipped)")
    parser.add_argument("--channels-last", action="store_true", help="networks and images in channels_last")
    parser.add_argument("--compile", action="store_true", help="torch.compile both networks (inductor)")
    parser.add_argument("--amp", action="store_true", help="bfloat16 autocast of the forward pass and losses")
    parser.add_argument("--paired", type=int, metavar="ROUNDS",
                        help="eager vs channels_last (--compile: also compiled) alternated in one process")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.paired:
        print(json.dumps({"device": args.device, "torch_threads": torch.get_num_threads(),
                          "paired": [paired(s, args.batch, args.paired, args.steps, args.device, args.compile)
                                     for s in args.sizes]}))
        return
    results = {"device": args.device, "torch_threads": torch.get_num_threads(),
               "matmul_gflop_per_s": round(matmul_rate(args.device), 1),
               "runs": [bench(s, args.steps, args.device, args.batch, args.profile, args.plain, args.depth_lr_scale,
                              args.channels_last, args.compile, args.amp)
                        for s in args.sizes]}
    for run in results["runs"]:
        run["share_of_matmul_peak"] = round(run["gflop_per_s"] / results["matmul_gflop_per_s"], 3)
    print(json.dumps(results))


if __name__ == "__main__":
    main()
