"""Training Endo-SfMLearner (and its ablations) on synth sequences.

Small functions rather than one trainer class: `build_models`, `snippet_losses`,
`train_epoch`, `validate`, `train` (the loop with checkpoints, resume and logging).
"""

from __future__ import annotations

import json
import math
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from learn.checkpoint import load_checkpoint, save_checkpoint
from learn.config import COLLAPSED_DISP_SPREAD, TrainConfig, depth_collapsed, restart_seed
from learn.data.sequence import find_sequences
from learn.data.snippets import SnippetDataset, split_train_val
from learn.losses.photometric import photo_geometric_loss
from learn.losses.smoothness import edge_aware_smoothness
from learn.losses.supervised import relative_pose_loss, scale_invariant_log_loss
from learn.models import DispNet, PoseNet, load_imagenet_weights


class NonFiniteLossError(RuntimeError):
    """The loss became NaN or infinite."""


def build_models(cfg: TrainConfig, seed: int | None = None) -> tuple[DispNet, PoseNet]:
    """The two networks, initialised from `seed` (default cfg.seed), on cfg.device."""
    torch.manual_seed(cfg.seed if seed is None else seed)
    disp_net, pose_net = DispNet(), PoseNet(attention=cfg.attention)
    if cfg.pretrained:
        load_imagenet_weights(disp_net.encoder, cfg.pretrained)
        load_imagenet_weights(pose_net.encoder, cfg.pretrained)
    return disp_net.to(cfg.device), pose_net.to(cfg.device)


def build_optimizer(disp_net, pose_net, cfg: TrainConfig) -> torch.optim.Adam:
    """Adam over both networks; the fused implementation (one kernel over all parameters:
    measured 67 -> 21 ms per step on a 2-core CPU for the two ResNet-18 networks)."""
    return torch.optim.Adam(list(disp_net.parameters()) + list(pose_net.parameters()), lr=cfg.lr, fused=True)


def learning_rate(step: int, total_steps: int, cfg: TrainConfig) -> float:
    """Learning rate of optimiser step `step` (0-based) of `total_steps`: a linear ramp
    lr * (step + 1) / warmup_steps over the first warmup_steps steps, then cfg.lr (constant)
    or cfg.lr * (1 + cos(pi * t)) / 2 with t going from 0 to 1 over the remaining steps (cosine)."""
    if step < 0 or total_steps < 1:
        raise ValueError(f"need step >= 0 and total_steps >= 1, got step={step}, total_steps={total_steps}")
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    if cfg.lr_schedule == "constant":
        return cfg.lr
    span = max(total_steps - cfg.warmup_steps, 1)
    t = min((step - cfg.warmup_steps) / span, 1.0)
    return cfg.lr * 0.5 * (1.0 + math.cos(math.pi * t))


def steps_per_epoch(n_batches: int, cfg: TrainConfig) -> int:
    """Optimiser steps in one epoch of a loader with n_batches batches."""
    return min(n_batches, cfg.max_steps_per_epoch or n_batches)


def snippet_losses(disp_net, pose_net, batch: dict, cfg: TrainConfig) -> dict[str, torch.Tensor]:
    """Losses of a batch of 3-frame snippets, both warp directions, full resolution
    (the supervised variant: ground-truth depth and pose losses instead).

    Each network runs once per batch: the depth network on the target and reference frames
    stacked ((1 + n_ref) B images), the pose network on all 2 n_ref ordered pairs stacked in
    the order tgt->ref_0, ref_0->tgt, tgt->ref_1, ... (larger convolutions: measured 1.7x
    faster on a 2-core CPU than one call per frame or pair at 64x64, batch 4). Batch-norm
    statistics are therefore taken over all frames of the batch.
    """
    if cfg.supervised:
        return supervised_losses(disp_net, pose_net, batch, cfg)
    dev = cfg.device
    tgt, refs, K = batch["tgt"].to(dev), batch["refs"].to(dev), batch["K"].to(dev)
    mask, ref_masks = batch["mask"].to(dev), batch["ref_masks"].to(dev)
    n_ref, b = refs.shape[1], tgt.shape[0]
    frames = [tgt] + [refs[:, j] for j in range(n_ref)]
    depths = (1.0 / disp_net(torch.cat(frames))[0]).split(b)
    firsts = torch.cat([x for j in range(n_ref) for x in (tgt, frames[1 + j])])
    seconds = torch.cat([x for j in range(n_ref) for x in (frames[1 + j], tgt)])
    poses = pose_net(firsts, seconds).split(b)
    photo = geometry = torch.zeros((), device=dev)
    smooth = edge_aware_smoothness(depths[0], tgt)
    for j in range(n_ref):
        ref, ref_depth, ref_mask = frames[1 + j], depths[1 + j], ref_masks[:, j]
        p1, g1 = photo_geometric_loss(tgt, ref, depths[0], ref_depth, poses[2 * j], K, cfg.brightness_mode,
                                      tgt_mask=mask, ref_mask=ref_mask)
        p2, g2 = photo_geometric_loss(ref, tgt, ref_depth, depths[0], poses[2 * j + 1], K, cfg.brightness_mode,
                                      tgt_mask=ref_mask, ref_mask=mask)
        photo, geometry = photo + p1 + p2, geometry + g1 + g2
        smooth = smooth + edge_aware_smoothness(ref_depth, ref)
    total = cfg.photo_weight * photo + cfg.smooth_weight * smooth + cfg.geometry_weight * geometry
    return {"total": total, "photo": photo, "smooth": smooth, "geometry": geometry}


