"""The training forward pass as one module, for DistributedDataParallel.

DDP wraps one module and expects one forward per backward; the supervised objective calls the
pose network once per frame pair, so the two networks and the objective are wrapped together:
`TrainingStep(batch)` returns the loss dict of `learn.objective.snippet_losses`.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from learn.config import TrainConfig
from learn.ddp.syncbn import convert_batchnorm
from learn.ddp.world import World
from learn.objective import snippet_losses


class TrainingStep(nn.Module):
    """disp_net + pose_net; forward(batch) -> {"total": ..., <term>: ...} scalars."""

    def __init__(self, disp_net: nn.Module, pose_net: nn.Module, cfg: TrainConfig) -> None:
        super().__init__()
        self.disp_net, self.pose_net, self.cfg = disp_net, pose_net, cfg

    def forward(self, batch: dict) -> dict[str, torch.Tensor]:
        return snippet_losses(self.disp_net, self.pose_net, batch, self.cfg)


def distributed_forward(disp_net: nn.Module, pose_net: nn.Module, cfg: TrainConfig,
                        world: World) -> Callable[[dict], dict[str, torch.Tensor]] | None:
    """The loss function of one training batch of several processes: the networks' batch norms
    switched to global statistics (in place) and wrapped with the objective in DDP; None for one
    process (then the caller runs snippet_losses itself). The multi-scale heads the loss does not
    use are found per step (find_unused_parameters). Buffers are not broadcast before each forward: the synchronised
    batch norms keep them identical on every rank."""
    if not world.distributed:
        return None
    from torch.nn.parallel import DistributedDataParallel

    convert_batchnorm(disp_net)
    convert_batchnorm(pose_net)
    device = torch.device(cfg.device)
    ids = [device.index] if device.type == "cuda" else None
    return DistributedDataParallel(TrainingStep(disp_net, pose_net, cfg), device_ids=ids,
                                   find_unused_parameters=True, forward_sync_buffers=False)
