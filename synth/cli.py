"""`synth` command line: a thin parser over synth.pipeline."""

from __future__ import annotations

import argparse
import sys

from synth.config import DOMAINS, ORGANS, ConfigError, load_config, parse_assignment
from synth.errors import GLPlatformError, UserError
from synth.render.gl_platform import PLATFORMS
from synth.resources import camera_names


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="synth", description="Synthetic capsule-endoscopy data.")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a sequence (frames, depth, poses)",
                       description="Render one sequence into OUT/<organ>_<camera>_seed<NNNN> "
                                   "(<organ>-ex-vivo_... in the ex-vivo domain).")
    r.add_argument("--config", help="scenes.yaml to read (default: the shipped scenes.yaml)")
    r.add_argument("--organ", help=f"organ ({', '.join(ORGANS)})")
    r.add_argument("--domain", help=f"scene domain ({', '.join(DOMAINS)}; default in-vivo): the closed lumen, or "
                                    "the EndoSLAM bench's opened organ on a foam scaffold")
    r.add_argument("--camera", help=f"camera preset ({', '.join(camera_names())})")
    r.add_argument("--frames", type=int, help="number of frames")
    r.add_argument("--seed", type=int, help="random seed (same seed: identical files)")
    r.add_argument("--out", help="output folder holding sequence folders (default synth/out)")
    r.add_argument("--name", help="sequence folder name (default <organ>_<camera>_seed<NNNN>)")
    r.add_argument("--gl", help=f"OpenGL platform ({', '.join(PLATFORMS)})")
    mode = r.add_mutually_exclusive_group()
    mode.add_argument("--overwrite", action="store_true", help="replace an existing sequence")
    mode.add_argument("--resume", action="store_true", help="render only the missing frames")
    r.add_argument("--export-mesh", metavar="PATH", help="also write the organ mesh (.ply or .obj)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenes.yaml key, e.g. --set trajectory.clearance_m=0.005")
    r.add_argument("--workers", type=int, help="parallel render processes (default: one per CPU core)")
    r.add_argument("--sequences", type=int, default=1, metavar="K",
                   help="render K sequences with seeds SEED..SEED+K-1 (with randomize.enabled: K different domains)")
    r.add_argument("--polyps", type=int, metavar="N",
                   help="number of polyps (writes Masks/; same as --set polyps.count=N)")
    r.add_argument("--randomize", action="store_true",
                   help="domain randomization on (same as --set randomize.enabled=true)")
    r.add_argument("--effects", choices=EFFECT_PRESETS,
                   help="lens and sensor effects preset (realistic: all on; none: all off)")
    r.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    from synth.augment import add_augment_arguments
    from synth.preview import add_preview_arguments
    from synth.video import add_video_arguments

    add_augment_arguments(sub.add_parser(
        "augment", help="new sequence from an existing one with the dataset's augmentations",
        description="Apply EndoSLAM-style augmentations to sequence SEQ and write a new sequence "
                    "(intrinsics, poses and meta.json updated consistently)."))
    add_preview_arguments(sub.add_parser("preview", help="PNG: organ mesh, trajectory, frustums and a contact sheet"))
    add_video_arguments(sub.add_parser("video", help="MP4 of the frames beside their depth"))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        outputs = _render(args) if args.command == "render" else [_run_tool(args)]
    except GLPlatformError as exc:
        print(f"synth: error: {exc}", file=sys.stderr)
        return 3
    except UserError as exc:
        print(f"synth: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("synth: interrupted; rerun with --resume to finish", file=sys.stderr)
        return 130
    for path in outputs:
        print(path)
    return 0


def _render(args: argparse.Namespace) -> list:
    """`synth render`: one or --sequences K sequence folders."""
    overrides = [parse_assignment(a) for a in args.set]
    flags = {k: getattr(args, k) for k in ("organ", "domain", "camera", "frames", "seed", "out", "name", "gl")}
    overrides.append({k: v for k, v in flags.items() if v is not None})
    if args.polyps is not None:
        overrides.append({"polyps": {"count": args.polyps}})
    if args.randomize:
        overrides.append({"randomize": {"enabled": True}})
    if args.effects is not None:
        overrides.append({"effects": _effects_preset(args.effects)})
    cfg = load_config(args.config, overrides)
    from synth.pipeline import prepare_render_dir, render_sequence

    if args.sequences < 1:
        raise ConfigError(f"--sequences must be a positive integer, got {args.sequences}")
    if args.sequences > 1 and args.export_mesh:
        raise ConfigError("--export-mesh writes one mesh; use it with --sequences 1")
    # each sequence's config is resolved with its own seed (a randomized domain is drawn from it)
    cfgs = [cfg] if args.sequences == 1 else [
        load_config(args.config, [*overrides, {"seed": cfg.seed + k, "name": f"{cfg.name}_{k:03d}" if cfg.name
                                                else None}]) for k in range(args.sequences)]
    for c in cfgs:  # every target checked before anything is written
        prepare_render_dir(c, args.overwrite, args.resume)
    roots = [render_sequence(c, overwrite=args.overwrite, resume=args.resume,
                             export_mesh=args.export_mesh, progress=not args.no_progress,
                             workers=args.workers) for c in cfgs]
    return roots


EFFECT_PRESETS = ("realistic", "none")


def _effects_preset(name: str) -> dict:
    from synth.effects.params import REALISTIC

    if name == "realistic":
        return REALISTIC
    return {k: {"enabled": False} for k in REALISTIC}


def _run_tool(args: argparse.Namespace):
    """`synth augment | preview | video`: the path written."""
    from synth.augment import run_augment
    from synth.preview import run_preview
    from synth.video import run_video

    return {"preview": run_preview, "video": run_video, "augment": run_augment}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
