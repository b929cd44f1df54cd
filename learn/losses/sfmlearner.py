"""SfMLearner's self-supervised loss (Zhou et al., CVPR 2017), for the `sfmlearner` baseline.

Per scale s (the depth network's four outputs; images area-downsampled and K scaled to each
scale): the view-synthesis L1 error of every source frame warped into the target, weighted by
the pose network's explainability mask E of that pair (learn.models.explainability), with the
regulariser cross-entropy(E, 1) = -log E that keeps E from explaining everything away (weight
0.2), and the second-order smoothness of the disparity (weight 0.5 / 2^s). Means are over the
valid pixels (projected inside the source, inside the image content) of the global batch.
"""

from __future__ import annotations

import torch

from learn.ddp.batch import masked_mean


def explained_l1(target: torch.Tensor, warped: torch.Tensor, explain: torch.Tensor,
                 valid: torch.Tensor) -> torch.Tensor:
    """Mean over valid pixels (B, 1, H, W) and channels of E * |target - warped|; images
    (B, C, H, W), explainability E (B, 1, H, W) in (0, 1)."""
    return masked_mean((target - warped).abs() * explain, valid)


def explainability_regulariser(explain: torch.Tensor, eps: float = 1e-7) -> torch.Tensor:
    """Binary cross-entropy of the mask E (B, 1, H, W) against 1: mean of -log E."""
    return -torch.log(explain.clamp(min=eps)).mean()


def second_order_smoothness(disp: torch.Tensor) -> torch.Tensor:
    """SfMLearner's smoothness of a disparity map (B, 1, H, W): mean |d2/dx2| + |d2/dxdy| +
    |d2/dydx| + |d2/dy2| of the finite differences."""
    def dx(x):
        return x[..., :, 1:] - x[..., :, :-1]

    def dy(x):
        return x[..., 1:, :] - x[..., :-1, :]

    gx, gy = dx(disp), dy(disp)
    return dx(gx).abs().mean() + dy(gx).abs().mean() + dx(gy).abs().mean() + dy(gy).abs().mean()
