"""Output folders that appear whole or not at all: `staged_output(out)` writes into a hidden
sibling folder and moves its files into `out` only when everything succeeded, so an error
half-way through `learn eval` or `learn infer` leaves `--out` as it was."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from synth.errors import ConfigError


@contextmanager
def staged_output(out: str | Path) -> Iterator[Path]:
    """Yield a fresh staging folder next to `out`; on success move every file in it to the same
    place under `out` (created when missing; other files in it are kept), on an exception remove
    the staging folder and any parent folders this call created, and re-raise."""
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    missing = [p for p in (out.parent, *out.parent.parents) if not p.exists()]
    stage = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(stage, ignore_errors=True)
    try:
        stage.mkdir(parents=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        for folder in missing:  # deepest first
            try:
                folder.rmdir()
            except OSError:
                break
        raise
    for src in sorted(p for p in stage.rglob("*") if not p.is_dir()):
        dst = out / src.relative_to(stage)
        dst.parent.mkdir(parents=True, exist_ok=True)
        os.replace(src, dst)
    shutil.rmtree(stage, ignore_errors=True)
