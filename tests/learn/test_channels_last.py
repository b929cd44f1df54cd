"""TrainConfig.channels_last: the same losses and gradients as the default memory layout."""

from __future__ import annotations

import torch

from learn.config import TrainConfig
from learn.train import build_models, snippet_losses


def batch(size: int = 64, n: int = 2) -> dict:
    g = torch.Generator().manual_seed(3)
    K = torch.tensor([[0.5 * size, 0, size / 2 - 0.5], [0, 0.5 * size, size / 2 - 0.5], [0, 0, 1.0]])
    return {"tgt": torch.rand(n, 3, size, size, generator=g), "refs": torch.rand(n, 2, 3, size, size, generator=g),
            "mask": torch.ones(n, 1, size, size), "ref_masks": torch.ones(n, 2, 1, size, size),
            "K": K.repeat(n, 1, 1)}


def losses_and_grad(channels_last: bool) -> tuple[dict[str, float], torch.Tensor, bool]:
    torch.set_num_threads(1)
    cfg = TrainConfig(batch_size=2, size=(64, 64), channels_last=channels_last)
    disp_net, pose_net = build_models(cfg, seed=0)
    out = snippet_losses(disp_net, pose_net, batch(), cfg)
    out["total"].backward()
    weight = disp_net.encoder.conv1.weight
    return ({k: float(v.detach()) for k, v in out.items()}, weight.grad.clone(),
            weight.is_contiguous(memory_format=torch.channels_last))


def test_channels_last_gives_the_default_losses_and_gradients():
    threads = torch.get_num_threads()
    try:
        base, grad, base_cl = losses_and_grad(False)
        fast, grad_cl, fast_cl = losses_and_grad(True)
    finally:
        torch.set_num_threads(threads)
    assert fast_cl and not base_cl  # the layout did change
    assert base.keys() == fast.keys()
    for k in base:  # float32 rounding of a different summation order
        assert abs(fast[k] - base[k]) <= 1e-4 * max(abs(base[k]), 1e-3), (k, base[k], fast[k])
    assert torch.allclose(grad_cl, grad, rtol=1e-3, atol=1e-6)
