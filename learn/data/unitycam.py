"""Loader for EndoSLAM's UnityCam part (folders written by the VR-Caps Unity simulator).

Layout of one organ folder::

    <organ>/Frames/image_NNNN.png                    RGB frames
    <organ>/Pixelwise Depths/aov_image_NNNN.png      8-bit relative depth, unit unknown
    <organ>/Poses/<organ>_position_rotation.csv      tX,tY,tZ,rX,rY,rZ,rW,time(s) per physics tick
    <organ>/cam.txt                                  intrinsics (optional, see `load_unitycam`)

Unity's world is left-handed and Y-up; its cameras look along their local +z with y up.
`unity_to_opencv_poses` converts such poses to our convention (right-handed world, OpenCV
camera axes); `learn.data.simcol` reuses it for SimCol3D, another Unity-made dataset.
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np

from learn.data.eval_sequence import EvalSequence
from learn.data.sequence import DataError, png_size
from synth.geometry.camera import CameraModel
from synth.geometry.transforms import poses_from_tq

FRAME_RE = re.compile(r"^image_(\d+)\.png$")
POSE_COLUMNS = ("tx", "ty", "tz", "rx", "ry", "rz", "rw", "time(s)")
DEPTH_DIR = "Pixelwise Depths"

# Change of basis between Unity (left-handed, y up) and our frames: flip y.
UNITY_FLIP = np.diag([1.0, -1.0, 1.0, 1.0])


def unity_to_opencv_poses(positions: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """Unity camera poses -> (N, 4, 4) camera-to-world poses, right-handed world, OpenCV axes.

    positions: (N, 3) camera positions p in Unity world coordinates (x right, y up, z forward,
    left-handed), any length unit (returned unchanged in scale); quats: (N, 4) Unity rotations
    (x, y, z, w) of a camera that looks along its local +z with its local y up.

    Derivation: Unity's quaternion -> matrix formula is the usual one, so R_unity =
    matrix_from_quat(q) maps Unity camera coordinates c_u to Unity world coordinates:
    w_u = R_unity c_u + p. Let S = diag(1, -1, 1). Flipping y of the camera frame turns
    Unity's camera axes (x right, y up, z forward) into OpenCV's (x right, y down, z forward):
    c_cv = S c_u; flipping y of the world turns Unity's left-handed world into a right-handed
    one: w = S w_u. Substituting, w = S R_unity S c_cv + S p, so

        R_cv = S R_unity S,   t = S p,

    i.e. pose_cv = S4 @ pose_unity @ S4 with S4 = diag(1, -1, 1, 1). det(R_cv) = det(R_unity) = +1.
    Raises ValueError on a zero quaternion.
    """
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    quats = np.asarray(quats, dtype=float).reshape(-1, 4)
    if len(positions) != len(quats):
        raise ValueError(f"{len(positions)} positions for {len(quats)} quaternions")
    return UNITY_FLIP @ poses_from_tq(positions, quats) @ UNITY_FLIP


def read_depth_image(path: Path, dtype: type) -> np.ndarray:
    """First channel of an integer depth image of `dtype` (np.uint8 or np.uint16), (H, W)."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError(f"{path}: cannot read depth image")
    if img.dtype != dtype:
        raise DataError(f"{path}: expected a {np.dtype(dtype).itemsize * 8}-bit depth PNG, got {img.dtype}")
    return img[..., 0] if img.ndim == 3 else img


def frame_size(path: Path) -> tuple[int, int]:
    """(width, height) in pixels of an image file (PNG from its header, others decoded)."""
    if path.suffix.lower() == ".png":
        return png_size(path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError(f"{path}: cannot read image")
    return img.shape[1], img.shape[0]


def read_cam_txt(path: Path) -> np.ndarray:
    """(3, 3) K from a cam.txt holding 9 numbers (row-major K) or 4 numbers (fx fy cx cy), pixels."""
    try:
        values = np.array(path.read_text().replace(",", " ").split(), dtype=float)
    except ValueError as exc:
        raise DataError(f"{path}: expected numbers (a 3x3 K or fx fy cx cy)") from exc
    if len(values) == 9:
        return values.reshape(3, 3)
    if len(values) == 4:
        fx, fy, cx, cy = values
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    raise DataError(f"{path}: expected 9 numbers (3x3 K) or 4 (fx fy cx cy), found {len(values)}")


def camera_from_matrix(name: str, K: np.ndarray, width: int, height: int, fps: float, source: str) -> CameraModel:
    """A distortion-free CameraModel from a (3, 3) K in pixels."""
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3):
        raise ValueError(f"K must be 3x3, got shape {K.shape}")
    return CameraModel(name, width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2], skew=K[0, 1], fps=fps,
                       source=source)


