"""A supervised anchor for self-supervised training (TrainConfig.anchor_data).

Each training step of a self-supervised variant also draws a batch of snippets from sequences
with ground truth (in a sim-to-real run: the synthetic source) and adds their supervised loss
(learn.objective.supervision: scale-invariant log depth + pose_weight x relative pose, the
networks' lengths in SUPERVISED_UNIT_M) times `anchor_weight` to the step's loss. The
self-supervised terms adapt the networks to the target frames while the anchor keeps the depth
the source taught. Both batches pass through the same networks in training mode (the
batch-norm statistics see both domains). Validation and model selection stay the target's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import torch
from torch.utils.data import DataLoader

from learn.config import TrainConfig
from learn.data.sequence import find_sequences
from learn.data.snippets import SnippetDataset
from learn.ddp.data import train_loader
from learn.ddp.world import World
from learn.objective import snippet_losses

# Added to the run's seed for the anchor batches' order and augmentation (not the target's).
ANCHOR_SEED_OFFSET = 7919
# Passes over the anchor set within one epoch get shuffles epoch * this + pass.
ANCHOR_PASSES_PER_EPOCH = 1000


def anchor_dataset(cfg: TrainConfig, size: tuple[int, int]) -> SnippetDataset | None:
    """The augmented snippets of cfg.anchor_data at the network input `size` (H, W), with
    ground-truth depth and relative poses (a DataError where a sequence lacks them); None
    without anchor data."""
    if not cfg.anchor_data:
        return None
    return SnippetDataset(find_sequences(cfg.anchor_data), size, cfg.skip, augment=True,
                          seed=cfg.seed + ANCHOR_SEED_OFFSET, with_depth=True, with_poses=True)


class AnchoredBatches:
    """The batches of `loader` (one epoch), each with key "anchor": the next batch of the
    anchor set, which is shuffled again (deterministically, from `seed` and `epoch`) whenever
    it runs out. len() is the loader's."""

    def __init__(self, loader: DataLoader, anchor_set: SnippetDataset, cfg: TrainConfig, world: World,
                 seed: int, epoch: int) -> None:
        self.loader, self.anchor_set, self.cfg, self.world = loader, anchor_set, cfg, world
        self.seed, self.epoch = seed + ANCHOR_SEED_OFFSET, epoch
        anchor_set.set_epoch(epoch)

    def __len__(self) -> int:
        return len(self.loader)

    def _anchor_pass(self, k: int) -> Iterator[dict]:
        return iter(train_loader(self.anchor_set, self.cfg, self.world, self.seed,
                                 self.epoch * ANCHOR_PASSES_PER_EPOCH + k))

    def __iter__(self) -> Iterator[dict]:
        k = 0
        anchors = self._anchor_pass(k)
        for batch in self.loader:
            anchor = next(anchors, None)
            if anchor is None:
                k += 1
                anchors = self._anchor_pass(k)
                anchor = next(anchors)
            yield {**batch, "anchor": anchor}


def anchor_objective(cfg: TrainConfig) -> TrainConfig:
    """The settings of the anchor's supervised loss: cfg as the supervised variant (no pose prior)."""
    return dataclasses.replace(cfg, variant="supervised", anchor_data=[], rotation_prior_weight=0.0,
                               translation_length_prior_weight=0.0,
                               translation_direction_prior_weight=0.0)


def anchored_losses(disp_net: torch.nn.Module, pose_net: torch.nn.Module, batch: dict,
                    cfg: TrainConfig, anchor_cfg: TrainConfig | None = None,
                    prior_net: torch.nn.Module | None = None) -> dict[str, torch.Tensor]:
    """snippet_losses of the batch under cfg's objective (with the pose priors' `prior_net`),
    with "total" raised by cfg.anchor_weight x the supervised total of batch["anchor"], whose
    terms are logged as "anchor_depth" and "anchor_pose". `anchor_cfg`: anchor_objective(cfg),
    computed once by a caller that steps many times."""
    own = snippet_losses(disp_net, pose_net, batch, cfg, prior_net=prior_net)
    anchor = snippet_losses(disp_net, pose_net, batch["anchor"], anchor_cfg or anchor_objective(cfg))
    return {**own, "total": own["total"] + cfg.anchor_weight * anchor["total"],
            "anchor_depth": anchor["depth"], "anchor_pose": anchor["pose"]}
