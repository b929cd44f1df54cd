"""Training Endo-SfMLearner (and its ablations) on synth sequences.

Small functions rather than one trainer class: `build_models`, `train_epoch`, `validate`,
`train` (the loop with checkpoints, resume, collapse restarts and logging). The loss is
`learn.objective`, the learning rate `learn.schedule`, the NaN guard and collapse detection
`learn.health`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from learn.adapt import (
    freeze_batch_norm_statistics,
    pose_prior_net,
    restart_batch_norm_statistics,
    train_only_batch_norm_affine,
)
from learn.anchor import AnchoredBatches, anchor_dataset, anchor_objective, anchored_losses
from learn.checkpoint import (
    check_resumable,
    checkpoint_config,
    read_checkpoint,
    restore,
    save_checkpoint,
)
from learn.config import KEEP, MAX_SIZE, MIN_SIZE, TrainConfig, one_process_option
from learn.data.sequence import find_sequences
from learn.data.snippets import SnippetDataset, split_train_val
from learn.ddp.data import BATCH_ORDER_SEED_STEP, local_batch_size, train_loader, val_loader
from learn.ddp.step import distributed_forward
from learn.ddp.world import SINGLE_PROCESS, World, joined, rank_device, world_from_env
from learn.health import NonFiniteLossError, check_finite, collapse_warning, disparity_spread, restart_seed
from learn.models import DispNet, PoseNet, load_imagenet_weights
from learn.objective import SUPERVISED_UNIT_M, snippet_losses
from learn.outdir import (
    RUN_LOCK_ENV,
    check_run_unlocked,
    held_run_lock,
    missing_folders,
    remove_unfinished_run,
    write_error,
)
from learn.schedule import learning_rate, set_learning_rate, steps_per_epoch
from learn.validation import validate
from synth.errors import ConfigError
from synth.progress import progress_bar
from synth.sequence.guard import check_output, folder_kind

__all__ = [
    "NonFiniteLossError", "RunExistsError", "build_models", "build_optimizer", "check_run_folder", "collapse_warning",
    "disparity_spread", "learning_rate", "one_process_option", "restart_batch_norm_statistics", "pose_prior_net",
    "run_record", "snippet_losses", "steps_per_epoch", "train", "train_epoch", "train_only_batch_norm_affine",
    "validate",
]


class RunExistsError(ConfigError, FileExistsError):
    """--out already holds a run and --resume was not given."""


def build_models(cfg: TrainConfig, seed: int | None = None) -> tuple[DispNet, PoseNet]:
    """The two networks, initialised from `seed` (default cfg.seed), then from cfg.pretrained's
    ImageNet encoder weights and cfg.init's checkpoint weights when given, on cfg.device. With
    cfg.depth_lr_scale == 0 the depth network's parameters do not require gradients: its weights
    would not move at learning rate 0 anyway, and its backward pass is skipped (the pose
    gradients are the same; batch-norm statistics still follow the data in train mode). With
    cfg.bn_stats_only neither network's parameters do, and every batch-norm layer starts its
    statistics afresh (`restart_batch_norm_statistics`; a resumed run then loads its own). With
    cfg.bn_affine_only only the batch-norm layers' affine weights and biases require gradients
    (`train_only_batch_norm_affine`)."""
    torch.manual_seed(cfg.seed if seed is None else seed)
    disp_net, pose_net = DispNet(), PoseNet(attention=cfg.attention, explainability=cfg.objective == "sfmlearner")
    if cfg.pretrained:
        load_imagenet_weights(disp_net.encoder, cfg.pretrained)
        load_imagenet_weights(pose_net.encoder, cfg.pretrained)
    if cfg.init:  # weights only: the run's optimiser, schedule and epochs start afresh
        restore(read_checkpoint(cfg.init), disp_net, pose_net, None, cfg.init)
    if cfg.bn_affine_only:
        train_only_batch_norm_affine(disp_net, pose_net)
    if cfg.depth_lr_scale == 0 or cfg.bn_stats_only:
        disp_net.requires_grad_(False)
    if cfg.bn_stats_only:
        pose_net.requires_grad_(False)
        restart_batch_norm_statistics(disp_net, pose_net)
    disp_net, pose_net = disp_net.to(cfg.device), pose_net.to(cfg.device)
    if cfg.channels_last:
        disp_net = disp_net.to(memory_format=torch.channels_last)
        pose_net = pose_net.to(memory_format=torch.channels_last)
    return disp_net, pose_net


def build_optimizer(disp_net: DispNet, pose_net: PoseNet, cfg: TrainConfig) -> torch.optim.Adam:
    """Adam over both networks; the fused implementation (one kernel over all parameters:
    measured 67 -> 21 ms per step on a 2-core CPU for the two ResNet-18 networks). With
    cfg.depth_lr_scale != 1 the depth network is a second parameter group whose `lr_scale`
    `set_learning_rate` applies (one group otherwise, as the checkpoints before it)."""
    if cfg.depth_lr_scale == 1:
        return torch.optim.Adam(list(disp_net.parameters()) + list(pose_net.parameters()), lr=cfg.lr, fused=True)
    groups = [{"params": list(disp_net.parameters()), "lr": cfg.lr * cfg.depth_lr_scale,
               "lr_scale": cfg.depth_lr_scale},
              {"params": list(pose_net.parameters()), "lr": cfg.lr, "lr_scale": 1.0}]
    return torch.optim.Adam(groups, lr=cfg.lr, fused=True)


def train_epoch(disp_net: DispNet, pose_net: PoseNet, loader: DataLoader, optimizer: torch.optim.Optimizer,
                cfg: TrainConfig, epoch: int, progress: bool = True, forward: Callable | None = None,
                world: World = SINGLE_PROCESS) -> dict[str, float]:
    """One epoch; the learning rate of each step follows `learning_rate` over all cfg.epochs.

    `forward(batch)` gives the loss dict (default: `snippet_losses` of the two networks; the DDP
    module in distributed training). With several processes the logged losses are the means over
    ranks (the one-process batch's values), reduced every step so that every rank sees a
    non-finite loss and stops together."""
    disp_net.train()
    pose_net.train()
    if cfg.freeze_bn_stats:
        freeze_batch_norm_statistics(disp_net, pose_net)
    forward = forward or (lambda b: snippet_losses(disp_net, pose_net, b, cfg))
    if cfg.bn_stats_only:  # forward passes only: the batch-norm statistics follow the data
        forward = torch.no_grad()(forward)
    sums: dict[str, float] = {}
    n_batches, n_images, start = 0, 0, time.perf_counter()
    total_steps = steps_per_epoch(len(loader), cfg)
    first_step, run_steps = epoch * total_steps, cfg.epochs * total_steps
    bar = progress_bar(loader, total=total_steps, desc=f"epoch {epoch}", unit="batch",
                       enabled=progress and world.is_main, leave=False)
    for step, batch in enumerate(bar):
        if step >= total_steps:
            break
        losses = forward(batch)
        logged = losses
        if world.distributed:  # mean over ranks: the global batch's values, identical everywhere
            mean = world.sum(torch.stack([v.detach() for v in losses.values()])) / world.size
            logged = dict(zip(losses, mean.unbind(), strict=True))
        check_finite(logged, epoch, step)
        if not cfg.bn_stats_only:
            set_learning_rate(optimizer, learning_rate(first_step + step, run_steps, cfg))
            optimizer.zero_grad(set_to_none=True)
            losses["total"].backward()
            optimizer.step()
        for k, v in logged.items():
            sums[k] = sums.get(k, 0.0) + v.item()
        n_batches += 1
        n_images += batch["tgt"].shape[0] * world.size
        bar.set_postfix(loss=f"{logged['total'].item():.4f}", img_s=f"{n_images / (time.perf_counter() - start):.1f}")
    metrics = {f"train/{k}": v / max(n_batches, 1) for k, v in sums.items()}
    metrics["train/images_per_s"] = n_images / max(time.perf_counter() - start, 1e-9)
    metrics["train/lr"] = learning_rate(first_step + max(n_batches - 1, 0), run_steps, cfg)
    return metrics


def _loaders(cfg: TrainConfig) -> tuple[SnippetDataset, SnippetDataset, tuple[int, int]]:
    """Training (augmented) and validation snippet datasets of cfg.data and the network input size (H, W)."""
    sequences = find_sequences(cfg.data)
    cam = sequences[0].camera
    size = cfg.size or tuple(32 * (v // 32) for v in (cam.height, cam.width))
    if not all(MIN_SIZE <= v <= MAX_SIZE for v in size):
        raise ConfigError(f"the frames of {sequences[0].name} are {cam.width}x{cam.height}: rounded down to multiples "
                          f"of 32 that is {size[1]}x{size[0]}, outside {MIN_SIZE}..{MAX_SIZE}; give --size H W "
                          f"(multiples of 32 in {MIN_SIZE}..{MAX_SIZE})")
    train_seqs, train_ranges, val_seqs, val_ranges = split_train_val(sequences, cfg.val_fraction, 2 * cfg.skip + 1)
    sup = cfg.supervised
    train_set = SnippetDataset(train_seqs, size, cfg.skip, augment=True, seed=cfg.seed, frame_ranges=train_ranges,
                               with_depth=sup, with_poses=sup)
    with_depth = sup or all(s.depths is not None for s in val_seqs)
    with_poses = sup or all(s.poses_csv is not None for s in val_seqs)
    val_set = SnippetDataset(val_seqs, size, cfg.skip, augment=False, with_depth=with_depth, frame_ranges=val_ranges,
                             with_poses=with_poses)
    if cfg.batch_size > len(train_set):
        raise ConfigError(f"--batch-size {cfg.batch_size} is larger than the {len(train_set)} training snippets of "
                          f"--data: give at most {len(train_set)}, or more frames")
    return train_set, val_set, size


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True, keep: str = "both") -> dict:
    """Train per `cfg`; checkpoints `last.pt` every epoch (and `best.pt` by validation loss)
    in cfg.out, with config.json and TensorBoard scalars. Returns the last epoch's metrics.

    The run folder is checked first (learn's output guard: not inside the data, a sequence or
    another run) and locked for the duration (learn.outdir.RunLock: a second training into it is
    refused, naming the first one's pid). A run folder this call created is removed again when
    it fails or is stopped before its first checkpoint (nothing to resume). `keep`: the
    checkpoints left when the run ends: "both", "last" (no best.pt) or "best" (last.pt, written
    every epoch for --resume after an interruption, is removed once every epoch has run).

    When the depth network collapses (validation disparity spread below COLLAPSED_DISP_SPREAD)
    the run starts again from epoch 0 with a new initialisation, at most cfg.collapse_restarts
    times; metrics["restart"] counts the restarts (metrics.jsonl keeps every attempt's epochs).

    Under torchrun (WORLD_SIZE > 1) every process runs this: cfg.batch_size is the global
    batch, split over the processes; rank 0 alone writes files (config.json records world_size)
    and shows progress (learn.ddp)."""
    if keep not in KEEP:
        raise ConfigError(f"unknown --keep {keep!r}; allowed: {', '.join(KEEP)}")
    world = world_from_env()
    device = rank_device(world, cfg.device)
    local_batch_size(cfg, world)
    with joined(world, device):
        metrics = _train_in_run_folder(cfg, dataclasses.replace(cfg, device=device), resume, progress, world, keep)
        world.barrier()  # every rank returns once rank 0 has written the last epoch
    return metrics


def check_run_folder(cfg: TrainConfig) -> Path:
    """The run folder cfg.out, resolved, after the output guard (synth.sequence.guard: not the
    data, nor inside it, a sequence or another run; it may be a run, for --resume) and the check
    that it is a folder if it exists; a ConfigError (one line) otherwise."""
    out = check_output(cfg.out, inputs=[*cfg.data, *cfg.anchor_data], may_be=("run",))
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {cfg.out}: exists and is not a folder")
    return out


def _train_in_run_folder(cfg: TrainConfig, run_cfg: TrainConfig, resume: bool, progress: bool, world: World,
                         keep: str) -> dict:
    """`_train` with the run folder checked, locked (by rank 0, unless the launcher of a
    multi-process run holds the lock: RUN_LOCK_ENV) and removed again when this call created
    it and no checkpoint was written."""
    if world.distributed and (option := one_process_option(cfg)):
        raise ConfigError(f"{option} runs in one process for now; leave out --nproc / torchrun")
    if world.is_main and not os.environ.get(RUN_LOCK_ENV):
        check_run_unlocked(cfg.out)  # at once: RunLock below takes it, or waits a second and says the same
    models = build_models(run_cfg)  # first: a bad --init is reported before the data is read
    out = check_run_folder(cfg)
    created = missing_folders(out) if world.is_main else []
    held = not world.is_main or os.environ.get(RUN_LOCK_ENV) == str(out)
    with held_run_lock(out, held):
        try:
            return _train(cfg, run_cfg, resume, progress, world, out, keep, models)
        except BaseException:
            remove_unfinished_run(out, created)
            raise


def _resume_hint(out: Path) -> str:
    if (out / "last.pt").is_file():
        return f"{out / 'last.pt'} is whole (the last finished epoch): free some space, then `learn train --resume`"
    return "no epoch was kept: free some space, then train again"


def _train(cfg: TrainConfig, run_cfg: TrainConfig, resume: bool, progress: bool, world: World, out: Path,
           keep: str, models: tuple[DispNet, PoseNet]) -> dict:
    """`train` in one process of `world` into the (checked, locked) run folder `out`, starting
    from `models` (build_models(run_cfg)); run_cfg is cfg on this rank's device (cfg is what
    config.json and the checkpoints record)."""
    from torch.utils.tensorboard import SummaryWriter

    disp_net, pose_net = models
    prior_net = pose_prior_net(cfg, pose_net)
    optimizer = build_optimizer(disp_net, pose_net, cfg)
    start_epoch, best, restart = 0, math.inf, 0
    if resume:
        if not (out / "last.pt").exists():
            why = (" (the run kept only best.pt: it was trained with --keep best)" if (out / "best.pt").exists()
                   else " (train without --resume to start a run)")
            raise ConfigError(f"cannot --resume {cfg.out}: no last.pt in it{why}")
        ckpt = read_checkpoint(out / "last.pt")
        # The settings first: another variant's networks would not take the weights, and the
        # message should name the setting, not the state-dict keys.
        check_resumable(checkpoint_config(ckpt, out / "last.pt"), cfg, ckpt["epoch"] + 1, Path(cfg.out))
        restore(ckpt, disp_net, pose_net, optimizer, out / "last.pt")
        if prior_net is not None and "rotation_prior_net" in ckpt:  # the prior as the run began, whatever
            prior_net.load_state_dict(ckpt["rotation_prior_net"])  # the --init file holds now
        start_epoch, best = ckpt["epoch"] + 1, ckpt["metrics"].get("best_val", math.inf)
        restart = int(ckpt["metrics"].get("restart", 0))
    elif (out / "last.pt").exists() or folder_kind(out) == "run":
        raise RunExistsError(f"{cfg.out} already holds a run; use --resume or another --out")
    train_set, val_set, size = _loaders(cfg)
    anchor_set = anchor_dataset(cfg, size)
    writer = None
    if world.is_main:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out {cfg.out}: cannot write there ({exc.strerror or exc})") from None
        _write_run_file(out / "config.json", json.dumps(run_record(cfg, size, world), indent=2) + "\n", out)
        writer = SummaryWriter(str(out / "tensorboard"))
    forward = _step_losses(disp_net, pose_net, run_cfg, world, prior_net)
    val_batches = val_loader(val_set, cfg, world)
    metrics: dict = {}
    try:
        while True:
            seed = restart_seed(cfg.seed, restart)
            for epoch in range(start_epoch, cfg.epochs):
                metrics = _train_and_validate(disp_net, pose_net, optimizer, train_set, val_batches, run_cfg, epoch,
                                              seed, writer, restart * cfg.epochs + epoch, progress, forward, world,
                                              anchor_set, prior_net)
                # Model selection: the photometric validation loss (no ground truth needed), or
                # the supervised variant's total loss.
                selection = metrics["val/total" if cfg.supervised else "val/photo"]
                best = min(best, selection)
                metrics["best_val"], metrics["restart"] = best, restart
                if world.is_main:
                    unit = SUPERVISED_UNIT_M if cfg.supervised else None  # self-supervised: unknown scale
                    save_checkpoint(out / "last.pt", disp_net, pose_net, optimizer, epoch, cfg.to_dict(), metrics, unit,
                                    prior_net, hint=_resume_hint(out))
                    if selection <= best and keep != "last":  # weights only: no optimiser state, no prior
                        save_checkpoint(out / "best.pt", disp_net, pose_net, None, epoch, cfg.to_dict(), metrics,
                                        unit, hint=_resume_hint(out))
                    line = json.dumps(dict(epoch=epoch, **metrics)) + "\n"
                    _write_run_file(out / "metrics.jsonl", line, out, append=True)
                    if progress:
                        tqdm.write(f"epoch {epoch}: " + ", ".join(f"{k}={v:.4f}" for k, v in sorted(metrics.items())))
                if (message := collapse_warning(metrics, epoch)) is None:
                    continue
                if restart < cfg.collapse_restarts and not cfg.bn_stats_only:  # no weight is trained to restart
                    if world.is_main:
                        warnings.warn(f"{message}; starting again from epoch 0 with seed "
                                      f"{restart_seed(cfg.seed, restart + 1)} (restart {restart + 1} of at most "
                                      f"{cfg.collapse_restarts})", RuntimeWarning, stacklevel=2)
                    break
                if world.is_main:
                    warnings.warn(f"{message} ({restart} restart(s) done, collapse_restarts={cfg.collapse_restarts}): "
                                  "retrain with another seed, a lower learning rate, a warm-up or pretrained encoder "
                                  "weights", RuntimeWarning, stacklevel=2)
            else:  # every epoch ran: done
                break
            restart += 1
            disp_net, pose_net = build_models(run_cfg, restart_seed(cfg.seed, restart))
            prior_net = pose_prior_net(cfg, pose_net)
            optimizer = build_optimizer(disp_net, pose_net, cfg)
            forward = _step_losses(disp_net, pose_net, run_cfg, world, prior_net)
            start_epoch, best = 0, math.inf
    finally:
        if writer is not None:
            writer.close()
    if world.is_main and keep != "both":  # the run is done: only the checkpoint asked for stays
        (out / ("best.pt" if keep == "last" else "last.pt")).unlink(missing_ok=True)
    return metrics


def run_record(cfg: TrainConfig, size: tuple[int, int], world: World) -> dict:
    """config.json of a run: cfg's settings, the network input size and, for a multi-process
    run, its process count world_size (absent: one process; learn.experiment.cache reads the
    file back as a TrainConfig after dropping resolved_size, and its runs are one-process)."""
    record = dict(cfg.to_dict(), resolved_size=list(size))
    if world.distributed:
        record["world_size"] = world.size
    return record


def _write_run_file(path: Path, text: str, out: Path, append: bool = False) -> None:
    """Write (or append) `text` to a file of the run folder `out`; a full disk: one line."""
    try:
        with open(path, "a" if append else "w") as f:
            f.write(text)
    except OSError as exc:
        raise write_error(path, exc, _resume_hint(out)) from None


def _step_losses(disp_net: DispNet, pose_net: PoseNet, cfg: TrainConfig, world: World,
                 prior_net: PoseNet | None = None) -> Callable | None:
    """The loss function of one training batch: DDP's for several processes, the anchored
    losses with cfg.anchor_data, snippet_losses with the pose priors' `prior_net`, else
    None (train_epoch's default, snippet_losses)."""
    if cfg.anchor_data:
        anchor_cfg = anchor_objective(cfg)
        return lambda batch: anchored_losses(disp_net, pose_net, batch, cfg, anchor_cfg, prior_net)
    if prior_net is not None:
        return lambda batch: snippet_losses(disp_net, pose_net, batch, cfg, prior_net=prior_net)
    return distributed_forward(disp_net, pose_net, cfg, world)


def _train_and_validate(disp_net: DispNet, pose_net: PoseNet, optimizer: torch.optim.Optimizer,
                        train_set: SnippetDataset, val_batches: DataLoader, cfg: TrainConfig, epoch: int, seed: int,
                        writer, log_step: int, progress: bool, forward: Callable | None, world: World,
                        anchor_set: SnippetDataset | None = None, prior_net: PoseNet | None = None) -> dict:
    """One training epoch (batch order and augmentation noise from `seed` and the epoch; each
    batch with an anchor batch when `anchor_set` is given) and validation; logs the scalars and
    a few depth maps to TensorBoard at `log_step` (attempts after a restart follow the earlier
    ones; `writer` None: not this rank). Returns the metrics."""
    train_set.set_epoch(epoch)
    loader = train_loader(train_set, cfg, world, seed, epoch)
    if anchor_set is not None:
        loader = AnchoredBatches(loader, anchor_set, cfg, world, seed, epoch)
    torch.manual_seed(seed * BATCH_ORDER_SEED_STEP + epoch)
    metrics = train_epoch(disp_net, pose_net, loader, optimizer, cfg, epoch, progress, forward, world)
    val_metrics, sample = validate(disp_net, pose_net, val_batches, cfg, world, prior_net)
    metrics.update(val_metrics)
    if writer is not None:
        for k, v in metrics.items():
            writer.add_scalar(k, v, log_step)
        if sample:
            writer.add_images("val/image", sample["image"], log_step)
            d = sample["depth"]
            writer.add_images("val/depth", d / d.amax((1, 2, 3), keepdim=True), log_step)
    return metrics