def read_unity_csv(path: Path) -> np.ndarray:
    """(M, 8) rows tX,tY,tZ,rX,rY,rZ,rW,time(s) of a VR-Caps pose CSV; a truncated last row is dropped."""
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    if not lines:
        raise DataError(f"{path}: empty pose file")
    header = tuple(h.strip().lower() for h in lines[0].split(","))
    if header[:7] != POSE_COLUMNS[:7]:
        raise DataError(f"{path}: expected header tX,tY,tZ,rX,rY,rZ,rW,time(s), got {lines[0].strip()!r}")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        fields = [f.strip() for f in line.split(",")]
        try:
            if len(fields) != 8:
                raise ValueError
            rows.append([float(f) for f in fields])
        except ValueError:
            if n == len(lines):  # VR-Caps often stops mid-row when recording ends
                break
            raise DataError(f"{path}: line {n} is not 8 numbers: {line.strip()!r}") from None
    if not rows:
        raise DataError(f"{path}: no pose rows")
    return np.array(rows)


def pose_rows_for_frames(n_rows: int, n_frames: int) -> np.ndarray:
    """Row index per frame: i if counts match, else round(i * (rows-1) / (frames-1)) (rows > frames)."""
    if n_rows == n_frames:
        return np.arange(n_frames)
    if n_rows < n_frames:
        raise ValueError(f"{n_rows} pose rows for {n_frames} frames")
    if n_frames == 1:
        return np.zeros(1, dtype=int)
    return np.rint(np.arange(n_frames) * (n_rows - 1) / (n_frames - 1)).astype(int)


def load_unitycam(folder: str | Path, depth_scale_m: float | None = None, K: np.ndarray | None = None) -> EvalSequence:
    """Load one UnityCam / VR-Caps organ folder as an EvalSequence.

    Frames: Frames/image_NNNN.png sorted by number. Poses: Poses/*_position_rotation.csv in
    Unity units (VR-Caps: metres), converted by `unity_to_opencv_poses`; None if there is no
    pose file. times: the CSV's time(s) column of the rows used, seconds.

    Row-to-frame mapping: equal counts -> row i is frame i. ASSUMPTION: VR-Caps logs one row
    per physics tick, not per frame, and writes no frame index; with more rows than frames
    the rows are taken at evenly spaced indices round(i * (rows-1) / (frames-1)), i.e. first
    and last frame on the first and last row. Fewer rows than frames raises DataError.

    Depth: `Pixelwise Depths/aov_image_NNNN.png` hold 8-bit relative depth of unknown unit;
    `read_depth` returns value / 255 * depth_scale_m (metres) and raises DataError if
    depth_scale_m was not given. depths is None if the folder is missing.

    Intrinsics (pixels): `K` if given, else `cam.txt` in the folder (9 numbers: 3x3 K, or
    fx fy cx cy); no distortion. Image size comes from the first frame.
    """
    folder = Path(folder)
    if (folder / "meta.json").is_file():
        raise DataError(f"{folder / 'meta.json'}: a synth sequence (already right-handed, OpenCV axes), "
                        "not Unity output; load it with learn.data.sequence.load_sequence")
    frames_dir = folder / "Frames"
    if not frames_dir.is_dir():
        raise DataError(f"{frames_dir}: missing (no frames)")
    indexed = sorted((int(m.group(1)), p) for p in frames_dir.iterdir() if (m := FRAME_RE.match(p.name)))
    if not indexed:
        raise DataError(f"{frames_dir}: no image_NNNN.png frames")
    frames = [p for _, p in indexed]
    width, height = frame_size(frames[0])

    if K is None:
        cam_txt = folder / "cam.txt"
        if not cam_txt.is_file():
            raise DataError(f"{cam_txt}: missing; UnityCam intrinsics are unknown without it, pass K")
        K, source = read_cam_txt(cam_txt), str(cam_txt)
    else:
        source = "K passed to load_unitycam"
    camera = camera_from_matrix(f"unitycam_{folder.name}", K, width, height, fps=30.0, source=source)

    poses = times = None
    pose_files = sorted((folder / "Poses").glob("*_position_rotation.csv")) if (folder / "Poses").is_dir() else []
    if pose_files:
        csv = pose_files[0]
        rows = read_unity_csv(csv)
        try:
            idx = pose_rows_for_frames(len(rows), len(frames))
        except ValueError as exc:
            raise DataError(f"{csv}: {exc} in {frames_dir}") from None
        rows = rows[idx]
        try:
            poses = unity_to_opencv_poses(rows[:, :3], rows[:, 3:7])
        except ValueError as exc:
            raise DataError(f"{csv}: {exc}") from None
        times = rows[:, 7].copy()

    depth_dir = folder / DEPTH_DIR
    depths = None
    if depth_dir.is_dir():
        depths = [depth_dir / f"aov_{p.name}" for p in frames]
        for d in depths:
            if not d.is_file():
                raise DataError(f"{d}: missing depth for frame {frames_dir / d.name[4:]}")

    def read_depth(path: Path) -> np.ndarray:
        """(H, W) float32 depth in metres: 8-bit value / 255 * depth_scale_m."""
        if depth_scale_m is None:
            raise DataError(f"{path}: UnityCam depth has no known unit; pass depth_scale_m")
        img = read_depth_image(path, np.uint8)
        return (img.astype(np.float32) / 255.0 * np.float32(depth_scale_m)).astype(np.float32)

    return EvalSequence(f"unitycam_{folder.name}", frames, camera, poses, times, depths, read_depth)