def supervised_losses(disp_net, pose_net, batch: dict, cfg: TrainConfig) -> dict[str, torch.Tensor]:
    """Scale-invariant log depth loss on the target and relative-pose loss both ways."""
    dev = cfg.device
    tgt, refs, mask = batch["tgt"].to(dev), batch["refs"].to(dev), batch["mask"].to(dev)
    depth_loss = scale_invariant_log_loss(1.0 / disp_net(tgt)[0], batch["depth"].to(dev), mask)
    rel = batch["rel_poses"].to(dev)
    pose_loss = torch.zeros((), device=dev)
    for j in range(refs.shape[1]):
        pose_loss = pose_loss + relative_pose_loss(pose_net(tgt, refs[:, j]), rel[:, j])
        pose_loss = pose_loss + relative_pose_loss(pose_net(refs[:, j], tgt), torch.linalg.inv(rel[:, j]))
    return {"total": depth_loss + cfg.pose_weight * pose_loss, "depth": depth_loss, "pose": pose_loss}


def depth_errors(pred: torch.Tensor, gt: torch.Tensor) -> dict[str, float]:
    """Median-scaled depth errors over pixels with ground truth (gt > 0)."""
    out = {"abs_rel": [], "rmse": []}
    for p, g in zip(pred, gt, strict=True):
        valid = g > 0
        if valid.sum() < 10:
            continue
        p, g = p[valid], g[valid]
        p = p * torch.median(g) / torch.median(p)
        out["abs_rel"].append(((p - g).abs() / g).mean().item())
        out["rmse"].append(torch.sqrt(((p - g) ** 2).mean()).item())
    return {k: float(np.mean(v)) for k, v in out.items() if v}


def train_epoch(disp_net, pose_net, loader, optimizer, cfg: TrainConfig, epoch: int, progress: bool = True):
    """One epoch; the learning rate of each step follows `learning_rate` over all cfg.epochs."""
    disp_net.train()
    pose_net.train()
    sums: dict[str, float] = {}
    n_batches, n_images, start = 0, 0, time.perf_counter()
    total_steps = steps_per_epoch(len(loader), cfg)
    first_step, run_steps = epoch * total_steps, cfg.epochs * total_steps
    bar = tqdm(loader, total=total_steps, desc=f"epoch {epoch}", unit="batch", disable=not progress,
               dynamic_ncols=True, leave=False)
    for step, batch in enumerate(bar):
        if step >= total_steps:
            break
        losses = snippet_losses(disp_net, pose_net, batch, cfg)
        if not torch.isfinite(losses["total"]):
            raise NonFiniteLossError(f"non-finite loss at epoch {epoch}, step {step}: "
                                + ", ".join(f"{k}={v.item():.4g}" for k, v in losses.items()))
        lr = learning_rate(first_step + step, run_steps, cfg)
        for group in optimizer.param_groups:
            group["lr"] = lr
        optimizer.zero_grad(set_to_none=True)
        losses["total"].backward()
        optimizer.step()
        for k, v in losses.items():
            sums[k] = sums.get(k, 0.0) + v.item()
        n_batches += 1
        n_images += batch["tgt"].shape[0]
        bar.set_postfix(loss=f"{losses['total'].item():.4f}", img_s=f"{n_images / (time.perf_counter() - start):.1f}")
    metrics = {f"train/{k}": v / max(n_batches, 1) for k, v in sums.items()}
    metrics["train/images_per_s"] = n_images / max(time.perf_counter() - start, 1e-9)
    metrics["train/lr"] = learning_rate(first_step + max(n_batches - 1, 0), run_steps, cfg)
    return metrics


