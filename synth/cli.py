"""`synth` command line: a thin parser over synth.pipeline."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from synth.config import ORGANS, ConfigError, load_config, parse_assignment
from synth.render.gl_platform import PLATFORMS, GLPlatformError
from synth.resources import camera_names


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="synth", description="Synthetic capsule-endoscopy data.")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a sequence (frames, depth, poses)",
                       description="Render one sequence into OUT/<organ>_<camera>_seed<NNNN>.")
    r.add_argument("--config", help="scenes.yaml to read (default: the shipped scenes.yaml)")
    r.add_argument("--organ", help=f"organ ({', '.join(ORGANS)})")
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
    r.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        overrides = [parse_assignment(a) for a in args.set]
        flags = {k: getattr(args, k) for k in ("organ", "camera", "frames", "seed", "out", "name", "gl")}
        overrides.append({k: v for k, v in flags.items() if v is not None})
        if args.polyps is not None:
            overrides.append({"polyps": {"count": args.polyps}})
        if args.randomize:
            overrides.append({"randomize": {"enabled": True}})
        cfg = load_config(args.config, overrides)
        from synth.pipeline import prepare_sequence_dir, render_sequence

        if args.sequences < 1:
            raise ConfigError(f"--sequences must be a positive integer, got {args.sequences}")
        if args.sequences > 1 and args.export_mesh:
            raise ConfigError("--export-mesh writes one mesh; use it with --sequences 1")
        cfgs = [dataclasses.replace(cfg, seed=cfg.seed + k,
                                    name=f"{cfg.name}_{k:03d}" if cfg.name and args.sequences > 1 else cfg.name)
                for k in range(args.sequences)]
        for c in cfgs:  # every target checked before anything is written
            prepare_sequence_dir(c, args.overwrite, args.resume)
        roots = [render_sequence(c, overwrite=args.overwrite, resume=args.resume,
                                 export_mesh=args.export_mesh, progress=not args.no_progress,
                                 workers=args.workers) for c in cfgs]
    except ConfigError as exc:
        print(f"synth: error: {exc}", file=sys.stderr)
        return 2
    except GLPlatformError as exc:
        print(f"synth: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("synth: interrupted; rerun with --resume to finish", file=sys.stderr)
        return 130
    for root in roots:
        print(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
