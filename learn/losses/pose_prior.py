"""Priors toward a frozen pose network (TrainConfig.rotation_prior_weight,
translation_length_prior_weight, translation_direction_prior_weight).

In a fine-tuning run the self-supervised pose network may drift from the network it started
from (in the sim-to-real experiment the validation rotation error fell for about three epochs,
then rose above zero motion's while the photometric loss kept falling; and at the frozen source
depth the translations settled 3-7x shorter than that depth implies). The terms compare the
trained network's outputs with those of a frozen copy of the starting network (Learning without
Forgetting's output-space form, Li & Hoiem 2016):

- `rotation_prior`: the L1 distance of the Euler angles, radians; translations free.
- `translation_length_prior`: the squared log ratio of the translation lengths; directions
  (and rotations) free, so a length change costs the same whatever the length's units.
- `translation_direction_prior`: 1 - the cosine of the angle between the translations; lengths
  (and rotations) free. With the length prior: the whole translation, in scale-free form.
"""

from __future__ import annotations

import torch
from torch import nn

# Added to both translation lengths before the log (the pose network's output units; its
# translations are 0.01 x a convolution's mean, about 1e-4 to 1e-1 in trained networks): keeps
# the log and its gradient finite at zero motion.
LENGTH_EPS = 1e-6


def _check_pose_vectors(pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> None:
    if pose_vec.ndim != 2 or pose_vec.shape[1] != 6 or prior_vec.shape != pose_vec.shape:
        raise ValueError(f"expected two (B, 6) pose vectors, got {tuple(pose_vec.shape)} and {tuple(prior_vec.shape)}")


def rotation_prior(pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> torch.Tensor:
    """Mean over the B pairs of sum_k |r_k - r'_k|, radians: the L1 distance of the Euler
    angles (pose_vec[:, 3:], as PoseNet outputs) from the prior's. pose_vec, prior_vec: (B, 6);
    no gradient flows to prior_vec."""
    _check_pose_vectors(pose_vec, prior_vec)
    return (pose_vec[:, 3:] - prior_vec[:, 3:].detach()).abs().sum(dim=1).mean()


def translation_length_prior(pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> torch.Tensor:
    """Mean over the B pairs of (log(|t| + eps) - log(|t'| + eps))^2: the squared log ratio of
    the translation lengths (pose_vec[:, :3], as PoseNet outputs) to the prior's; eps =
    LENGTH_EPS. pose_vec, prior_vec: (B, 6); no gradient flows to prior_vec. Zero for any
    translation of the prior's length, whatever its direction; x2 or x0.5 costs log(2)^2 = 0.48."""
    _check_pose_vectors(pose_vec, prior_vec)
    length = pose_vec[:, :3].norm(dim=1)
    prior_length = prior_vec[:, :3].detach().norm(dim=1)
    return (torch.log(length + LENGTH_EPS) - torch.log(prior_length + LENGTH_EPS)).square().mean()


def translation_direction_prior(pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> torch.Tensor:
    """Mean over the B pairs of 1 - t.t' / (sqrt(|t|^2 + eps^2) sqrt(|t'|^2 + eps^2)): 1 - the
    cosine of the angle between the translation (pose_vec[:, :3]) and the prior's (to within
    eps^2 / |t|^2), 0 (same direction) to 2 (opposite; zero motion: 1); eps = LENGTH_EPS.
    pose_vec, prior_vec: (B, 6); no gradient flows to prior_vec. A 30-degree turn costs 0.134,
    whatever the lengths."""
    _check_pose_vectors(pose_vec, prior_vec)
    t, prior_t = pose_vec[:, :3], prior_vec[:, :3].detach()
    eps2 = LENGTH_EPS**2
    norms = torch.sqrt(t.square().sum(dim=1) + eps2) * torch.sqrt(prior_t.square().sum(dim=1) + eps2)
    return (1 - (t * prior_t).sum(dim=1) / norms).mean()


class RotationPrior(nn.Module):
    """Module form of `rotation_prior`."""

    def forward(self, pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> torch.Tensor:
        return rotation_prior(pose_vec, prior_vec)


class TranslationLengthPrior(nn.Module):
    """Module form of `translation_length_prior`."""

    def forward(self, pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> torch.Tensor:
        return translation_length_prior(pose_vec, prior_vec)


class TranslationDirectionPrior(nn.Module):
    """Module form of `translation_direction_prior`."""

    def forward(self, pose_vec: torch.Tensor, prior_vec: torch.Tensor) -> torch.Tensor:
        return translation_direction_prior(pose_vec, prior_vec)
