"""Checkpoints: weights, optimizer, epoch, config; written atomically, loaded with
weights_only=True and strict keys (a missing or unexpected key is an error).

A missing, unreadable or foreign checkpoint is a user error (CheckpointError, a DataError) with
a one-line message: "<path>: not a checkpoint of this project (...)" for a file torch cannot read
(text, truncated, another program's file) and "<path>: refused unsafe content (...)" for a pickle
that holds anything but tensors and plain containers (weights_only refuses it: nothing of it runs).
`check_resumable` says which settings of a resumed run differ from its checkpoint's.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import torch
from torch import nn

from synth.errors import ConfigError, DataError

if TYPE_CHECKING:
    from learn.config import TrainConfig

REQUIRED_KEYS = ("disp_net", "pose_net", "epoch", "config")
NOT_OURS = "not a checkpoint of this project"


class CheckpointError(DataError, RuntimeError):
    """A checkpoint file is missing, unreadable, or does not fit the networks."""


def save_checkpoint(path: str | Path, disp_net: nn.Module, pose_net: nn.Module, optimizer, epoch: int,
                    config: dict, metrics: dict, length_unit_m: float | None = None,
                    prior_net: nn.Module | None = None, hint: str = "") -> None:
    """Write {disp_net, pose_net, optimizer (or {}), epoch, config, metrics} to `path` atomically,
    `length_unit_m` (metres per unit of the networks' lengths) where the lengths are metric, and
    the pose priors' frozen network as "rotation_prior_net" (the key of the first prior) where the run has one.

    Written to .tmp-<name> beside it, then renamed over `path`: a failed write (a full disk, or
    any other OSError) removes the temporary file, leaves `path` as it was and raises
    learn.outdir.OutputWriteError (one line naming the file and the cause, then `hint`)."""
    from learn.outdir import write_error

    path = Path(path)
    tmp = path.with_name(f".tmp-{path.name}")
    state = {
        "disp_net": disp_net.state_dict(), "pose_net": pose_net.state_dict(),
        "optimizer": optimizer.state_dict() if optimizer is not None else {},
        "epoch": epoch, "config": config, "metrics": metrics,
        **({"length_unit_m": float(length_unit_m)} if length_unit_m is not None else {}),
        **({"rotation_prior_net": prior_net.state_dict()} if prior_net is not None else {}),
    }
    try:
        # A Python file object: torch then reports a failed write as the OSError it is (ENOSPC...),
        # where with a path its zip writer raises "RuntimeError: unexpected pos".
        with open(tmp, "wb") as f:
            torch.save(state, f)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise write_error(path, exc, hint) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise


def _first_line(exc: BaseException, limit: int = 160) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[:limit - 3] + "..."


def read_torch_file(path: str | Path, what: str, error: type[DataError] = DataError,
                    foreign: str | None = None) -> object:
    """torch.load(path) on the CPU with weights_only=True. A missing file raises `error`
    ("<what> not found: path"); a pickle with anything but tensors and plain containers
    "path: refused unsafe content (...)"; any other unreadable file "path: <foreign> (...)",
    foreign defaulting to "not a readable <what>"."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{what} not found: {path}")
    foreign = foreign or f"not a readable {what}"
    try:
        with warnings.catch_warnings():  # e.g. "Detected pickle protocol 4": a second stderr line
            warnings.simplefilter("ignore")
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        # The weights-only unpickler names the global a pickle asks for (code it would run).
        if found := re.search(r"GLOBAL (\S+)", str(exc)):
            raise error(f"{path}: refused unsafe content (it asks for the Python object {found.group(1)[:80]}; "
                        "torch.load(weights_only=True) ran nothing)") from exc
        raise error(f"{path}: {foreign} (torch's safe loader cannot read it)") from exc
    except Exception as exc:  # torch.load raises KeyError, RuntimeError, EOFError, ... for foreign bytes
        if isinstance(exc, EOFError):
            reason = "empty or cut short"
        elif "zip archive" in str(exc):
            reason = "a damaged or truncated zip archive"
        else:
            reason = f"torch cannot read it: {type(exc).__name__} {_first_line(exc, 60)}"
        raise error(f"{path}: {foreign} ({reason})") from exc


