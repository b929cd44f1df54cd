"""Atomic file writes: write beside the target, then rename over it."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from pathlib import Path

TMP_PREFIX = ".tmp-"


def _temp_path(path: Path) -> Path:
    """Hidden temporary name next to `path`, unique per process and thread, same suffix (some
    writers choose the format by it). A fixed name, not mkstemp's random one: ~4x less
    overhead per file, which counts for the per-frame writers."""
    return path.with_name(f"{TMP_PREFIX}{path.stem}.{os.getpid()}-{threading.get_ident()}{path.suffix}")


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> None:
    """Call `write(tmp_path)` to create a temporary file next to `path`, then rename it to
    `path`. Readers never see a partial file; on error the temporary file is removed."""
    path = Path(path)
    tmp_path = _temp_path(path)
    try:
        write(tmp_path)
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    atomic_write(path, lambda p: p.write_bytes(data))


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))
