"""The training processes of a run: rank, size, device and the process group.

`world_from_env()` reads what torchrun sets (RANK, WORLD_SIZE, LOCAL_RANK); without it the
world is one process and nothing distributed runs. `World` wraps the few collectives training
needs (a barrier, a mean over ranks, rank 0's value everywhere); every one is a no-op for a
single process.
"""

from __future__ import annotations

import contextlib
import datetime
import os
from collections.abc import Iterator
from dataclasses import dataclass

import torch
import torch.distributed as dist

from synth.errors import ConfigError

# How long a collective waits for the other ranks before it fails (a dead rank is normally
# noticed sooner: torchrun stops the others when one exits).
COLLECTIVE_TIMEOUT = datetime.timedelta(minutes=30)


@dataclass(frozen=True)
class World:
    """rank in [0, size); local_rank: the rank on this machine (the CUDA device index)."""

    rank: int = 0
    size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        """Rank 0: the one process that writes files, logs and shows progress."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.size > 1

    def barrier(self) -> None:
        if self.distributed:
            dist.barrier()

    def sum(self, values: torch.Tensor) -> torch.Tensor:
        """Element-wise sum over ranks of a 1-D float tensor (float64 on the CPU), the same
        bytes on every rank (rank 0's result is broadcast)."""
        if not self.distributed:
            return values
        out = values.detach().to(dist_device(), torch.float64).clone()
        dist.all_reduce(out)
        dist.broadcast(out, src=0)
        return out.cpu()

    def sum_dict(self, values: dict[str, float]) -> dict[str, float]:
        """{key: sum over ranks}; every rank must pass the same keys in the same order."""
        if not self.distributed:
            return dict(values)
        summed = self.sum(torch.tensor(list(values.values()), dtype=torch.float64))
        return dict(zip(values, summed.tolist(), strict=True))


def world_from_env(environ: dict[str, str] | None = None) -> World:
    """The World torchrun describes in the environment (RANK, WORLD_SIZE, LOCAL_RANK), or a
    single process when WORLD_SIZE is unset or 1."""
    env = os.environ if environ is None else environ
    if env.get("WORLD_SIZE", "1") == "1":
        return World()
    try:
        size, rank = int(env["WORLD_SIZE"]), int(env["RANK"])
        local_rank = int(env.get("LOCAL_RANK", rank))
    except (KeyError, ValueError):
        raise ConfigError("WORLD_SIZE is set but RANK / LOCAL_RANK are missing or not numbers: start distributed "
                          "training with torchrun or `learn train --nproc N`") from None
    if not 0 <= rank < size:
        raise ConfigError(f"RANK {rank} is not in [0, WORLD_SIZE {size})")
    if not env.get("MASTER_ADDR") or not env.get("MASTER_PORT"):
        raise ConfigError(f"WORLD_SIZE is {size} but MASTER_ADDR / MASTER_PORT are not set: start distributed "
                          "training with torchrun or `learn train --nproc N`")
    return World(rank, size, local_rank)


SINGLE_PROCESS = World()


def dist_device() -> torch.device:
    """The device collectives of the default group run on: CUDA under NCCL, else the CPU."""
    if dist.is_initialized() and dist.get_backend() == "nccl":
        return torch.device("cuda", torch.cuda.current_device())
    return torch.device("cpu")


def rank_device(world: World, device: str) -> str:
    """The torch device of this rank: cuda:<local_rank> for --device cuda (one GPU per
    process), the CPU for cpu; other devices cannot be shared between processes here."""
    dev = torch.device(device)
    if not world.distributed:
        return device
    if dev.type == "cuda":
        if dev.index is not None:
            raise ConfigError(f"--device {device}: with several processes each one uses cuda:<local rank>; "
                              "pass --device cuda")
        if world.local_rank >= torch.cuda.device_count():
            raise ConfigError(f"local rank {world.local_rank} has no GPU: this machine has "
                              f"{torch.cuda.device_count()} (use at most that many processes per machine)")
        return f"cuda:{world.local_rank}"
    if dev.type != "cpu":
        raise ConfigError(f"--device {device}: distributed training runs on cpu (gloo) or cuda (NCCL)")
    return "cpu"


@contextlib.contextmanager
def joined(world: World, device: str) -> Iterator[World]:
    """Join the process group of `world` (gloo on the CPU, NCCL on CUDA) for the duration, with
    a second group for the global-batch statistics (see learn.ddp.batch); a single process
    joins nothing."""
    if not world.distributed:
        yield world
        return
    from learn.ddp import batch

    cuda = torch.device(device).type == "cuda"
    if cuda:
        torch.cuda.set_device(torch.device(device))
    backend = "nccl" if cuda else "gloo"
    dist.init_process_group(backend, rank=world.rank, world_size=world.size, timeout=COLLECTIVE_TIMEOUT)
    try:
        # Statistics of the global batch run in their own group, so that they never interleave
        # with DDP's gradient buckets, which are reduced asynchronously during backward.
        group = dist.new_group(backend=backend, timeout=COLLECTIVE_TIMEOUT)
        with batch.statistics_over(group):
            yield world
    finally:
        dist.destroy_process_group()
