"""Pose network: ResNet-18 on two stacked frames, optional ESAB stem attention, SC-SfMLearner pose decoder."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from learn.models.attention import SpatialAttention
from learn.models.resnet import ResNet18Encoder

__all__ = ["PoseDecoder", "PoseNet"]

MEAN = 0.45
STD = 0.225


class PoseDecoder(nn.Module):
    """(B, 512, h, w) encoder feature -> (B, 6) pose (tx, ty, tz, rx, ry, rz): the last 1x1
    convolution's spatial mean times `output_scale` (0.01, as the public SfMLearner /
    SC-SfMLearner / Endo-SfMLearner code; not a parameter, not in the state dict)."""

    def __init__(self, in_channels: int = 512, output_scale: float = 0.01) -> None:
        super().__init__()
        self.output_scale = output_scale
        self.squeeze = nn.Conv2d(in_channels, 256, kernel_size=1)
        self.pose0 = nn.Conv2d(256, 256, kernel_size=3, padding=1)
        self.pose1 = nn.Conv2d(256, 256, kernel_size=3, padding=1)
        self.pose2 = nn.Conv2d(256, 6, kernel_size=1)
        self.relu = nn.ReLU(inplace=True)

    def forward(self, feat: Tensor) -> Tensor:
        """(B, 512, h, w) -> (B, 6)."""
        out = self.relu(self.squeeze(feat))
        out = self.relu(self.pose0(out))
        out = self.relu(self.pose1(out))
        out = self.pose2(out).mean(dim=(2, 3))
        return self.output_scale * out


class PoseNet(nn.Module):
    """Relative pose between two frames.

    Args:
        attention: ``None`` for the plain SC-SfMLearner PoseNet, or an ESAB variant (``"paper"`` / ``"reference"``)
            inserted as the encoder's ``stem_attention``.

    ``forward(img1, img2)`` with both (B, 3, H, W) in [0, 1] returns (B, 6) = (tx, ty, tz, rx, ry, rz), rotations as
    Euler angles in radians.
    """

    def __init__(self, attention: str | None = "paper", explainability: bool = False) -> None:
        super().__init__()
        stem = None if attention is None else SpatialAttention(channels=64, variant=attention)
        self.encoder = ResNet18Encoder(in_channels=6, stem_attention=stem)
        self.decoder = PoseDecoder(self.encoder.num_ch_enc[-1])
        if explainability:  # SfMLearner's mask branch (learn.models.explainability)
            from learn.models.explainability import ExplainabilityDecoder

            self.explainability = ExplainabilityDecoder(self.encoder.num_ch_enc[-1])

    def _features(self, img1: Tensor, img2: Tensor) -> Tensor:
        if img1.dim() != 4 or img1.shape[1] != 3 or img1.shape != img2.shape:
            raise ValueError(
                f"expected two images of the same shape (B, 3, H, W), got {tuple(img1.shape)} and {tuple(img2.shape)}"
            )
        x = torch.cat([(img1 - MEAN) / STD, (img2 - MEAN) / STD], dim=1)
        return self.encoder(x)[-1]

    def forward(self, img1: Tensor, img2: Tensor) -> Tensor:
        """(B, 3, H, W), (B, 3, H, W) in [0, 1] -> (B, 6)."""
        return self.decoder(self._features(img1, img2))

    def pose_and_masks(self, img1: Tensor, img2: Tensor) -> tuple[Tensor, list[Tensor]]:
        """(B, 6) pose and the explainability masks of the pair, full resolution first (a
        PoseNet built with explainability=True)."""
        feat = self._features(img1, img2)
        return self.decoder(feat), self.explainability(feat)
