"""Distributed data-parallel training (torchrun / DistributedDataParallel; gloo on the CPU,
NCCL on CUDA): the process group (`world`), statistics over the global batch (`batch`,
`syncbn`), the training data split over ranks (`data`) and `learn train --nproc N` (`launch`).

A run with N processes and global batch size B is the run of one process with batch B, up to
float rounding: the batch order is one permutation shared by all ranks (each takes B / N
snippets of every global batch), batch-norm statistics, masked loss means and batch brightness
statistics span the global batch, gradients are averaged by DDP, and validation is split by
batches and summed over ranks.
"""

from learn.ddp.world import SINGLE_PROCESS, World, world_from_env

__all__ = ["SINGLE_PROCESS", "World", "world_from_env"]
