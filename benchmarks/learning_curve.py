"""Learning curve of Endo-SfMLearner on a CPU budget: held-out depth RMSE every N steps.

Trains from random weights on TRAIN (rendered sequences) and prints, every `--every` steps,
the mean training photometric loss and the median-scaled depth RMSE (ground truth below 0.2 m, as in the experiments) on
evenly spaced snippets of TEST, next to the best constant depth. `--gt-pose` feeds the
ground-truth relative poses to the loss instead of the pose network (a diagnostic: how fast
depth learns once motion is known). The last line is JSON.

    python benchmarks/learning_curve.py TRAIN TEST [--size 64] [--steps 1000] [--every 100]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from torch.utils.data import DataLoader

import learn.train as training
from learn.config import TrainConfig
from learn.data.sequence import find_sequences
from learn.data.snippets import SnippetDataset
from learn.geometry import matrix_to_pose_vec
from learn.metrics.depth import depth_metrics

MAX_DEPTH_M = 0.2


class GroundTruthPoses:
    """Stands in for the pose network in `snippet_losses`: returns the batch's ground-truth
    motion for the stacked pairs the loss asks for (tgt->ref_0, ref_0->tgt, tgt->ref_1, ...),
    with translations in depth-network units (`units_per_m`)."""

    def __init__(self, rel_poses: torch.Tensor, units_per_m: float) -> None:
        self.rel, self.scale = rel_poses, units_per_m

    def __call__(self, img1: torch.Tensor, img2: torch.Tensor) -> torch.Tensor:
        n_ref = self.rel.shape[1]
        if img1.shape[0] != 2 * n_ref * self.rel.shape[0]:
            raise ValueError(f"expected {2 * n_ref} stacked pairs per snippet, got batch {img1.shape[0]}")
        T = torch.cat([m for j in range(n_ref) for m in (self.rel[:, j], torch.linalg.inv(self.rel[:, j]))])
        vec = matrix_to_pose_vec(T)
        return torch.cat([vec[:, :3] * self.scale, vec[:, 3:]], 1)


def median_scaled_rmse(pred: torch.Tensor, gt: torch.Tensor) -> float:
    """Depth RMSE (m) of (N, 1, H, W) maps as the experiments report it (learn.metrics)."""
    return depth_metrics(pred[:, 0].numpy(), gt[:, 0].numpy(), max_depth=MAX_DEPTH_M)["rmse"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("train")
    parser.add_argument("test")
    parser.add_argument("--size", type=int, default=64)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--every", type=int, default=100)
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--gt-pose", action="store_true")
    args = parser.parse_args()

    cfg = TrainConfig(data=[args.train], variant="endosfm", size=(args.size, args.size), lr=args.lr)
    disp_net, pose_net = training.build_models(cfg)
    train = SnippetDataset(find_sequences([args.train]), cfg.size, 1, augment=True, seed=0, with_poses=args.gt_pose)
    test = SnippetDataset(find_sequences([args.test]), cfg.size, 1, augment=False, with_depth=True)
    held = [test[i] for i in np.linspace(0, len(test) - 1, 24).astype(int)]
    images = torch.stack([b["tgt"] for b in held])
    depths = torch.stack([b["depth"] for b in held])
    constant = median_scaled_rmse(torch.ones_like(depths), depths)
    optimizer = training.build_optimizer(disp_net, pose_net, cfg)
    loader = DataLoader(train, batch_size=cfg.batch_size, shuffle=True, drop_last=True,
                        generator=torch.Generator().manual_seed(0))
    curve, photo, step, start = [], [], 0, time.perf_counter()
    while step < args.steps:
        for batch in loader:
            disp_net.train()
            pose_net.train()
            poses = GroundTruthPoses(batch["rel_poses"], 5.0) if args.gt_pose else pose_net
            losses = training.snippet_losses(disp_net, poses, batch, cfg)
            optimizer.zero_grad(set_to_none=True)
            losses["total"].backward()
            optimizer.step()
            step += 1
            photo.append(losses["photo"].item())
            if step % args.every == 0:
                disp_net.eval()
                with torch.no_grad():
                    rmse = median_scaled_rmse(1.0 / disp_net(images)[0], depths)
                curve.append({"step": step, "photo": round(float(np.mean(photo[-args.every:])), 4),
                              "rmse": round(rmse, 5), "vs_constant_pct": round(100 * (1 - rmse / constant), 1),
                              "seconds": round(time.perf_counter() - start, 1)})
                print(curve[-1], flush=True)
            if step >= args.steps:
                break
    print(json.dumps({"size": args.size, "lr": args.lr, "gt_pose": args.gt_pose,
                      "constant_rmse": round(constant, 5), "curve": curve}))


if __name__ == "__main__":
    main()
