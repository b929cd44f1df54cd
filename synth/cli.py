"""`synth` command line: a thin parser over synth.pipeline.

Exit codes: 0 done, 1 an internal error (a bug: a traceback), 2 a usage or configuration error
or a full disk (one line on stderr; nothing written, or a folder --resume finishes), 3 no usable
OpenGL platform, 130 interrupted (Ctrl-C), 143 stopped by SIGTERM: render resumes with --resume,
augment starts again with --overwrite, preview and video leave nothing (INTERRUPT_HINTS).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from synth import __version__
from synth.config import DOMAINS, ORGANS, ConfigError, load_config, parse_assignment
from synth.config_checks import DEFAULT_MEMORY_FRACTION, GB, default_memory_budget
from synth.config_schema import MAX_POLYPS
from synth.errors import GLPlatformError, UserError
from synth.interrupts import Terminated, sigterm_as_interrupt
from synth.render.gl_platform import PLATFORMS
from synth.resources import camera_names, default_scenes_path, load_yaml, read_config_text

MAX_WORKERS = 256
MAX_SEQUENCES = 10_000


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, like every other error of synth
    (argparse prints the whole usage first), exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"synth: error: {self.prog}: {message} (see {self.prog} --help)\n")


class HelpFormatter(argparse.HelpFormatter):
    """Shows each option's default after its help, unless the help already states it (an
    option without a default, e.g. an augmentation, is 'none': not applied)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if ("default" in text or not action.option_strings or action.required or action.default is False
                or action.default == [] or action.default is argparse.SUPPRESS):
            return text
        return f"{text} (default: none)" if action.default is None else f"{text} (default: %(default)s)"


def _shipped_defaults() -> dict:
    """The top-level keys of the shipped scenes.yaml, for the help texts ({} if unreadable)."""
    try:
        data = load_yaml(read_config_text(default_scenes_path()), "scenes.yaml")
    except (UserError, OSError):
        return {}
    return data if isinstance(data, dict) else {}


