"""Training-step benchmark: images/s and peak memory of the default Endo-SfMLearner model
(DispNet + Attention PoseNet, 3-frame snippets, both warp directions, batch 4) on random
data at 320x320 and 128x128. The last line of output is JSON.

    python benchmarks/train_step.py [--device cpu] [--steps 5] [--sizes 320 128]
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import torch

from learn.config import TrainConfig
from learn.train import build_models, build_optimizer, snippet_losses


def bench(size: int, steps: int, device: str, batch: int) -> dict:
    cfg = TrainConfig(device=device, batch_size=batch, size=(size, size))
    disp_net, pose_net = build_models(cfg)
    opt = build_optimizer(disp_net, pose_net, cfg)
    K = torch.tensor([[0.5 * size, 0, size / 2 - 0.5], [0, 0.5 * size, size / 2 - 0.5], [0, 0, 1.0]])
    data = {
        "tgt": torch.rand(batch, 3, size, size), "refs": torch.rand(batch, 2, 3, size, size),
        "mask": torch.ones(batch, 1, size, size), "ref_masks": torch.ones(batch, 2, 1, size, size),
        "K": K.repeat(batch, 1, 1),
    }
    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()

    def step() -> None:
        loss = snippet_losses(disp_net, pose_net, data, cfg)["total"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    step()  # warm-up
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    sec = (time.perf_counter() - start) / steps
    out = {"size": size, "batch": batch, "seconds_per_step": round(sec, 3), "images_per_s": round(batch / sec, 2),
           "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    if device.startswith("cuda"):
        out["peak_gpu_mb"] = round(torch.cuda.max_memory_allocated() / 2**20, 1)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 320])
    args = parser.parse_args()
    results = {"device": args.device, "torch_threads": torch.get_num_threads(),
               "runs": [bench(s, args.steps, args.device, args.batch) for s in args.sizes]}
    print(json.dumps(results))


if __name__ == "__main__":
    main()
