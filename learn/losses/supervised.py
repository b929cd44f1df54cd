"""Supervised losses on synthetic ground truth: scale-invariant log depth and relative pose.

A monocular network's depth is defined up to scale, and evaluation median-scales it, so the
depth loss is Eigen et al.'s scale-invariant log error; the pose loss compares the predicted
target->reference transform with the ground truth (translation in centimetres, rotation by
the Frobenius distance of the matrices, about sqrt(2) * angle in radians for small angles).
"""

from __future__ import annotations

import torch
from torch import nn

from learn.ddp.batch import mean_of_items
from learn.geometry import pose_vec_to_matrix


def scale_invariant_log_loss(pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None = None,
                             lam: float = 0.85) -> torch.Tensor:
    """Mean over images of mean(d^2) - lam * mean(d)^2, d = log(pred) - log(gt), over pixels
    with gt > 0 (and `valid`). pred, gt, valid: (B, 1, H, W); pred > 0. Images without
    ground truth are skipped (the mean is over the global batch's images with it); returns 0 if none has any."""
    if pred.shape != gt.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and gt {tuple(gt.shape)} must have the same shape")
    mask = gt > 0
    if valid is not None:
        mask = mask & (valid > 0.5)
    losses = []
    for p, g, m in zip(pred, gt, mask, strict=True):
        if m.sum() < 2:
            continue
        d = torch.log(p[m]) - torch.log(g[m])
        losses.append((d * d).mean() - lam * d.mean() ** 2)
    return mean_of_items(losses, pred)


def relative_pose_loss(pred_vec: torch.Tensor, gt: torch.Tensor, rot_weight: float = 10.0) -> torch.Tensor:
    """pred_vec (B, 6) pose vectors (as PoseNet outputs), gt (B, 4, 4) transforms: mean
    L1 translation error in cm + rot_weight * Frobenius distance of the rotations."""
    if pred_vec.ndim != 2 or pred_vec.shape[1] != 6 or gt.shape != (pred_vec.shape[0], 4, 4):
        raise ValueError(f"expected (B, 6) and (B, 4, 4), got {tuple(pred_vec.shape)} and {tuple(gt.shape)}")
    pred = pose_vec_to_matrix(pred_vec)
    trans = (pred[:, :3, 3] - gt[:, :3, 3]).abs().sum(dim=1) * 100.0
    rot = torch.linalg.matrix_norm(pred[:, :3, :3] - gt[:, :3, :3])
    return (trans + rot_weight * rot).mean()


class ScaleInvariantLogLoss(nn.Module):
    """Module form of `scale_invariant_log_loss`."""

    def __init__(self, lam: float = 0.85) -> None:
        super().__init__()
        self.lam = lam

    def forward(self, pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        return scale_invariant_log_loss(pred, gt, valid, self.lam)


class RelativePoseLoss(nn.Module):
    """Module form of `relative_pose_loss`."""

    def __init__(self, rot_weight: float = 10.0) -> None:
        super().__init__()
        self.rot_weight = rot_weight

    def forward(self, pred_vec: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
        return relative_pose_loss(pred_vec, gt, self.rot_weight)
