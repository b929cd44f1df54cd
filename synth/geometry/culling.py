"""View-frustum culling of bounding spheres for a pinhole camera (pure maths)."""

from __future__ import annotations

import numpy as np


def frustum_planes(width: int, height: int, f: float, cx: float, cy: float) -> np.ndarray:
    """Inward unit normals (4, 3) of the side planes of a pinhole frustum in the OpenCV
    camera frame (planes pass through the optical centre). Pixel centres at integers;
    the image spans [-0.5, W - 0.5] x [-0.5, H - 0.5]."""
    x0, x1 = (-0.5 - cx) / f, (width - 0.5 - cx) / f
    y0, y1 = (-0.5 - cy) / f, (height - 0.5 - cy) / f
    corners = np.array([[x0, y0, 1.0], [x1, y0, 1.0], [x1, y1, 1.0], [x0, y1, 1.0]])
    planes = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        n = np.cross(a, b)
        planes.append(n / np.linalg.norm(n))
    planes = np.array(planes)
    # Orient inward: the ray through the image centre is inside (for crops that do not
    # contain the principal point too).
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 1.0])
    return planes * np.sign(planes @ centre)[:, None]


def spheres_in_frustum(
    centres_world: np.ndarray,
    radii: np.ndarray,
    pose_c2w: np.ndarray,
    planes: np.ndarray,
    znear: float,
    zfar: float,
) -> np.ndarray:
    """Boolean mask (K,) of spheres (K, 3), (K,) that may intersect the frustum of a camera
    at `pose_c2w` (OpenCV axes). Conservative: never rejects a visible sphere."""
    rot, t = pose_c2w[:3, :3], pose_c2w[:3, 3]
    local = (centres_world - t) @ rot  # world -> camera coordinates
    inside = (local[:, 2] + radii >= znear) & (local[:, 2] - radii <= zfar)
    for n in planes:
        inside &= local @ n >= -radii
    return inside
