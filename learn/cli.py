"""`learn` command line: a thin parser over learn.train, learn.infer, learn.evaluate and
learn.experiment. The `train` flags are generated from TrainConfig's fields
(learn.train_flags), so every training default lives in TrainConfig only. User mistakes (synth.errors.UserError)
print one line and exit 2, argparse's too (`OneLineParser`); anything else is a bug and propagates.

Exit status: EXIT_CODES (also in `learn --help`). Every command that writes checks its --out
first (synth.sequence.guard.check_output: not an input, nor inside one, a sequence or a run
folder; no /proc, dangling symlink or symlink loop); `learn train` locks its run folder
(learn.outdir.RunLock). SIGTERM is handled like Ctrl-C (synth.interrupts): staging folders and
unfinished new run folders are removed, and one line says what is left.

`train`, `infer`, `eval` and `experiment` need PyTorch (the `learn` extra); without it they
say so in one line. `metrics` and `report` need no PyTorch. Torch's CPU thread count is set deliberately
(--threads, default `default_threads()`: the cores not already busy), because torch's default
of one thread per core runs ~8x slower on a loaded machine (0.34 vs 2.68 images/s measured on
a busy 2-core CPU).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path

from learn import __version__
from learn.config import check_device
from learn.train_flags import add_train_arguments, train_config
from synth.errors import ConfigError, UserError
from synth.interrupts import Terminated, sigterm_as_interrupt
from synth.sequence.guard import check_output

EXIT_CODES = """exit status:
  0    done
  1    training stopped: the loss became NaN or infinite (the message names the last good checkpoint, if any)
  2    a user error: bad option or value (argparse's too), data, configuration or checkpoint; an --out that
       is an input, lies inside one, a sequence or a run folder, or is not a writable folder; an existing run
       without --resume; a run folder another learn train holds (its pid named); a full disk or other failed
       write (the file and the cause named; with train, the last whole last.pt is kept for --resume);
       PyTorch not installed (one line on stderr, nothing written to --out)
  130  interrupted (Ctrl-C): one line; eval / infer leave --out as it was; `learn train --resume` continues
       from the last finished epoch (a new run folder without a finished epoch is removed)
  143  stopped by SIGTERM, as Ctrl-C (with --nproc the launcher stops every rank and says so in one line)
  141  stdout closed by its reader (e.g. `| head`): ends quietly"""
INSTALL_HINT = "pip install 'endosynth[learn]'"
MAX_THREADS = 256  # --threads and --nproc


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, like every other error of learn (argparse
    prints the whole usage first), exit status 2; its sub-command parsers are of this class too."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"learn: error: {self.prog}: {' '.join(message.split())} (see {self.prog} --help)\n")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Every option's default in --help ("(default: X)"), except for flags, options without a
    default and help texts that already say it; the epilog keeps its line breaks."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("%(default)" in text or "default" in text.lower() or default is None or default is False
                or default is argparse.SUPPRESS
                or action.option_strings == [] or isinstance(action, argparse._VersionAction)):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, (tuple, list)) else "%(default)s"
        return f"{text} (default: {shown})" if text else f"(default: {shown})"


def default_threads() -> int:
    """Torch CPU threads when --threads is not given: OMP_NUM_THREADS when set, else the usable
    CPUs minus the 1-minute load average (rounded), at least 1."""
    env = os.environ.get("OMP_NUM_THREADS", "").strip()
    if env.isdigit() and int(env) > 0:
        return int(env)
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cpus = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        load = 0.0
    return max(1, min(cpus, cpus - int(round(load))))


def _threads(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {value!r}") from None
    if not 1 <= n <= MAX_THREADS:
        raise argparse.ArgumentTypeError(f"must be a whole number in 1..{MAX_THREADS}, got {n}")
    return n


@contextlib.contextmanager
def quiet_broken_pipe() -> Iterator[None]:
    """End quietly when stdout's reader has gone (`learn metrics ... | head`): no BrokenPipeError
    traceback, neither now nor at interpreter exit (stdout is pointed at /dev/null)."""
    try:
        yield
        sys.stdout.flush()
    except BrokenPipeError:
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise SystemExit(141) from None  # 128 + SIGPIPE, as a shell reports a killed writer

def _add_common(p: argparse.ArgumentParser) -> None:
    """--threads and --no-progress, shared by train, infer, eval and experiment."""
    p.add_argument("--threads", type=_threads, metavar="N",
                   help="torch CPU threads (default: OMP_NUM_THREADS when set, else the CPUs not busy: "
                        "CPU count minus the 1-minute load average, at least 1; "
                        "torch's own default, one per core, is several times slower on a loaded machine)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def _add_deterministic(p: argparse.ArgumentParser) -> None:
    p.add_argument("--deterministic", action="store_true",
                   help="the same weights whatever the machine's core count: train on one torch thread (CPU "
                        "training is bit-reproducible at a fixed thread count, and differs between thread counts: "
                        "docs/statistics.md); overrides --threads")


def _subparser(sub, name: str, help: str) -> argparse.ArgumentParser:
    return sub.add_parser(name, help=help, description=help[:1].upper() + help[1:] + ".",
                          formatter_class=HelpFormatter, epilog=EXIT_CODES)


def _parser() -> argparse.ArgumentParser:
    from learn.config import KEEP

    parser = OneLineParser(prog="learn", description="Self-supervised depth and pose learning.",
                                     formatter_class=HelpFormatter, epilog=EXIT_CODES)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    t = _subparser(sub, "train", "train Endo-SfMLearner or an ablation on synth sequences")
    add_train_arguments(t)
    t.add_argument("--no-attention", action="store_true", help="PoseNet without ESAB (same as --variant no-attention)")
    t.add_argument("--resume", action="store_true", help="continue the run in --out from last.pt")
    t.add_argument("--keep", choices=list(KEEP), default="both",
                   help="checkpoints left when the run ends: both, last (last.pt with the optimiser state, for "
                        "--resume; no best.pt) or best (best.pt, weights only: eval / infer; last.pt is written "
                        "every epoch, so an interrupted run resumes, and removed at the end, so the run cannot be "
                        "extended) (default: both)")
    t.add_argument("--nproc", type=_threads, default=1, metavar="N",
                   help="train in N processes with DistributedDataParallel (gloo on the CPU, one GPU each with "
                        "--device cuda); --batch-size stays the global batch (as torchrun --nproc-per-node N)")
    _add_common(t)
    _add_deterministic(t)
    i = _subparser(sub, "infer", "depth maps and trajectory of a sequence")
    i.add_argument("--checkpoint", required=True, metavar="PT", help="a learn checkpoint (last.pt or best.pt of a run)")
    i.add_argument("--data", required=True, metavar="SEQ", help="one sequence folder (written by synth render)")
    i.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: depth/depth_NNNNNN.exr and .png, trajectory_tum.txt, cam.txt")
    i.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1, mps")
    _add_common(i)
    e = _subparser(sub, "eval", "depth and trajectory metrics on sequences with ground truth")
    e.add_argument("--checkpoint", required=True, metavar="PT", help="a learn checkpoint (last.pt or best.pt of a run)")
    e.add_argument("--data", action="append", required=True, metavar="SEQ",
                   help="a sequence folder or a folder of sequences (repeatable)")
    e.add_argument("--out", required=True, metavar="DIR", help="output folder: metrics.json, report.md, figures/")
    e.add_argument("--max-depth", type=float, metavar="M",
                   help="depth cap in metres for the depth metrics (default: no cap)")
    e.add_argument("--layout", default="synth", choices=["synth", "endoslam", "unitycam", "simcol", "checkerboard"],
                   help="dataset layout of --data (endoslam: .../Cameras/<cam>/<organ>/<trajectory>, or a folder "
                        "holding Cameras/; checkerboard: a folder of real MiroCam checkerboard frames "
                        "mirocam_checkerboard_*.jpg, depth scored on the board)")
    e.add_argument("--depth-scale", type=float, metavar="M",
                   help="UnityCam: metres per unit of the 8-bit depth (VR-Caps depth has no known unit)")
    e.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1, mps")
    _add_common(e)
    x = _subparser(sub, "experiment", "render, train and evaluate as an experiment YAML says; one report")
    x.add_argument("config", help="e.g. experiments/smoke.yaml")
    x.add_argument("--out", required=True, metavar="DIR", help="report folder, e.g. reports/smoke")
    x.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="render the sequences and run the trainings as Ray tasks, each with --threads CPUs: on "
                        "the cluster at ADDRESS, or a local Ray without ADDRESS (cluster extra; default: no Ray)")
    x.add_argument("--runs", nargs="+", metavar="RUN",
                   help="only these runs (rows), with the runs their weights start from and the sequences they "
                        "need, e.g. one seed pair of experiments/adaptation.yaml (default: all)")
    _add_deterministic(x)
    x.add_argument("--replicate", nargs="+", metavar="NAME",
                   help="only these replicates (seed triples) of a file with a replicates block, e.g. a; "
                        "finished work stays cached, so a file can be run one replicate at a time (default: all)")
    _add_common(x)
    r = _subparser(sub, "report", "docs/results.md from experiment reports' results.json (no hand-typed figure)")
    r.add_argument("reports", nargs="+", metavar="REPORT", help="report folders of learn experiment (results.json)")
    r.add_argument("--out", required=True, metavar="FILE", help="the Markdown file to write, e.g. docs/results.md")
    from learn.metrics.cli import add_arguments

    add_arguments(_subparser(sub, "metrics", "ATE / RPE of a trajectory file against ground truth (JSON)"))
    return parser


def require_torch(command: str) -> None:
    """ConfigError (one line, exit 2) when PyTorch or TensorBoard (the `learn` extra) is missing."""
    needed = ["torch"] + (["tensorboard"] if command in ("train", "experiment") else [])
    for name in needed:
        try:
            __import__(name)
        except ImportError as exc:
            raise ConfigError(f"learn {command} needs {'PyTorch' if name == 'torch' else 'TensorBoard'} "
                              f"({exc.name or name} is not installed): {INSTALL_HINT}") from None


def _set_threads(n: int | None) -> None:
    import torch

    torch.set_num_threads(n or default_threads())


def _non_finite_message(exc: Exception, out: str) -> str:
    last = Path(out) / "last.pt"
    if last.is_file():
        return f"{exc}; the last good checkpoint is {last} (continue with --resume, perhaps with a lower --lr)"
    return (f"{exc}; no checkpoint was written (not even one epoch finished): retrain with a lower --lr, "
            "--warmup-steps or another --seed")


def report_error(line: str) -> None:
    """Print the one error line; a rank of `learn train --nproc` leaves it in the launcher's
    error folder instead (the launcher prints one line for the whole run)."""
    folder = os.environ.get("LEARN_DDP_ERROR_DIR")
    if folder:
        with contextlib.suppress(OSError):
            Path(folder, f"rank{os.environ.get('RANK', '0')}.txt").write_text(line)
            return
    print(line, file=sys.stderr)


def _without_nproc(argv: list[str]) -> list[str]:
    """argv without its --nproc option (the launched processes are the ranks)."""
    out, skip = [], False
    for arg in argv:
        if skip:
            skip = False
        elif arg == "--nproc":
            skip = True
        elif not arg.startswith("--nproc="):
            out.append(arg)
    return out


def _launch_training(args: argparse.Namespace, argv: list[str]) -> int:
    """`learn train --nproc N` (N > 1): check what can be checked here, then start the ranks."""
    import torch

    from learn.ddp.data import local_batch_size
    from learn.ddp.launch import launch_training
    from learn.ddp.world import World, world_from_env
    from learn.outdir import RUN_LOCK_ENV, RunLock, missing_folders, remove_unfinished_run
    from learn.train import check_run_folder, one_process_option

    if world_from_env().distributed:
        raise ConfigError("--nproc inside a torchrun process: start the ranks with one or the other")
    cfg = train_config(args)
    if option := one_process_option(cfg):
        raise ConfigError(f"{option} runs in one process for now; leave out --nproc")
    local_batch_size(cfg, World(0, args.nproc, 0))
    if torch.device(args.device).type == "cuda" and args.nproc > torch.cuda.device_count():
        raise ConfigError(f"--nproc {args.nproc} with --device cuda: this machine has {torch.cuda.device_count()} "
                          "GPU(s), one per process")
    threads = args.threads or max(1, default_threads() // args.nproc)
    out = check_run_folder(cfg)
    # The launcher holds the run folder's lock for all ranks (the pid a second training names is
    # the one the user started), and removes a new run folder in which no epoch finished.
    created = missing_folders(out)
    with RunLock(out):
        os.environ[RUN_LOCK_ENV] = str(out)
        try:
            code = launch_training(_without_nproc(argv), args.nproc, threads)
        finally:
            os.environ.pop(RUN_LOCK_ENV, None)
        if code != 0:
            remove_unfinished_run(out, created)
    return code


def _run(args: argparse.Namespace, argv: list[str]) -> int:
    require_torch(args.command)
    if getattr(args, "deterministic", False):
        if getattr(args, "nproc", 1) > 1 or getattr(args, "ray", None):
            raise ConfigError("--deterministic trains in one process on one thread: leave out --nproc / --ray")
        args.threads = 1
    _set_threads(args.threads)
    if getattr(args, "device", None) is not None:
        check_device(args.device)
    if args.command == "train" and args.nproc > 1:
        return _launch_training(args, argv)
    if args.command == "train":
        from learn.train import NonFiniteLossError, train

        cfg = train_config(args)
        try:
            train(cfg, resume=args.resume, progress=not args.no_progress, keep=args.keep)
        except NonFiniteLossError as exc:
            report_error(f"learn: error: {_non_finite_message(exc, args.out)}")
            return 1
    elif args.command == "experiment":
        from learn.experiment import run_experiment
        from learn.experiment.spec import load_spec

        real_frames = load_spec(args.config).real_frames
        check_output(args.out, inputs=[args.config, *([real_frames] if real_frames is not None else [])])
        run_experiment(args.config, args.out, progress=not args.no_progress, ray=args.ray, threads=args.threads,
                       only=args.runs, replicates=args.replicate)
        print(f"{args.out}/report.md")
    elif args.command == "eval":
        from learn.evaluate import evaluate

        result = evaluate(args.checkpoint, args.data, args.out, args.device, args.max_depth,
                          not args.no_progress, args.layout, args.depth_scale)
        if result.get("warning"):
            print(f"learn: warning: {result['warning']}", file=sys.stderr)
        print(json.dumps(result["mean"]))
    else:
        from learn.infer import infer_sequence, training_in_progress

        if note := training_in_progress(args.checkpoint):
            print(f"learn: warning: {note}", file=sys.stderr)
        print(infer_sequence(args.checkpoint, args.data, args.out, args.device, not args.no_progress))
    return 0


def _report(args: argparse.Namespace, argv: list[str]) -> int:
    """`learn report`: docs/results.md (or --out) from experiment reports."""
    from learn.experiment.report import write_results_document

    check_output(args.out, inputs=args.reports)
    write_results_document(args.reports, args.out, "learn " + " ".join(argv))
    print(args.out)
    return 0


def _stopped_hint(args: argparse.Namespace) -> str:
    """What a stopped command leaves, for its one line."""
    if args.command == "train":
        if (Path(args.out) / "last.pt").is_file():
            return "; `learn train --resume` continues from the last finished epoch"
        return "; no epoch had finished, so no run was kept: start it again"
    if args.command in ("eval", "infer"):
        return f"; nothing was written to {args.out}"
    if args.command == "experiment":
        return "; run it again: finished renders, trainings and evaluations are reused, a training resumes"
    return ""


def main(argv: list[str] | None = None) -> int:
    """Entry point of `learn`; returns the exit status (EXIT_CODES; 2: a user error, printed as one line)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    with quiet_broken_pipe():  # `learn --help | head` too
        args = _parser().parse_args(argv)
        rank = bool(os.environ.get("LEARN_DDP_LAUNCHED"))  # a rank of `learn train --nproc`: the launcher says it
        # SIGTERM as Ctrl-C (Terminated), so that every clean-up runs; not in a rank, which the
        # launcher's agent stops at once (a rank blocked in a collective would not see it)
        signals = contextlib.nullcontext() if rank else sigterm_as_interrupt()
        try:
            with signals:
                if args.command == "metrics":
                    from learn.metrics.cli import run

                    return run(args)
                if args.command == "report":
                    return _report(args, argv)
                return _run(args, argv)
        except UserError as exc:
            message = " ".join(str(exc).split())
            report_error(f"learn: error: {message}")
            return 2
        except Terminated:
            if not rank:
                print(f"learn: stopped by SIGTERM{_stopped_hint(args)}", file=sys.stderr)
            return 143
        except KeyboardInterrupt:
            if not rank:
                print(f"learn: interrupted{_stopped_hint(args)}", file=sys.stderr)
            return 130


if __name__ == "__main__":
    sys.exit(main())
