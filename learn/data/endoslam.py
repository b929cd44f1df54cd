"""Loader for EndoSLAM's ex-vivo part: robot-held cameras in ex-vivo organs.

Layout: ``Cameras/<Cam>/<Organ>/<Trajectory>/{Frames,Poses}`` with Cam one of HighCam,
LowCam, MiroCam, PillCam (``Cameras/<Cam>/Calibration`` is skipped). Poses/ holds one pose
file per trajectory: csv or txt (with a header naming the columns, or headerless rows
``frame tx ty tz qx qy qz qw``), or xlsx with columns ImageFrame, Pose_Index, trans_x..z,
quot_x..w. Positions in metres, quaternions (x, y, z, w); the poses are those of the robot's
end effector, which `hand_eye` turns into camera poses.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from learn.data.eval_sequence import EvalSequence
from learn.data.sequence import DataError
from learn.data.unitycam import frame_size
from synth.geometry.camera import CameraModel, Distortion
from synth.geometry.transforms import poses_from_tq

# Intrinsics from the EndoSLAM paper, appendix table "Intrinsic parameters for MiroCam,
# PillCam, HighCam and LowCam under the pinhole assumption" (pixels; K = [[fx, skew, cx],
# [0, fy, cy], [0, 0, 1]], radial k1, k2). PillCam uses the "PillCam Cam1" (front camera) row.
# fps: nominal device frame rates from the paper (PillCam is adaptive 4-35 fps: lowest rate).
ENDOSLAM_CAMERAS: dict[str, dict[str, float]] = {
    "HighCam": {"width": 640, "height": 480, "fx": 957.4119, "fy": 959.3861, "skew": 5.6242,
                "cx": 282.1921, "cy": 170.7316, "k1": 0.2533, "k2": -0.2085, "fps": 20.0},
    "LowCam": {"width": 640, "height": 480, "fx": 816.8598, "fy": 814.8223, "skew": 0.2072,
               "cx": 308.2864, "cy": 158.3971, "k1": 0.2345, "k2": -0.7908, "fps": 20.0},
    "MiroCam": {"width": 320, "height": 320, "fx": 156.0418, "fy": 155.7529, "skew": 0.0,
                "cx": 178.5604, "cy": 181.8043, "k1": -0.2486, "k2": 0.0614, "fps": 3.0},
    "PillCam": {"width": 256, "height": 256, "fx": 74.2002, "fy": 74.4184, "skew": 0.0,
                "cx": 129.9724, "cy": 129.1209, "k1": 0.1994, "k2": -0.1279, "fps": 4.0},
}
SOURCE = "EndoSLAM paper, appendix intrinsics table (pinhole assumption)"

IMAGE_EXTS = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}
POSE_EXTS = (".csv", ".txt", ".xlsx")  # preference order when Poses/ holds several files

# Accepted header names (lower case) per column.
COLUMN_ALIASES: dict[str, tuple[str, ...]] = {
    "frame": ("frame", "imageframe", "image_frame"),
    "tx": ("tx", "trans_x", "x"),
    "ty": ("ty", "trans_y", "y"),
    "tz": ("tz", "trans_z", "z"),
    "qx": ("qx", "quot_x", "rot_x"),
    "qy": ("qy", "quot_y", "rot_y"),
    "qz": ("qz", "quot_z", "rot_z"),
    "qw": ("qw", "quot_w", "rot_w"),
}
VALUE_KEYS = ("tx", "ty", "tz", "qx", "qy", "qz", "qw")
SPLIT_RE = re.compile(r"[,;\s]+")
INT_RE = re.compile(r"\d+")


def endoslam_camera(name: str, width: int | None = None, height: int | None = None) -> CameraModel:
    """CameraModel of an EndoSLAM camera from the paper's table; size defaults to the table's."""
    c = ENDOSLAM_CAMERAS[name]
    return CameraModel(
        name, int(width or c["width"]), int(height or c["height"]), c["fx"], c["fy"], c["cx"], c["cy"],
        skew=c["skew"], distortion=Distortion(k1=c["k1"], k2=c["k2"]), fps=c["fps"], source=SOURCE,
    )


def _cameras_root(root: Path) -> Path:
    return root / "Cameras" if (root / "Cameras").is_dir() else root


def list_endoslam(root: str | Path) -> list[tuple[str, str, str]]:
    """(camera, organ, trajectory) of every trajectory folder with Frames/ under root.

    root is the dataset folder holding Cameras/, or the Cameras folder itself.
    """
    root = Path(root)
    cams = _cameras_root(root)
    if not cams.is_dir():
        raise DataError(f"{cams}: not a folder")
    out = []
    for cam in ENDOSLAM_CAMERAS:
        cam_dir = cams / cam
        if not cam_dir.is_dir():
            continue
        for organ in sorted(p for p in cam_dir.iterdir() if p.is_dir() and p.name != "Calibration"):
            out.extend((cam, organ.name, t.name) for t in sorted(organ.iterdir()) if (t / "Frames").is_dir())
    return out


def _to_float(value: object) -> float:
    if value is None or (isinstance(value, str) and not value.strip()):
        raise ValueError("empty cell")
    return float(value)  # type: ignore[arg-type]


def _frame_number(value: object) -> int:
    """Frame number from a cell: a number (123, 123.0) or a name holding one (image_0123.png)."""
    try:
        f = _to_float(value)
    except (TypeError, ValueError):
        found = INT_RE.findall(str(value if value is not None else ""))
        if not found:
            raise ValueError(f"no frame number in {value!r}") from None
        return int(found[-1])
    if f != int(f):
        raise ValueError(f"frame number {value!r} is not an integer")
    return int(f)


def _header_columns(path: Path, header: list[object]) -> dict[str, int]:
    names = [str(h).strip().strip("\"'").lower() if h is not None else "" for h in header]
    cols: dict[str, int] = {}
    for key, aliases in COLUMN_ALIASES.items():
        found = [i for i, name in enumerate(names) if name in aliases]
        if len(found) > 1:
            raise DataError(f"{path}: ambiguous header, columns {[names[i] for i in found]} all read as {key}")
        if found:
            cols[key] = found[0]
    missing = [k for k in VALUE_KEYS if k not in cols]
    if missing:
        raise DataError(f"{path}: header {[str(h) for h in header]} lacks columns for {', '.join(missing)}")
    return cols


def _parse_rows(path: Path, rows: list[list[object]]) -> tuple[np.ndarray | None, np.ndarray]:
    """Rows of cells -> frame numbers (N,) or None (no frame column), values (N, 7) tx..tz qx..qw."""
    if not rows:
        raise DataError(f"{path}: no pose rows")
    try:
        [_to_float(v) for v in rows[0]]
        has_header = False
    except (TypeError, ValueError):
        has_header = True
    if has_header:
        cols = _header_columns(path, rows[0])
        body = rows[1:]
    else:
        if len(rows[0]) != 8:
            raise DataError(f"{path}: headerless rows must be 'frame tx ty tz qx qy qz qw' (8 columns), "
                            f"found {len(rows[0])}")
        cols = {"frame": 0, **{k: i + 1 for i, k in enumerate(VALUE_KEYS)}}
        body = rows
    frames, values = [], []
    for n, row in enumerate(body, start=2 if has_header else 1):
        try:
            values.append([_to_float(row[cols[k]]) for k in VALUE_KEYS])
            if "frame" in cols:
                frames.append(_frame_number(row[cols["frame"]]))
        except (IndexError, TypeError, ValueError) as exc:
            raise DataError(f"{path}: row {n}: {exc}") from None
    if not values:
        raise DataError(f"{path}: no pose rows")
    return (np.array(frames, dtype=int) if "frame" in cols else None), np.array(values, dtype=float)


def _read_text_rows(path: Path) -> list[list[object]]:
    rows: list[list[object]] = []
    for line in path.read_text(errors="replace").splitlines():
        line = line.strip().lstrip("\ufeff")
        if not line or line.startswith("#"):
            continue
        rows.append([tok for tok in SPLIT_RE.split(line) if tok])
    return rows


def _read_xlsx_rows(path: Path) -> list[list[object]]:
    try:
        import openpyxl
    except ImportError:
        raise DataError(f"{path}: install openpyxl to read .xlsx pose files") from None
    try:
        book = openpyxl.load_workbook(path, read_only=True, data_only=True)
    except Exception as exc:  # openpyxl raises several unrelated types for a bad file
        raise DataError(f"{path}: cannot read as .xlsx ({exc})") from None
    try:
        sheet = book.worksheets[0]
        rows = [list(r) for r in sheet.iter_rows(values_only=True)]
    finally:
        book.close()
    return [r for r in rows if any(v is not None and str(v).strip() for v in r)]


def read_pose_file(path: str | Path) -> tuple[np.ndarray | None, np.ndarray]:
    """Read an EndoSLAM pose file -> (frame numbers (N,) or None, (N, 7) tx ty tz [m] qx qy qz qw).

    csv/txt: a header row naming the columns (case-insensitive: frame/ImageFrame/image_frame,
    tx/trans_x/x, ty/trans_y/y, tz/trans_z/z, qx/quot_x/rot_x, qy/quot_y, qz/quot_z, qw/quot_w;
    other columns ignored), or headerless rows ``frame tx ty tz qx qy qz qw`` separated by
    commas or whitespace. xlsx (first sheet, header in the first row) needs openpyxl.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: missing pose file")
    rows = _read_xlsx_rows(path) if path.suffix.lower() == ".xlsx" else _read_text_rows(path)
    return _parse_rows(path, rows)


