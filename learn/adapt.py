"""Adapting a trained model to a new domain: the batch-norm statistics re-estimated (AdaBN) or
kept (freeze_bn_stats), only the batch-norm affine weights trained (TENT), and the frozen pose
network the pose priors pull toward (learn.losses.pose_prior)."""

from __future__ import annotations

import copy

import torch

from learn.config import TrainConfig
from learn.models import PoseNet


def restart_batch_norm_statistics(*nets: torch.nn.Module) -> None:
    """AdaBN's start: every batch-norm layer's running mean / variance reset (0 / 1, no batch
    counted) and its momentum None, so that train-mode forward passes make them the plain
    average over the batches seen (counted in `num_batches_tracked`, which checkpoints keep:
    a resumed run goes on averaging)."""
    for net in nets:
        for module in net.modules():
            if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                module.reset_running_stats()
                module.momentum = None


def freeze_batch_norm_statistics(*nets: torch.nn.Module) -> None:
    """Every batch-norm layer of `nets` in eval mode (call after `net.train()`): it normalises
    with its stored running statistics and does not update them; its affine weights still
    train, and the rest of each network stays in train mode."""
    for net in nets:
        for module in net.modules():
            if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                module.eval()


def train_only_batch_norm_affine(*nets: torch.nn.Module) -> None:
    """TENT's parameters (Wang et al. 2021): every parameter of `nets` stops requiring gradients
    except the batch-norm layers' affine weights and biases (Adam skips parameters without a
    gradient: the others keep their values)."""
    for net in nets:
        net.requires_grad_(False)
        for module in net.modules():
            if isinstance(module, torch.nn.modules.batchnorm._BatchNorm) and module.affine:
                module.weight.requires_grad_(True)
                module.bias.requires_grad_(True)


def pose_prior_net(cfg: TrainConfig, pose_net: PoseNet) -> PoseNet | None:
    """The pose priors' network (cfg.pose_prior: any of the three): a frozen copy of `pose_net`
    as it starts (cfg.init's weights), in eval mode (its batch-norm statistics as stored) and
    without gradients; None without a prior. Built before --resume loads the run's own weights;
    a resumed run then loads the copy its last.pt keeps."""
    if not cfg.pose_prior:
        return None
    prior = copy.deepcopy(pose_net).eval()
    prior.requires_grad_(False)
    return prior
