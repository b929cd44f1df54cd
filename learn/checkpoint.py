"""Checkpoints: weights, optimizer, epoch, config; written atomically, loaded with
weights_only=True and strict keys (a missing or unexpected key is an error)."""

from __future__ import annotations

import os
from pathlib import Path

import torch
from torch import nn


def save_checkpoint(path: str | Path, disp_net: nn.Module, pose_net: nn.Module, optimizer, epoch: int,
                    config: dict, metrics: dict) -> None:
    path = Path(path)
    tmp = path.with_name(f".tmp-{path.name}")
    torch.save({
        "disp_net": disp_net.state_dict(), "pose_net": pose_net.state_dict(),
        "optimizer": optimizer.state_dict() if optimizer is not None else {},
        "epoch": epoch, "config": config, "metrics": metrics,
    }, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str | Path, disp_net: nn.Module, pose_net: nn.Module, optimizer=None) -> dict:
    """Load weights (strict) and optimizer state; returns the checkpoint dict."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    for key in ("disp_net", "pose_net", "epoch", "config"):
        if key not in ckpt:
            raise ValueError(f"{path}: not a learn checkpoint (no {key!r})")
    disp_net.load_state_dict(ckpt["disp_net"], strict=True)
    pose_net.load_state_dict(ckpt["pose_net"], strict=True)
    if optimizer is not None and ckpt.get("optimizer"):
        optimizer.load_state_dict(ckpt["optimizer"])
    return ckpt