def read_checkpoint(path: str | Path) -> dict:
    """The checkpoint dict of `path` (on the CPU), checked to hold REQUIRED_KEYS."""
    ckpt = read_torch_file(path, "checkpoint", CheckpointError, foreign=NOT_OURS)
    for key in REQUIRED_KEYS:
        if not isinstance(ckpt, dict) or key not in ckpt:
            raise CheckpointError(f"{path}: {NOT_OURS} (no {key!r})")
    if not isinstance(ckpt["config"], dict) or not isinstance(ckpt["epoch"], int):
        raise CheckpointError(f"{path}: {NOT_OURS} (malformed 'config' or 'epoch')")
    return ckpt


def checkpoint_config(ckpt: dict, path: str | Path):
    """The TrainConfig stored in a checkpoint dict (a CheckpointError when it is not one)."""
    from learn.config import TrainConfig

    try:
        return TrainConfig.from_dict(ckpt["config"])
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: {NOT_OURS} (its training settings: {_first_line(exc)})") from exc


def restore(ckpt: dict, disp_net: nn.Module, pose_net: nn.Module, optimizer=None, path: str | Path = "") -> None:
    """Load a checkpoint dict's weights (strict) and optimizer state (when both exist)."""
    try:
        disp_net.load_state_dict(ckpt["disp_net"], strict=True)
        pose_net.load_state_dict(ckpt["pose_net"], strict=True)
    except (RuntimeError, TypeError, AttributeError, KeyError) as exc:
        raise CheckpointError(f"{path}: the weights do not fit the networks: {_first_line(exc, 300)}") from exc
    if optimizer is not None and ckpt.get("optimizer"):
        optimizer.load_state_dict(ckpt["optimizer"])


def load_checkpoint(path: str | Path, disp_net: nn.Module, pose_net: nn.Module, optimizer=None) -> dict:
    """Load weights (strict) and optimizer state; returns the checkpoint dict."""
    ckpt = read_checkpoint(path)
    restore(ckpt, disp_net, pose_net, optimizer, path)
    return ckpt


def _short(value: object, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def check_resumable(stored: TrainConfig, cfg: TrainConfig, epochs_done: int, out: Path) -> None:
    """ConfigError naming every setting of `cfg` that differs from the run's `stored` one.

    The run folder may differ (a run can be moved) and the data folders may be spelled differently
    (compared as resolved paths).
    `epochs` may differ when the learning rate does not depend on it (--lr-schedule constant):
    a finished run continues for more epochs exactly as if it had been started with them."""
    a, b = stored.to_dict(), cfg.to_dict()
    a["out"] = b["out"]
    for key in ("data", "anchor_data"):
        a[key], b[key] = [str(Path(p).resolve()) for p in a[key]], [str(Path(p).resolve()) for p in b[key]]
    differing = [k for k in b if a.get(k) != b[k]]
    if differing == ["epochs"] and cfg.lr_schedule == "constant":
        if cfg.epochs < epochs_done:
            raise ConfigError(f"cannot --resume {out} with --epochs {cfg.epochs}: it has already trained "
                              f"{epochs_done} epochs")
        return
    if differing:
        changes = ", ".join(f"{k} {_short(getattr(stored, k))} -> {_short(getattr(cfg, k))}" for k in differing)
        why = ""
        if "epochs" in differing and cfg.lr_schedule != "constant":
            why = (f" (the {cfg.lr_schedule} learning-rate schedule spans all epochs, so more epochs make another "
                   "run; only --lr-schedule constant continues for more epochs)")
        raise ConfigError(f"cannot --resume {out}: it was trained with other settings: {changes}{why}; "
                          "pass the run's settings (its config.json) or use another --out")
