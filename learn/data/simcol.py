"""Loader for SimCol3D (synthetic colonoscopy made with Unity, MICCAI 2022 challenge).

Layout::

    SyntheticColon_<I|II|III>/Frames_<S|B|O><n>/FrameBuffer_NNNN.png   RGB frames
    SyntheticColon_<I|II|III>/Frames_<S|B|O><n>/Depth_NNNN.png         16-bit depth, 0..20 cm
    SyntheticColon_<I|II|III>/SavedPosition_<S|B|O><n>.txt             per frame: tx ty tz (cm)
    SyntheticColon_<I|II|III>/SavedRotationQuaternion_<S|B|O><n>.txt   per frame: qx qy qz qw
    SyntheticColon_<I|II|III>/cam.txt                                   intrinsics (not parsed)

Poses are in Unity's left-handed, y-up world and converted exactly as for UnityCam
(`learn.data.unitycam.unity_to_opencv_poses`, S = diag(1, -1, 1) on world and camera).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from learn.data.eval_sequence import EvalSequence
from learn.data.sequence import DataError
from learn.data.unitycam import camera_from_matrix, frame_size, read_depth_image, unity_to_opencv_poses

# The published SimCol3D camera (pixels): 475x475 pinhole, no distortion. The dataset's
# cam.txt stores these numbers in an undocumented order, so it is not parsed; pass K to override.
SIMCOL_SIZE = (475, 475)
SIMCOL_K = np.array([[227.60416, 0.0, 237.5], [0.0, 227.60416, 237.5], [0.0, 0.0, 1.0]])
SIMCOL_FPS = 30.0  # nominal: the dataset gives no frame rate
SIMCOL_POSITION_UNIT_M = 0.01  # SavedPosition files are in centimetres
# Depth PNG value v -> metres: v / (255 * 256) * 0.20, as the official SimCol3D evaluation
# (evaluation/eval_synthetic_depth.py, "please use this to load ground truth depth") and data
# helpers read it; v = 65535 is thus 0.2008 m (v / 65535 * 0.20 differs by 0.4 %).
SIMCOL_DEPTH_DIVISOR = 255.0 * 256.0
SIMCOL_DEPTH_FULL_SCALE_M = 0.20

FRAMES_RE = re.compile(r"^Frames_([A-Za-z]+\d+)")
RGB_RE = re.compile(r"^FrameBuffer_(\d+)\.png$")


def read_simcol_depth(path: Path) -> np.ndarray:
    """(H, W) float32 z-depth in metres from a SimCol3D 16-bit Depth_NNNN.png."""
    img = read_depth_image(path, np.uint16)
    return (img.astype(np.float64) / SIMCOL_DEPTH_DIVISOR * SIMCOL_DEPTH_FULL_SCALE_M).astype(np.float32)


def _read_columns(path: Path, ncols: int) -> np.ndarray:
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.replace(",", " ").split()]
        except ValueError:
            values = []
        if len(values) != ncols:
            raise DataError(f"{path}: line {n} is not {ncols} numbers: {line.strip()!r}")
        rows.append(values)
    if not rows:
        raise DataError(f"{path}: no rows")
    return np.array(rows)


def load_simcol(frames_dir: str | Path, K: np.ndarray | None = None) -> EvalSequence:
    """Load one SimCol3D trajectory folder (``.../SyntheticColon_I/Frames_S1``) as an EvalSequence.

    Frames: FrameBuffer_NNNN.png sorted by NNNN; frame number NNNN uses row NNNN of the pose
    files. Poses: SavedPosition (cm, converted to metres) and SavedRotationQuaternion beside
    the frames folder, converted from Unity's left-handed world; None if both are missing.
    Camera: K (pixels) if given, else the published SimCol3D camera (`SIMCOL_K`, 475x475,
    a warning if the frames have another size); no distortion. times: number / 30 s (nominal).
    Depth: Depth_NNNN.png via `read_simcol_depth` (metres); None if no depth file exists.
    """
    frames_dir = Path(frames_dir)
    if not frames_dir.is_dir():
        raise DataError(f"{frames_dir}: missing (no frames)")
    m = FRAMES_RE.match(frames_dir.name)
    if not m:
        raise DataError(f"{frames_dir}: expected a folder named Frames_<S|B|O><n>")
    code = m.group(1)
    indexed = sorted((int(r.group(1)), p) for p in frames_dir.iterdir() if (r := RGB_RE.match(p.name)))
    if not indexed:
        raise DataError(f"{frames_dir}: no FrameBuffer_NNNN.png frames")
    numbers = np.array([n for n, _ in indexed], dtype=int)
    frames = [p for _, p in indexed]
    width, height = frame_size(frames[0])

    if K is None:
        if (width, height) != SIMCOL_SIZE:
            warnings.warn(f"{frames[0]}: {width}x{height} frames but the SimCol3D camera is 475x475; "
                          "pass K", stacklevel=2)
        K, source = SIMCOL_K, "SimCol3D published camera"
    else:
        source = "K passed to load_simcol"
    camera = camera_from_matrix(f"simcol_{code}", K, width, height, fps=SIMCOL_FPS, source=source)

    pos_path = frames_dir.parent / f"SavedPosition_{code}.txt"
    rot_path = frames_dir.parent / f"SavedRotationQuaternion_{code}.txt"
    poses = None
    if pos_path.is_file() or rot_path.is_file():
        for p in (pos_path, rot_path):
            if not p.is_file():
                raise DataError(f"{p}: missing (the other pose file of {frames_dir.name} exists)")
        pos = _read_columns(pos_path, 3)
        rot = _read_columns(rot_path, 4)
        if len(pos) != len(rot):
            raise DataError(f"{rot_path}: {len(rot)} rows but {pos_path.name} has {len(pos)}")
        if numbers[-1] >= len(pos):
            raise DataError(f"{pos_path}: {len(pos)} rows, no pose for frame {frames[-1].name}")
        try:
            poses = unity_to_opencv_poses(pos[numbers] * SIMCOL_POSITION_UNIT_M, rot[numbers])
        except ValueError as exc:
            raise DataError(f"{rot_path}: {exc}") from None

    depths = [frames_dir / p.name.replace("FrameBuffer_", "Depth_") for p in frames]
    present = [d.is_file() for d in depths]
    if not any(present):
        depths_out = None
    elif not all(present):
        raise DataError(f"{depths[present.index(False)]}: missing depth")
    else:
        depths_out = depths
    times = numbers.astype(float) / SIMCOL_FPS
    name = f"simcol_{frames_dir.parent.name}_{code}"
    return EvalSequence(name, frames, camera, poses, times, depths_out, read_simcol_depth if depths_out else None)
