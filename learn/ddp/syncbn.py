"""Batch normalisation with statistics over the global batch, on the CPU (gloo) as on CUDA.

torch.nn.SyncBatchNorm refuses CPU tensors, so this is the same computation written with plain
collectives: the forward gathers each rank's (count, mean, sum of squared deviations) per
channel and combines them (Chan et al.'s parallel variance, the same on every rank); the
backward sums sum(dy) and sum(dy * x_hat) over ranks. `SyncBatchNorm2d` keeps BatchNorm2d's
parameters, buffers and state-dict keys; with local statistics (validation, one process) it
is BatchNorm2d.
"""

from __future__ import annotations

import torch
from torch import nn

from learn.ddp import batch


class _SyncBatchNormFunction(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, eps: float):
        # Statistics and gradient sums in float64, as BatchNorm2d accumulates on the CPU: the
        # gradient sums of a batch norm cancel almost exactly, and float32 partial sums of each
        # rank lose that cancellation (measured: gradients off by ~1% from the one-process ones).
        dims = (0, 2, 3)
        count = x.numel() // x.shape[1]
        x64 = x.double()
        mean_local = x64.mean(dims)
        m2_local = ((x64 - mean_local[None, :, None, None]) ** 2).sum(dims)
        stats = torch.stack([torch.full_like(mean_local, float(count)), mean_local, m2_local])
        counts, means, m2s = batch.gather_over_ranks(stats).unbind(1)  # each (world, C)
        n = counts.sum(0)
        mean = (counts * means).sum(0) / n
        m2 = (m2s + counts * (means - mean) ** 2).sum(0)
        invstd = torch.rsqrt(m2 / n + eps)
        x_hat = ((x64 - mean[None, :, None, None]) * invstd[None, :, None, None]).to(x.dtype)
        ctx.save_for_backward(x_hat, weight, invstd)
        ctx.n = n
        y = x_hat * weight[None, :, None, None] + bias[None, :, None, None]
        mean, unbiased = mean.to(x.dtype), (m2 / (n - 1).clamp(min=1.0)).to(x.dtype)
        ctx.mark_non_differentiable(mean, unbiased)
        return y, mean, unbiased

    @staticmethod
    def backward(ctx, grad_y: torch.Tensor, _mean, _var):
        x_hat, weight, invstd = ctx.saved_tensors
        dims = (0, 2, 3)
        gy64 = grad_y.double()
        sum_dy, sum_dy_xhat = gy64.sum(dims), (gy64 * x_hat).sum(dims)
        total = batch.sum_over_ranks_detached(torch.stack([sum_dy, sum_dy_xhat])) / ctx.n
        shape = (1, -1, 1, 1)
        grad_x = (weight.double() * invstd).view(shape) * (gy64 - total[0].view(shape) - x_hat * total[1].view(shape))
        return grad_x.to(grad_y.dtype), sum_dy_xhat.to(weight.dtype), sum_dy.to(weight.dtype), None


class SyncBatchNorm2d(nn.BatchNorm2d):
    """BatchNorm2d whose training statistics span the global batch (inside
    `learn.ddp.batch.statistics_over`); running statistics are updated from the global ones
    (unbiased variance, as BatchNorm2d), so they stay identical on every rank."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or batch.statistics_group() is None or not self.track_running_stats:
            return super().forward(x)
        if x.ndim != 4:
            raise ValueError(f"expected (B, C, H, W) input, got {tuple(x.shape)}")
        y, mean, var = _SyncBatchNormFunction.apply(x, self.weight, self.bias, self.eps)
        with torch.no_grad():
            self.num_batches_tracked.add_(1)
            factor = self.momentum if self.momentum is not None else 1.0 / float(self.num_batches_tracked)
            self.running_mean.mul_(1.0 - factor).add_(mean, alpha=factor)
            self.running_var.mul_(1.0 - factor).add_(var, alpha=factor)
        return y


def convert_batchnorm(module: nn.Module) -> nn.Module:
    """`module` with every BatchNorm2d replaced by a SyncBatchNorm2d holding the same parameters
    and buffers (state-dict keys unchanged); returns the module (replaced in place below it)."""
    if isinstance(module, nn.BatchNorm2d) and not isinstance(module, SyncBatchNorm2d):
        if not module.affine:
            raise ValueError("SyncBatchNorm2d needs affine batch norm (weight and bias)")
        sync = SyncBatchNorm2d(module.num_features, module.eps, module.momentum, module.affine,
                               module.track_running_stats, device=module.weight.device, dtype=module.weight.dtype)
        sync.load_state_dict(module.state_dict())
        sync.train(module.training)
        with torch.no_grad():  # share the very tensors (an optimiser built before still sees them)
            sync.weight, sync.bias = module.weight, module.bias
        return sync
    for name, child in module.named_children():
        setattr(module, name, convert_batchnorm(child))
    return module
