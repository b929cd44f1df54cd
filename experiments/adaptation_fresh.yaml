# Fresh-pair check of the adaptation recipes that experiments/adaptation.yaml chose on its own
# test sets. That file's later rows were declared one after another, each after the test results
# of the rows before, so the rows that pass most there were also chosen on those test sets and
# their pass rate overstates what a new pair gives. This file tests the two rows that passed on
# two of adaptation.yaml's three pairs, unchanged, with their chain and the statistics-only row,
# on three new source / target-train / target-test seed triples: d (51, 52, 53), e (61, 62, 63),
# f (71, 72, 73), declared here on 2026-12-18 before any run on any of them. Every setting is
# adaptation.yaml's (same domains, cameras, frame counts, 12 epochs of 95 steps at 64 x 64);
# nothing is tuned on these pairs, and every result is reported as it comes.
# Rows per pair (as in adaptation.yaml):
#   source_long             supervised on the randomized synthetic MiroCam source, 12 epochs
#   target_bn_stats_long    its weights with the target's batch-norm statistics (AdaBN; no weight
#                           trained: the statistics-only control)
#   target_pose_prior_long  from target_bn_stats_long, depth frozen, the pose network trained
#                           self-supervised on the target with rotation and translation-length
#                           priors toward the frozen starting network (1.0 each)
#   target_full_prior_long  the same with stored batch-norm statistics (freeze_bn_stats) and a
#                           translation-direction prior (1.0) as well
# Converted 2026-12-24 to the replicate form (the same runs, settings, sequences and seeds; the
# runs' folders are now NAME@PAIR.s0, e.g. target_pose_prior_long@d.s0). One pair:
#   learn experiment experiments/adaptation_fresh.yaml --out reports/fresh --replicate d
# One test sequence per pair is a single draw: experiments/transfer.yaml replicates the recipes
# on ten test sequences per triple and two training seeds.
name: adaptation_fresh
description: adaptation.yaml's chosen recipes on three fresh seed pairs declared before any run
render:
  train:
    source:
      - {organ: colon, camera: mirocam, frames: 480, set: {
          randomize.enabled: true, randomize.texture_families: [colon, small-intestine, stomach],
          effects.vignetting.enabled: true, effects.noise.enabled: true, effects.exposure.enabled: true,
          effects.motion_blur.enabled: true, effects.chromatic_aberration.enabled: true}}
    target:
      - {organ: colon, domain: ex-vivo, camera: pillcam, frames: 480}
  test:
    target_test:
      - {organ: colon, domain: ex-vivo, camera: pillcam, frames: 60}
replicates:
  seeds:
    d: {source: 51, target: 52, target_test: [53]}
    e: {source: 61, target: 62, target_test: [63]}
    f: {source: 71, target: 72, target_test: [73]}
fixed_depth_from: {target_test: [target]}
train: {epochs: 12, max_steps_per_epoch: 95, size: [64, 64], batch_size: 4, lr: 3.0e-4}
runs:
  source_long: {variant: supervised, train_set: source}
  target_bn_stats_long: {variant: endosfm, train_set: target, init: source_long,
                         train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}}
  target_pose_prior_long: {variant: endosfm, train_set: target, init: target_bn_stats_long,
                           train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, rotation_prior_weight: 1.0,
                                   translation_length_prior_weight: 1.0}}
  target_full_prior_long: {variant: endosfm, train_set: target, init: target_bn_stats_long,
                           train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                   rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0,
                                   translation_direction_prior_weight: 1.0}}
controls: [target_bn_stats_long]
max_depth_m: 0.2
# Each model's depth on the real reference frames (a picture) and on the real checkerboards (numbers).
real_frames: ../../shared/reference_frames
