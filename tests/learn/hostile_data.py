"""GL-free tiny sequence folders for the hostile-input tests (VR-Caps layout: Frames/, cam.txt,
Poses/ with the pose CSV and TUM file, depth EXRs; no meta.json)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from synth.io.camera_files import write_cam_txt
from synth.io.images import encode_depth_exr, encode_rgb_png
from synth.io.poses import write_tum, write_vrcaps_csv

# The repository, the smallest training run, and a child process's environment (one thread).
ROOT = Path(__file__).resolve().parents[2]
TINY = ["--epochs", "1", "--batch-size", "2", "--size", "64", "64", "--steps-per-epoch", "1", "--no-progress",
        "--threads", "1"]
PY_ENV = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(ROOT))



def poses_along_z(n: int, step: float = 0.002) -> np.ndarray:
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 2, 3] = step * np.arange(n)
    return poses


def make_sequence(root: Path, n: int = 6, size: int = 64, fps: float = 10.0, seed: int = 0) -> Path:
    """A sequence folder of n textured frames (size x size) moving along the optical axis."""
    rng = np.random.default_rng(seed)
    (root / "Frames").mkdir(parents=True)
    (root / "Pixelwise Depths").mkdir()
    (root / "Poses").mkdir()
    yy, xx = np.mgrid[:size, :size] / size
    phase = rng.uniform(0, 6, 3)
    for i in range(n):
        s = 0.15 * i
        value = 0.5 + 0.25 * np.sin(9 * xx + s + phase[0]) * np.cos(7 * yy + phase[1]) + 0.2 * np.sin(23 * xx * yy)
        rgb = np.clip(np.stack([value, 0.7 * value, 0.6 * value], -1) * 255, 0, 255).astype(np.uint8)
        (root / "Frames" / f"image_{i:06d}.png").write_bytes(encode_rgb_png(rgb))
        depth = (0.02 + 0.02 * yy + 0.01 * xx).astype(np.float32)
        (root / "Pixelwise Depths" / f"depth_{i:06d}.exr").write_bytes(encode_depth_exr(depth))
    f = size * 0.8
    write_cam_txt(root / "cam.txt", np.array([[f, 0, size / 2], [0, f, size / 2], [0, 0, 1.0]]))
    times, poses = np.arange(n) / fps, poses_along_z(n)
    write_vrcaps_csv(root / "Poses" / "colon_position_rotation.csv", times, poses)
    write_tum(root / "Poses" / "trajectory_tum.txt", times, poses)
    return root


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under root (relative path -> bytes): compare before / after to prove nothing changed."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