def _index_frames(frames_dir: Path) -> dict[int, Path]:
    """Frame number (the last integer in the file name) -> image path."""
    out: dict[int, Path] = {}
    for p in sorted(frames_dir.iterdir()):
        if p.suffix.lower() not in IMAGE_EXTS:
            continue
        found = INT_RE.findall(p.stem)
        if not found:
            continue
        n = int(found[-1])
        if n in out:
            raise DataError(f"{p}: frame number {n} also used by {out[n].name}")
        out[n] = p
    return out


def _pose_file(poses_dir: Path) -> Path:
    if not poses_dir.is_dir():
        raise DataError(f"{poses_dir}: missing (no pose file)")
    for ext in POSE_EXTS:
        found = sorted(p for p in poses_dir.iterdir() if p.suffix.lower() == ext and not p.name.startswith("~$"))
        if found:
            return found[0]
    raise DataError(f"{poses_dir}: no .csv, .txt or .xlsx pose file")


def load_endoslam(
    root: str | Path, camera: str, organ: str, trajectory: str, hand_eye: np.ndarray | None = None
) -> EvalSequence:
    """Load one ex-vivo trajectory: ``<root>/Cameras/<camera>/<organ>/<trajectory>`` (or root = Cameras).

    Frames are matched to pose rows by the integer in each image name (image_0123.png,
    123.png, frame123.jpg); only frames with a pose are kept, sorted by frame number.
    Without a frame column (header file) row i maps to the i-th frame by number, and the
    counts must match.

    Poses: the file gives end-effector (robot) poses T_robot, camera-to-world, metres;
    camera poses are T_cam = T_robot @ hand_eye, with hand_eye (4, 4) the camera pose in the
    end-effector frame. The default is identity: for the real data pass the hand-eye
    transform from the paper's appendix table (its values are not included here).

    Camera: the paper's pinhole table (`ENDOSLAM_CAMERAS`); a warning is issued when the
    frames are not the table's size. times: frame_number / fps seconds with nominal fps
    20 (HighCam, LowCam), 3 (MiroCam), 4 (PillCam). No depth.
    """
    if camera not in ENDOSLAM_CAMERAS:
        raise DataError(f"{camera!r}: unknown EndoSLAM camera, expected one of {', '.join(ENDOSLAM_CAMERAS)}")
    he = np.eye(4) if hand_eye is None else np.asarray(hand_eye, dtype=float)
    if he.shape != (4, 4) or not np.allclose(he[3], [0, 0, 0, 1]) or not np.allclose(
            he[:3, :3] @ he[:3, :3].T, np.eye(3), atol=1e-6) or np.linalg.det(he[:3, :3]) < 0:
        raise ValueError("hand_eye must be a 4x4 rigid transform (rotation with det +1)")
    folder = _cameras_root(Path(root)) / camera / organ / trajectory
    frames_dir = folder / "Frames"
    if not frames_dir.is_dir():
        raise DataError(f"{frames_dir}: missing (no frames)")
    pose_path = _pose_file(folder / "Poses")
    numbers, values = read_pose_file(pose_path)

    by_number = _index_frames(frames_dir)
    if numbers is None:
        if len(values) != len(by_number):
            raise DataError(f"{pose_path}: no frame column and {len(values)} rows for {len(by_number)} frames "
                            f"in {frames_dir}")
        numbers = np.array(sorted(by_number), dtype=int)
    order = np.argsort(numbers, kind="stable")
    numbers, values = numbers[order], values[order]
    dup = numbers[1:][numbers[1:] == numbers[:-1]]
    if len(dup):
        raise DataError(f"{pose_path}: frame {dup[0]} has more than one pose")
    keep = np.array([n in by_number for n in numbers], dtype=bool)
    if not keep.any():
        raise DataError(f"{pose_path}: no frame number matches an image in {frames_dir}")
    numbers, values = numbers[keep], values[keep]
    frames = [by_number[int(n)] for n in numbers]

    try:
        robot = poses_from_tq(values[:, :3], values[:, 3:7])
    except ValueError as exc:
        raise DataError(f"{pose_path}: {exc}") from None
    poses = robot @ he

    width, height = frame_size(frames[0])
    cam = endoslam_camera(camera, width, height)
    table = ENDOSLAM_CAMERAS[camera]
    if (width, height) != (table["width"], table["height"]):
        warnings.warn(f"{frames[0]}: {width}x{height} frames but the {camera} calibration is for "
                      f"{int(table['width'])}x{int(table['height'])}; intrinsics may not apply", stacklevel=2)
    times = numbers.astype(float) / table["fps"]
    return EvalSequence(f"endoslam_{camera}_{organ}_{trajectory}", frames, cam, poses, times)
