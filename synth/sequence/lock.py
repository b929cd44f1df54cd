"""One render at a time per sequence folder: a lock file holding the owner's pid.

The owner holds an advisory lock (flock) on <sequence>/.synth-render.lock for the whole render,
so the kernel releases it when the owner dies, however it dies: a lock file whose flock nobody
holds is stale (its owner was killed) and the next render takes it over. Where the file
system has no flock, the pid in the file decides (stale when no such process runs on this host).
"""

from __future__ import annotations

import contextlib
import errno
import os
import socket
import time
from pathlib import Path

from synth.errors import ConfigError
from synth.sequence.layout import LOCK_FILE

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows
    fcntl = None

ACQUIRE_RETRY_S = 1.0  # another process may hold the flock for an instant while it checks the lock
NO_FLOCK_ERRNOS = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL}


class SequenceLockedError(ConfigError):
    """Another process is rendering into the sequence folder."""


def _locked_message(root: Path, owner: str) -> str:
    return (f"sequence folder {str(root)!r} is being rendered by another synth process ({owner}); "
            "wait for it to finish, or stop it and use --resume")


def _read_owner(path: Path) -> tuple[int | None, str]:
    """(pid, host) written in the lock file `path`; pid None when unreadable."""
    try:
        words = path.read_text().split()
        return int(words[0]), words[1] if len(words) > 1 else ""
    except (OSError, ValueError, IndexError):
        return None, ""


def _owner_text(pid: int | None, host: str) -> str:
    if pid is None:
        return "pid unknown"
    return f"pid {pid}" + (f" on {host}" if host and host != socket.gethostname() else "")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _held_without_flock(path: Path) -> bool:
    """The fallback where flock is unavailable: does the pid in the lock file still run here?"""
    pid, host = _read_owner(path)
    if pid is None or pid == os.getpid():
        return False
    if host and host != socket.gethostname():
        return True  # cannot check another host's processes
    return _pid_alive(pid)


def lock_holder(root: Path, name: str = LOCK_FILE) -> str | None:
    """Who holds the lock `name` (default: the render lock) of the folder `root` ('pid N'), or
    None when nobody does (no lock file, or a stale one). Writes nothing."""
    path = Path(root) / name
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        if fcntl is None:
            return _owner_text(*_read_owner(path)) if _held_without_flock(path) else None
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _owner_text(*_read_owner(path))
        except OSError as exc:
            if exc.errno in NO_FLOCK_ERRNOS:
                return _owner_text(*_read_owner(path)) if _held_without_flock(path) else None
            raise
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def check_unlocked(root: Path) -> None:
    """Raise SequenceLockedError (one line) when another process renders into `root`."""
    holder = lock_holder(root)
    if holder is not None:
        raise SequenceLockedError(_locked_message(Path(root), holder))


class SequenceLock:
    """The render lock of one sequence folder (or, with `name`, another lock file of that
    mechanism, e.g. learn's run lock), held from `acquire` to `release`."""

    def __init__(self, root: Path, name: str = LOCK_FILE) -> None:
        self.root = Path(root)
        self.path = self.root / name
        self.fd: int | None = None

    def acquire(self) -> SequenceLock:
        """Take the lock (creating the folder), or raise SequenceLockedError (one line)."""
        self.root.mkdir(parents=True, exist_ok=True)
        deadline = time.monotonic() + ACQUIRE_RETRY_S
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                if self._try_lock(fd):
                    st = os.fstat(fd)
                    try:
                        same = os.stat(self.path).st_ino == st.st_ino
                    except FileNotFoundError:
                        same = False
                    if same:  # not a file its previous owner removed while we opened it
                        os.ftruncate(fd, 0)
                        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
                        self.fd, fd = fd, None
                        return self
                elif time.monotonic() > deadline:
                    raise SequenceLockedError(_locked_message(self.root, _owner_text(*_read_owner(self.path))))
            finally:
                if fd is not None:
                    os.close(fd)
            time.sleep(0.05)

    def _try_lock(self, fd: int) -> bool:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return True
            except BlockingIOError:
                return False
            except OSError as exc:
                if exc.errno not in NO_FLOCK_ERRNOS:
                    raise
        return not _held_without_flock(self.path)

    def release(self) -> None:
        """Remove the lock file and let go of it (idempotent)."""
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self.fd)  # closing the descriptor ends the flock
        self.fd = None

    def __enter__(self) -> SequenceLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


__all__ = ["SequenceLock", "SequenceLockedError", "check_unlocked", "lock_holder"]
