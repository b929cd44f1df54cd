"""Reading a sequence folder: `open_sequence(path)` -> `Sequence` (camera, frames, streams, poses).

The camera is the one stored in meta.json (after augmentation, randomization or a rig: the
camera the frames were taken with), never rebuilt from a preset. Folders without meta.json
(VR-Caps-style exports with only cam.txt) open with `require_meta=False`: a pinhole camera
from cam.txt and the frames found in Frames/.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from synth.errors import DataError
from synth.io.camera_files import camera_from_meta, read_cam_txt
from synth.io.frame_table import read_frame_table
from synth.io.poses import read_tum, read_vrcaps_csv
from synth.sequence.layout import (
    CAM_TXT,
    FORMAT_VERSION,
    FRAMES_CSV,
    POSES_DIR,
    TUM_FILE,
    SequenceLayout,
    poses_csv_name,
)
from synth.sequence.meta import read_meta
from synth.sequence.streams import STREAM_NAMES, StreamOptions, stream

FRAME_RE = re.compile(r"^image_(\d+)\.png$")


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG header without decoding the image. Raises DataError."""
    try:
        with open(path, "rb") as f:
            head = f.read(24)
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n":
        raise DataError(f"{path}: not a PNG file")
    return struct.unpack(">II", head[16:24])


@dataclass(frozen=True)
class Sequence:
    """An opened sequence folder. Pixel arrays follow the streams' conventions (see
    synth.sequence.streams): rgb (H, W, 3) uint8, depth (H, W) float32 metres."""

    root: Path
    meta: dict | None  # None for a folder without meta.json
    camera: Any  # CameraModel, KannalaBrandtCamera or ScaramuzzaCamera
    indices: list[int]  # frames whose RGB file exists, ascending
    times: np.ndarray | None  # (N,) seconds, one per pose row
    poses: np.ndarray | None  # (N, 4, 4) camera-to-world, row i = frame i
    poses_file: Path | None

    @property
    def name(self) -> str:
        return self.root.name

    @property
    def organ(self) -> str:
        return str((self.meta or {}).get("organ", "colon"))

    @property
    def layout(self) -> SequenceLayout:
        return SequenceLayout(self.root, self.organ)

    @property
    def fps(self) -> float:
        return float(self.camera.fps)

    @property
    def complete(self) -> bool:
        return self.meta is not None and self.meta.get("status") == "complete"

    def path(self, name: str, index: int) -> Path:
        """File of stream `name` for frame `index` (meta.json's pattern where it has one)."""
        pattern = ((self.meta or {}).get("files") or {}).get(name)
        return self.root / pattern.format(index=index) if pattern else stream(name).path(self.root, index)

    def has(self, name: str) -> bool:
        """Whether the stream `name` has a file for the first frame."""
        return bool(self.indices) and self.path(name, self.indices[0]).is_file()

    def written(self, name: str) -> bool:
        """Whether the render wrote stream `name`: meta.json documents its encoding (depth EXR,
        normals, flow), it is always written (RGB, 16-bit depth), or frame 0 has it (masks)."""
        s = stream(name)
        if s.meta_key:
            return bool((self.meta or {}).get(s.meta_key))
        return s.enabled(StreamOptions(write_exr=False)) or self.has(name)

    @property
    def streams(self) -> tuple[str, ...]:
        """The per-frame streams present (their names, see STREAMS)."""
        return tuple(n for n in STREAM_NAMES if self.has(n))

    def read(self, name: str, index: int) -> Any:
        """Decode frame `index` of stream `name`, or None when that file does not exist."""
        path = self.path(name, index)
        if not path.is_file():
            return None
        try:
            return stream(name).decode(path, self.meta or {})
        except (OSError, ValueError, KeyError) as exc:
            raise DataError(f"cannot read {str(path)!r}: {exc}") from None

    def rgb(self, index: int) -> np.ndarray:
        out = self.read("rgb", index)
        if out is None:
            raise DataError(f"{str(self.path('rgb', index))!r}: missing frame")
        return out

    def depth(self, index: int) -> np.ndarray | None:
        """(H, W) float32 z-depth in metres (EXR if present, else the 16-bit PNG), or None."""
        exr = self.read("depth_exr", index)
        if exr is not None:
            return exr
        return self.read("depth_png", index) if (self.meta or {}).get("depth_png") else None

    def mask(self, index: int) -> np.ndarray | None:
        """(H, W) uint8 polyp mask (255 = polyp), or None."""
        return self.read("mask", index)

    def light_table(self) -> dict[str, np.ndarray] | None:
        """frames.csv (frame, time_s, light_gain, luminance), or None."""
        path = self.root / FRAMES_CSV
        return read_frame_table(path) if path.is_file() else None


