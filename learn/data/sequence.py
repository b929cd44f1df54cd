"""Reading and validating sequence folders written by `synth render`.

A sequence folder holds Frames/image_NNNNNN.png, cam.txt (3x3 K) and meta.json (camera model
with OpenCV distortion); optionally Pixelwise Depths/depth_NNNNNN.exr and
Poses/<organ>_position_rotation.csv. Problems raise DataError naming the file.
"""

from __future__ import annotations

import json
import re
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.errors import DataError
from synth.geometry.camera import CameraModel
from synth.io.camera_files import camera_from_meta

FRAME_RE = re.compile(r"^image_(\d+)\.png$")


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


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG header without decoding the image."""
    with open(path, "rb") as f:
        head = f.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n":
        raise DataError(f"{path}: not a PNG file")
    return struct.unpack(">II", head[16:24])


def _camera(root: Path, width: int, height: int) -> CameraModel:
    cam_txt = root / "cam.txt"
    if not cam_txt.is_file():
        raise DataError(f"{cam_txt}: missing (3x3 intrinsic matrix)")
    try:
        K = np.array(cam_txt.read_text().split(), dtype=float).reshape(3, 3)
    except ValueError as exc:
        raise DataError(f"{cam_txt}: expected 9 numbers") from exc
    meta = root / "meta.json"
    if not meta.is_file():
        return CameraModel(root.name, width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2], skew=K[0, 1])
    m = json.loads(meta.read_text())
    cam = m.get("camera", {})
    if not np.allclose(np.array(cam.get("K", K)), K, atol=1e-6):
        raise DataError(f"{cam_txt}: K differs from the camera in {meta}")
    if (cam.get("width", width), cam.get("height", height)) != (width, height):
        raise DataError(f"{meta}: camera size {cam.get('width')}x{cam.get('height')} != frames {width}x{height}")
    try:
        return camera_from_meta({"camera": {"preset": root.name, "width": width, "height": height, **cam}})
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{meta}: invalid camera block ({exc})") from exc


def load_sequence(root: str | Path) -> SequenceInfo:
    """Index and validate one sequence folder."""
    root = Path(root)
    frames_dir = root / "Frames"
    if not frames_dir.is_dir():
        raise DataError(f"{frames_dir}: missing (no frames)")
    indexed = sorted((int(m.group(1)), p) for p in frames_dir.iterdir() if (m := FRAME_RE.match(p.name)))
    if len(indexed) < 3:
        raise DataError(f"{frames_dir}: needs at least 3 frames, found {len(indexed)}")
    width = len(indexed[0][1].name) - len("image_.png")
    for expected, (idx, _) in enumerate(indexed):
        if idx != expected:
            missing = frames_dir / f"image_{expected:0{width}d}.png"
            raise DataError(f"{missing}: missing frame (frames must be numbered 0..N-1 without gaps)")
    frames = [p for _, p in indexed]
    size = png_size(frames[0])
    for p in frames[1:]:
        if png_size(p) != size:
            raise DataError(f"{p}: size {png_size(p)} differs from {frames[0].name} {size}")
    camera = _camera(root, *size)
    depth_dir = root / "Pixelwise Depths"
    depths = [depth_dir / p.name.replace("image_", "depth_").replace(".png", ".exr") for p in frames]
    if not all(d.is_file() for d in depths):
        depths = None
    poses = sorted((root / "Poses").glob("*_position_rotation.csv")) if (root / "Poses").is_dir() else []
    poses_csv = poses[0] if poses else None
    if poses_csv is not None:
        rows = sum(1 for line in poses_csv.read_text().splitlines()[1:] if line.strip())
        if rows != len(frames):
            raise DataError(f"{poses_csv}: {rows} pose rows for {len(frames)} frames")
    return SequenceInfo(root, frames, camera, depths, poses_csv)


def find_sequences(paths: list[str | Path]) -> list[SequenceInfo]:
    """Each path is a sequence folder or a folder of sequence folders."""
    out = []
    for path in map(Path, paths):
        if not path.is_dir():
            raise DataError(f"{path}: not a folder")
        if (path / "Frames").is_dir():
            out.append(load_sequence(path))
            continue
        children = sorted(p for p in path.iterdir() if (p / "Frames").is_dir())
        if not children:
            raise DataError(f"{path}: holds no sequence (no Frames/ folder in it or its sub-folders)")
        out.extend(load_sequence(p) for p in children)
    return out
