"""`learn train --nproc N`: the run started as N processes by torch's elastic launcher, as
`torchrun --standalone --nproc-per-node N -m learn train ...` would, with a quiet launcher.

Rank 0's output (progress) reaches the terminal; the other ranks' goes to log files. A rank's
error line goes to a file of the launcher's, which prints one line for the run (rank 0's, or
that of the rank that failed first by itself) and ends with that rank's exit status, like a
one-process run.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import sys
import tempfile
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path

# Set in the ranks `launch_training` starts.
LAUNCHED_ENV = "LEARN_DDP_LAUNCHED"
ERROR_DIR_ENV = "LEARN_DDP_ERROR_DIR"  # where each rank writes its one error line (learn.cli.report_error)


@contextlib.contextmanager
def _quiet_launcher() -> Iterator[None]:
    """Silence the elastic agent's own logging (rendezvous, 'Received 15 death signal', 'Sending
    process ... SIGTERM'): its loggers set their own levels, so logging is disabled outright in
    this process (it only launches) for the duration."""
    logging.disable(logging.CRITICAL)
    try:
        yield
    finally:
        logging.disable(logging.NOTSET)


def _message(log_dir: Path, error_dir: Path, rank: int, local_rank: int) -> str:
    """The one-line error a rank left (its error file), else the last line of its stderr log."""
    path = error_dir / f"rank{rank}.txt"
    if path.is_file():
        return path.read_text(errors="replace").strip()
    for log in sorted(log_dir.glob(f"*/attempt_*/{local_rank}/stderr.log")):
        lines = [line.strip() for line in log.read_text(errors="replace").splitlines() if line.strip()]
        if lines:
            return lines[-1]
    return ""


def exit_status(code: int) -> int:
    """A child's exit code as a shell reports it (killed by signal s: 128 + s)."""
    return 128 - code if code < 0 else code


def launch_training(argv: Sequence[str], nproc: int, threads: int) -> int:
    """Run `python -m learn <argv> --threads <threads>` in `nproc` local processes (one
    rendezvous on a free port, no restarts); returns the exit status of the run: 0, or the
    status of the first rank that failed (its one-line message printed when it was not rank 0)."""
    from torch.distributed.elastic.multiprocessing import DefaultLogsSpecs, Std
    from torch.distributed.elastic.multiprocessing.api import SignalException
    from torch.distributed.elastic.multiprocessing.errors import ChildFailedError
    from torch.distributed.launcher.api import LaunchConfig, elastic_launch

    log_dir = Path(tempfile.mkdtemp(prefix="learn-ddp-"))
    error_dir = log_dir / "errors"
    error_dir.mkdir()
    config = LaunchConfig(
        min_nodes=1, max_nodes=1, nproc_per_node=nproc, run_id=str(uuid.uuid4()), rdzv_backend="c10d",
        rdzv_endpoint="localhost:0", max_restarts=0, monitor_interval=0.1, start_method="spawn",
        logs_specs=DefaultLogsSpecs(log_dir=str(log_dir), redirects={r: Std.ALL for r in range(1, nproc)}))
    args = ["-m", "learn", *argv, "--threads", str(threads)]
    os.environ[LAUNCHED_ENV] = "1"  # the ranks leave the interrupt message to this process
    os.environ[ERROR_DIR_ENV] = str(error_dir)  # ... and their error lines, printed here once
    try:
        with _quiet_launcher():
            elastic_launch(config, sys.executable)(*args)
        return 0
    except ChildFailedError as exc:
        # The rank that failed by itself (positive status; the others may have been stopped by the
        # agent): rank 0 when it did, else the first; its line is the one printed.
        own = {r: f for r, f in exc.failures.items() if f.exitcode > 0}
        rank = 0 if 0 in own else min(own, key=lambda r: own[r].timestamp) if own else exc.get_first_failure()[0]
        failure = exc.failures[rank]
        if line := _message(log_dir, error_dir, rank, failure.local_rank):
            print(line if line.startswith("learn:") or rank == 0 else f"learn: error: rank {rank}: {line}",
                  file=sys.stderr)
        return exit_status(failure.exitcode)
    except SignalException as exc:  # SIGTERM / SIGINT to the launcher: the workers were stopped
        how = "stopped by SIGTERM" if int(exc.sigval) == 15 else "interrupted"
        print(f"learn: {how}; `learn train --resume` continues from the last finished epoch", file=sys.stderr)
        return 128 + int(exc.sigval)
    finally:
        os.environ.pop(LAUNCHED_ENV, None)
        os.environ.pop(ERROR_DIR_ENV, None)
        shutil.rmtree(log_dir, ignore_errors=True)