def disparity_spread(disp: torch.Tensor) -> float:
    """Mean over images of the coefficient of variation (std / mean) of a (B, 1, H, W)
    disparity batch: 0 for a constant prediction, ~0.2-0.5 for a tube seen from inside."""
    if disp.ndim != 4 or disp.shape[1] != 1:
        raise ValueError(f"disparity must be (B, 1, H, W), got {tuple(disp.shape)}")
    flat = disp.flatten(1).double()
    return float((flat.std(dim=1) / flat.mean(dim=1).clamp_min(1e-12)).mean())


def collapse_warning(metrics: dict[str, float], epoch: int) -> str | None:
    """The warning for a collapsed depth network (see COLLAPSED_DISP_SPREAD), or None."""
    spread = metrics.get("val/disp_spread")
    if not depth_collapsed(spread):
        return None
    return (f"epoch {epoch}: the depth network predicts a constant depth (validation disparity spread "
            f"{spread:.2e} < {COLLAPSED_DISP_SPREAD:g}) and will not recover")


@torch.no_grad()
def validate(disp_net, pose_net, loader, cfg: TrainConfig) -> tuple[dict[str, float], dict]:
    """Validation losses (no augmentation) and, where ground truth exists, depth errors.
    Also returns a few (image, predicted depth) pairs for logging."""
    disp_net.eval()
    pose_net.eval()
    sums: dict[str, float] = {}
    errs: dict[str, list[float]] = {}
    n, sample, spreads = 0, {}, []
    for batch in loader:
        losses = snippet_losses(disp_net, pose_net, batch, cfg)
        for k, v in losses.items():
            sums[k] = sums.get(k, 0.0) + v.item()
        n += 1
        disp = disp_net(batch["tgt"].to(cfg.device))[0]
        spreads.append(disparity_spread(disp))
        if "depth" in batch:
            pred = 1.0 / disp
            for k, v in depth_errors(pred.cpu(), batch["depth"]).items():
                errs.setdefault(k, []).append(v)
            if not sample:
                sample = {"image": batch["tgt"][:4], "depth": pred[:4].cpu()}
    metrics = {f"val/{k}": v / max(n, 1) for k, v in sums.items()}
    metrics.update({f"val/depth_{k}": float(np.mean(v)) for k, v in errs.items()})
    if spreads:
        metrics["val/disp_spread"] = float(np.mean(spreads))
    return metrics, sample


