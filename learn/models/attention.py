"""ESAB: the spatial attention block of Endo-SfMLearner, inserted after the pose encoder's stem."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["SpatialAttention"]

VARIANTS = ("paper", "reference")


class SpatialAttention(nn.Module):
    """Residual spatial attention ``X + S(X)`` on a (B, channels, H, W) feature map.

    Both variants work on a 1x1-projected, 4x4 max-pooled (ceil mode) copy of X with ``inner_channels`` channels and
    upsample the result back to X's size with nearest interpolation, so any H, W works.

    ``variant="paper"`` follows the paper's equations: theta, phi, g are separate 1x1 convs; the channel covariance
    ``P = relu(theta @ phi^T / N)`` (B, C, C) is scaled by 1 / N (N = pooled pixels) for numerical stability, mixed by
    ``psi`` (a Linear(C, C) on the last dim), softmax-normalised over the last dim, and applied to g: ``Z = A @ g``.

    ``variant="reference"`` follows the public Endo-SfMLearner code: ``q = pool(conv(X))``,
    ``a = softmax(conv(relu(q * q)), dim=1)`` (over channels), ``Z = a * q``.

    Finally ``S = up(conv1x1(Z, C -> channels))``. That last conv (``self.out``) is zero-initialised, so the block
    is exactly the identity at initialisation and training starts from the plain network.
    """

    def __init__(self, channels: int = 64, inner_channels: int = 4, variant: str = "paper") -> None:
        super().__init__()
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if channels < 1 or inner_channels < 1:
            raise ValueError(f"channels and inner_channels must be positive, got {channels}, {inner_channels}")
        self.channels = channels
        self.inner_channels = inner_channels
        self.variant = variant
        self.pool = nn.MaxPool2d(kernel_size=4, stride=4, ceil_mode=True)
        if variant == "paper":
            self.theta = nn.Conv2d(channels, inner_channels, kernel_size=1)
            self.phi = nn.Conv2d(channels, inner_channels, kernel_size=1)
            self.g = nn.Conv2d(channels, inner_channels, kernel_size=1)
            self.psi = nn.Linear(inner_channels, inner_channels)
        else:
            self.query = nn.Conv2d(channels, inner_channels, kernel_size=1)
            self.mix = nn.Conv2d(inner_channels, inner_channels, kernel_size=1)
        self.out = nn.Conv2d(inner_channels, channels, kernel_size=1)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def _paper(self, x: Tensor) -> Tensor:
        theta = self.pool(self.theta(x))
        b, c, h, w = theta.shape
        n = h * w
        theta = theta.flatten(2)  # (B, C, N)
        phi = self.pool(self.phi(x)).flatten(2)  # (B, C, N)
        g = self.pool(self.g(x)).flatten(2)  # (B, C, N)
        p = F.relu(torch.bmm(theta, phi.transpose(1, 2)) / n)  # (B, C, C)
        a = torch.softmax(self.psi(p), dim=-1)  # (B, C, C)
        return torch.bmm(a, g).view(b, c, h, w)  # (B, C, h, w)

    def _reference(self, x: Tensor) -> Tensor:
        q = self.pool(self.query(x))  # (B, C, h, w)
        a = torch.softmax(self.mix(F.relu(q * q)), dim=1)
        return a * q

    def forward(self, x: Tensor) -> Tensor:
        """(B, channels, H, W) -> (B, channels, H, W)."""
        if x.dim() != 4 or x.shape[1] != self.channels:
            raise ValueError(f"expected input of shape (B, {self.channels}, H, W), got {tuple(x.shape)}")
        z = self._paper(x) if self.variant == "paper" else self._reference(x)
        s = F.interpolate(self.out(z), size=x.shape[-2:], mode="nearest")
        return x + s
