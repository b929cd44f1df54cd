"""Brightness-aware photometric loss with geometry consistency (Endo-SfMLearner).

For a target/reference pair: warp the reference into the target with the target depth and
the relative pose, align its brightness (see brightness.py), and compare with
0.15 * L1 + 0.85 * (1 - SSIM) / 2 on valid pixels, weighted by M = 1 - D_diff where
D_diff = |D_computed - D_projected| / (D_computed + D_projected) is the geometry
inconsistency, whose mean over valid pixels is the geometry-consistency loss.
"""

from __future__ import annotations

import torch
from torch import nn

from learn.ddp.batch import masked_mean
from learn.geometry import inverse_warp
from learn.losses.brightness import align_brightness
from learn.losses.ssim import ssim_dissimilarity

L1_WEIGHT = 0.15
SSIM_WEIGHT = 0.85


def photo_geometric_loss(
    tgt_img: torch.Tensor,
    ref_img: torch.Tensor,
    tgt_depth: torch.Tensor,
    ref_depth: torch.Tensor,
    pose: torch.Tensor,
    K: torch.Tensor,
    brightness: str = "affine",
    depth_weighting: bool = True,
    tgt_mask: torch.Tensor | None = None,
    ref_mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(photometric loss, geometry-consistency loss), scalars.

    Images (B, 3, H, W) in [0, 1]; depths (B, 1, H, W); pose (B, 6) target -> reference;
    K (B, 3, 3); optional masks (B, 1, H, W) of pixels with image content (1) in each frame.
    Both means pool all valid pixels of the batch (of the global batch in distributed training).
    """
    if tgt_img.shape != ref_img.shape or tgt_depth.shape[-2:] != tgt_img.shape[-2:]:
        raise ValueError(f"mismatched shapes: images {tuple(tgt_img.shape)} / {tuple(ref_img.shape)}, "
                         f"depth {tuple(tgt_depth.shape)}")
    warped, valid, computed, projected = inverse_warp(ref_img, tgt_depth, ref_depth, pose, K)
    if tgt_mask is not None:
        valid = valid * tgt_mask
    if ref_mask is not None:
        warped_mask, *_ = inverse_warp(ref_mask, tgt_depth, ref_depth, pose, K)
        valid = valid * (warped_mask > 0.999).to(valid.dtype)
    diff_depth = ((computed - projected).abs() / (computed + projected).clamp(min=1e-7)).clamp(0.0, 1.0)
    aligned = align_brightness(warped, tgt_img, valid, brightness)
    diff = L1_WEIGHT * (tgt_img - aligned).abs().clamp(0.0, 1.0) + SSIM_WEIGHT * ssim_dissimilarity(tgt_img, aligned)
    if depth_weighting:
        diff = diff * (1.0 - diff_depth)
    return masked_mean(diff, valid), masked_mean(diff_depth, valid)


class PhotoGeometricLoss(nn.Module):
    """Module form of `photo_geometric_loss` with fixed brightness mode and weighting."""

    def __init__(self, brightness: str = "affine", depth_weighting: bool = True) -> None:
        super().__init__()
        self.brightness = brightness
        self.depth_weighting = depth_weighting

    def forward(self, tgt_img, ref_img, tgt_depth, ref_depth, pose, K, tgt_mask=None, ref_mask=None):
        return photo_geometric_loss(tgt_img, ref_img, tgt_depth, ref_depth, pose, K, self.brightness,
                                    self.depth_weighting, tgt_mask, ref_mask)
