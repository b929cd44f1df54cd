"""A rotation prior toward a frozen pose network (TrainConfig.rotation_prior_weight).

In a fine-tuning run the self-supervised pose network may drift from the rotations of the
network it started from (in the sim-to-real experiment the validation rotation error fell for
about three epochs, then rose above zero motion's while the photometric loss kept falling).
This term penalises the L1 distance of the predicted Euler angles from those of a frozen copy
of the starting network (Learning without Forgetting's output-space form, Li & Hoiem 2016),
rotation only: translations stay free.
"""

from __future__ import annotations

import torch
from torch import nn


def rotation_prior(pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> torch.Tensor:
    """Mean over the B pairs of sum_k |r_k - r'_k|, radians: the L1 distance of the Euler
    angles (pose_vec[:, 3:], as PoseNet outputs) from the prior's. pose_vec, prior_vec: (B, 6);
    no gradient flows to prior_vec."""
    if pose_vec.ndim != 2 or pose_vec.shape[1] != 6 or prior_vec.shape != pose_vec.shape:
        raise ValueError(f"expected two (B, 6) pose vectors, got {tuple(pose_vec.shape)} and {tuple(prior_vec.shape)}")
    return (pose_vec[:, 3:] - prior_vec[:, 3:].detach()).abs().sum(dim=1).mean()


class RotationPrior(nn.Module):
    """Module form of `rotation_prior`."""

    def forward(self, pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> torch.Tensor:
        return rotation_prior(pose_vec, prior_vec)
