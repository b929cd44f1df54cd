"""`learn train --nproc N`: the run started as N processes by torch's elastic launcher, as
`torchrun --standalone --nproc-per-node N -m learn train ...` would, with a quiet launcher.

Rank 0's output (progress, messages) reaches the terminal; the other ranks' goes to log files
that are read only to report a failure that rank 0 did not: the command ends with one line and
the failing rank's exit status, like a one-process run.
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


def _last_line(log_dir: Path, local_rank: int) -> str:
    """The last non-empty line of a rank's stderr log ('' when there is none)."""
    for path in sorted(log_dir.glob(f"*/attempt_*/{local_rank}/stderr.log")):
        lines = [line.strip() for line in path.read_text(errors="replace").splitlines() if line.strip()]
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
    config = LaunchConfig(
        min_nodes=1, max_nodes=1, nproc_per_node=nproc, run_id=str(uuid.uuid4()), rdzv_backend="c10d",
        rdzv_endpoint="localhost:0", max_restarts=0, monitor_interval=0.1, start_method="spawn",
        logs_specs=DefaultLogsSpecs(log_dir=str(log_dir), redirects={r: Std.ALL for r in range(1, nproc)}))
    args = ["-m", "learn", *argv, "--threads", str(threads)]
    os.environ[LAUNCHED_ENV] = "1"  # the ranks leave the interrupt message to this process
    try:
        with _quiet_launcher():
            elastic_launch(config, sys.executable)(*args)
        return 0
    except ChildFailedError as exc:
        if 0 in exc.failures:  # rank 0 printed its own message
            return exit_status(exc.failures[0].exitcode)
        rank, failure = exc.get_first_failure()
        if line := _last_line(log_dir, failure.local_rank):
            print(f"{line} (rank {rank})" if line.startswith("learn:") else f"learn: error: rank {rank}: {line}",
                  file=sys.stderr)
        return exit_status(failure.exitcode)
    except SignalException as exc:  # SIGTERM / SIGINT to the launcher: the workers were stopped
        print("learn: interrupted; `learn train --resume` continues from the last finished epoch", file=sys.stderr)
        return 128 + int(exc.sigval)
    finally:
        os.environ.pop(LAUNCHED_ENV, None)
        shutil.rmtree(log_dir, ignore_errors=True)
