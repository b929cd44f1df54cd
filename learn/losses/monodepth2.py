"""Monodepth2's self-supervised loss (Godard et al., ICCV 2019), for the `monodepth2` baseline.

Per scale s (the depth network's four outputs, each upsampled to the full resolution): the
reprojection error pe = 0.85 (1 - SSIM) / 2 + 0.15 L1, averaged over the colour channels, of
each source frame warped into the target; the per-pixel minimum over the source frames (pixels
occluded in one source take the other); auto-masking: a pixel where an unwarped source already
matches the target better than any warp (a static scene, a camera at rest, an object moving
with the camera) joins the minimum through the identity errors, so it costs only that error
(ties broken by noise of 1e-5 as in the published code, but a fixed per-pixel pattern rather than
fresh noise every step: it draws nothing from torch's random generator, and every sample (so
every rank of a distributed run) gets the same pattern, so N processes compute what one
process computes for the same global batch). The smoothness term is the edge-aware
first-order smoothness of the mean-normalised disparity at scale s against the image at that
scale, weighted 1 / 2^s. The losses are means over the image content (masks) of the global
batch; images in [0, 1] (Monodepth2 normalises only the network inputs).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from learn.ddp.batch import masked_mean
from learn.losses.smoothness import edge_aware_smoothness
from learn.losses.ssim import ssim_dissimilarity

SSIM_WEIGHT, L1_WEIGHT = 0.85, 0.15
IDENTITY_NOISE = 1e-5
NOISE_SEED = 20190


def tie_breaking_noise(like: torch.Tensor) -> torch.Tensor:
    """(1, 1, H, W): a fixed pattern of standard normal values for images like `like`
    ((B, C, H, W)), from its own generator (seed NOISE_SEED); the same for every call."""
    gen = torch.Generator().manual_seed(NOISE_SEED)
    noise = torch.randn(1, 1, *like.shape[-2:], generator=gen)
    return noise.to(device=like.device, dtype=like.dtype)


def reprojection_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B, 1, H, W): 0.85 SSIM dissimilarity + 0.15 L1, each averaged over the channels of
    (B, C, H, W) images."""
    l1 = (pred - target).abs().mean(1, keepdim=True)
    return SSIM_WEIGHT * ssim_dissimilarity(pred, target).mean(1, keepdim=True) + L1_WEIGHT * l1


def min_reprojection_loss(target: torch.Tensor, sources: list[torch.Tensor], warped: list[torch.Tensor],
                          valid: list[torch.Tensor], mask: torch.Tensor | None = None,
                          automask: bool = True) -> torch.Tensor:
    """Mean over the target's content pixels (`mask`, (B, 1, H, W); all when None) of the
    per-pixel minimum reprojection error over the warped sources (each (B, C, H, W), with its
    valid-projection mask) and, with `automask`, over the unwarped sources plus 1e-5 times
    `tie_breaking_noise`.
    A warp that leaves the source image counts as an infinite error there."""
    errors = [torch.where(v > 0.5, reprojection_error(w, target), torch.full_like(v, float("inf")))
              for w, v in zip(warped, valid, strict=True)]
    if automask:
        noise = IDENTITY_NOISE * tie_breaking_noise(target)
        errors += [reprojection_error(s, target) + noise for s in sources]
    best = torch.cat(errors, 1).min(1, keepdim=True).values
    content = torch.isfinite(best).to(best.dtype)
    if mask is not None:
        content = content * mask
    return masked_mean(torch.where(content > 0, best, torch.zeros_like(best)), content)


def disparity_smoothness(disp: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Edge-aware smoothness of mean-normalised disparity disp (B, 1, h, w) against image
    (B, C, H, W) resized to (h, w) (area averaging)."""
    if image.shape[-2:] != disp.shape[-2:]:
        image = F.interpolate(image, size=disp.shape[-2:], mode="area")
    return edge_aware_smoothness(disp, image)  # the same form, on disparity


class MinReprojectionLoss(nn.Module):
    """Module form of `min_reprojection_loss`."""

    def __init__(self, automask: bool = True) -> None:
        super().__init__()
        self.automask = automask

    def forward(self, target, sources, warped, valid, mask=None):
        return min_reprojection_loss(target, sources, warped, valid, mask, self.automask)
