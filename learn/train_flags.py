"""The `learn train` flags, generated from TrainConfig's fields (`TRAIN_FLAGS`), so that every
training default lives in TrainConfig only, and the TrainConfig of parsed arguments."""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from typing import Any

from learn.config import (
    ATTENTION_IMPLS,
    BRIGHTNESS_OVERRIDES,
    LOSS_IMAGES,
    MAX_SIZE,
    MIN_SIZE,
    VARIANTS,
    SettingError,
    TrainConfig,
)
from learn.schedule import LR_SCHEDULES
from synth.errors import ConfigError

# TrainConfig field -> (flag, extra argparse options); type, nargs and default come from the
# field. Fields not listed here have no flag (the loss weights, val_fraction).
TRAIN_FLAGS: dict[str, tuple[str, dict[str, Any]]] = {
    "data": ("--data", dict(action="append", required=True, metavar="DIR",
                            help="a sequence folder or a folder of sequences (repeatable)")),
    "out": ("--out", dict(help="run folder (checkpoints, config.json, TensorBoard)")),
    "variant": ("--variant", dict(choices=list(VARIANTS), help="model and loss: endosfm (the paper), an ablation "
                                  "(no-attention, no-brightness, sc-sfmlearner), a baseline (sfmlearner, monodepth2), "
                                  "or supervised (trained on the ground truth)")),
    "attention_impl": ("--attention", dict(choices=list(ATTENTION_IMPLS), help="ESAB form")),
    "brightness": ("--brightness", dict(choices=list(BRIGHTNESS_OVERRIDES), help="override the brightness mode "
                                                                                "(default: the variant's)")),
    "loss_images": ("--loss-images", dict(choices=list(LOSS_IMAGES), help="images the photometric and smoothness "
                                          "losses compare: normalised ((x - 0.45) / 0.225, out-of-frame pixels 0; "
                                          "the public code's scale) or unit ([0, 1])")),
    "epochs": ("--epochs", dict(help="training epochs (with --resume and --lr-schedule constant: may be raised to "
                                     "continue a finished run)")),
    "batch_size": ("--batch-size", dict(help="snippets per optimiser step")),
    "lr": ("--lr", dict(help="peak learning rate (Adam)")),
    "depth_lr_scale": ("--depth-lr-scale", dict(help="the depth network's learning rate as a fraction of --lr, "
                                                     "0-1 (0: its weights stay as they start, e.g. from --init)")),
    "bn_affine_only": ("--bn-affine-only", dict(help="train only the batch-norm layers' affine weights and biases "
                                                    "(TENT), e.g. from --init on a new domain")),
    "freeze_bn_stats": ("--freeze-bn-stats", dict(help="both networks' batch-norm layers normalise with, and keep, "
                                                      "their stored statistics while training (with --init or "
                                                      "--pretrained)")),
    "channels_last": ("--channels-last", dict(help="networks and images in channels_last memory format (for "
                                                  "GPUs; same losses to float rounding)")),
    "bn_stats_only": ("--bn-stats-only", dict(help="train no weight: re-estimate both networks' batch-norm "
                                                  "statistics on --data (AdaBN), e.g. from --init on a new domain")),
    "lr_schedule": ("--lr-schedule", dict(choices=list(LR_SCHEDULES),
                                          help="after the warm-up: constant, or cosine decay to 0 at the last step")),
    "warmup_steps": ("--warmup-steps", dict(help="linear learning-rate warm-up steps")),
    "size": ("--size", dict(metavar=("H", "W"), help=f"training size, multiples of 32 in {MIN_SIZE}..{MAX_SIZE} "
                                            "(default: the frames' size rounded down to multiples of 32)")),
    "skip": ("--skip", dict(help="frame step inside a snippet")),
    "seed": ("--seed", dict(help="seed of the initialisation, batch order and augmentation (runs repeat exactly)")),
    "device": ("--device", dict(help="torch device: cpu, cuda, cuda:1, mps")),
    "max_steps_per_epoch": ("--steps-per-epoch", dict(help="cap on batches per epoch, for short runs (default: all)")),
    "collapse_restarts": ("--collapse-restarts", dict(
        metavar="N", help="start again with a new initialisation when the depth network collapses, at most N times")),
    "num_workers": ("--workers", dict(help="data-loader processes (0: load in the training process)")),
    "init": ("--init", dict(metavar="PT", help="start from the weights of a learn checkpoint (last.pt or best.pt of "
                                               "any variant with the same networks, e.g. a supervised run; strict "
                                               "keys; not its optimiser or epoch)")),
    "anchor_data": ("--anchor-data", dict(action="append", metavar="DIR",
                                          help="sequences with ground truth (e.g. the synthetic source) whose "
                                               "supervised loss each self-supervised step adds (repeatable)")),
    "anchor_weight": ("--anchor-weight", dict(help="weight of that supervised anchor loss")),
    "rotation_prior_weight": ("--rotation-prior-weight", dict(
        help="weight of the L1 distance (radians) of the pose network's rotations from those of a frozen copy of "
             "the --init network (0: none; Endo-SfMLearner variants)")),
    "translation_length_prior_weight": ("--translation-length-prior-weight", dict(
        help="weight of the squared log ratio of the pose network's translation lengths to those of a frozen copy "
             "of the --init network (directions free; 0: none; Endo-SfMLearner variants)")),
    "translation_direction_prior_weight": ("--translation-direction-prior-weight", dict(
        help="weight of 1 - the cosine of the angle between the pose network's translations and those of a frozen "
             "copy of the --init network (lengths free; 0: none; Endo-SfMLearner variants)")),
    "pretrained": ("--pretrained", dict(metavar="PATH", help="torchvision ResNet-18 ImageNet state dict file for both "
                                                                 "encoders (default: random initialisation)")),
}


def _field_options(f: dataclasses.Field, hint: Any) -> dict[str, Any]:
    """argparse type / nargs / default of a TrainConfig field (Optional unwrapped)."""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = next(a for a in args if a is not type(None))
        args = typing.get_args(hint)
    origin = typing.get_origin(hint)
    if origin is list:  # appended values; no default list for argparse to append to
        return {"type": args[0]}
    if hint is bool:  # a switch
        return {"action": "store_true", "default": f.default}
    options: dict[str, Any] = {"default": f.default}
    if origin is tuple:
        options.update(type=args[0], nargs=len(args))
    else:
        options["type"] = hint
    return options


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """The `train` flags of the TrainConfig fields in TRAIN_FLAGS, in that order."""
    hints = typing.get_type_hints(TrainConfig)
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    for name, (flag, extra) in TRAIN_FLAGS.items():
        if "choices" not in extra and hints[name] is not bool:  # the flag's own name, not the field's, in --help
            extra = {"metavar": flag.lstrip("-").replace("-", "_").upper(), **extra}
        parser.add_argument(flag, dest=name, **_field_options(fields[name], hints[name]), **extra)


def train_config(args: argparse.Namespace) -> TrainConfig:
    """The TrainConfig of parsed `train` arguments (--no-attention turns endosfm into no-attention)."""
    kw = {name: getattr(args, name) for name in TRAIN_FLAGS}
    if args.no_attention and kw["variant"] == "endosfm":
        kw["variant"] = "no-attention"
    if kw["size"] is not None:
        kw["size"] = tuple(kw["size"])
    kw["anchor_data"] = kw["anchor_data"] or []
    try:
        return TrainConfig(**kw)
    except SettingError as exc:  # named by its flag here, not by the field
        if exc.setting in TRAIN_FLAGS:
            raise ConfigError(f"{TRAIN_FLAGS[exc.setting][0]} {exc.problem}") from None
        raise
