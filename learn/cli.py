"""`learn` command line: a thin parser over learn.train, learn.infer, learn.evaluate and
learn.experiment. The `train` flags are generated from TrainConfig's fields (`TRAIN_FLAGS`),
so every training default lives in TrainConfig only. User mistakes (synth.errors.UserError)
print one line and exit 2; anything else is a bug and propagates."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import types
import typing
from typing import Any

from learn.config import ATTENTION_IMPLS, BRIGHTNESS_OVERRIDES, VARIANTS, TrainConfig
from learn.schedule import LR_SCHEDULES
from synth.errors import UserError

# TrainConfig field -> (flag, extra argparse options); type, nargs and default come from the
# field. Fields not listed here have no flag (the loss weights, val_fraction).
TRAIN_FLAGS: dict[str, tuple[str, dict[str, Any]]] = {
    "data": ("--data", dict(action="append", required=True, metavar="DIR",
                            help="a sequence folder or a folder of sequences (repeatable)")),
    "out": ("--out", dict(help="run folder (checkpoints, config.json, TensorBoard)")),
    "variant": ("--variant", dict(choices=list(VARIANTS))),
    "attention_impl": ("--attention", dict(choices=list(ATTENTION_IMPLS), help="ESAB form")),
    "brightness": ("--brightness", dict(choices=list(BRIGHTNESS_OVERRIDES), help="override the brightness mode")),
    "epochs": ("--epochs", {}),
    "batch_size": ("--batch-size", {}),
    "lr": ("--lr", dict(help="peak learning rate (Adam)")),
    "lr_schedule": ("--lr-schedule", dict(choices=list(LR_SCHEDULES),
                                          help="after the warm-up: constant, or cosine decay to 0 at the last step")),
    "warmup_steps": ("--warmup-steps", dict(help="linear learning-rate warm-up steps")),
    "size": ("--size", dict(metavar=("H", "W"), help="training size (multiples of 32)")),
    "skip": ("--skip", dict(help="frame step inside a snippet")),
    "seed": ("--seed", {}),
    "device": ("--device", {}),
    "max_steps_per_epoch": ("--steps-per-epoch", dict(help="cap on batches per epoch (short runs)")),
    "collapse_restarts": ("--collapse-restarts", dict(
        metavar="N", help="start again with a new initialisation when the depth network collapses, at most N times")),
    "num_workers": ("--workers", dict(help="data-loader processes")),
    "pretrained": ("--pretrained", dict(metavar="PATH", help="torchvision ResNet-18 ImageNet state dict file")),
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
        if "choices" not in extra:  # the flag's own name, not the field's, in --help
            extra = {"metavar": flag.lstrip("-").replace("-", "_").upper(), **extra}
        parser.add_argument(flag, dest=name, **_field_options(fields[name], hints[name]), **extra)


def train_config(args: argparse.Namespace) -> TrainConfig:
    """The TrainConfig of parsed `train` arguments (--no-attention turns endosfm into no-attention)."""
    kw = {name: getattr(args, name) for name in TRAIN_FLAGS}
    if args.no_attention and kw["variant"] == "endosfm":
        kw["variant"] = "no-attention"
    if kw["size"] is not None:
        kw["size"] = tuple(kw["size"])
    return TrainConfig(**kw)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="learn", description="Self-supervised depth and pose learning.")
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train Endo-SfMLearner or an ablation on synth sequences")
    add_train_arguments(t)
    t.add_argument("--no-attention", action="store_true", help="PoseNet without ESAB (same as --variant no-attention)")
    t.add_argument("--resume", action="store_true", help="continue the run in --out from last.pt")
    t.add_argument("--no-progress", action="store_true")
    i = sub.add_parser("infer", help="depth maps and trajectory of a sequence")
    i.add_argument("--checkpoint", required=True)
    i.add_argument("--data", required=True, metavar="SEQ")
    i.add_argument("--out", required=True)
    i.add_argument("--device", default="cpu")
    i.add_argument("--no-progress", action="store_true")
    e = sub.add_parser("eval", help="depth and trajectory metrics on sequences with ground truth")
    e.add_argument("--checkpoint", required=True)
    e.add_argument("--data", action="append", required=True, metavar="SEQ")
    e.add_argument("--out", required=True)
    e.add_argument("--max-depth", type=float, help="depth cap in metres for the depth metrics")
    e.add_argument("--layout", default="synth", choices=["synth", "endoslam", "unitycam", "simcol"],
                   help="dataset layout of --data (endoslam: .../Cameras/<cam>/<organ>/<trajectory>)")
    e.add_argument("--depth-scale", type=float, metavar="M",
                   help="UnityCam: metres per unit of the 8-bit depth (VR-Caps depth has no known unit)")
    e.add_argument("--device", default="cpu")
    e.add_argument("--no-progress", action="store_true")
    x = sub.add_parser("experiment", help="render, train and evaluate as an experiment YAML says; one report")
    x.add_argument("config", help="e.g. experiments/smoke.yaml")
    x.add_argument("--out", required=True, help="report folder, e.g. reports/smoke")
    x.add_argument("--no-progress", action="store_true")
    from learn.metrics.cli import add_arguments

    add_arguments(sub.add_parser("metrics", help="ATE / RPE of a trajectory file against ground truth (JSON)"))
    return parser


def _run(args: argparse.Namespace) -> int:
    if args.command == "train":
        from learn.train import NonFiniteLossError, train

        cfg = train_config(args)
        try:
            train(cfg, resume=args.resume, progress=not args.no_progress)
        except NonFiniteLossError as exc:
            print(f"learn: error: {exc}; the last good checkpoint is {args.out}/last.pt", file=sys.stderr)
            return 1
    elif args.command == "experiment":
        from learn.experiment import run_experiment

        run_experiment(args.config, args.out, progress=not args.no_progress)
        print(f"{args.out}/report.md")
    elif args.command == "eval":
        from learn.evaluate import evaluate

        result = evaluate(args.checkpoint, args.data, args.out, args.device, args.max_depth,
                          not args.no_progress, args.layout, args.depth_scale)
        print(json.dumps(result["mean"]))
    else:
        from learn.infer import infer_sequence

        print(infer_sequence(args.checkpoint, args.data, args.out, args.device, not args.no_progress))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of `learn`; returns the exit status (2: a user error, printed as one line)."""
    args = _parser().parse_args(argv)
    if args.command == "metrics":
        from learn.metrics.cli import run

        return run(args)
    try:
        return _run(args)
    except UserError as exc:
        message = " ".join(str(exc).split())
        print(f"learn: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
