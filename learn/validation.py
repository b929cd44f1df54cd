"""Validation of a training run: the losses on the held-out snippets and, where the sequences
have ground truth, median-scaled depth errors, snippet pose errors and the disparity spread
(the collapse test's input); summed over ranks in a multi-process run."""

from __future__ import annotations

import torch
from torch.utils.data import DataLoader

from learn.config import TrainConfig
from learn.ddp.batch import local_statistics
from learn.ddp.world import SINGLE_PROCESS, World
from learn.geometry import pose_vec_to_matrix
from learn.health import disparity_spread
from learn.metrics.depth import MEDIAN_SCALED_KEYS, median_scaled_errors
from learn.metrics.snippet_pose import (
    SNIPPET_POSE_KEYS,
    TRANSLATION_SUM_KEYS,
    one_scale_translation_rmse,
    snippet_pose_errors,
    translation_sums,
)
from learn.models import DispNet, PoseNet
from learn.objective import objective_terms, snippet_losses


@torch.no_grad()
def validate(disp_net: DispNet, pose_net: PoseNet, loader: DataLoader, cfg: TrainConfig,
             world: World = SINGLE_PROCESS, prior_net: PoseNet | None = None) -> tuple[dict[str, float], dict]:
    """Validation losses (no augmentation; `prior_net`: the pose priors' network) and, where
    ground truth exists, depth errors: means over batches (summed over ranks when the batches
    are dealt out to several). Also returns a few (image, predicted depth) pairs of the first
    batch for logging (rank 0)."""
    disp_net.eval()
    pose_net.eval()
    sums: dict[str, float] = {}
    n, sample = 0, {}
    with local_statistics():
        for batch in loader:
            losses = snippet_losses(disp_net, pose_net, batch, cfg, prior_net=prior_net)
            for k, v in losses.items():
                sums[k] = sums.get(k, 0.0) + v.item()
            n += 1
            disp = disp_net(batch["tgt"].to(cfg.device))[0]
            sums["@disp_spread"] = sums.get("@disp_spread", 0.0) + disparity_spread(disp)
            if "depth" in batch:
                pred = 1.0 / disp
                errors = median_scaled_errors(pred.cpu(), batch["depth"])
                for k, v in errors.items():
                    sums[f"@depth_{k}"] = sums.get(f"@depth_{k}", 0.0) + v
                if errors:
                    sums["@n_depth"] = sums.get("@n_depth", 0.0) + 1
                if not sample:
                    sample = {"image": batch["tgt"][:4], "depth": pred[:4].cpu()}
            if "rel_poses" in batch:
                tgt, refs = batch["tgt"].to(cfg.device), batch["refs"].to(cfg.device)
                pred_poses = torch.stack([pose_vec_to_matrix(pose_net(tgt, refs[:, j]))
                                          for j in range(refs.shape[1])], 1)
                pred_np, gt_np = pred_poses.cpu().numpy(), batch["rel_poses"].numpy()
                for k, v in (snippet_pose_errors(pred_np, gt_np) | translation_sums(pred_np, gt_np)).items():
                    sums[f"@{k}"] = sums.get(f"@{k}", 0.0) + v
    sums["@n"] = float(n)
    if world.distributed:  # every rank needs the same keys: a rank without batches has none
        keys = validation_keys(cfg, loader.dataset)
        sums = world.sum_dict({k: sums.get(k, 0.0) for k in keys})
    n, n_depth = sums.pop("@n"), sums.pop("@n_depth", 0.0)
    metrics = {f"val/{k}": v / max(n, 1) for k, v in sums.items() if not k.startswith("@")}
    metrics.update({f"val/{k[1:]}": v / n_depth for k, v in sums.items() if k.startswith("@depth_") and n_depth})
    metrics.update({f"val/{k}": sums[f"@{k}"] / n for k in SNIPPET_POSE_KEYS if f"@{k}" in sums and n})
    if sums.get("@trans_n"):
        one_scale, zero = one_scale_translation_rmse({k: sums[f"@{k}"] for k in TRANSLATION_SUM_KEYS})
        metrics["val/pose_trans_one_scale_rmse_m"], metrics["val/zero_motion_trans_rmse_m"] = one_scale, zero
    if n:
        metrics["val/disp_spread"] = sums["@disp_spread"] / n
    return metrics, sample


def validation_keys(cfg: TrainConfig, dataset) -> list[str]:
    """The validation sums every rank reports, in one order (losses, spread, depth errors, counts)."""
    keys = ["total", *(term.name for term in objective_terms(cfg)), "@disp_spread"]
    if getattr(dataset, "with_depth", False):
        keys += [f"@depth_{k}" for k in MEDIAN_SCALED_KEYS] + ["@n_depth"]
    if getattr(dataset, "poses", None) is not None:
        keys += [f"@{k}" for k in SNIPPET_POSE_KEYS + TRANSLATION_SUM_KEYS]
    return keys + ["@n"]


__all__ = ["validate", "validation_keys"]
