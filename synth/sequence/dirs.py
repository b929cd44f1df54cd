"""Sequence folders on disk: the writable probe, prepare / resume / overwrite, temp cleanup.

Everything here validates before anything is written; problems raise ConfigError (one line).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from synth.errors import ConfigError, short
from synth.io.atomic import TMP_PREFIX
from synth.io.camera_files import read_meta_json
from synth.sequence.guard import check_output, resolve_path
from synth.sequence.layout import (
    BACK_STREAM_DIR,
    CAM_TXT,
    FORMAT,
    FORMAT_VERSION,
    FRAMES_CSV,
    LOCK_FILE,
    META_JSON,
    POSES_DIR,
    SequenceLayout,
)
from synth.sequence.lock import check_unlocked
from synth.sequence.meta import config_key
from synth.sequence.streams import STREAMS

STATES = ("absent", "complete", "partial", "stale")


def check_writable(out: Path, what: str = "output folder") -> None:
    """Raise ConfigError unless `out` is (or can be created as) a writable folder. Permissions
    alone do not tell (e.g. /proc accepts no new folders, even for root), so this creates and
    at once removes an empty folder in the nearest existing parent; it leaves nothing. A
    dangling symlink, a symlink loop or a pseudo file system is refused first (guard)."""
    probe = out = resolve_path(out, what)
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"{what} {str(out)!r} is not writable: {str(probe)!r} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {str(out)!r} is not writable (no write permission on {str(probe)!r})")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".synth-probe-", dir=probe))
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise ConfigError(f"{what} {short(str(out), 200)} is not writable: cannot create a folder in "
                          f"{short(str(probe), 200)} ({reason})") from None


def clear_temp_files(root: Path) -> None:
    """Remove the temporary files an interrupted atomic write left under `root`."""
    for tmp in root.rglob(f"{TMP_PREFIX}*"):
        tmp.unlink(missing_ok=True)


def _synth_meta(root: Path) -> dict | None:
    """meta.json of a sequence of this format in `root`, or None."""
    try:
        meta = read_meta_json(root / "meta.json")
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) and meta.get("format") == FORMAT else None


def _stored_config_key(meta: dict) -> dict:
    from synth.config import config_from_dict

    return config_key(config_from_dict(meta["config"]).to_dict())


def sequence_state(cfg: Any) -> str:
    """What <out>/<sequence name> holds for a cache deciding whether to reuse it: 'absent'
    (nothing there), 'complete' or 'partial' (a finished or interrupted render of this synth's
    format with `cfg`'s content settings: reuse or resume), or 'stale' (anything else)."""
    root = Path(cfg.out) / cfg.sequence_name
    if not root.exists():
        return "absent"
    meta = _synth_meta(root)
    try:
        same = (meta is not None and meta.get("format_version") == FORMAT_VERSION
                and _stored_config_key(meta) == config_key(cfg.to_dict()))
    except (ValueError, KeyError, TypeError):
        return "stale"
    if not same:
        return "stale"
    return {"complete": "complete", "rendering": "partial"}.get(meta.get("status"), "stale")


# What a render of this tool writes at the top of a sequence folder (a folder holding nothing
# else was started by it, even where meta.json is missing: a render of an earlier version).
OWN_NAMES = frozenset({META_JSON, CAM_TXT, FRAMES_CSV, POSES_DIR, BACK_STREAM_DIR, LOCK_FILE}
                      | {s.folder for s in STREAMS})


def _contents(root: Path) -> list[Path]:
    """The entries of `root` that count (not the render lock, not temporary files)."""
    return [p for p in root.iterdir() if p.name != LOCK_FILE and not p.name.startswith(TMP_PREFIX)]


def _has_frame_files(root: Path) -> bool:
    return any(p.is_file() for s in STREAMS if (root / s.folder).is_dir() for p in (root / s.folder).iterdir())


def prepare_render_dir(cfg: Any, overwrite: bool, resume: bool) -> SequenceLayout:
    """Validate the target folder of a render of `cfg` without writing anything.

    A folder that another process is rendering into is refused (synth.sequence.lock). One
    that a render of this tool started and did not finish is accepted by --overwrite and
    --resume: it holds meta.json (status 'rendering', written before any other file), or only
    the render lock and temporary files (treated as empty), or, from an earlier version, only
    names of this layout without meta.json (--overwrite; --resume while it holds no frame)."""
    if overwrite and resume:
        raise ConfigError("--overwrite and --resume exclude each other; choose one")
    out = check_output(cfg.out, what="output folder")  # not inside a sequence or run folder
    check_writable(out)
    layout = SequenceLayout(Path(cfg.out) / cfg.sequence_name, cfg.organ)
    root = layout.root
    if root.exists() and not root.is_dir():
        raise ConfigError(f"sequence path {str(root)!r} exists and is not a folder")
    if root.is_dir():
        check_unlocked(root)
    if root.is_dir() and (contents := _contents(root)):
        if not (overwrite or resume):
            raise ConfigError(f"sequence folder {str(root)!r} is not empty; use --overwrite or --resume")
        if not layout.meta.is_file():
            if all(p.name in OWN_NAMES for p in contents) and (overwrite or not _has_frame_files(root)):
                return layout  # started by an earlier version of this tool, nothing to keep
            raise ConfigError(f"refusing to reuse {str(root)!r}: it holds no meta.json of a synth sequence")
        meta = read_meta_json(layout.meta)
        if meta.get("format") != FORMAT:
            raise ConfigError(f"refusing to reuse {str(root)!r}: meta.json is not a {FORMAT}")
        if resume and meta.get("format_version") != FORMAT_VERSION:
            raise ConfigError(f"cannot --resume {str(root)!r}: written as format version {meta.get('format_version')}, "
                              f"this synth writes version {FORMAT_VERSION}; use --overwrite")
        if resume and meta.get("augmentation"):
            raise ConfigError(f"cannot --resume {str(root)!r}: it was written by synth augment, not rendered")
        if resume:
            old, new = _stored_config_key(meta), config_key(cfg.to_dict())
            if old != new:
                diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                raise ConfigError(
                    f"cannot --resume {str(root)!r}: it was rendered with different settings ({', '.join(diff)})"
                )
    return layout


def prepare_derived_dir(source: Path, out: Path, overwrite: bool) -> None:
    """Validate the folder of a sequence derived from `source` (synth augment) without writing:
    outside the source, empty or (with `overwrite`) a synth sequence, writable."""
    check_output(out, inputs=[source], what="output folder", may_be=("sequence",))
    src_r, out_r = source.resolve(), out.resolve()
    if out_r == src_r or src_r in out_r.parents or out_r in src_r.parents:
        raise ConfigError(f"output folder {str(out)!r} must lie outside the source sequence (and not contain it)")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"output path {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ConfigError(f"output folder {str(out)!r} is not empty; use --overwrite")
        if _synth_meta(out) is None:
            raise ConfigError(f"refusing to overwrite {str(out)!r}: it holds no meta.json of a synth sequence")
    check_writable(out)


def start_dir(root: Path, overwrite: bool) -> None:
    """Create (with `overwrite`: first empty, all but the render lock) the sequence folder
    `root` and clear stale temp files."""
    root.mkdir(parents=True, exist_ok=True)
    if overwrite:
        for p in root.iterdir():
            if p.name == LOCK_FILE:
                continue
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
    clear_temp_files(root)


__all__ = ["STATES", "check_writable", "clear_temp_files", "prepare_derived_dir", "prepare_render_dir",
           "sequence_state", "start_dir"]
