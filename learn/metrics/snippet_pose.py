"""Relative-pose errors of snippets: what a pose network gets right between the frames of one
snippet, measured during validation where the sequences have ground-truth poses.

Scale-free for self-supervised networks: the rotation error is the angle of R_pred^T R_gt, and
the translation error is taken after the one least-squares scale per snippet that best maps
the predicted translations onto the true ones (the snippet alignment of SfMLearner's 5-frame
ATE, here over the snippet's relative poses). Zero motion (identity for every pose) is scored
the same way as the reference a pose network has to beat: its rotation error is the true
rotation angle, its translation error the true translation's length.
"""

from __future__ import annotations

import math

import torch

SNIPPET_POSE_KEYS = ("pose_rot_deg", "pose_trans_m", "zero_motion_rot_deg", "zero_motion_trans_m")


def rotation_angle_deg(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (...) rotation angles in degrees (in [0, 180])."""
    cos = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0) / 2.0).clamp(-1.0, 1.0)
    return torch.rad2deg(torch.acos(cos))


def snippet_pose_errors(pred: torch.Tensor, gt: torch.Tensor) -> dict[str, float]:
    """Mean rotation error (degrees) and scale-aligned translation error of predicted relative
    poses, and the same errors of zero motion.

    Args:
        pred: (B, n, 4, 4) predicted transforms, target camera -> each of the snippet's n
            reference cameras, translations in any unit (one unknown scale per snippet).
        gt: (B, n, 4, 4) the true transforms, translations in metres.

    Returns:
        pose_rot_deg: mean over the B x n poses of the angle of R_pred^T R_gt;
        pose_trans_m: mean over them of |s_b t_pred - t_gt| (metres), s_b >= 0 the least-squares
            scale of snippet b (0 where every predicted translation of the snippet is 0);
        zero_motion_rot_deg, zero_motion_trans_m: the same for identity predictions.
    """
    if pred.ndim != 4 or pred.shape[-2:] != (4, 4) or gt.shape != pred.shape:
        raise ValueError(f"expected two (B, n, 4, 4) tensors of one shape, got {tuple(pred.shape)} and "
                         f"{tuple(gt.shape)}")
    pred, gt = pred.double(), gt.double()
    rot = rotation_angle_deg(pred[..., :3, :3].transpose(-1, -2) @ gt[..., :3, :3])
    t_pred, t_gt = pred[..., :3, 3], gt[..., :3, 3]
    num = (t_pred * t_gt).sum(dim=(-1, -2))
    den = (t_pred * t_pred).sum(dim=(-1, -2))
    scale = torch.where(den > 0, num / den.clamp_min(torch.finfo(den.dtype).tiny), torch.zeros_like(den))
    scale = scale.clamp_min(0.0)
    trans = (scale[:, None, None] * t_pred - t_gt).norm(dim=-1)
    out = {
        "pose_rot_deg": rot.mean().item(),
        "pose_trans_m": trans.mean().item(),
        "zero_motion_rot_deg": rotation_angle_deg(gt[..., :3, :3]).mean().item(),
        "zero_motion_trans_m": t_gt.norm(dim=-1).mean().item(),
    }
    if not all(math.isfinite(v) for v in out.values()):
        raise ValueError("relative poses must be finite")
    return out
