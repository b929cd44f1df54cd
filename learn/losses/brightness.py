"""Affine brightness alignment T_b(I) = a * I + c of a warped image to the target.

Modes (selectable for ablations):
- "affine" (default): closed form per image and channel over valid pixels,
  a = std_t / std_w, c = mean_t - a * mean_w (matches mean and contrast exactly).
- "reference": as the public Endo-SfMLearner code: per-channel statistics over the whole
  (global) batch, padding included, with the scale inverted (a = std_w / std_t); in effect mostly
  the mean is matched. Kept to reproduce published numbers.
- "none": no alignment (SC-SfMLearner).
"""

from __future__ import annotations

import torch
from torch import nn

from learn.ddp.batch import channel_mean_std

BRIGHTNESS_MODES = ("affine", "reference", "none")


def align_brightness(
    warped: torch.Tensor, target: torch.Tensor, valid: torch.Tensor, mode: str = "affine", eps: float = 1e-6
) -> torch.Tensor:
    """Return T_b(warped): (B, C, H, W) warped and target images, valid (B, 1, H, W) mask."""
    if mode not in BRIGHTNESS_MODES:
        raise ValueError(f"unknown brightness mode {mode!r}; allowed: {', '.join(BRIGHTNESS_MODES)}")
    if mode == "none":
        return warped
    if mode == "reference":
        (mean_w, std_w), (mean_t, std_t) = channel_mean_std(warped), channel_mean_std(target)
        a = std_w / (std_t + eps)
        return a * (warped - mean_w) + mean_t
    n = valid.sum((2, 3), keepdim=True).clamp(min=1.0)
    mean_w = (warped * valid).sum((2, 3), keepdim=True) / n
    mean_t = (target * valid).sum((2, 3), keepdim=True) / n
    var_w = (((warped - mean_w) * valid) ** 2).sum((2, 3), keepdim=True) / n
    var_t = (((target - mean_t) * valid) ** 2).sum((2, 3), keepdim=True) / n
    a = torch.sqrt(var_t + eps**2) / torch.sqrt(var_w + eps**2)
    c = mean_t - a * mean_w
    return a * warped + c


class BrightnessAlignment(nn.Module):
    """Module form of `align_brightness` with a fixed mode."""

    def __init__(self, mode: str = "affine") -> None:
        super().__init__()
        if mode not in BRIGHTNESS_MODES:
            raise ValueError(f"unknown brightness mode {mode!r}; allowed: {', '.join(BRIGHTNESS_MODES)}")
        self.mode = mode

    def forward(self, warped: torch.Tensor, target: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        return align_brightness(warped, target, valid, self.mode)
