"""cam.txt (the 3x3 intrinsic matrix, as SC-SfMLearner-style loaders read it) and meta.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from synth.geometry.camera_registry import camera_from_meta_block
from synth.geometry.device import CameraDevice
from synth.io.atomic import atomic_write_text


def write_cam_txt(path: str | Path, K: np.ndarray) -> None:  # noqa: N803
    """3 lines of 3 numbers: the intrinsic matrix K (pixels, OpenCV convention)."""
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise ValueError(f"K must be a finite (3, 3) matrix, got {K.shape}")
    atomic_write_text(path, "\n".join(" ".join(f"{v:.9g}" for v in row) for row in K) + "\n")


def read_cam_txt(path: str | Path) -> np.ndarray:
    values = np.array(Path(path).read_text().split(), dtype=float)
    if values.size != 9:
        raise ValueError(f"{path}: expected 9 numbers (a 3x3 K), found {values.size}")
    return values.reshape(3, 3)


def write_meta_json(path: str | Path, meta: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(meta, indent=2, sort_keys=False) + "\n")


def read_meta_json(path: str | Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text())


def camera_from_meta(meta: dict[str, Any]) -> CameraDevice:
    """The camera model of a sequence from its meta.json (any model synth writes):
    CameraModel, KannalaBrandtCamera or ScaramuzzaCamera, by the camera block's `model`."""
    return camera_from_meta_block(meta["camera"])