def _poses(root: Path, meta: dict | None) -> tuple[np.ndarray | None, np.ndarray | None, Path | None]:
    files = (meta or {}).get("files") or {}
    tum = root / files.get("tum", f"{POSES_DIR}/{TUM_FILE}")
    if meta is not None:
        csv = root / files.get("poses_csv", f"{POSES_DIR}/{poses_csv_name(str(meta.get('organ', 'colon')))}")
    else:
        found = sorted((root / POSES_DIR).glob("*_position_rotation.csv")) if (root / POSES_DIR).is_dir() else []
        csv = found[0] if found else root / POSES_DIR / "none"
    for path, reader in ((tum, read_tum), (csv, read_vrcaps_csv)):
        if path.is_file():
            try:
                times, poses = reader(path)
            except DataError:
                raise  # names the file and row already
            except (OSError, ValueError) as exc:
                raise DataError(f"cannot read the poses {str(path)!r}: {exc}") from None
            return times, poses, path
    return None, None, None


def read_intrinsics(root: Path) -> np.ndarray:
    """K (3, 3) from the sequence's cam.txt. Raises DataError naming the file."""
    cam_txt = root / CAM_TXT
    if not cam_txt.is_file():
        raise DataError(f"{cam_txt}: missing (3x3 intrinsic matrix)")
    try:
        return read_cam_txt(cam_txt)
    except ValueError:
        raise DataError(f"{cam_txt}: expected 9 numbers") from None


def _camera_from_cam_txt(root: Path, indices: list[int]) -> Any:
    from synth.geometry.camera import CameraModel

    K = read_intrinsics(root)
    width, height = png_size(stream("rgb").path(root, indices[0])) if indices else (0, 0)
    return CameraModel(root.name, width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2], skew=K[0, 1])


def _scan_frames(root: Path) -> list[int]:
    frames_dir = root / stream("rgb").folder
    if not frames_dir.is_dir():
        return []
    return sorted(int(m.group(1)) for p in frames_dir.iterdir() if (m := FRAME_RE.match(p.name)))


# What an unfinished folder's status means, and how to finish it.
UNFINISHED = {
    "rendering": "a render in progress or interrupted: finish it with synth render --resume",
    "augmenting": "an augment in progress or interrupted: run synth augment again with --overwrite",
}


def check_readable(root: Path, meta: dict, allow_partial: bool = False) -> None:
    """The reader rule: a folder written by a newer synth (format_version above this one's) or
    not finished (status other than 'complete', unless `allow_partial`) is refused in one
    line (DataError). Every command that reads a sequence goes through it (open_sequence)."""
    version = meta.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= FORMAT_VERSION:
        raise DataError(f"{str(root)!r}: format_version {version!r} is not one this synth reads "
                        f"(1..{FORMAT_VERSION}); read it with the synth that wrote it")
    status = meta.get("status")
    if status != "complete" and not allow_partial:
        why = UNFINISHED.get(status, "not written by a finished synth command")
        raise DataError(f"{str(root)!r} is not complete (status {status!r}: {why}); "
                        f"--allow-partial reads it as it is where a command offers it")


def open_sequence(path: str | Path, require_meta: bool = True, allow_partial: bool = False) -> Sequence:
    """Open the sequence folder `path`. Raises DataError (one line) when it is not a folder,
    has no (valid) meta.json (unless `require_meta` is False), is unfinished or of a newer
    format (check_readable; `allow_partial` reads an unfinished one), has no frames, or a bad
    camera."""
    root = Path(path)
    if not root.is_dir():
        raise DataError(f"{str(root)!r} is not a folder (expected a sequence folder from synth render)")
    meta = read_meta(root) if require_meta or (root / "meta.json").is_file() else None
    if meta is not None:
        check_readable(root, meta, allow_partial)
        try:
            n = int(meta.get("frames", 0))
        except (TypeError, ValueError):
            raise DataError(f"{str(root / 'meta.json')!r}: 'frames' is not an integer") from None
        pattern = (meta.get("files") or {}).get("rgb") or stream("rgb").pattern()
        indices = [i for i in range(n) if (root / pattern.format(index=i)).is_file()]
        try:
            camera = camera_from_meta(meta)
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"{str(root / 'meta.json')!r}: invalid camera block ({exc})") from None
    else:
        indices = _scan_frames(root)
        camera = _camera_from_cam_txt(root, indices)
    if not indices:
        raise DataError(f"{str(root)!r} holds no frames (no {stream('rgb').pattern().format(index=0)})")
    times, poses, poses_file = _poses(root, meta)
    return Sequence(root, meta, camera, indices, times, poses, poses_file)
