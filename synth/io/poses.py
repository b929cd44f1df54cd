"""Trajectory files: VR-Caps-style pose CSV and TUM text, writers with matching readers.

Both store camera-to-world poses of the optical centre (OpenCV camera axes) in the
right-handed world frame, metres, quaternions (x, y, z, w).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from synth.geometry.transforms import poses_from_tq, quat_from_matrix
from synth.io.atomic import atomic_write_text

VRCAPS_HEADER = "tX,tY,tZ,rX,rY,rZ,rW,time(s)"
TUM_HEADER = "# timestamp tx ty tz qx qy qz qw"


def _check(times: np.ndarray, poses: np.ndarray) -> None:
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(times) != len(poses):
        raise ValueError(f"need (N,) times and (N, 4, 4) poses, got {times.shape}, {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise ValueError("poses must be finite")


def _rows(times: np.ndarray, poses: np.ndarray) -> np.ndarray:
    quat = quat_from_matrix(poses[:, :3, :3])
    return np.concatenate([poses[:, :3, 3], quat, times[:, None]], axis=1)


def write_vrcaps_csv(path: str | Path, times: np.ndarray, poses: np.ndarray) -> None:
    """One row per frame (row i = frame i): tX,tY,tZ,rX,rY,rZ,rW,time(s)."""
    _check(times, poses)
    lines = [VRCAPS_HEADER]
    for r in _rows(times, poses):
        lines.append(",".join(f"{v:.9f}" for v in r[:7]) + f",{r[7]:.6f}")
    atomic_write_text(path, "\n".join(lines) + "\n")


def read_vrcaps_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """-> times (N,), poses (N, 4, 4)."""
    text = Path(path).read_text().splitlines()
    if not text or text[0].strip() != VRCAPS_HEADER:
        raise ValueError(f"{path}: expected header {VRCAPS_HEADER!r}")
    data = np.array([[float(x) for x in line.split(",")] for line in text[1:] if line.strip()])
    data = data.reshape(-1, 8)
    return data[:, 7], poses_from_tq(data[:, :3], data[:, 3:7])


def write_tum(path: str | Path, times: np.ndarray, poses: np.ndarray) -> None:
    """TUM RGB-D format: 'timestamp tx ty tz qx qy qz qw' per line (readable by evo)."""
    _check(times, poses)
    lines = [TUM_HEADER]
    for r in _rows(times, poses):
        lines.append(f"{r[7]:.6f} " + " ".join(f"{v:.9f}" for v in r[:7]))
    atomic_write_text(path, "\n".join(lines) + "\n")


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """-> times (N,), poses (N, 4, 4)."""
    rows = [
        [float(x) for x in line.split()]
        for line in Path(path).read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    data = np.array(rows).reshape(-1, 8)
    return data[:, 0], poses_from_tq(data[:, 1:4], data[:, 4:8])
