"""A dataset-independent view of one evaluation sequence (frames, camera, ground truth).

Loaders for public datasets' layouts (EndoSLAM, UnityCam / VR-Caps, SimCol3D) and for our
own output return `EvalSequence`, so evaluation code does not care where frames came from.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.geometry.camera import CameraModel


@dataclass(frozen=True)
class EvalSequence:
    """frames: image paths in time order; camera: intrinsics and distortion of the frames;
    poses: (N, 4, 4) camera-to-world ground truth in a right-handed frame, metres, OpenCV
    camera axes, or None; times: (N,) seconds or None; depths: per-frame depth files or None,
    read with `read_depth(path) -> (H, W) float32 metres`."""

    name: str
    frames: list[Path]
    camera: CameraModel
    poses: np.ndarray | None = None
    times: np.ndarray | None = None
    depths: list[Path] | None = None
    read_depth: Callable[[Path], np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self.frames)
