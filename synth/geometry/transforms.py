"""Rigid transforms and quaternions.

Conventions (see docs/reference.md): 4x4 homogeneous matrices, poses are camera-to-world,
quaternions are (x, y, z, w) with unit norm and w >= 0, lengths in metres.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# OpenCV camera axes (x right, y down, z forward) -> OpenGL camera axes (x right, y up, z back).
CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def make_pose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Build a (4, 4) transform from a (3, 3) rotation and a (3,) translation."""
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = translation
    return pose


def invert_pose(pose: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms, shape (..., 4, 4)."""
    rot = pose[..., :3, :3]
    trans = pose[..., :3, 3]
    out = np.zeros_like(pose)
    rot_t = np.swapaxes(rot, -1, -2)
    out[..., :3, :3] = rot_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rot_t, trans)
    out[..., 3, 3] = 1.0
    return out


def quat_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation -> (..., 4) unit quaternion (x, y, z, w) with w >= 0."""
    quat = Rotation.from_matrix(rotation).as_quat()
    sign = np.where(quat[..., 3:4] < 0.0, -1.0, 1.0)
    return quat * sign


def matrix_from_quat(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternion (x, y, z, w) -> (..., 3, 3) rotation. Normalises the input."""
    quat = np.asarray(quat, dtype=float)
    norm = np.linalg.norm(quat, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ValueError("quaternion with zero norm")
    return Rotation.from_quat(quat / norm).as_matrix()


def poses_from_tq(translation: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(N, 3) translations and (N, 4) quaternions (x, y, z, w) -> (N, 4, 4) poses."""
    n = len(translation)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = matrix_from_quat(quat)
    poses[:, :3, 3] = translation
    return poses


def cv_pose_to_gl(pose_cv: np.ndarray) -> np.ndarray:
    """Camera-to-world pose with OpenCV camera axes -> the same camera with OpenGL axes."""
    return pose_cv @ CV_TO_GL


def look_rotation(forward: np.ndarray, down_hint: np.ndarray) -> np.ndarray:
    """Camera-to-world rotation of an OpenCV camera looking along `forward`.

    Columns are the camera's x (right), y (down) and z (forward) axes in world coordinates;
    `down_hint` fixes the roll (the image's downward direction), it must not be parallel
    to `forward`.
    """
    z = np.asarray(forward, dtype=float)
    z = z / np.linalg.norm(z)
    y = np.asarray(down_hint, dtype=float)
    y = y - np.dot(y, z) * z
    norm = np.linalg.norm(y)
    if norm < 1e-9:
        raise ValueError("down_hint is parallel to forward")
    y = y / norm
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)


def rotation_angle(rotation: np.ndarray) -> np.ndarray:
    """Rotation angle in radians of (..., 3, 3) rotations, in [0, pi]."""
    trace = np.trace(rotation, axis1=-2, axis2=-1)
    return np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))


def scale_intrinsics(K: np.ndarray, sx: float, sy: float) -> np.ndarray:
    """K (3, 3) for an image resized by (sx, sy), OpenCV pixel centres at integers:
    fx sx, skew sx, fy sy, cx' = (cx + 0.5) sx - 0.5, cy' = (cy + 0.5) sy - 0.5."""
    K = np.asarray(K, dtype=float)
    out = K.copy()
    out[0, 0], out[0, 1], out[0, 2] = K[0, 0] * sx, K[0, 1] * sx, (K[0, 2] + 0.5) * sx - 0.5
    out[1, 1], out[1, 2] = K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5
    return out
