"""Statistics over the global batch: sums that span every rank's share of the batch.

Losses that pool over the whole batch (masked means over all pixels of all images, the
`reference` brightness statistics, batch-norm statistics) call these; outside distributed
training (`statistics_over` not entered) they are the plain local arithmetic, unchanged.

Gradients: DDP averages the ranks' gradients, so each collective's backward returns on every
rank the gradient of the sum of all ranks' losses with respect to that rank's input (for a sum
over ranks: the gradients summed over ranks). With that, N ranks reproduce the one-process
gradient of the global batch.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
import torch.distributed as dist

_GROUP: dist.ProcessGroup | None = None


@contextlib.contextmanager
def statistics_over(group: dist.ProcessGroup | None) -> Iterator[None]:
    """Within this block, batch statistics are summed over the ranks of `group` (None: local)."""
    global _GROUP
    previous, _GROUP = _GROUP, group
    try:
        yield
    finally:
        _GROUP = previous


@contextlib.contextmanager
def local_statistics() -> Iterator[None]:
    """Within this block, batch statistics are this rank's own (validation, inference)."""
    with statistics_over(None):
        yield


def statistics_group() -> dist.ProcessGroup | None:
    """The group batch statistics span, or None when they are local."""
    return _GROUP


class _SumOverRanks(torch.autograd.Function):
    """all_reduce(SUM) whose backward is all_reduce(SUM) of the incoming gradient."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, group: dist.ProcessGroup) -> torch.Tensor:
        ctx.group = group
        out = x.contiguous().clone()
        dist.all_reduce(out, group=group)
        return out

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, None]:
        out = grad.contiguous().clone()
        dist.all_reduce(out, group=ctx.group)
        return out, None


def sum_over_ranks(x: torch.Tensor) -> torch.Tensor:
    """x summed element-wise over the ranks of the statistics group (x itself without one);
    differentiable."""
    if _GROUP is None:
        return x
    return _SumOverRanks.apply(x, _GROUP)


def gather_over_ranks(x: torch.Tensor) -> torch.Tensor:
    """(world, *x.shape): every rank's x, in rank order (not differentiable); (1, *x.shape)
    without a statistics group."""
    if _GROUP is None:
        return x.detach()[None]
    parts = [torch.empty_like(x) for _ in range(dist.get_world_size(_GROUP))]
    dist.all_gather(parts, x.detach().contiguous(), group=_GROUP)
    return torch.stack(parts)


def masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of x over the pixels where mask is 1, over the whole (global) batch: x (B, C, H, W),
    mask broadcastable to it; 0 where the mask is empty."""
    mask = mask.expand_as(x)
    num, den = (x * mask).sum(), mask.sum()
    if _GROUP is not None:
        num, den = sum_over_ranks(torch.stack([num, den])).unbind()
    return num / den.clamp(min=1.0)


def channel_mean_std(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-channel mean and (unbiased) standard deviation of x (B, C, H, W) over the global
    batch and all pixels, each (1, C, 1, 1)."""
    dims = (0, 2, 3)
    if _GROUP is None:
        return x.mean(dims, keepdim=True), x.std(dims, keepdim=True)
    n = sum_over_ranks(torch.tensor(float(x.numel() // x.shape[1]), dtype=x.dtype, device=x.device))
    mean = sum_over_ranks(x.sum(dims, keepdim=True)) / n
    var = sum_over_ranks(((x - mean) ** 2).sum(dims, keepdim=True)) / (n - 1)
    return mean, var.sqrt()


def mean_of_items(values: list[torch.Tensor], like: torch.Tensor) -> torch.Tensor:
    """Mean of per-image scalars over the global batch (0 when there are none anywhere; `like`
    gives the device and dtype, and a zero gradient path, when this rank has none)."""
    if _GROUP is None:
        return torch.stack(values).mean() if values else like.sum() * 0.0
    num = torch.stack(values).sum() if values else like.sum() * 0.0
    den = torch.tensor(float(len(values)), dtype=num.dtype, device=num.device)
    num, den = sum_over_ranks(torch.stack([num, den])).unbind()
    return num / den.clamp(min=1.0)


def sum_over_ranks_detached(x: torch.Tensor) -> torch.Tensor:
    """x summed over the ranks of the statistics group, no autograd (inside a backward)."""
    if _GROUP is None:
        return x
    out = x.detach().contiguous().clone()
    dist.all_reduce(out, group=_GROUP)
    return out
