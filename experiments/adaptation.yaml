# Sim-to-real adaptation at smoke scale: does a depth / pose model learned with ground truth on
# randomized synthetic colons help self-supervised learning on another domain seen through
# another camera? Source: in-vivo colon, MiroCam, randomized textures (three families),
# lighting, intrinsics and lens / sensor effects, with ground truth. Target: the ex-vivo bench
# (`synth render --domain ex-vivo`: opened colon on a foam scaffold, robot-arm motion) seen by
# the PillCam COLON2 camera (wider field of view); its ground truth is used only to evaluate
# (and by the supervised upper bound). Rows per pair:
#   source_only        supervised on the source, tested on the target as it is
#   target_scratch     Endo-SfMLearner self-supervised on the target from random weights
#   target_pretrained  the same, started from source_only's weights (`learn train --init`),
#                      fine-tuned at lr 1e-4 (a third of the from-scratch lr, declared here
#                      before any run)
#   target_supervised  supervised on the target: the upper bound
#   target_pretrained_slow  as target_pretrained, its depth network at a tenth of that lr (below)
#   target_anchored    as target_pretrained, with the source's supervised loss kept (below)
#   (and the later rows below, each with the reason it was added, declared before it ran)
# Three source / target-train / target-test seed triples declared before any run (2026-12-17):
# a (21, 22, 77), b (31, 32, 87), c (41, 42, 67); read each run against its own pair's test set.
# The fixed-depth-map baseline of each target test set is the median depth map of its pair's
# target training colon (ground truth no self-supervised row sees).
# Changed after pair a's first run (2026-12-17; smoothness weight 0.1 as everywhere else): both
# target rows collapsed to flat depth. benchmarks/objective_check.py on target_a's training
# sequence (64 x 64, ground-truth poses; about half of each PillCam frame sees no surface)
# scored the far-clamped depth below the true one at weight 0.1 and the true depth lowest at
# 0.01, so the target self-supervised rows use smooth_weight 0.01. That choice used pair a's
# target ground truth: pairs b and c test it, pair a does not. Also since that run: the
# undistortion mask leaves out the PillCam frame's fold band (learn.data.snippets.Undistorter).
# Since pair b's first run (2026-12-17, commit 1b85de9): the supervised networks' lengths are in
# centimetres (learn.objective.SUPERVISED_UNIT_M; in metres the depth floor of 0.1 m saturated
# every disparity on this domain) and the ex-vivo view tilts 25 degrees down at the tissue
# (scenes.yaml domain_defaults; about a third of the PillCam circle had seen the dark room, the
# real PillCam bench frames a tenth). Every pair is re-run under these.
# Added 2026-12-17 after pairs b and c under the current code, before any run of it: rows
# target_pretrained_slow_X, as target_pretrained_X with the depth network fine-tuned at a tenth
# of the pose network's learning rate (depth_lr_scale 0.1: 1e-5). Why: on b and c the
# self-supervised fine-tuning undid the source depth (b: validation depth RMSE 0.0196 -> 0.0240;
# c: flat in epoch 0) while its trajectories were the best. The value 0.1 was set, not tuned;
# each pair's result is reported as it comes, and pairs b and c motivated the row.
# Added 2026-12-17 after every row above had run on all three pairs (the slow rows: a passes,
# b passes in depth only, c fails both), before any run of it: rows target_anchored_X, as
# target_pretrained_X plus the supervised loss of a source_X batch in every step (anchor_set,
# learn.anchor; anchor_weight 1.0, set, not tuned), so that the source's depth supervision stays
# while the self-supervised terms adapt to the target.
# Added 2026-12-18, before any run of it: rows target_frozen_depth_X, as target_pretrained_X
# with the depth network's learning rate 0 (depth_lr_scale 0: its weights stay the source's,
# only its batch-norm statistics follow the target, as in AdaBN), so that only the pose network
# adapts. Why: on every pair the target fine-tuning improved the trajectory over source_only's
# (ATE vs constant velocity a -111% -> +10%, b -18% -> +14%, c +8% -> +34%) and undid the source
# depth (vs the fixed map a +3.6% -> -9.0%, b +44% -> -11%, c -6.2% -> -19%), and the pose
# networks learned no rotation, so the depth network may be bending to explain it. Set, not tuned.
# Added 2026-12-18 after target_frozen_depth_a had run (depth RMSE 0.01014 m: +37% vs the fixed
# map, where source_only_a with the same depth weights has +3.6%), before any run of it: rows
# target_bn_stats_X, the control that separates the two things target_frozen_depth changes.
# One epoch from source_only_X's weights at lr 1e-12 (Adam moves a weight by about lr per step:
# the weights stay the source's to 1e-10), depth_lr_scale 0: only both networks' batch-norm
# statistics follow the target (AdaBN), nothing is learned from the target's images.
# Changed 2026-12-18 after that form had run on all three pairs (its depth equalled
# target_frozen_depth's to 0.5%): the rows use `bn_stats_only` (learn train --bn-stats-only),
# the exact form of the same control: no weight is trained (no optimiser step), the statistics
# are reset and re-estimated as the plain average over the epoch's target batches (momentum
# None) instead of lr 1e-12 and the moving average of momentum 0.1. Both forms are reported.
# Added 2026-12-18 after every row above had run on all three pairs (target_frozen_depth: a and
# c beat both baselines, b's trajectory is 2.6% behind constant velocity), before any run of
# them: rows source_long_X, target_frozen_depth_long_X and target_bn_stats_long_X, as
# source_only_X, target_frozen_depth_X and target_bn_stats_X with the source trained for the
# experiment's 12 epochs (1140 steps) instead of 4 (380). Why: source_only_a's validation pose
# loss was still falling after 4 epochs (6.52 -> 5.93), and the comparison's supervised model on
# train_41, resumed from 2 to 8 epochs, cut its ATE on test_67 from 0.0525 to 0.0124 m; the
# source's pose network starts the frozen-depth rows. 12 is the experiment's default, not tuned.
# Added 2026-12-18 after the _long rows had run on all three pairs (target_frozen_depth_long: a
# beats both baselines, b and c trail constant velocity by 1.6% and 56.7%; target_bn_stats_long
# beats both on all three), before any run of them: rows target_rotation_prior_long_X, as
# target_frozen_depth_long_X but started from target_bn_stats_long_X (the source's weights with
# the target's batch-norm statistics) and with a rotation prior toward that network, frozen
# (rotation_prior_weight 1.0: the L1 distance in radians of the Euler angles, mean over the
# ordered pairs; learn.losses.pose_prior; translations free). Why: a re-run of the frozen-depth
# rows that logged the snippets' pose errors on the target validation block (its ground truth,
# which no row trains on) showed the rotation error below zero motion's for about three epochs
# and above it from epoch 5-6 on, while the photometric loss kept falling; the scale-aligned
# translation error kept improving. That diagnostic motivated the row; the weight 1.0 (the
# photometric term's) is set, not tuned, and no epoch count was chosen from it.
# Added 2026-12-18 after target_rotation_prior_long had run on all three pairs (a passes,
# +45.7% / +2.0%; b and c trail constant velocity by 6.2% and 48.4%), before any run of them: rows
# target_bn_affine_long_X, TENT (Wang et al. 2021) on the pose network: started from
# target_bn_stats_long_X, the depth network frozen (depth_lr_scale 0), and of the pose network
# only the batch-norm layers' affine weights and biases trained (bn_affine_only; 9,600 of its
# 12.5M weights) with the self-supervised loss, no rotation prior. Why: with every pose weight free,
# the self-supervised training at the frozen source depth shortened the translations about 4x
# (Sim(3) scale 0.0227 vs the statistics-only 0.0056 on c) and made the trajectories worse; a
# photometric check on target_c's training frames without ground truth (the statistics-only
# model's own depth and poses, translations scaled) scored x0.5 below x1 (0.751 vs 0.760). Few
# parameters limit how far the pose network can move toward that. lr 1e-4 as the other
# fine-tuning rows; set, not tuned.
# Added 2026-12-18 after target_bn_affine_long had run on all three pairs (it fails on all three:
# ATE -91.4% / -157.5% / -29.9% against constant velocity), before any run of them: rows
# target_pose_prior_long_X, as target_rotation_prior_long_X (started from target_bn_stats_long_X,
# depth frozen, rotation prior 1.0) plus a translation-length prior toward the same frozen network
# (translation_length_prior_weight 1.0: the squared log ratio of each ordered pair's translation
# length to the frozen network's, mean over the pairs; learn.losses.pose_prior; directions free).
# Why: from the 12-epoch source every self-supervised row shortened the translations 3-7x against
# the frozen depth's scale (Sim(3) scale over median depth scale; the statistics-only model's is
# 2.5 / 1.3 / 0.9), and turning the statistics-only model's translations 30 degrees moved the
# photometric loss's best length to x0.5 / x0.25 (benchmarks/translation_scale.py --turn-deg): an
# uncertain direction pulls the lengths short. The prior keeps each pair's length at the
# statistics-only model's, whose trajectories beat both baselines on all three pairs, so the
# self-supervised loss can only move the directions and (within the rotation prior) rotations.
# Weight 1.0: a 10% length change costs 0.009, about the photometric differences measured between
# translation scales; set, not tuned.
# Added 2026-12-18 after target_pose_prior_long had run on pair a (ATE -262.0% against constant
# velocity, Sim(3) scale 0.054) and while it ran on b and c, before any run of them: two rows, both
# from target_bn_stats_long_X with the depth frozen and freeze_bn_stats (both networks' batch-norm
# layers normalise with their stored statistics while training, so the pose network trains as it
# is tested): target_frozen_bn_long_X with the rotation and translation-length priors (1.0 each, as
# target_pose_prior_long_X); target_full_prior_long_X with those and a translation-direction prior
# (translation_direction_prior_weight 1.0: 1 - the cosine of the angle to the frozen network's
# translation, mean over the ordered pairs). Why (one-off scripts, since benchmarks/translation_direction.py, on
# target_test_a's ground truth, which no row trains on): the statistics-only model's per-step
# translations point along the true ones (median cosine 0.74); after any self-supervised pose
# training they do not (eval mode: frozen depth 0.02, rotation prior 0.22, pose prior -0.07, TENT
# 0.63 with a mean of 0.13); the pose-prior row's are much better in training mode (0.61) than in
# eval mode (-0.07), and its eval-mode lengths are 3x shorter than the prior's although the prior
# held the training-mode ones: the batch statistics of training and the stored ones of testing
# differ. The direction prior keeps the one output the earlier priors left free. Weights 1.0 (a
# 30-degree turn costs 0.134); set, not tuned.
name: adaptation
description: synthetic (randomized, source camera) -> ex-vivo (other camera) depth and pose adaptation
render:
  train:
    source_a:
      - {organ: colon, camera: mirocam, seed: 21, frames: 480, set: &randomized {
          randomize.enabled: true, randomize.texture_families: [colon, small-intestine, stomach],
          effects.vignetting.enabled: true, effects.noise.enabled: true, effects.exposure.enabled: true,
          effects.motion_blur.enabled: true, effects.chromatic_aberration.enabled: true}}
    target_a:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 22, frames: 480}
    source_b:
      - {organ: colon, camera: mirocam, seed: 31, frames: 480, set: *randomized}
    target_b:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 32, frames: 480}
    source_c:
      - {organ: colon, camera: mirocam, seed: 41, frames: 480, set: *randomized}
    target_c:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 42, frames: 480}
  test:
    target_test_a:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 77, frames: 60}
    target_test_b:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 87, frames: 60}
    target_test_c:
      - {organ: colon, domain: ex-vivo, camera: pillcam, seed: 67, frames: 60}
