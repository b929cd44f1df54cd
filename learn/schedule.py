"""Learning-rate schedule: a linear warm-up, then constant or cosine decay to 0."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from learn.config import TrainConfig

LR_SCHEDULES = ("constant", "cosine")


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
    """Optimiser steps in one epoch of a loader with n_batches batches (cfg.max_steps_per_epoch caps it)."""
    return min(n_batches, cfg.max_steps_per_epoch or n_batches)


def set_learning_rate(optimizer, lr: float) -> None:
    """Set the learning rate of every parameter group of `optimizer`: lr times the group's
    `lr_scale` (1 where it has none)."""
    for group in optimizer.param_groups:
        group["lr"] = lr * group.get("lr_scale", 1.0)