def _parser() -> argparse.ArgumentParser:
    shipped = _shipped_defaults()

    def default(*keys: str) -> str:
        """'default <value> from scenes.yaml' for the shipped scenes.yaml's value at `keys`."""
        value = shipped
        for key in keys:
            value = value.get(key) if isinstance(value, dict) else None
        if value is None or isinstance(value, dict):
            return "default from scenes.yaml"
        return f"default {value} from scenes.yaml".replace("%", "%%")  # argparse formats help texts with %

    parser = OneLineParser(prog="synth", description="Synthetic capsule-endoscopy data.",
                           epilog="Exit status: 0 done; 2 usage or configuration error (one line, nothing "
                                  "written; a full disk: rerun with --resume); 3 no usable OpenGL platform; "
                                  "130 interrupted, 143 SIGTERM (render: rerun with --resume; augment: rerun with "
                                  "--overwrite).",
                           formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"synth (endosynth) {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                help="what to do (synth COMMAND --help for its options)")
    r = sub.add_parser("render", help="render a sequence (frames, depth, poses)", formatter_class=HelpFormatter,
                       description="Render one sequence into OUT/<organ>_<camera>_seed<NNNN> "
                                   "(<organ>-ex-vivo_... in the ex-vivo domain). Defaults come from scenes.yaml "
                                   "(--config), then the organ's, the domain's and the camera preset's defaults.",
                       epilog="Every scenes.yaml key (for --set) with its default, unit, allowed range and "
                              "meaning: synth render --help-config.")
    r.add_argument("--help-config", action=HelpConfigAction,
                   help="print every config key: name, default (shipped scenes.yaml), unit, allowed range, "
                        "description; then exit")
    r.add_argument("--config", metavar="YAML",
                   help=f"scenes.yaml to read (default: the shipped {str(default_scenes_path()).replace('%', '%%')})")
    r.add_argument("--organ", help=f"organ ({', '.join(ORGANS)}; {default('organ')})")
    r.add_argument("--domain", help=f"scene domain ({', '.join(DOMAINS)}; {default('domain')}): the closed lumen, "
                                    "or the EndoSLAM bench's opened organ on a foam scaffold")
    r.add_argument("--camera", help=f"camera preset ({', '.join(camera_names())}; {default('camera')})")
    r.add_argument("--frames", type=int, metavar="N", help=f"number of frames (1..100000; {default('frames')})")
    r.add_argument("--seed", type=int, help=f"random seed, >= 0 (same seed: identical files; {default('seed')})")
    r.add_argument("--out", metavar="DIR", help=f"output folder holding sequence folders ({default('out')})")
    r.add_argument("--name", help="sequence folder name inside OUT (default <organ>_<camera>_seed<NNNN>)")
    r.add_argument("--gl", help=f"OpenGL platform ({', '.join(PLATFORMS)}; {default('gl')})")
    mode = r.add_mutually_exclusive_group()
    mode.add_argument("--overwrite", action="store_true", help="replace an existing sequence")
    mode.add_argument("--resume", action="store_true", help="render only the missing frames")
    r.add_argument("--export-mesh", metavar="PATH", help="also write the organ mesh (.ply or .obj; default: none)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenes.yaml key, e.g. --set trajectory.clearance_m=0.005 (repeatable)")
    r.add_argument("--workers", type=int, metavar="N",
                   help=f"parallel render processes, 1..{MAX_WORKERS} (default: one per CPU core, "
                        f"{os.cpu_count() or 1} here)")
    r.add_argument("--sequences", type=int, default=1, metavar="K",
                   help="render K sequences with seeds SEED..SEED+K-1 (with randomize.enabled: K different domains)")
    r.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="render the sequences as Ray tasks, one per sequence: on the cluster at ADDRESS "
                        "(e.g. auto or ray://head:10001), or a local Ray without ADDRESS (needs the cluster "
                        "extra; default: no Ray)")
    r.add_argument("--ray-gpus", type=float, default=0.0, metavar="G",
                   help="GPUs per Ray task (EGL renders on the GPU Ray assigns; default: %(default)s)")
    r.add_argument("--polyps", type=int, metavar="N",
                   help=f"number of polyps, 0..{MAX_POLYPS} (writes Masks/; same as --set polyps.count=N; "
                        f"{default('polyps', 'count')})")
    r.add_argument("--randomize", action="store_true",
                   help="domain randomization on (same as --set randomize.enabled=true)")
    r.add_argument("--effects", choices=EFFECT_PRESETS,
                   help="lens and sensor effects preset (realistic: all on; none: all off; default: scenes.yaml's "
                        "effects with the camera preset's calibrated response)")
    r.add_argument("--clean-twin", action="store_true",
                   help="also write each sequence that has artefacts without them into <name>_clean beside it: "
                        "the same trajectory, light-control gains and noise seeds (needs an artefact on)")
    r.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    budget = default_memory_budget() / GB
    share = f"{DEFAULT_MEMORY_FRACTION:.0%}".replace("%", "%%")  # argparse formats help texts with %
    r.add_argument("--max-memory", type=float, metavar="GB",
                   help=f"refuse, before anything is allocated or written, a render whose estimated memory "
                        f"(organ mesh, texture, trajectory, light-control probes, frame buffers and scene copies "
                        f"of every worker) exceeds GB gigabytes (default: {share} of the physical memory, "
                        f"{budget:.3g} GB here)")
    from synth.augment import add_augment_arguments
    from synth.preview import add_preview_arguments
    from synth.video import add_video_arguments

    add_augment_arguments(sub.add_parser(
        "augment", help="new sequence from an existing one with the dataset's augmentations",
        formatter_class=HelpFormatter,
        description="Apply EndoSLAM-style augmentations to sequence SEQ and write a new sequence "
                    "(intrinsics, poses and meta.json updated consistently)."))
    add_preview_arguments(sub.add_parser("preview", help="PNG: organ mesh, trajectory, frustums and a contact sheet",
                                         formatter_class=HelpFormatter))
    add_video_arguments(sub.add_parser("video", help="MP4 of the frames beside their depth",
                                       formatter_class=HelpFormatter))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        with sigterm_as_interrupt():
            outputs = _render(args) if args.command == "render" else [_run_tool(args)]
    except GLPlatformError as exc:
        print(f"synth: error: {exc}", file=sys.stderr)
        return 3
    except UserError as exc:
        print(f"synth: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        how = "stopped by SIGTERM" if isinstance(exc, Terminated) else "interrupted"
        print(f"synth: {how}; {INTERRUPT_HINTS[args.command]}", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    for path in outputs:
        print(path)
    return 0


# What an interrupted command leaves and how to go on (each command's own way: only render resumes).
INTERRUPT_HINTS = {
    "render": "rerun with --resume to finish",
    "augment": "the output folder is unfinished (status 'augmenting', which every reader refuses); "
               "run the same synth augment with --overwrite",
    "preview": "nothing was written; run it again",
    "video": "nothing was written; run it again",
}


def _render(args: argparse.Namespace) -> list:
    """`synth render`: one or --sequences K sequence folders."""
    if args.max_memory is not None and not (math.isfinite(args.max_memory) and args.max_memory > 0):
        raise ConfigError(f"--max-memory must be a positive number of gigabytes, got {args.max_memory:g}")
    budget = None if args.max_memory is None else args.max_memory * GB
    overrides = [parse_assignment(a) for a in args.set]
    flags = {k: getattr(args, k) for k in ("organ", "domain", "camera", "frames", "seed", "out", "name", "gl")}
    overrides.append({k: v for k, v in flags.items() if v is not None})
    if args.polyps is not None:
        overrides.append({"polyps": {"count": args.polyps}})
    if args.randomize:
        overrides.append({"randomize": {"enabled": True}})
    if args.effects is not None:
        overrides.append({"effects": _effects_preset(args.effects)})
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise ConfigError(f"--workers must be an integer in 1..{MAX_WORKERS} (omit it for one per CPU core), "
                          f"got {args.workers}")
    if not 1 <= args.sequences <= MAX_SEQUENCES:
        raise ConfigError(f"--sequences must be an integer in 1..{MAX_SEQUENCES}, got {args.sequences}")
    if args.sequences > 1 and args.export_mesh:
        raise ConfigError("--export-mesh writes one mesh; use it with --sequences 1")
    # the memory estimate counts every render process (Ray: one per task)
    workers = 1 if args.ray is not None else args.workers or max(1, os.cpu_count() or 1)
    cfg = load_config(args.config, overrides, max_memory_bytes=budget, workers=workers)
    from synth.pipeline import prepare_render_dir, render_sequence
    from synth.sequence.dirs import check_writable

    # each sequence's config is resolved with its own seed (a randomized domain is drawn from it)
    cfgs = [cfg] if args.sequences == 1 else [
        load_config(args.config, [*overrides, {"seed": cfg.seed + k, "name": f"{cfg.name}_{k:03d}" if cfg.name
                                                else None}], max_memory_bytes=budget, workers=workers)
        for k in range(args.sequences)]
    if args.clean_twin:
        # a twin for every sequence with an artefact on (with --randomize, some seeds draw none)
        if not any(c.artefacts.enabled for c in cfgs):
            raise ConfigError("--clean-twin needs an artefact on (e.g. --set artefacts.lens_fouling.enabled=true, "
                              "or --randomize drawing one); none is")
        cfgs = [twin for c in cfgs for twin in ((c, clean_twin_config(c)) if c.artefacts.enabled else (c,))]
    if args.ray is not None:
        if args.export_mesh:
            raise ConfigError("--export-mesh is not available with --ray")
        from synth.cluster import render_on_ray

        check_writable(Path(cfg.out), "output folder")
        return render_on_ray(cfgs, None if args.ray == "local" else args.ray, overwrite=args.overwrite,
                             resume=args.resume, progress=not args.no_progress, gpus_per_task=args.ray_gpus)
    for c in cfgs:  # every target checked before anything is written
        prepare_render_dir(c, args.overwrite, args.resume)
    check_writable(Path(cfg.out), "output folder")
    if args.export_mesh:
        check_writable(Path(args.export_mesh).parent, "--export-mesh folder")
    roots = [render_sequence(c, overwrite=args.overwrite, resume=args.resume,
                             export_mesh=args.export_mesh, progress=not args.no_progress,
                             workers=args.workers) for c in cfgs]
    return roots


EFFECT_PRESETS = ("realistic", "none")
CLEAN_TWIN_SUFFIX = "_clean"


def clean_twin_config(cfg):
    """The config of `cfg`'s clean twin: every artefact off, the folder <name>_clean; all else
    (seed, so trajectory, light-control gains and effect noise) the same."""
    import dataclasses

    from synth.artefacts.apply import ArtefactsParams
    from synth.config import MAX_NAME_LENGTH

    name = cfg.sequence_name + CLEAN_TWIN_SUFFIX
    if len(name) > MAX_NAME_LENGTH:
        raise ConfigError(f"--clean-twin: the twin's folder name {name!r} is longer than {MAX_NAME_LENGTH} "
                          "characters; give a shorter --name")
    return dataclasses.replace(cfg, artefacts=ArtefactsParams(), name=name)


def config_table(width: int = 44) -> str:
    """The --help-config table: every config key (synth.config_schema) with its default in the
    shipped scenes.yaml, unit, allowed range and description."""
    from synth.config_schema import SCHEMA

    flat: dict[str, object] = {}

    def walk(node: object, prefix: str) -> None:
        for key, value in (node.items() if isinstance(node, dict) else ()):
            if isinstance(value, dict):
                walk(value, f"{prefix}{key}.")
            else:
                flat[f"{prefix}{key}"] = value

    shipped = _shipped_defaults()
    walk({k: v for k, v in shipped.items() if k not in ("organ_defaults", "domain_defaults")}, "")

    def show(value: object) -> str:
        if value is None:
            return "null"
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, list):
            return "[" + ", ".join(show(v) for v in value) + "]"
        return str(value)

    rows = [(name, show(flat.get(name, "-")), key.unit or "-", key.allowed(), key.description)
            for name, key in SCHEMA.items()]
    heads = ("key", "default", "unit", "allowed", "description")
    widths = [min(max(len(r[i]) for r in [heads, *rows]), width) for i in range(4)]
    lines = ["Every key of the render config (scenes.yaml; --set KEY=VALUE). Defaults: the shipped scenes.yaml "
             "(an organ's, a domain's and a camera preset's defaults may override them). Ranges: [a, b] "
             "closed, (a, b) open; a pair marked low <= high is a range drawn from.", ""]
    for row in [heads, *rows]:
        lines.append("  ".join(c.ljust(w) for c, w in zip(row[:4], widths, strict=True)) + "  " + row[4])
    return "\n".join(lines) + "\n"


class HelpConfigAction(argparse.Action):
    """--help-config: print `config_table()` and exit 0 (like --help, whatever else is given)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        sys.stdout.write(config_table())
        parser.exit(0)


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
