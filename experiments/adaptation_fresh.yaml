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
# One pair: learn experiment experiments/adaptation_fresh.yaml --out reports/fresh_d --runs
# source_long_d target_bn_stats_long_d target_pose_prior_long_d target_full_prior_long_d
name: adaptation_fresh
description: adaptation.yaml's chosen recipes on three fresh seed pairs declared before any run
render:
  train:
    source_d:
      - {organ: colon, camera: mirocam, seed: 51, frames: 480, set: &randomized {
          randomize.enabled: true, randomize.texture_families: [colon, small-intestine, stomach],
          effects.vignetting.enabled: true, effects.noise.enabled: true, effects.exposure.enabled: true,
          effects.motion_blur.enabled: true, effects.chromatic_aberration.enabled: true}}
    target_d:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 52, frames: 480}
    source_e:
      - {organ: colon, camera: mirocam, seed: 61, frames: 480, set: *randomized}
    target_e:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 62, frames: 480}
    source_f:
      - {organ: colon, camera: mirocam, seed: 71, frames: 480, set: *randomized}
    target_f:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 72, frames: 480}
  test:
    target_test_d:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 53, frames: 60}
    target_test_e:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 63, frames: 60}
    target_test_f:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 73, frames: 60}
fixed_depth_from: {target_test_d: [target_d], target_test_e: [target_e], target_test_f: [target_f]}
train: {epochs: 12, max_steps_per_epoch: 95, size: [64, 64], batch_size: 4, lr: 3.0e-4}
runs:
  source_long_d: {variant: supervised, train_set: source_d, test: [target_test_d]}
  target_bn_stats_long_d: {variant: endosfm, train_set: target_d, init: source_long_d,
                            train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_d]}
  target_pose_prior_long_d: {variant: endosfm, train_set: target_d, init: target_bn_stats_long_d,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, rotation_prior_weight: 1.0,
                                       translation_length_prior_weight: 1.0}, test: [target_test_d]}
  target_full_prior_long_d: {variant: endosfm, train_set: target_d, init: target_bn_stats_long_d,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                       rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0,
                                       translation_direction_prior_weight: 1.0}, test: [target_test_d]}
  source_long_e: {variant: supervised, train_set: source_e, test: [target_test_e]}
  target_bn_stats_long_e: {variant: endosfm, train_set: target_e, init: source_long_e,
                            train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_e]}
  target_pose_prior_long_e: {variant: endosfm, train_set: target_e, init: target_bn_stats_long_e,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, rotation_prior_weight: 1.0,
                                       translation_length_prior_weight: 1.0}, test: [target_test_e]}
  target_full_prior_long_e: {variant: endosfm, train_set: target_e, init: target_bn_stats_long_e,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                       rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0,
                                       translation_direction_prior_weight: 1.0}, test: [target_test_e]}
  source_long_f: {variant: supervised, train_set: source_f, test: [target_test_f]}
  target_bn_stats_long_f: {variant: endosfm, train_set: target_f, init: source_long_f,
                            train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_f]}
  target_pose_prior_long_f: {variant: endosfm, train_set: target_f, init: target_bn_stats_long_f,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, rotation_prior_weight: 1.0,
                                       translation_length_prior_weight: 1.0}, test: [target_test_f]}
  target_full_prior_long_f: {variant: endosfm, train_set: target_f, init: target_bn_stats_long_f,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                       rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0,
                                       translation_direction_prior_weight: 1.0}, test: [target_test_f]}
max_depth_m: 0.2
# Each model's depth on the real reference frames (a picture) and on the real checkerboards (numbers).
real_frames: ../../shared/reference_frames