def _loaders(cfg: TrainConfig):
    sequences = find_sequences(cfg.data)
    size = cfg.size or tuple(32 * (v // 32) for v in (sequences[0].camera.height, sequences[0].camera.width))
    train_seqs, train_ranges, val_seqs, val_ranges = split_train_val(sequences, cfg.val_fraction, 2 * cfg.skip + 1)
    sup = cfg.supervised
    train_set = SnippetDataset(train_seqs, size, cfg.skip, augment=True, seed=cfg.seed, frame_ranges=train_ranges,
                               with_depth=sup, with_poses=sup)
    with_depth = sup or all(s.depths is not None for s in val_seqs)
    val_set = SnippetDataset(val_seqs, size, cfg.skip, augment=False, with_depth=with_depth, frame_ranges=val_ranges,
                             with_poses=sup)
    return train_set, val_set, size


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True) -> dict:
    """Train per `cfg`; checkpoints `last.pt` every epoch (and `best.pt` by validation loss)
    in cfg.out, with config.json and TensorBoard scalars. Returns the last epoch's metrics.

    When the depth network collapses (validation disparity spread below COLLAPSED_DISP_SPREAD)
    the run starts again from epoch 0 with a new initialisation, at most cfg.collapse_restarts
    times; metrics["restart"] counts the restarts (metrics.jsonl keeps every attempt's epochs)."""
    from torch.utils.tensorboard import SummaryWriter

    out = Path(cfg.out)
    train_set, val_set, size = _loaders(cfg)
    disp_net, pose_net = build_models(cfg)
    optimizer = build_optimizer(disp_net, pose_net, cfg)
    start_epoch, best, restart = 0, math.inf, 0
    if resume:
        ckpt = load_checkpoint(out / "last.pt", disp_net, pose_net, optimizer)
        if TrainConfig.from_dict(ckpt["config"]) != cfg:
            raise ValueError(f"cannot --resume {out}: it was trained with a different configuration")
        start_epoch, best = ckpt["epoch"] + 1, ckpt["metrics"].get("best_val", math.inf)
        restart = int(ckpt["metrics"].get("restart", 0))
    elif (out / "last.pt").exists():
        raise FileExistsError(f"{out} already holds a run; use --resume or another --out")
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(dict(cfg.to_dict(), resolved_size=list(size)), indent=2) + "\n")
    writer = SummaryWriter(str(out / "tensorboard"))
    val_loader = DataLoader(val_set, batch_size=cfg.batch_size, shuffle=False, num_workers=cfg.num_workers)
    metrics: dict = {}
    try:
        while True:
            seed = restart_seed(cfg.seed, restart)
            for epoch in range(start_epoch, cfg.epochs):
                metrics = _train_and_validate(disp_net, pose_net, optimizer, train_set, val_loader, cfg, epoch, seed,
                                              writer, restart * cfg.epochs + epoch, progress)
                # Model selection: the photometric validation loss (no ground truth needed), or
                # the supervised variant's total loss.
                selection = metrics["val/total" if cfg.supervised else "val/photo"]
                best = min(best, selection)
                metrics["best_val"], metrics["restart"] = best, restart
                save_checkpoint(out / "last.pt", disp_net, pose_net, optimizer, epoch, cfg.to_dict(), metrics)
                if selection <= best:
                    save_checkpoint(out / "best.pt", disp_net, pose_net, None, epoch, cfg.to_dict(), metrics)
                with open(out / "metrics.jsonl", "a") as f:
                    f.write(json.dumps(dict(epoch=epoch, **metrics)) + "\n")
                if progress:
                    tqdm.write(f"epoch {epoch}: " + ", ".join(f"{k}={v:.4f}" for k, v in sorted(metrics.items())))
                if (message := collapse_warning(metrics, epoch)) is None:
                    continue
                if restart < cfg.collapse_restarts:
                    warnings.warn(f"{message}; starting again from epoch 0 with seed "
                                  f"{restart_seed(cfg.seed, restart + 1)} (restart {restart + 1} of at most "
                                  f"{cfg.collapse_restarts})", RuntimeWarning, stacklevel=2)
                    break
                warnings.warn(f"{message} ({restart} restart(s) done, collapse_restarts={cfg.collapse_restarts}): "
                              "retrain with another seed, a lower learning rate, a warm-up or pretrained encoder "
                              "weights", RuntimeWarning, stacklevel=2)
            else:  # every epoch ran: done
                break
            restart += 1
            disp_net, pose_net = build_models(cfg, restart_seed(cfg.seed, restart))
            optimizer = build_optimizer(disp_net, pose_net, cfg)
            start_epoch, best = 0, math.inf
    finally:
        writer.close()
    return metrics


def _train_and_validate(disp_net, pose_net, optimizer, train_set, val_loader, cfg: TrainConfig, epoch: int, seed: int,
                        writer, log_step: int, progress: bool) -> dict:
    """One training epoch (batch order and augmentation noise from `seed` and the epoch) and
    validation; logs the scalars and a few depth maps to TensorBoard at `log_step` (attempts
    after a restart follow the earlier ones). Returns the metrics."""
    train_set.set_epoch(epoch)
    gen = torch.Generator().manual_seed(seed * 100_003 + epoch)
    loader = DataLoader(train_set, batch_size=cfg.batch_size, shuffle=True, generator=gen,
                        num_workers=cfg.num_workers, drop_last=len(train_set) > cfg.batch_size)
    torch.manual_seed(seed * 100_003 + epoch)
    metrics = train_epoch(disp_net, pose_net, loader, optimizer, cfg, epoch, progress)
    val_metrics, sample = validate(disp_net, pose_net, val_loader, cfg)
    metrics.update(val_metrics)
    for k, v in metrics.items():
        writer.add_scalar(k, v, log_step)
    if sample:
        writer.add_images("val/image", sample["image"], log_step)
        d = sample["depth"]
        writer.add_images("val/depth", d / d.amax((1, 2, 3), keepdim=True), log_step)
    return metrics
