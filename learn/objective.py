"""The training objective as a declarative list of weighted, named loss terms.

A forward pass runs the networks on a batch of 3-frame snippets once and keeps what the terms
need (`ViewSynthesis` for the self-supervised objective, `Supervision` for the supervised
variant); each `LossTerm` turns that into a scalar; the total is the weighted sum of the terms
in list order, and every term is logged under its name. Adding a loss is one entry in
`objective_terms`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from learn.config import LOSS_IMAGE_MEAN, LOSS_IMAGE_STD, TrainConfig
from learn.geometry import inverse_warp
from learn.losses.monodepth2 import disparity_smoothness, min_reprojection_loss
from learn.losses.photometric import photo_geometric_loss
from learn.losses.pose_prior import rotation_prior, translation_direction_prior, translation_length_prior
from learn.losses.sfmlearner import explainability_regulariser, explained_l1, second_order_smoothness
from learn.losses.smoothness import edge_aware_smoothness
from learn.losses.supervised import relative_pose_loss, scale_invariant_log_loss
from learn.models import DispNet, PoseNet


@dataclass(frozen=True)
class ViewSynthesis:
    """Network outputs of one self-supervised batch (B snippets, n_ref reference frames).

    frames: 1 + n_ref images (B, 3, H, W) in [0, 1], target first; depths: their depths
    (B, 1, H, W); pairs: per ordered pair tgt->ref_0, ref_0->tgt, tgt->ref_1, ... the
    (photometric, geometry-consistency) scalars of `photo_geometric_loss`; smoothness: the
    edge-aware smoothness scalar of each frame's depth, target first; poses: the pose vectors
    (B, 6) of the ordered pairs in that order; prior_poses: the same from the frozen prior
    network (a pose prior, TrainConfig.pose_prior), else None.
    """

    frames: list[torch.Tensor]
    depths: tuple[torch.Tensor, ...]
    pairs: list[tuple[torch.Tensor, torch.Tensor]]
    smoothness: list[torch.Tensor]
    poses: tuple[torch.Tensor, ...] = ()
    prior_poses: tuple[torch.Tensor, ...] | None = None


@dataclass(frozen=True)
class Supervision:
    """Scalars of one supervised batch: the target's scale-invariant log depth loss and the
    relative-pose losses of tgt->ref_j and ref_j->tgt for each reference frame, in that order."""

    depth: torch.Tensor
    poses: list[torch.Tensor]


@dataclass(frozen=True)
class MultiScaleSynthesis:
    """Scalars of one Monodepth2 batch, per scale s (full resolution first): the minimum
    reprojection loss and the disparity smoothness (unweighted)."""

    photo: list[torch.Tensor]
    smooth: list[torch.Tensor]


@dataclass(frozen=True)
class ExplainedSynthesis:
    """Scalars of one SfMLearner batch, per scale s (full resolution first): the explained L1
    view-synthesis error and the explainability regulariser, summed over the source frames, and
    the disparity's second-order smoothness (unweighted)."""

    photo: list[torch.Tensor]
    explain: list[torch.Tensor]
    smooth: list[torch.Tensor]


Outputs = ViewSynthesis | Supervision | MultiScaleSynthesis | ExplainedSynthesis
# Monodepth2's published smoothness weight (its terms are averaged over the scales).
MONODEPTH2_SMOOTH_WEIGHT = 1e-3
# SfMLearner's published weights (summed over the scales): smoothness 0.5 / 2^s, explainability 0.2.
SFMLEARNER_SMOOTH_WEIGHT, SFMLEARNER_EXPLAIN_WEIGHT = 0.5, 0.2


@dataclass(frozen=True)
class LossTerm:
    """One term of the objective: logged as `name`, added to the total as weight * fn(outputs)."""

    name: str
    weight: float
    fn: Callable[[Outputs], torch.Tensor]


def _accumulate(values: Sequence[torch.Tensor], start: torch.Tensor) -> torch.Tensor:
    """start + values[0] + values[1] + ..., summed left to right."""
    total = start
    for v in values:
        total = total + v
    return total


