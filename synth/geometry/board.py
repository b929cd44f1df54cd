"""Checkerboard geometry: inner corners in a frame, the board's pose by PnP through any synth
camera model, and what each pixel sees of the board plane.

Board frame: inner corner (i, j) at (i * square, j * square, 0) metres, row-major with
pattern[0] corners per row (OpenCV's order). Poses map board points X_b to camera points
R X_b + t.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from scipy.optimize import least_squares


def find_corners(gray: np.ndarray, pattern: tuple[int, int]) -> list[np.ndarray]:
    """Candidate (N, 2) inner-corner sets (row-major, pattern[0] per row) of an 8-bit gray
    frame: OpenCV's sector-based detector (with a fixed random seed: it samples) and the
    classic detector refined with cornerSubPix. Empty if neither finds the board."""
    out = []
    cv2.setRNGSeed(0)
    ok, c = cv2.findChessboardCornersSB(gray, pattern, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    if ok:
        out.append(c.reshape(-1, 2).astype(np.float64))
    ok, c = cv2.findChessboardCorners(gray, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        c = cv2.cornerSubPix(gray, c, (4, 4), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 0.01))
        out.append(c.reshape(-1, 2).astype(np.float64))
    return out


def board_object_points(pattern: tuple[int, int], square_m: float) -> np.ndarray:
    """(N, 3) board-frame corner positions (metres), in the corner order of find_corners."""
    return np.array([[i * square_m, j * square_m, 0.0] for j in range(pattern[1]) for i in range(pattern[0])])


def board_pose(camera: Any, corners: np.ndarray, pattern: tuple[int, int], square_m: float
               ) -> tuple[np.ndarray, np.ndarray, float]:
    """PnP with any synth camera model: (R (3, 3), t (3,) metres, RMS reprojection error px).
    Initial pose from cv2.solvePnP on the model's undistorted rays, refined by least squares
    through camera.project."""
    obj = board_object_points(pattern, square_m)
    rays, _ = camera.pixel_rays(corners)
    xy = rays[:, :2] / rays[:, 2:]
    _, rvec, tvec = cv2.solvePnP(obj, xy, np.eye(3), None, flags=cv2.SOLVEPNP_ITERATIVE)

    def residual(p: np.ndarray) -> np.ndarray:
        return (camera.project(obj @ cv2.Rodrigues(p[:3])[0].T + p[3:])[0] - corners).ravel()

    sol = least_squares(residual, np.r_[rvec.ravel(), tvec.ravel()])
    return cv2.Rodrigues(sol.x[:3])[0], sol.x[3:], float(np.sqrt(np.mean(sol.fun**2)))


def plane_hits(rays: np.ndarray, R: np.ndarray, t: np.ndarray, square_m: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where rays (..., 3) from the camera centre meet the board plane: the points (..., 3)
    (camera frame, metres), their board coordinates in squares (..., 2) (inner corners at
    integers) and whether the plane is hit in front of the camera (...)."""
    normal = R[:, 2]
    den = rays @ normal
    safe = np.where(np.abs(den) > 1e-9, den, 1.0)
    lam = np.where(np.abs(den) > 1e-9, (t @ normal) / safe, -1.0)
    points = rays * lam[..., None]
    q = (points - t) @ R
    return points, q[..., :2] / square_m, lam > 0


def board_coordinates(camera: Any, R: np.ndarray, t: np.ndarray, square_m: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pixel of the frame: the board-plane point it sees ((H, W, 3), camera frame, metres), its
    board coordinates in squares (H, W, 2) (inner corners at integers) and validity (H, W)."""
    rays, valid = camera.pixel_rays()
    points, q, front = plane_hits(rays, R, t, square_m)
    return points, q, valid & front


def pinhole_board_depth(K: np.ndarray, size: tuple[int, int], R: np.ndarray, t: np.ndarray,
                        pattern: tuple[int, int], square_m: float, margin_squares: float = 1.0) -> np.ndarray:
    """(H, W) z-depth (metres) of the board plane in a pinhole image with intrinsics K (pixel
    centres at integer coordinates), on the board's squares: the inner-corner grid extended by
    `margin_squares` on every side (its outer ring of squares); 0 elsewhere."""
    h, w = size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T
    points, q, front = plane_hits(rays, R, t, square_m)
    inside = (front & (q[..., 0] >= -margin_squares) & (q[..., 0] <= pattern[0] - 1 + margin_squares)
              & (q[..., 1] >= -margin_squares) & (q[..., 1] <= pattern[1] - 1 + margin_squares))
    return np.where(inside, points[..., 2], 0.0)
