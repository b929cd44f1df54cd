"""ESAB: the spatial attention block of Endo-SfMLearner, inserted after the pose encoder's stem."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["SpatialAttention", "pointwise"]

VARIANTS = ("paper", "reference")


def pointwise(x: Tensor, weight: Tensor, bias: Tensor | None = None) -> Tensor:
    """A 1x1 convolution as one matrix product: x (B, C_in, H, W), weight (C_out, C_in, 1, 1),
    bias (C_out,) or None -> (B, C_out, H, W); equals F.conv2d(x, weight, bias) to float32
    rounding. On the CPU, oneDNN's backward pass of a 1x1 convolution with few output channels
    (64 -> 4 at 64 x 64, batch 16) ran at 2 GFLOP/s, the matrix product's at the speed of the
    other convolutions (benchmarks/train_step.py --profile)."""
    b, _, h, w = x.shape
    y = torch.matmul(weight.flatten(1), x.flatten(2))  # (B, C_out, H W)
    if bias is not None:
        y = y + bias[:, None]
    return y.view(b, -1, h, w)


class SpatialAttention(nn.Module):
    """Residual spatial attention ``X + S(X)`` on a (B, channels, H, W) feature map.

    Both variants work on a 1x1-projected, 4x4 max-pooled (ceil mode) copy of X with ``inner_channels`` channels and
    upsample the result back to X's size with nearest interpolation, so any H, W works.

    ``variant="paper"`` follows the paper's equations: theta, phi, g are separate 1x1 convs; the channel covariance
    ``P = relu(theta @ phi^T / N)`` (B, C, C) is scaled by 1 / N (N = pooled pixels) for numerical stability, mixed by
    ``psi`` (a Linear(C, C) on the last dim), softmax-normalised over the last dim, and applied to g: ``Z = A @ g``.

    Then ``S = up(conv1x1(Z, C -> channels))``. That last conv (``self.out``) is zero-initialised, so the block
    is exactly the identity at initialisation and training starts from the plain network.

    ``variant="reference"`` is the public Endo-SfMLearner code's block, operation for operation (docs/reference.md):
    three bias-free 1x1 convs ``conv1`` (channels -> C), ``conv2`` (C -> C), ``conv3`` (C -> channels), PyTorch's
    default initialisation (528 parameters for 64 -> 4), and, for X of shape (B, channels, H, W) with H and W
    multiples of 4: ``q = maxpool4x4(conv1(X))`` (B, C, h, w); ``r = q.reshape(B, C, w, h)`` (memory order, not a
    transpose); ``y = relu(r @ q)`` (B, C, w, w); ``t = softmax(conv2(y), dim=1)``; ``o = t @ r`` (B, C, w, h);
    ``u = nearest-upsample x4 of conv3(o)`` (B, channels, 4w, 4h) reshaped (memory order) to X's shape; X + u.
    """

    def __init__(self, channels: int = 64, inner_channels: int = 4, variant: str = "paper",
                 projection: str = "matmul") -> None:
        super().__init__()
        if projection not in ("matmul", "conv"):
            raise ValueError(f"projection must be matmul or conv, got {projection!r}")
        self.projection = projection  # how the paper variant's 1x1 projections of X run ("conv": nn.Conv2d)
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if channels < 1 or inner_channels < 1:
            raise ValueError(f"channels and inner_channels must be positive, got {channels}, {inner_channels}")
        self.channels = channels
        self.inner_channels = inner_channels
        self.variant = variant
        if variant == "reference":
            self.conv1 = nn.Conv2d(channels, inner_channels, kernel_size=1, bias=False)
            self.conv2 = nn.Conv2d(inner_channels, inner_channels, kernel_size=1, bias=False)
            self.conv3 = nn.Conv2d(inner_channels, channels, kernel_size=1, bias=False)
            self.pool = nn.MaxPool2d(kernel_size=4, stride=4)
            return
        self.pool = nn.MaxPool2d(kernel_size=4, stride=4, ceil_mode=True)
        if variant == "paper":
            self.theta = nn.Conv2d(channels, inner_channels, kernel_size=1)
            self.phi = nn.Conv2d(channels, inner_channels, kernel_size=1)
            self.g = nn.Conv2d(channels, inner_channels, kernel_size=1)
            self.psi = nn.Linear(inner_channels, inner_channels)
        self.out = nn.Conv2d(inner_channels, channels, kernel_size=1)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def _paper(self, x: Tensor) -> Tensor:
        if self.projection == "conv":
            projected = [self.theta(x), self.phi(x), self.g(x)]
        else:  # theta, phi and g in one matrix product
            weight = torch.cat([self.theta.weight, self.phi.weight, self.g.weight])
            bias = torch.cat([self.theta.bias, self.phi.bias, self.g.bias])
            projected = pointwise(x, weight, bias).split(self.inner_channels, dim=1)
        theta, phi, g = (self.pool(t) for t in projected)
        b, c, h, w = theta.shape
        n = h * w
        theta, phi, g = theta.flatten(2), phi.flatten(2), g.flatten(2)  # (B, C, N) each
        p = F.relu(torch.bmm(theta, phi.transpose(1, 2)) / n)  # (B, C, C)
        a = torch.softmax(self.psi(p), dim=-1)  # (B, C, C)
        return torch.bmm(a, g).view(b, c, h, w)  # (B, C, h, w)

    def _reference(self, x: Tensor) -> Tensor:
        b, _, height, width = x.shape
        if height % 4 or width % 4:
            raise ValueError(f"the reference attention needs H and W divisible by 4, got {height}x{width}")
        q = self.pool(self.conv1(x))  # (B, C, h, w); nn.Conv2d as the public code (bit-exact to it)
        _, c, h, w = q.shape
        r = q.reshape(b, c, w, h)  # memory order, as the public code
        y = F.relu(torch.matmul(r, q))  # (B, C, w, w)
        t = torch.softmax(self.conv2(y), dim=1)
        o = torch.matmul(t, r)  # (B, C, w, h)
        u = F.interpolate(self.conv3(o), scale_factor=4, mode="nearest")  # (B, channels, 4w, 4h)
        return x + u.reshape(x.shape)

    def forward(self, x: Tensor) -> Tensor:
        """(B, channels, H, W) -> (B, channels, H, W)."""
        if x.dim() != 4 or x.shape[1] != self.channels:
            raise ValueError(f"expected input of shape (B, {self.channels}, H, W), got {tuple(x.shape)}")
        if self.variant == "reference":
            return self._reference(x)
        z = self._paper(x)
        s = F.interpolate(self.out(z), size=x.shape[-2:], mode="nearest")
        return x + s
