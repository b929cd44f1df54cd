"""Differentiable camera geometry for view synthesis (PyTorch, batched).

Conventions: K is (B, 3, 3) in pixels with OpenCV pixel centres at integer coordinates; a
pose vector (B, 6) is (tx, ty, tz, rx, ry, rz), Euler angles in radians with
R = Rx(rx) @ Ry(ry) @ Rz(rz) (the SfMLearner convention), and maps points from the
target camera's frame into the reference camera's frame: X_ref = R X_tgt + t.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def euler_to_matrix(angles: torch.Tensor) -> torch.Tensor:
    """(B, 3) Euler angles (rx, ry, rz) -> (B, 3, 3) rotation Rx @ Ry @ Rz."""
    x, y, z = angles[:, 0], angles[:, 1], angles[:, 2]
    one, zero = torch.ones_like(x), torch.zeros_like(x)
    rx = torch.stack([one, zero, zero, zero, x.cos(), -x.sin(), zero, x.sin(), x.cos()], 1).view(-1, 3, 3)
    ry = torch.stack([y.cos(), zero, y.sin(), zero, one, zero, -y.sin(), zero, y.cos()], 1).view(-1, 3, 3)
    rz = torch.stack([z.cos(), -z.sin(), zero, z.sin(), z.cos(), zero, zero, zero, one], 1).view(-1, 3, 3)
    return rx @ ry @ rz


def pose_vec_to_matrix(vec: torch.Tensor) -> torch.Tensor:
    """(B, 6) pose vector -> (B, 4, 4) rigid transform."""
    if vec.ndim != 2 or vec.shape[1] != 6:
        raise ValueError(f"pose vector must be (B, 6), got {tuple(vec.shape)}")
    out = torch.eye(4, dtype=vec.dtype, device=vec.device).repeat(vec.shape[0], 1, 1)
    out[:, :3, :3] = euler_to_matrix(vec[:, 3:])
    out[:, :3, 3] = vec[:, :3]
    return out


def matrix_to_pose_vec(T: torch.Tensor) -> torch.Tensor:
    """(B, 4, 4) rigid transforms -> (B, 6) pose vectors (t, Euler rx ry rz with R = Rx Ry Rz),
    the inverse of `pose_vec_to_matrix` for |ry| < pi / 2."""
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"transforms must be (B, 4, 4), got {tuple(T.shape)}")
    R, t = T[:, :3, :3], T[:, :3, 3]
    ry = torch.asin(R[:, 0, 2].clamp(-1.0, 1.0))
    rx = torch.atan2(-R[:, 1, 2], R[:, 2, 2])
    rz = torch.atan2(-R[:, 0, 1], R[:, 0, 0])
    return torch.cat([t, torch.stack([rx, ry, rz], 1)], 1)


def pixel_grid(height: int, width: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """(3, H*W) homogeneous pixel coordinates (u, v, 1), pixel centres at integers."""
    v, u = torch.meshgrid(torch.arange(height, device=device, dtype=dtype),
                          torch.arange(width, device=device, dtype=dtype), indexing="ij")
    return torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(height * width, device=device, dtype=dtype)])


def backproject(depth: torch.Tensor, K_inv: torch.Tensor) -> torch.Tensor:
    """(B, 1, H, W) z-depth and (B, 3, 3) inverse intrinsics -> (B, 3, H*W) camera points."""
    b, _, h, w = depth.shape
    rays = K_inv @ pixel_grid(h, w, depth.device, depth.dtype).unsqueeze(0)
    return rays * depth.reshape(b, 1, -1)


def project(points: torch.Tensor, K: torch.Tensor, eps: float = 1e-7) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, 3, N) camera points -> pixel coordinates (B, 2, N) and z (B, 1, N)."""
    pix = K @ points
    z = pix[:, 2:3]
    return pix[:, :2] / z.clamp(min=eps), z


def normalize_pixels(uv: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Pixels (B, 2, N) -> grid_sample coordinates in [-1, 1] for align_corners=False
    (pixel centre i maps to (2 i + 1) / size - 1)."""
    x = (2.0 * uv[:, 0] + 1.0) / width - 1.0
    y = (2.0 * uv[:, 1] + 1.0) / height - 1.0
    return torch.stack([x, y], dim=-1)


def inverse_warp(
    ref_img: torch.Tensor,
    tgt_depth: torch.Tensor,
    ref_depth: torch.Tensor,
    pose: torch.Tensor,
    K: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Synthesize the target view from a reference view.

    ref_img (B, C, H, W), tgt_depth and ref_depth (B, 1, H, W), pose (B, 6) or (B, 4, 4)
    mapping target-camera points into the reference camera, K (B, 3, 3).
    Returns (warped image (B, C, H, W), valid mask (B, 1, H, W) of pixels that project
    inside the reference image in front of it, computed depth: the target points' z in the
    reference frame (B, 1, H, W), projected depth: ref_depth sampled there (B, 1, H, W)).
    Sampling uses grid_sample(align_corners=False) with the matching normalisation.
    """
    b, _, h, w = ref_img.shape
    T = pose_vec_to_matrix(pose) if pose.ndim == 2 else pose
    points = backproject(tgt_depth, torch.linalg.inv(K))
    points_ref = T[:, :3, :3] @ points + T[:, :3, 3:]
    uv, z = project(points_ref, K)
    grid = normalize_pixels(uv, h, w).view(b, h, w, 2)
    warped = F.grid_sample(ref_img, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    projected_depth = F.grid_sample(ref_depth, grid, mode="bilinear", padding_mode="border", align_corners=False)
    inside = (grid.abs() <= 1.0).all(dim=-1, keepdim=True).permute(0, 3, 1, 2)
    valid = (inside & (z.view(b, 1, h, w) > 1e-7)).to(ref_img.dtype)
    return warped, valid, z.view(b, 1, h, w), projected_depth


class InverseWarp(nn.Module):
    """Module form of `inverse_warp`."""

    def forward(self, ref_img, tgt_depth, ref_depth, pose, K):
        return inverse_warp(ref_img, tgt_depth, ref_depth, pose, K)
