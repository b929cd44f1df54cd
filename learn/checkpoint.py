"""Checkpoints: weights, optimizer, epoch, config; written atomically, loaded with
weights_only=True and strict keys (a missing or unexpected key is an error).

A missing, unreadable or foreign checkpoint is a user error (CheckpointError, a DataError).
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import torch
from torch import nn

from synth.errors import DataError

REQUIRED_KEYS = ("disp_net", "pose_net", "epoch", "config")


class CheckpointError(DataError, RuntimeError):
    """A checkpoint file is missing, unreadable, or does not fit the networks."""


def save_checkpoint(path: str | Path, disp_net: nn.Module, pose_net: nn.Module, optimizer, epoch: int,
                    config: dict, metrics: dict) -> None:
    """Write {disp_net, pose_net, optimizer (or {}), epoch, config, metrics} to `path` atomically."""
    path = Path(path)
    tmp = path.with_name(f".tmp-{path.name}")
    torch.save({
        "disp_net": disp_net.state_dict(), "pose_net": pose_net.state_dict(),
        "optimizer": optimizer.state_dict() if optimizer is not None else {},
        "epoch": epoch, "config": config, "metrics": metrics,
    }, tmp)
    os.replace(tmp, path)


def read_torch_file(path: str | Path, what: str, error: type[DataError] = DataError) -> object:
    """torch.load(path) on the CPU with weights_only=True; a missing or unreadable file
    raises `error` ("<what> not found: path", "path: not a readable <what> (reason)")."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{what} not found: {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, EOFError, RuntimeError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise error(f"{path}: not a readable {what} ({reason})") from exc


def read_checkpoint(path: str | Path) -> dict:
    """The checkpoint dict of `path` (on the CPU), checked to hold REQUIRED_KEYS."""
    ckpt = read_torch_file(path, "checkpoint", CheckpointError)
    for key in REQUIRED_KEYS:
        if not isinstance(ckpt, dict) or key not in ckpt:
            raise CheckpointError(f"{path}: not a learn checkpoint (no {key!r})")
    return ckpt


def restore(ckpt: dict, disp_net: nn.Module, pose_net: nn.Module, optimizer=None, path: str | Path = "") -> None:
    """Load a checkpoint dict's weights (strict) and optimizer state (when both exist)."""
    try:
        disp_net.load_state_dict(ckpt["disp_net"], strict=True)
        pose_net.load_state_dict(ckpt["pose_net"], strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: the weights do not fit the networks: {exc}") from exc
    if optimizer is not None and ckpt.get("optimizer"):
        optimizer.load_state_dict(ckpt["optimizer"])


def load_checkpoint(path: str | Path, disp_net: nn.Module, pose_net: nn.Module, optimizer=None) -> dict:
    """Load weights (strict) and optimizer state; returns the checkpoint dict."""
    ckpt = read_checkpoint(path)
    restore(ckpt, disp_net, pose_net, optimizer, path)
    return ckpt
