"""Edge-aware first-order smoothness of mean-normalised depth."""

from __future__ import annotations

import torch
from torch import nn


def edge_aware_smoothness(depth: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Scalar loss for depth (B, 1, H, W) guided by image (B, 3, H, W): mean of
    |d/dx (D / mean D)| exp(-mean_c |d/dx I|) plus the same along y."""
    if depth.ndim != 4 or depth.shape[1] != 1 or image.shape[-2:] != depth.shape[-2:]:
        raise ValueError(f"need depth (B, 1, H, W) and image (B, C, H, W), got {tuple(depth.shape)}, "
                         f"{tuple(image.shape)}")
    norm = depth / (depth.mean((2, 3), keepdim=True) + 1e-7)
    grad_dx = (norm[..., :, :-1] - norm[..., :, 1:]).abs()
    grad_dy = (norm[..., :-1, :] - norm[..., 1:, :]).abs()
    grad_ix = (image[..., :, :-1] - image[..., :, 1:]).abs().mean(1, keepdim=True)
    grad_iy = (image[..., :-1, :] - image[..., 1:, :]).abs().mean(1, keepdim=True)
    return (grad_dx * torch.exp(-grad_ix)).mean() + (grad_dy * torch.exp(-grad_iy)).mean()


class EdgeAwareSmoothness(nn.Module):
    def forward(self, depth: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
        return edge_aware_smoothness(depth, image)
