"""`learn` command line: a thin parser over learn.train and learn.infer."""

from __future__ import annotations

import argparse
import json
import sys

from learn.config import LR_SCHEDULES, VARIANTS, TrainConfig


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="learn", description="Self-supervised depth and pose learning.")
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train Endo-SfMLearner or an ablation on synth sequences")
    t.add_argument("--data", action="append", required=True, metavar="DIR",
                   help="a sequence folder or a folder of sequences (repeatable)")
    t.add_argument("--out", default="runs/endosfm", help="run folder (checkpoints, config.json, TensorBoard)")
    t.add_argument("--variant", default="endosfm", choices=list(VARIANTS))
    t.add_argument("--no-attention", action="store_true", help="PoseNet without ESAB (same as --variant no-attention)")
    t.add_argument("--attention", default="paper", choices=["paper", "reference"], help="ESAB form")
    t.add_argument("--brightness", choices=["affine", "reference", "none"], help="override the brightness mode")
    t.add_argument("--epochs", type=int, default=200)
    t.add_argument("--batch-size", type=int, default=4)
    t.add_argument("--lr", type=float, default=1e-4, help="peak learning rate (Adam)")
    t.add_argument("--lr-schedule", default="constant", choices=list(LR_SCHEDULES),
                   help="after the warm-up: constant, or cosine decay to 0 at the last step")
    t.add_argument("--warmup-steps", type=int, default=0, help="linear learning-rate warm-up steps")
    t.add_argument("--size", type=int, nargs=2, metavar=("H", "W"), help="training size (multiples of 32)")
    t.add_argument("--skip", type=int, default=1, help="frame step inside a snippet")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--device", default="cpu")
    t.add_argument("--steps-per-epoch", type=int, help="cap on batches per epoch (short runs)")
    t.add_argument("--collapse-restarts", type=int, default=2, metavar="N",
                   help="start again with a new initialisation when the depth network collapses, at most N times")
    t.add_argument("--workers", type=int, default=0, help="data-loader processes")
    t.add_argument("--pretrained", metavar="PATH", help="torchvision ResNet-18 ImageNet state dict file")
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


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from learn.data.sequence import DataError

    if args.command == "metrics":
        from learn.metrics.cli import run

        return run(args)

    try:
        if args.command == "train":
            from learn.train import NonFiniteLossError, train

            variant = "no-attention" if args.no_attention and args.variant == "endosfm" else args.variant
            cfg = TrainConfig(
                data=args.data, out=args.out, variant=variant, attention_impl=args.attention,
                brightness=args.brightness, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                lr_schedule=args.lr_schedule, warmup_steps=args.warmup_steps, collapse_restarts=args.collapse_restarts,
                size=tuple(args.size) if args.size else None, skip=args.skip, seed=args.seed, device=args.device,
                max_steps_per_epoch=args.steps_per_epoch, num_workers=args.workers, pretrained=args.pretrained,
            )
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
    except (DataError, ValueError, FileExistsError, FileNotFoundError) as exc:  # incl. ExperimentError
        print(f"learn: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
