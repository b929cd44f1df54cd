"""The output guard every command calls before it writes: no command writes into its input.

`check_output(out, inputs)` refuses, in one line (ConfigError) and before anything is written:
- an `out` that is, or lies inside, one of the command's input folders (a sequence it reads,
  a run whose checkpoint it loads);
- an `out` inside any sequence folder or learn run folder found on disk (its own data would be
  mixed with theirs), and an `out` that is such a folder where the command does not write
  that kind (`may_be`);
- odd paths: the kernel's pseudo file systems (/proc, /sys, /dev), a dangling symlink, a
  symlink loop, a parent that is a file, a folder that cannot be written.
It returns the absolute path (symlinks resolved) that the command should write to.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterable
from pathlib import Path

from synth.errors import ConfigError, short
from synth.sequence.layout import CAM_TXT, FORMAT, META_JSON

PSEUDO_FILE_SYSTEMS = (Path("/proc"), Path("/sys"), Path("/dev"))
SCRATCH_UNDER_DEV = (Path("/dev/shm"),)  # a normal tmpfs: output may go there
MAX_SHOWN = 200  # characters of a path quoted in a message


def _show(path: object) -> str:
    """repr of a path for a message, cut in the middle beyond MAX_SHOWN characters."""
    text = repr(str(path))
    if len(text) <= MAX_SHOWN:
        return text
    half = (MAX_SHOWN - 3) // 2
    return text[:half] + "..." + text[-half:]
KINDS = ("sequence", "run")


def _meta_names_format(meta: Path) -> bool:
    """Whether `meta` is a readable file whose head names this format (the head only: a huge
    meta.json is not read whole). False when unreadable: the folder may still be a VR-Caps one."""
    try:
        with open(meta, "rb") as f:
            return FORMAT.encode() in f.read(4096)
    except OSError:
        return False


def folder_kind(path: Path) -> str | None:
    """'sequence' (a synth sequence: meta.json of this format, or a VR-Caps-style folder with
    Frames/ and cam.txt), 'run' (a learn run: config.json beside metrics.jsonl or a checkpoint),
    or None."""
    try:
        if not path.is_dir():
            return None
        if _meta_names_format(path / META_JSON):
            return "sequence"
        if (path / "Frames").is_dir() and (path / CAM_TXT).is_file():
            return "sequence"
        run_files = ("metrics.jsonl", "last.pt", "best.pt")
        if (path / "config.json").is_file() and any((path / n).is_file() for n in run_files):
            return "run"
    except OSError:
        return None
    return None


def resolve_path(path: str | Path, what: str = "--out") -> Path:
    """`path` made absolute with every symlink resolved. Raises ConfigError (one line) for an
    empty path, NUL characters, a symlink loop, a dangling symlink, or a pseudo file system."""
    text = str(path)
    if not text.strip():
        raise ConfigError(f"{what} must be a path, got an empty string")
    if "\0" in text:
        raise ConfigError(f"{what} must be a path without NUL characters, got {short(text)}")
    p = Path(text).expanduser()
    p = p if p.is_absolute() else Path.cwd() / p
    try:
        real = Path(os.path.realpath(p, strict=False))
        # realpath leaves a loop unresolved instead of failing: walk the components to tell
        probe = p
        while True:
            if probe.is_symlink() and not probe.exists():
                try:
                    os.stat(probe)
                except OSError as exc:
                    if exc.errno == errno.ELOOP:
                        raise  # a loop: the message below
                target = os.readlink(probe)
                raise ConfigError(f"{what} {_show(text)}: {_show(probe)} is a dangling symlink "
                                  f"(to {_show(target)}); give a real path")
            if probe.parent == probe:
                break
            probe = probe.parent
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ConfigError(f"{what} {_show(text)}: a symlink loop; give a real path") from None
        raise ConfigError(f"{what} {_show(text)}: cannot use this path ({exc.strerror or exc})") from None
    except RuntimeError:  # symlink loop on older Pythons
        raise ConfigError(f"{what} {_show(text)}: a symlink loop; give a real path") from None
    for pseudo in PSEUDO_FILE_SYSTEMS:
        if any(real == ok or ok in real.parents for ok in SCRATCH_UNDER_DEV):
            break
        if real == pseudo or pseudo in real.parents:
            raise ConfigError(f"{what} {_show(text)}: {pseudo} is the kernel's, not a place for output; "
                              f"give a folder on a disk")
    return real


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def check_output(out: str | Path, inputs: Iterable[str | Path] = (), what: str = "--out",
                 may_be: tuple[str, ...] = ()) -> Path:
    """The absolute, resolved `out` after the checks in the module docstring; `inputs`: the
    folders the command reads (sequences, run folders); `may_be`: folder kinds ('sequence',
    'run') that `out` itself may be (e.g. 'run' for `learn train --resume`)."""
    real = resolve_path(out, what)
    for src in inputs:
        src_real = resolve_path(src, "input")
        if _inside(real, src_real):
            where = "is" if real == src_real else "lies inside"
            raise ConfigError(f"{what} {_show(out)} {where} the input {_show(src)}: "
                              f"no command writes into its input; choose a folder outside it")
    for folder in (real, *real.parents):
        kind = folder_kind(folder)
        if kind is None:
            continue
        if folder == real:
            if kind in may_be:
                continue
            maker = "synth render" if kind == "sequence" else "learn train"
            raise ConfigError(f"{what} {_show(out)} is a {kind} folder (written by {maker}); "
                              f"choose a new folder")
        raise ConfigError(f"{what} {_show(out)} lies inside the {kind} folder {_show(folder)}; "
                          f"choose a folder outside it")
    probe = real
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe != real and not probe.is_dir():
        raise ConfigError(f"{what} {_show(out)} cannot be created: {_show(probe)} is a file")
    if not os.access(probe if probe.is_dir() else probe.parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {_show(out)} is not writable (no write permission on "
                          f"{_show(probe)})")
    return real


__all__ = ["KINDS", "check_output", "folder_kind", "resolve_path"]
