"""The training and validation data of one rank.

Training: torch's DistributedSampler draws one permutation per epoch (seeded by the run's
seed and the epoch, the same on every rank) and gives rank r the snippets r, r + N, ... of it,
so that the N ranks' batches of step k together are the one-process batch k of global size B.
Validation: the one-process batches (in order) are dealt out to the ranks, batch i to rank
i mod N; the ranks' per-batch sums are added up afterwards (learn.train.validate).
"""

from __future__ import annotations

from torch.utils.data import BatchSampler, DataLoader, Dataset, DistributedSampler, SequentialSampler

from learn.config import TrainConfig
from learn.ddp.world import World
from synth.errors import ConfigError

# Seeds of the per-epoch batch order: seed * BATCH_ORDER_SEED_STEP + epoch.
BATCH_ORDER_SEED_STEP = 100_003


def local_batch_size(cfg: TrainConfig, world: World) -> int:
    """Snippets per rank and step: the global --batch-size divided by the processes."""
    if cfg.batch_size % world.size:
        raise ConfigError(f"--batch-size {cfg.batch_size} is the global batch of all {world.size} processes: "
                          f"use a multiple of {world.size}")
    return cfg.batch_size // world.size


def train_loader(dataset: Dataset, cfg: TrainConfig, world: World, seed: int, epoch: int) -> DataLoader:
    """This rank's shuffled training batches of `epoch` (full batches only, unless the whole
    share is smaller than one batch)."""
    local = local_batch_size(cfg, world)
    sampler = DistributedSampler(dataset, num_replicas=world.size, rank=world.rank, shuffle=True,
                                 seed=seed * BATCH_ORDER_SEED_STEP, drop_last=True)
    sampler.set_epoch(epoch)
    return DataLoader(dataset, batch_size=local, sampler=sampler, num_workers=cfg.num_workers,
                      drop_last=len(sampler) > local)


def val_loader(dataset: Dataset, cfg: TrainConfig, world: World) -> DataLoader:
    """This rank's validation batches: batches i = rank, rank + N, ... of the sequential
    one-process batches of size --batch-size."""
    batches = list(BatchSampler(SequentialSampler(range(len(dataset))), cfg.batch_size, drop_last=False))
    return DataLoader(dataset, batch_sampler=batches[world.rank::world.size], num_workers=cfg.num_workers)
