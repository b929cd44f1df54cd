"""Depth network: ResNet-18 encoder and a monodepth2-style multi-scale disparity decoder (SC-SfMLearner DispNet)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from learn.models.resnet import ResNet18Encoder

__all__ = ["ConvBlock", "DispNet", "ReflectConv3x3"]

MEAN = 0.45
STD = 0.225


class ReflectConv3x3(nn.Sequential):
    """3x3 convolution with reflection padding 1: (B, C_in, H, W) -> (B, C_out, H, W)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__(nn.ReflectionPad2d(1), nn.Conv2d(in_channels, out_channels, kernel_size=3))


class ConvBlock(nn.Sequential):
    """Reflection-padded 3x3 conv followed by ELU: (B, C_in, H, W) -> (B, C_out, H, W)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__(ReflectConv3x3(in_channels, out_channels), nn.ELU(inplace=True))


class DispNet(nn.Module):
    """Multi-scale disparity network.

    Args:
        num_scales: number of output scales (1 to 5); scale s has resolution H / 2^s, W / 2^s.
        alpha, beta: disparity = alpha * sigmoid(.) + beta, so it lies in (beta, alpha + beta).

    ``forward`` takes (B, 3, H, W) images in [0, 1] with H, W multiples of 32. In training mode it returns the list
    ``[disp_0, ..., disp_{num_scales - 1}]`` (full resolution first), each (B, 1, H / 2^s, W / 2^s); in eval mode
    only ``[disp_0]``.
    """

    num_ch_dec: tuple[int, ...] = (16, 32, 64, 128, 256)

    def __init__(self, num_scales: int = 4, alpha: float = 10.0, beta: float = 0.01) -> None:
        super().__init__()
        if not 1 <= num_scales <= 5:
            raise ValueError(f"num_scales must be in 1..5, got {num_scales}")
        if alpha <= 0 or beta <= 0:
            raise ValueError(f"alpha and beta must be positive, got alpha={alpha}, beta={beta}")
        self.num_scales = num_scales
        self.alpha = alpha
        self.beta = beta
        self.encoder = ResNet18Encoder(in_channels=3)
        enc = self.encoder.num_ch_enc
        dec = self.num_ch_dec
        # upconv0[i]: before the upsample; upconv1[i]: after concatenating the skip feature.
        self.upconv0 = nn.ModuleList(ConvBlock(enc[-1] if i == 4 else dec[i + 1], dec[i]) for i in range(5))
        self.upconv1 = nn.ModuleList(ConvBlock(dec[i] + (enc[i - 1] if i > 0 else 0), dec[i]) for i in range(5))
        self.dispconvs = nn.ModuleList(ReflectConv3x3(dec[s], 1) for s in range(num_scales))

    def forward(self, img: Tensor) -> list[Tensor]:
        """(B, 3, H, W) in [0, 1] -> list of (B, 1, H / 2^s, W / 2^s) disparities (all scales only in training)."""
        if img.dim() != 4 or img.shape[1] != 3:
            raise ValueError(f"expected images of shape (B, 3, H, W), got {tuple(img.shape)}")
        h, w = img.shape[-2:]
        if h % 32 or w % 32:
            raise ValueError(f"image height and width must be multiples of 32, got {h}x{w}")
        feats = self.encoder((img - MEAN) / STD)
        disps: dict[int, Tensor] = {}
        x = feats[-1]
        for i in range(4, -1, -1):
            x = self.upconv0[i](x)
            size = feats[i - 1].shape[-2:] if i > 0 else (h, w)
            x = F.interpolate(x, size=size, mode="nearest")
            if i > 0:
                x = torch.cat([x, feats[i - 1]], dim=1)
            x = self.upconv1[i](x)
            if i < self.num_scales and (self.training or i == 0):
                disps[i] = self.alpha * torch.sigmoid(self.dispconvs[i](x)) + self.beta
        if self.training:
            return [disps[s] for s in range(self.num_scales)]
        return [disps[0]]

    def depth(self, img: Tensor) -> Tensor:
        """(B, 3, H, W) in [0, 1] -> full-resolution depth 1 / disp, (B, 1, H, W)."""
        return 1.0 / self.forward(img)[0]
