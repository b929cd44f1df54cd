"""Trajectory files: VR-Caps-style pose CSV and TUM text, writers with matching readers.

Both store camera-to-world poses of the optical centre (OpenCV camera axes) in the
right-handed world frame, metres, quaternions (x, y, z, w).

The readers refuse what would silently poison training or scoring: a row without 8 values, a
cell that is not a number, NaN or infinity, a zero-length quaternion. They raise
synth.errors.DataError (a ValueError) naming the file, the row and the column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from synth.errors import DataError
from synth.geometry.transforms import poses_from_tq, quat_from_matrix
from synth.io.atomic import atomic_write_text

VRCAPS_HEADER = "tX,tY,tZ,rX,rY,rZ,rW,time(s)"
TUM_HEADER = "# timestamp tx ty tz qx qy qz qw"
VRCAPS_COLUMNS = VRCAPS_HEADER.split(",")
TUM_COLUMNS = TUM_HEADER[2:].split()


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


def _read_lines(path: str | Path) -> list[str]:
    try:
        return Path(path).read_text().splitlines()
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a text file") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror or exc})") from None


def _parse_rows(path: str | Path, rows: list[tuple[int, list[str]]], columns: list[str]) -> np.ndarray:
    """(line number, cells) rows -> (N, len(columns)) float array; DataError naming file, row and column."""
    data = np.empty((len(rows), len(columns)))
    for r, (line_no, cells) in enumerate(rows):
        where = f"{path}: row {r + 1} (line {line_no})"
        if len(cells) != len(columns):
            raise DataError(f"{where}: {len(cells)} values, expected {len(columns)} ({' '.join(columns)})")
        for c, cell in enumerate(cells):
            try:
                value = float(cell)
            except ValueError:
                raise DataError(f"{where}: {columns[c]} {cell[:40]!r} is not a number") from None
            if not np.isfinite(value):
                raise DataError(f"{where}: {columns[c]} is {cell.strip()[:40]} (poses must be finite)")
            data[r, c] = value
    return data


def _poses(path: str | Path, data: np.ndarray, t_col: int, q_cols: slice) -> np.ndarray:
    norms = np.linalg.norm(data[:, q_cols], axis=1)
    if np.any(norms < 1e-9):
        raise DataError(f"{path}: row {int(np.argmax(norms < 1e-9)) + 1}: zero-length quaternion")
    return poses_from_tq(data[:, t_col:t_col + 3], data[:, q_cols])


def read_vrcaps_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """-> times (N,), poses (N, 4, 4). DataError for a bad header, row or cell."""
    text = _read_lines(path)
    if not text or text[0].strip() != VRCAPS_HEADER:
        raise DataError(f"{path}: expected header {VRCAPS_HEADER!r}")
    rows = [(n, line.split(",")) for n, line in enumerate(text[1:], start=2) if line.strip()]
    data = _parse_rows(path, rows, VRCAPS_COLUMNS)
    return data[:, 7], _poses(path, data, 0, slice(3, 7))


SEQUENCE_COMMENT = "# sequence: "


def write_tum(path: str | Path, times: np.ndarray, poses: np.ndarray, sequence: str | None = None) -> None:
    """TUM RGB-D format: 'timestamp tx ty tz qx qy qz qw' per line (readable by evo); with
    `sequence`, a second comment line '# sequence: <name>' says whose trajectory it is."""
    _check(times, poses)
    lines = [TUM_HEADER]
    if sequence is not None:
        lines.append(SEQUENCE_COMMENT + " ".join(str(sequence).split()))
    for r in _rows(times, poses):
        lines.append(f"{r[7]:.6f} " + " ".join(f"{v:.9f}" for v in r[:7]))
    atomic_write_text(path, "\n".join(lines) + "\n")


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """-> times (N,), poses (N, 4, 4). DataError for a bad row or cell ('#' lines are comments)."""
    rows = [(n, line.split()) for n, line in enumerate(_read_lines(path), start=1)
            if line.strip() and not line.lstrip().startswith("#")]
    data = _parse_rows(path, rows, TUM_COLUMNS)
    return data[:, 0], _poses(path, data, 1, slice(4, 8))