def photometric_term(out: ViewSynthesis) -> torch.Tensor:
    """Sum over both warp directions of every pair of the brightness-aware photometric loss."""
    return _accumulate([p for p, _ in out.pairs], torch.zeros((), device=out.frames[0].device))


def geometry_term(out: ViewSynthesis) -> torch.Tensor:
    """Sum over both warp directions of every pair of the geometry-consistency loss."""
    return _accumulate([g for _, g in out.pairs], torch.zeros((), device=out.frames[0].device))


def smoothness_term(out: ViewSynthesis) -> torch.Tensor:
    """Edge-aware smoothness of every frame's depth (target first), summed."""
    return _accumulate(out.smoothness[1:], out.smoothness[0])


def depth_term(out: Supervision) -> torch.Tensor:
    """Scale-invariant log depth loss of the target."""
    return out.depth


def pose_term(out: Supervision) -> torch.Tensor:
    """Relative-pose loss, summed over both directions of every pair."""
    return _accumulate(out.poses, torch.zeros((), device=out.depth.device))


def _pose_prior_mean(out: ViewSynthesis, prior: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> torch.Tensor:
    """`prior` (learn.losses.pose_prior) averaged over the ordered pairs."""
    if out.prior_poses is None:
        raise ValueError("a pose prior (TrainConfig.pose_prior) needs the prior pose network: pass prior_net to "
                         "snippet_losses")
    values = [prior(p, q) for p, q in zip(out.poses, out.prior_poses, strict=True)]
    return _accumulate(values[1:], values[0]) / len(values)


def rotation_prior_term(out: ViewSynthesis) -> torch.Tensor:
    """Rotation prior averaged over the ordered pairs."""
    return _pose_prior_mean(out, rotation_prior)


def translation_length_prior_term(out: ViewSynthesis) -> torch.Tensor:
    """Translation-length prior averaged over the ordered pairs."""
    return _pose_prior_mean(out, translation_length_prior)


def translation_direction_prior_term(out: ViewSynthesis) -> torch.Tensor:
    """Translation-direction prior averaged over the ordered pairs."""
    return _pose_prior_mean(out, translation_direction_prior)


def multiscale_photo_term(out: MultiScaleSynthesis) -> torch.Tensor:
    """Monodepth2: the minimum reprojection loss averaged over the scales."""
    return _accumulate(out.photo[1:], out.photo[0]) / len(out.photo)


def multiscale_smooth_term(out: MultiScaleSynthesis) -> torch.Tensor:
    """Monodepth2: sum_s smoothness_s / 2^s, averaged over the scales."""
    return _accumulate([v / 2**s for s, v in enumerate(out.smooth)][1:], out.smooth[0]) / len(out.smooth)


def explained_photo_term(out: ExplainedSynthesis) -> torch.Tensor:
    """SfMLearner: the explained L1 error summed over the scales."""
    return _accumulate(out.photo[1:], out.photo[0])


def explained_smooth_term(out: ExplainedSynthesis) -> torch.Tensor:
    """SfMLearner: sum_s second-order smoothness_s / 2^s."""
    return _accumulate([v / 2**s for s, v in enumerate(out.smooth)][1:], out.smooth[0])


def explainability_term(out: ExplainedSynthesis) -> torch.Tensor:
    """SfMLearner: the explainability regulariser summed over the scales."""
    return _accumulate(out.explain[1:], out.explain[0])


def objective_terms(cfg: TrainConfig) -> list[LossTerm]:
    """The variant's loss terms, weights from `cfg` (published: 1 / 0.1 / 0.5) or, for
    monodepth2, its own (1 / 1e-3)."""
    if cfg.supervised:
        return [LossTerm("depth", 1.0, depth_term), LossTerm("pose", cfg.pose_weight, pose_term)]
    if cfg.objective == "sfmlearner":
        return [LossTerm("photo", 1.0, explained_photo_term),
                LossTerm("smooth", SFMLEARNER_SMOOTH_WEIGHT, explained_smooth_term),
                LossTerm("explain", SFMLEARNER_EXPLAIN_WEIGHT, explainability_term)]
    if cfg.objective == "monodepth2":
        return [LossTerm("photo", 1.0, multiscale_photo_term),
                LossTerm("smooth", MONODEPTH2_SMOOTH_WEIGHT, multiscale_smooth_term)]
    terms = [LossTerm("photo", cfg.photo_weight, photometric_term),
             LossTerm("smooth", cfg.smooth_weight, smoothness_term),
             LossTerm("geometry", cfg.geometry_weight, geometry_term)]
    if cfg.rotation_prior_weight:
        terms.append(LossTerm("rotation_prior", cfg.rotation_prior_weight, rotation_prior_term))
    if cfg.translation_length_prior_weight:
        terms.append(LossTerm("translation_length_prior", cfg.translation_length_prior_weight,
                              translation_length_prior_term))
    if cfg.translation_direction_prior_weight:
        terms.append(LossTerm("translation_direction_prior", cfg.translation_direction_prior_weight,
                              translation_direction_prior_term))
    return terms


def weighted_total(terms: Sequence[LossTerm], values: dict[str, torch.Tensor]) -> torch.Tensor:
    """sum_k weight_k * values[name_k], summed left to right in list order."""
    total = terms[0].weight * values[terms[0].name]
    for term in terms[1:]:
        total = total + term.weight * values[term.name]
    return total


def loss_images(frames: Sequence[torch.Tensor], masks: Sequence[torch.Tensor], mode: str) -> list[torch.Tensor]:
    """The images the photometric and smoothness losses compare (see learn.config.LOSS_IMAGES):
    frames (B, 3, H, W) in [0, 1] themselves ("unit"), or (x - 0.45) / 0.225 with the pixels
    outside each frame's image content (masks (B, 1, H, W), 1 inside) at 0 ("normalised")."""
    if mode == "unit":
        return list(frames)
    return [(f - LOSS_IMAGE_MEAN) / LOSS_IMAGE_STD * m for f, m in zip(frames, masks, strict=True)]


def view_synthesis(disp_net: DispNet, pose_net: PoseNet, batch: dict, cfg: TrainConfig,
                   prior_net: PoseNet | None = None) -> ViewSynthesis:
    """Run the networks on a batch of snippets and warp both ways at full resolution; with
    `prior_net` (a frozen pose network) also its poses of the same pairs, without gradients.

    Each network runs once per batch: the depth network on the target and reference frames
    stacked ((1 + n_ref) B images), the pose network on all 2 n_ref ordered pairs stacked in
    the order tgt->ref_0, ref_0->tgt, tgt->ref_1, ... (larger convolutions: measured 1.7x
    faster on a 2-core CPU than one call per frame or pair at 64x64, batch 4). Batch-norm
    statistics are therefore taken over all frames of the batch.
    """
    dev = cfg.device
    tgt, refs, K = batch["tgt"].to(dev), batch["refs"].to(dev), batch["K"].to(dev)
    mask, ref_masks = batch["mask"].to(dev), batch["ref_masks"].to(dev)
    n_ref, b = refs.shape[1], tgt.shape[0]
    frames = [tgt] + [refs[:, j] for j in range(n_ref)]
    depths = (1.0 / disp_net(torch.cat(frames))[0]).split(b)
    firsts = torch.cat([x for j in range(n_ref) for x in (tgt, frames[1 + j])])
    seconds = torch.cat([x for j in range(n_ref) for x in (frames[1 + j], tgt)])
    poses = pose_net(firsts, seconds).split(b)
    prior_poses = None
    if prior_net is not None:
        with torch.no_grad():
            prior_poses = prior_net(firsts, seconds).split(b)
    seen = loss_images(frames, [mask] + [ref_masks[:, j] for j in range(n_ref)], cfg.loss_images)
    tgt = seen[0]
    # The losses are computed in this order (target smoothness, then per reference frame both
    # warps and its smoothness) so that autograd accumulates the gradients in the same order
    # as the original inline loss: bit-identical training runs.
    pairs, smoothness = [], [edge_aware_smoothness(depths[0], tgt)]
    for j in range(n_ref):
        ref, ref_depth, ref_mask = seen[1 + j], depths[1 + j], ref_masks[:, j]
        pairs.append(photo_geometric_loss(tgt, ref, depths[0], ref_depth, poses[2 * j], K, cfg.brightness_mode,
                                          tgt_mask=mask, ref_mask=ref_mask))
        pairs.append(photo_geometric_loss(ref, tgt, ref_depth, depths[0], poses[2 * j + 1], K, cfg.brightness_mode,
                                          tgt_mask=ref_mask, ref_mask=mask))
        smoothness.append(edge_aware_smoothness(ref_depth, ref))
    return ViewSynthesis(frames, depths, pairs, smoothness, poses, prior_poses)


# The supervised networks' length unit, metres: depth 1 / disp and pose translations are in
# centimetres, so DispNet's range (1 / (alpha + beta), 1 / beta) = (0.1, 100) covers 1 mm to 1 m.
# In metres the floor was 0.1 m, above most capsule depths (ex-vivo median 18 mm): the loss's
# (1 - lam) mean(d)^2 term drove every disparity to alpha + beta (sigmoid 1, no gradient), and a
# depth / pose scale mismatch would have been handed to a self-supervised run started from it.
SUPERVISED_UNIT_M = 0.01


def network_translation_in_metres(pose_vec: torch.Tensor, unit_m: float = SUPERVISED_UNIT_M) -> torch.Tensor:
    """(B, 6) pose vectors with translations in `unit_m` (default SUPERVISED_UNIT_M) -> the same in metres."""
    return torch.cat([pose_vec[:, :3] * unit_m, pose_vec[:, 3:]], dim=1)


def supervision(disp_net: DispNet, pose_net: PoseNet, batch: dict, cfg: TrainConfig) -> Supervision:
    """Depth and pose losses against the batch's ground truth (depth (B, 1, H, W) metres,
    rel_poses (B, n_ref, 4, 4) target -> reference), the networks' lengths in SUPERVISED_UNIT_M."""
    dev = cfg.device
    tgt, refs, mask = batch["tgt"].to(dev), batch["refs"].to(dev), batch["mask"].to(dev)
    depth = scale_invariant_log_loss(SUPERVISED_UNIT_M / disp_net(tgt)[0], batch["depth"].to(dev), mask)
    rel = batch["rel_poses"].to(dev)
    poses = []
    for j in range(refs.shape[1]):
        poses.append(relative_pose_loss(network_translation_in_metres(pose_net(tgt, refs[:, j])), rel[:, j]))
        poses.append(relative_pose_loss(network_translation_in_metres(pose_net(refs[:, j], tgt)),
                                        torch.linalg.inv(rel[:, j])))
    return Supervision(depth, poses)


def multiscale_synthesis(disp_net: DispNet, pose_net: PoseNet, batch: dict, cfg: TrainConfig) -> MultiScaleSynthesis:
    """Monodepth2's forward pass: the depth network on the targets only (all scales), the pose
    network on every (target, source) pair at once (target -> source), each scale's target
    disparity upsampled to full resolution and every source warped with it. Images in [0, 1]."""
    dev = cfg.device
    tgt, refs, K = batch["tgt"].to(dev), batch["refs"].to(dev), batch["K"].to(dev)
    mask, ref_masks = batch["mask"].to(dev), batch["ref_masks"].to(dev)
    n_ref, b = refs.shape[1], tgt.shape[0]
    sources = [refs[:, j] for j in range(n_ref)]
    poses = pose_net(torch.cat([tgt] * n_ref), torch.cat(sources)).split(b)
    photo, smooth = [], []
    for disp in disp_net(tgt):
        depth = 1.0 / F.interpolate(disp, size=tgt.shape[-2:], mode="bilinear", align_corners=False)
        warped, valid = [], []
        for j, src in enumerate(sources):
            w, v, _, _ = inverse_warp(src, depth, depth, poses[j], K)
            src_mask, *_ = inverse_warp(ref_masks[:, j], depth, depth, poses[j], K)
            warped.append(w)
            valid.append(v * (src_mask > 0.999).to(v.dtype))
        photo.append(min_reprojection_loss(tgt, sources, warped, valid, mask))
        smooth.append(disparity_smoothness(disp, tgt))
    return MultiScaleSynthesis(photo, smooth)


def _scaled_intrinsics(K: torch.Tensor, sx: float, sy: float) -> torch.Tensor:
    """K (B, 3, 3) of images resized by (sx, sy), pixel centres at integers (as scale_intrinsics)."""
    out = K.clone()
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = K[:, 0, 0] * sx, K[:, 0, 1] * sx, (K[:, 0, 2] + 0.5) * sx - 0.5
    out[:, 1, 1], out[:, 1, 2] = K[:, 1, 1] * sy, (K[:, 1, 2] + 0.5) * sy - 0.5
    return out


def explained_synthesis(disp_net: DispNet, pose_net: PoseNet, batch: dict, cfg: TrainConfig) -> ExplainedSynthesis:
    """SfMLearner's forward pass: the depth network on the targets (all scales), the pose and
    explainability network on every (target, source) pair at once; at each scale the images
    area-downsampled, K scaled, each source warped with the target's depth. Images in [0, 1]."""
    dev = cfg.device
    tgt, refs, K = batch["tgt"].to(dev), batch["refs"].to(dev), batch["K"].to(dev)
    mask, ref_masks = batch["mask"].to(dev), batch["ref_masks"].to(dev)
    n_ref, b = refs.shape[1], tgt.shape[0]
    H, W = tgt.shape[-2:]
    sources = [refs[:, j] for j in range(n_ref)]
    pose, masks = pose_net.pose_and_masks(torch.cat([tgt] * n_ref), torch.cat(sources))
    poses = pose.split(b)
    photo, explain, smooth = [], [], []
    for s, disp in enumerate(disp_net(tgt)):
        h, w = disp.shape[-2:]
        K_s, depth = _scaled_intrinsics(K, w / W, h / H), 1.0 / disp

        def at_scale(x, h=h, w=w):
            return x if x.shape[-2:] == (h, w) else F.interpolate(x, size=(h, w), mode="area")

        tgt_s, content = at_scale(tgt), (at_scale(mask) > 0.999).to(tgt.dtype)
        p = e = torch.zeros((), device=tgt.device)
        for j, src in enumerate(sources):
            warped, valid, _, _ = inverse_warp(at_scale(src), depth, depth, poses[j], K_s)
            src_mask, *_ = inverse_warp(at_scale(ref_masks[:, j]), depth, depth, poses[j], K_s)
            valid = valid * content * (src_mask > 0.999).to(valid.dtype)
            e_mask = masks[s].split(b)[j]
            p = p + explained_l1(tgt_s, warped, e_mask, valid)
            e = e + explainability_regulariser(e_mask)
        photo.append(p)
        explain.append(e)
        smooth.append(second_order_smoothness(disp))
    return ExplainedSynthesis(photo, explain, smooth)


def snippet_losses(disp_net: DispNet, pose_net: PoseNet, batch: dict, cfg: TrainConfig,
                   terms: Sequence[LossTerm] | None = None,
                   prior_net: PoseNet | None = None) -> dict[str, torch.Tensor]:
    """{"total": weighted sum, <term name>: value, ...} of a batch (scalars); `terms`
    defaults to `objective_terms(cfg)`; `prior_net`: the frozen pose network of the pose
    priors (cfg.pose_prior, Endo-SfMLearner objective)."""
    terms = objective_terms(cfg) if terms is None else terms
    if cfg.channels_last:  # the (B, C, H, W) images in channels_last, as the networks' weights
        batch = {k: v.contiguous(memory_format=torch.channels_last) if torch.is_tensor(v) and v.dim() == 4 else v
                 for k, v in batch.items()}
    if cfg.objective == "self-supervised":
        outputs = view_synthesis(disp_net, pose_net, batch, cfg, prior_net)
    else:
        forward = {"supervised": supervision, "monodepth2": multiscale_synthesis,
                   "sfmlearner": explained_synthesis}[cfg.objective]
        outputs = forward(disp_net, pose_net, batch, cfg)
    values = {term.name: term.fn(outputs) for term in terms}
    return {"total": weighted_total(terms, values), **values}