fixed_depth_from: {target_test_a: [target_a], target_test_b: [target_b], target_test_c: [target_c]}
train: {epochs: 12, max_steps_per_epoch: 95, size: [64, 64], batch_size: 4, lr: 3.0e-4}
runs:
  source_only_a: {variant: supervised, train_set: source_a, train: {epochs: 4}, test: [target_test_a]}
  target_scratch_a: {variant: endosfm, train_set: target_a, train: {smooth_weight: 0.01}, test: [target_test_a]}
  target_pretrained_a: {variant: endosfm, train_set: target_a, init: source_only_a, train: {lr: 1.0e-4, smooth_weight: 0.01},
                        test: [target_test_a]}
  target_supervised_a: {variant: supervised, train_set: target_a, train: {epochs: 4}, test: [target_test_a]}
  target_pretrained_slow_a: {variant: endosfm, train_set: target_a, init: source_only_a,
                             train: {lr: 1.0e-4, depth_lr_scale: 0.1, smooth_weight: 0.01}, test: [target_test_a]}
  target_anchored_a: {variant: endosfm, train_set: target_a, init: source_only_a, anchor_set: source_a,
                      train: {lr: 1.0e-4, smooth_weight: 0.01, anchor_weight: 1.0}, test: [target_test_a]}
  target_frozen_depth_a: {variant: endosfm, train_set: target_a, init: source_only_a,
                           train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01}, test: [target_test_a]}
  target_bn_stats_a: {variant: endosfm, train_set: target_a, init: source_only_a,
                       train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_a]}
  source_long_a: {variant: supervised, train_set: source_a, test: [target_test_a]}
  target_frozen_depth_long_a: {variant: endosfm, train_set: target_a, init: source_long_a,
                                train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01}, test: [target_test_a]}
  target_bn_stats_long_a: {variant: endosfm, train_set: target_a, init: source_long_a,
                            train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_a]}
  target_rotation_prior_long_a: {variant: endosfm, train_set: target_a, init: target_bn_stats_long_a,
                                   train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01,
                                           rotation_prior_weight: 1.0}, test: [target_test_a]}
  target_bn_affine_long_a: {variant: endosfm, train_set: target_a, init: target_bn_stats_long_a,
                              train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, bn_affine_only: true},
                              test: [target_test_a]}
  target_pose_prior_long_a: {variant: endosfm, train_set: target_a, init: target_bn_stats_long_a,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, rotation_prior_weight: 1.0,
                                       translation_length_prior_weight: 1.0}, test: [target_test_a]}
  target_frozen_bn_long_a: {variant: endosfm, train_set: target_a, init: target_bn_stats_long_a,
                              train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                      rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0},
                              test: [target_test_a]}
  target_full_prior_long_a: {variant: endosfm, train_set: target_a, init: target_bn_stats_long_a,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                       rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0,
                                       translation_direction_prior_weight: 1.0}, test: [target_test_a]}
  source_only_b: {variant: supervised, train_set: source_b, train: {epochs: 4}, test: [target_test_b]}
  target_scratch_b: {variant: endosfm, train_set: target_b, train: {smooth_weight: 0.01}, test: [target_test_b]}
  target_pretrained_b: {variant: endosfm, train_set: target_b, init: source_only_b, train: {lr: 1.0e-4, smooth_weight: 0.01},
                        test: [target_test_b]}
  target_supervised_b: {variant: supervised, train_set: target_b, train: {epochs: 4}, test: [target_test_b]}
  target_pretrained_slow_b: {variant: endosfm, train_set: target_b, init: source_only_b,
                             train: {lr: 1.0e-4, depth_lr_scale: 0.1, smooth_weight: 0.01}, test: [target_test_b]}
  target_anchored_b: {variant: endosfm, train_set: target_b, init: source_only_b, anchor_set: source_b,
                      train: {lr: 1.0e-4, smooth_weight: 0.01, anchor_weight: 1.0}, test: [target_test_b]}
  target_frozen_depth_b: {variant: endosfm, train_set: target_b, init: source_only_b,
                           train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01}, test: [target_test_b]}
  target_bn_stats_b: {variant: endosfm, train_set: target_b, init: source_only_b,
                       train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_b]}
  source_long_b: {variant: supervised, train_set: source_b, test: [target_test_b]}
  target_frozen_depth_long_b: {variant: endosfm, train_set: target_b, init: source_long_b,
                                train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01}, test: [target_test_b]}
  target_bn_stats_long_b: {variant: endosfm, train_set: target_b, init: source_long_b,
                            train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_b]}
  target_rotation_prior_long_b: {variant: endosfm, train_set: target_b, init: target_bn_stats_long_b,
                                   train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01,
                                           rotation_prior_weight: 1.0}, test: [target_test_b]}
  target_bn_affine_long_b: {variant: endosfm, train_set: target_b, init: target_bn_stats_long_b,
                              train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, bn_affine_only: true},
                              test: [target_test_b]}
  target_pose_prior_long_b: {variant: endosfm, train_set: target_b, init: target_bn_stats_long_b,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, rotation_prior_weight: 1.0,
                                       translation_length_prior_weight: 1.0}, test: [target_test_b]}
  target_frozen_bn_long_b: {variant: endosfm, train_set: target_b, init: target_bn_stats_long_b,
                              train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                      rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0},
                              test: [target_test_b]}
  target_full_prior_long_b: {variant: endosfm, train_set: target_b, init: target_bn_stats_long_b,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                       rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0,
                                       translation_direction_prior_weight: 1.0}, test: [target_test_b]}
  source_only_c: {variant: supervised, train_set: source_c, train: {epochs: 4}, test: [target_test_c]}
  target_scratch_c: {variant: endosfm, train_set: target_c, train: {smooth_weight: 0.01}, test: [target_test_c]}
  target_pretrained_c: {variant: endosfm, train_set: target_c, init: source_only_c, train: {lr: 1.0e-4, smooth_weight: 0.01},
                        test: [target_test_c]}
  target_supervised_c: {variant: supervised, train_set: target_c, train: {epochs: 4}, test: [target_test_c]}
  target_pretrained_slow_c: {variant: endosfm, train_set: target_c, init: source_only_c,
                             train: {lr: 1.0e-4, depth_lr_scale: 0.1, smooth_weight: 0.01}, test: [target_test_c]}
  target_anchored_c: {variant: endosfm, train_set: target_c, init: source_only_c, anchor_set: source_c,
                      train: {lr: 1.0e-4, smooth_weight: 0.01, anchor_weight: 1.0}, test: [target_test_c]}
  target_frozen_depth_c: {variant: endosfm, train_set: target_c, init: source_only_c,
                           train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01}, test: [target_test_c]}
  target_bn_stats_c: {variant: endosfm, train_set: target_c, init: source_only_c,
                       train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_c]}
  source_long_c: {variant: supervised, train_set: source_c, test: [target_test_c]}
  target_frozen_depth_long_c: {variant: endosfm, train_set: target_c, init: source_long_c,
                                train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01}, test: [target_test_c]}
  target_bn_stats_long_c: {variant: endosfm, train_set: target_c, init: source_long_c,
                            train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}, test: [target_test_c]}
  target_rotation_prior_long_c: {variant: endosfm, train_set: target_c, init: target_bn_stats_long_c,
                                   train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01,
                                           rotation_prior_weight: 1.0}, test: [target_test_c]}
  target_bn_affine_long_c: {variant: endosfm, train_set: target_c, init: target_bn_stats_long_c,
                              train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, bn_affine_only: true},
                              test: [target_test_c]}
  target_pose_prior_long_c: {variant: endosfm, train_set: target_c, init: target_bn_stats_long_c,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, rotation_prior_weight: 1.0,
                                       translation_length_prior_weight: 1.0}, test: [target_test_c]}
  target_frozen_bn_long_c: {variant: endosfm, train_set: target_c, init: target_bn_stats_long_c,
                              train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                      rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0},
                              test: [target_test_c]}
  target_full_prior_long_c: {variant: endosfm, train_set: target_c, init: target_bn_stats_long_c,
                               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, freeze_bn_stats: true,
                                       rotation_prior_weight: 1.0, translation_length_prior_weight: 1.0,
                                       translation_direction_prior_weight: 1.0}, test: [target_test_c]}
max_depth_m: 0.2
# Each model's depth on the real reference frames (a picture) and on the real checkerboards (numbers).
real_frames: ../../shared/reference_frames
