"""SfMLearner's explainability mask (Zhou et al., CVPR 2017), on our pose encoder.

A decoder from the pose encoder's deepest feature (B, 512, H / 32, W / 32) through five x2
nearest upsamplings with 3x3 convolutions and ELU (256, 128, 64, 32, 16 channels) to sigmoid
masks at four scales (H / 8, H / 4, H / 2, H; returned full resolution first): per pixel, how
much the view-synthesis error of that (target, source) pair should count. No skips, as the
original's mask branch.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from learn.models.dispnet import ConvBlock, ReflectConv3x3

CHANNELS = (256, 128, 64, 32, 16)
NUM_SCALES = 4


class ExplainabilityDecoder(nn.Module):
    """(B, in_channels, h, w) feature -> [mask_0 (B, 1, 32 h, 32 w), ..., mask_3 (B, 1, 4 h, 4 w)] in (0, 1)."""

    def __init__(self, in_channels: int = 512) -> None:
        super().__init__()
        chans = (in_channels, *CHANNELS)
        self.upconvs = nn.ModuleList(ConvBlock(chans[i], chans[i + 1]) for i in range(len(CHANNELS)))
        self.maskconvs = nn.ModuleList(ReflectConv3x3(CHANNELS[-1 - s], 1) for s in range(NUM_SCALES))

    def forward(self, feat: Tensor) -> list[Tensor]:
        x, masks = feat, {}
        for i, conv in enumerate(self.upconvs):
            x = conv(F.interpolate(x, scale_factor=2, mode="nearest"))
            scale = len(CHANNELS) - 1 - i  # resolution H / 2^scale after this block
            if scale < NUM_SCALES:
                masks[scale] = torch.sigmoid(self.maskconvs[scale](x))
        return [masks[s] for s in range(NUM_SCALES)]
