"""Indexing and validating sequence folders written by `synth render` for training.

Folders are opened with `synth.sequence.open_sequence` (the camera stored in meta.json; a
VR-Caps-style folder without meta.json gets a pinhole camera from cam.txt) and checked for what
training needs: at least 3 frames numbered 0..N-1 without gaps, one frame size matching the
camera, every PNG complete (its chunks walk to IEND and pass their CRC: a truncated frame is found
before anything is written, not 50 s into training), cam.txt agreeing with meta.json, one pose
row per frame with finite numbers and increasing timestamps. Problems raise DataError naming
the file.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.errors import DataError
from synth.geometry.camera import CameraModel
from synth.io.poses import read_vrcaps_csv
from synth.sequence.layout import POSES_DIR
from synth.sequence.reader import Sequence, open_sequence, png_size, read_intrinsics
from synth.sequence.streams import stream

__all__ = ["DataError", "SequenceInfo", "check_png", "find_sequences", "load_sequence", "png_size"]
MIN_FRAMES = 3


@dataclass(frozen=True)
class SequenceInfo:
    root: Path
    frames: list[Path]
    camera: CameraModel
    depths: list[Path] | None  # float32 EXR z-depth per frame, when present
    poses_csv: Path | None

    @property
    def name(self) -> str:
        return self.root.name

    def __len__(self) -> int:
        return len(self.frames)


def check_png(path: Path) -> None:
    """Raise DataError unless `path` is a complete PNG: every chunk whole and passing its CRC,
    ending with IEND (cheap: no decoding; catches truncated and corrupted files)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise DataError(f"{path}: not a PNG file")
    pos = 8
    while pos + 12 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        end = pos + 12 + length
        if end > len(data):
            break
        if zlib.crc32(data[pos + 4:end - 4]) != struct.unpack(">I", data[end - 4:end])[0]:
            raise DataError(f"{path}: damaged PNG (chunk {kind.decode('latin-1')!r} at byte {pos} fails its CRC)")
        if kind == b"IEND":
            return
        pos = end
    raise DataError(f"{path}: truncated PNG ({len(data)} bytes, ends before its IEND chunk)")


def _check_frames(seq: Sequence) -> list[Path]:
    frames_dir = seq.root / stream("rgb").folder
    if len(seq.indices) < MIN_FRAMES:
        raise DataError(f"{frames_dir}: needs at least {MIN_FRAMES} frames, found {len(seq.indices)}")
    for expected, idx in enumerate(seq.indices):
        if idx != expected:
            raise DataError(f"{seq.path('rgb', expected)}: missing frame (frames must be numbered 0..N-1 without gaps)")
    frames = [seq.path("rgb", i) for i in seq.indices]
    size = (seq.camera.width, seq.camera.height)
    for p in frames:
        if png_size(p) != size:
            raise DataError(f"{p}: size {png_size(p)} differs from the camera's {size}")
        check_png(p)
    return frames


def _check_cam_txt(seq: Sequence) -> None:
    K = read_intrinsics(seq.root)
    if not np.allclose(seq.camera.K, K, atol=1e-6):
        raise DataError(f"{seq.root / 'cam.txt'}: K differs from the camera in {seq.root / 'meta.json'}")


def load_sequence(root: str | Path) -> SequenceInfo:
    """Index and validate one sequence folder."""
    root = Path(root)
    if not (root / stream("rgb").folder).is_dir():
        raise DataError(f"{root / stream('rgb').folder}: missing (no frames)")
    seq = open_sequence(root, require_meta=False)
    _check_cam_txt(seq)
    frames = _check_frames(seq)
    depths = [seq.path("depth_exr", i) for i in seq.indices]
    missing = [d for d in depths if not d.is_file()]
    if missing and (len(missing) < len(depths) or seq.written("depth_exr")):
        # a folder whose render wrote depth must have all of it: without one frame the depth
        # validation would silently drop every depth metric
        raise DataError(f"{missing[0]}: missing depth frame ({len(missing)} of {len(depths)} missing); "
                        f"finish the render with synth render --resume, or render it again")
    if missing:
        depths = None
    poses = sorted((root / POSES_DIR).glob("*_position_rotation.csv")) if (root / POSES_DIR).is_dir() else []
    poses_csv = poses[0] if poses else None
    if poses_csv is not None:
        times, _ = read_vrcaps_csv(poses_csv)  # DataError naming the row of a bad cell
        if len(times) != len(frames):
            raise DataError(f"{poses_csv}: {len(times)} pose rows for {len(frames)} frames")
    return SequenceInfo(root, frames, seq.camera, depths, poses_csv)


def find_sequences(paths: list[str | Path]) -> list[SequenceInfo]:
    """Each path is a sequence folder or a folder of sequence folders."""
    frames = stream("rgb").folder
    out = []
    for path in map(Path, paths):
        if not path.is_dir():
            raise DataError(f"{path}: not a folder")
        if (path / frames).is_dir():
            out.append(load_sequence(path))
            continue
        children = sorted(p for p in path.iterdir() if (p / frames).is_dir())
        if not children:
            raise DataError(f"{path}: holds no sequence (no {frames}/ folder in it or its sub-folders)")
        out.extend(load_sequence(p) for p in children)
    return out
