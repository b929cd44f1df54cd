"""Output folders of the learn commands.

- `staged_output(out)`: folders that appear whole or not at all (`learn eval`, `learn infer`):
  written into a hidden sibling folder whose files move into `out` only when everything
  succeeded, so an error, Ctrl-C or SIGTERM half-way leaves `--out` as it was.
- `RunLock(run)`: one `learn train` at a time per run folder (the render lock's mechanism,
  synth.sequence.lock: a flock on <run>/.learn-train.lock holding the owner's pid), so that two
  trainings never mix their config.json, checkpoints and metrics.jsonl.
- `missing_folders` / `remove_unfinished_run`: a run folder that a failed or stopped `learn
  train` created and in which no epoch finished is removed again (nothing to resume in it).
- `write_error`: the one line for a file that could not be written (a full disk, ...).
"""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from synth.errors import ConfigError, UserError
from synth.sequence.lock import SequenceLock, SequenceLockedError, lock_holder

RUN_LOCK_FILE = ".learn-train.lock"
# Set by the launcher of `learn train --nproc` (learn.cli) to the run folder whose RunLock it holds.
RUN_LOCK_ENV = "LEARN_RUN_LOCK_HELD"
# Errors of the device or file system, not of the program: reported in one line (exit 2).
WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS})
CHECKPOINTS = ("last.pt", "best.pt")


class OutputWriteError(UserError, OSError):
    """A file of the output could not be written (full disk, quota, read-only file system...)."""


def write_error(path: str | Path, exc: OSError, hint: str = "") -> OutputWriteError:
    """The one-line error for `exc` raised while writing `path` ('cannot write PATH: No space
    left on device (ENOSPC)'), with `hint` appended after '; '."""
    name = errno.errorcode.get(exc.errno or 0, "")
    cause = f"{exc.strerror or type(exc).__name__}" + (f" ({name})" if name else "")
    return OutputWriteError(f"cannot write {path}: {cause}" + (f"; {hint}" if hint else ""))


@contextmanager
def staged_output(out: str | Path) -> Iterator[Path]:
    """Yield a fresh staging folder next to `out`; on success move every file in it to the same
    place under `out` (created when missing; other files in it are kept), on an exception
    (Ctrl-C and SIGTERM included) remove the staging folder and any parent folders this call
    created, and re-raise; an OSError of the disk (WRITE_ERRNOS) becomes an OutputWriteError."""
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    missing = missing_folders(out.parent)
    stage = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(stage, ignore_errors=True)
    try:
        stage.mkdir(parents=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    try:
        yield stage
        for src in sorted(p for p in stage.rglob("*") if not p.is_dir()):
            dst = out / src.relative_to(stage)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
    except BaseException as exc:
        shutil.rmtree(stage, ignore_errors=True)
        remove_empty_folders(missing)
        if isinstance(exc, OSError) and not isinstance(exc, UserError) and exc.errno in WRITE_ERRNOS:
            raise write_error(exc.filename or out, exc, f"nothing was written to {out}") from None
        raise
    shutil.rmtree(stage, ignore_errors=True)


def missing_folders(path: str | Path) -> list[Path]:
    """`path` and those of its parents that do not exist, deepest first."""
    path = Path(path).absolute()
    return [p for p in (path, *path.parents) if not p.exists()]


def remove_empty_folders(folders: list[Path]) -> None:
    """Remove `folders` (deepest first, as missing_folders gives them) while they are empty."""
    for folder in folders:  # deepest first
        try:
            folder.rmdir()
        except OSError:
            break


def remove_unfinished_run(out: str | Path, created: list[Path]) -> bool:
    """Remove the run folder `out` when this command created it (`created`: missing_folders(out)
    before it started) and no checkpoint was written into it (no epoch finished: nothing to
    resume), then the parent folders it created; returns whether it did."""
    out = Path(out).absolute()
    if not created or created[0] != out or any((out / name).exists() for name in CHECKPOINTS):
        return False
    shutil.rmtree(out, ignore_errors=True)
    remove_empty_folders(created[1:])
    return True


class RunLockedError(ConfigError):
    """Another `learn train` is writing into the run folder."""


def run_locked_message(root: Path, owner: str) -> str:
    return (f"run folder {str(root)!r} is in use by another learn train ({owner}); wait for it to finish, "
            "or stop it and use --resume")


def run_lock_holder(root: str | Path) -> str | None:
    """Who holds the training lock of the run folder `root` ('pid N'), or None when nobody
    does (no lock file, or a stale one: its owner died). Writes nothing."""
    return lock_holder(Path(root), RUN_LOCK_FILE)


def check_run_unlocked(root: str | Path) -> None:
    """RunLockedError (one line, naming the holder) when a training holds the run folder `root`."""
    holder = run_lock_holder(root)
    if holder is not None:
        raise RunLockedError(run_locked_message(Path(root), holder))


class RunLock(SequenceLock):
    """The training lock of one run folder (created when missing), held from `acquire` to
    `release`; `acquire` raises RunLockedError naming the process that holds it."""

    def __init__(self, root: str | Path) -> None:
        super().__init__(Path(root), RUN_LOCK_FILE)

    def acquire(self) -> RunLock:
        try:
            super().acquire()
        except SequenceLockedError:
            raise RunLockedError(run_locked_message(self.root, run_lock_holder(self.root) or "pid unknown")) from None
        except OSError as exc:
            raise ConfigError(f"--out {self.root}: cannot write there ({exc.strerror or exc})") from None
        return self


@contextmanager
def held_run_lock(root: str | Path, held: bool) -> Iterator[None]:
    """RunLock(root) for the block, unless `held` (the lock is held already, e.g. by the
    launcher of a multi-process run)."""
    if held:
        yield
        return
    with RunLock(root):
        yield


__all__ = ["CHECKPOINTS", "RUN_LOCK_ENV", "RUN_LOCK_FILE", "OutputWriteError", "RunLock", "RunLockedError",
           "check_run_unlocked", "held_run_lock", "missing_folders", "remove_empty_folders",
           "remove_unfinished_run", "run_lock_holder", "staged_output", "write_error"]
