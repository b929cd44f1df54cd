# Does training on synthetic data transfer? The recipes experiments/adaptation.yaml showed to
# matter, declared once and replicated over three seed triples (source train, target train,
# target test) and, for the adapted rows, two training seeds; every row is scored on ten target
# test sequences per triple (30 in all) and on the ten real MiroCam checkerboard frames.
#   source             supervised on randomized synthetic in-vivo colons (MiroCam), tested on the target as it is
#   stats_only         source's weights with the target's batch-norm statistics (AdaBN; no weight
#                      trained): the control every other row is compared with
#   pose_prior         from stats_only, depth frozen, the pose network trained self-supervised on the
#                      target with rotation and translation-length priors toward stats_only (1.0 each)
#   target_scratch     Endo-SfMLearner self-supervised on the target from random weights
#   target_supervised  supervised on the target's ground truth: the upper bound
# Target: the ex-vivo bench (opened colon on a foam scaffold, robot-arm motion) seen by the
# PillCam COLON2 camera; its ground truth is used only to score (and by target_supervised).
# Sized for a 2-core CPU: 6 epochs of 40 steps at 64 x 64 (adaptation.yaml: 12 of 95), the
# target's supervised upper bound 3. Changed from 8 of 60 (4 for the upper bound) on 2026-12-24
# after the first training of triple a had run two epochs (about 60-110 s each, which would have
# taken about 45 minutes per triple), before any evaluation. Measured wall time per seed triple:
# in the issue note and docs/results.md.
# Seed triples and test seeds declared 2026-12-24 before any run of this file; the report is
# shipped as it comes. Measured wall time per seed triple (from a clean checkout, 2-core CPU, 2
# torch threads): a 2753 s and b 2077 s while tests ran beside them, c 1364 s alone.
# Thread-count check (2026-12-24): target_supervised (one training seed) retrained on one torch
# thread changed 3 of its 19 verdict words (RPE-r against both motion baselines, RPE-t against
# stats_only; none of the opening table's), so the row is widened to training seeds [0, 1],
# declared here before any run of seed 1; the check is repeated on the widened row. Result (both
# seeds retrained on one thread, benchmarks/verdict_stability.py): still 4 of its 19 verdict words
# change (one in the opening table: depth RMSE against stats_only, better -> no difference shown;
# Holm p 0.044 -> 0.33), and one of source's (depth RMSE against stats_only, Holm p 0.049 ->
# 0.052). Two training seeds do not yet make this row's verdicts thread-proof, so the row is
# widened again to training seeds [0, 1, 2, 3, 4, 5] (2026-12-24, declared here before any run of
# seeds 2-5), and the check is repeated with all six retrained on one thread. Result (2026-12-24,
# benchmarks/verdict_stability.py): 2 of the row's 19 verdict words change (RPE-r against zero
# motion, worse -> no difference shown, Holm p 1.6e-7 -> 0.12; ATE against stats_only, better ->
# no difference shown, Holm p 0.039 -> 0.84), 3 of 89 in the whole report. Six seeds do not make
# the row thread-proof either: the per-sequence test treats the 10 test sequences of a triple as
# independent although they share its trained models (docs/statistics.md).
# Motion: the reports of 2026-12-24 morning (kept in git history, commit fcfa405) were rendered with
# the motion of format versions 1-3 (spline at a fixed frame rate) and the look before issue 36.
# Second run, declared 2026-12-24 13:10 UTC before any of it ran: the same seed triples, rendered
# with the current motion models (capsule in vivo, robot arm ex vivo, PillCam's adaptive frame
# rate) and the clinical look (crumpled ex-vivo tissue, wet sparkle, pale in-vivo mucosa); every
# row at training seeds [0, 1], so that the nested test (docs/statistics.md) sees each row's
# model noise; trained with --deterministic (one torch thread, the same weights on any core
# count), replicates a and b side by side, then c. Measured wall times (clean worktree at 704da9d,
# 2-core CPU, one torch thread each): a 3658 s and b 3660 s side by side with other work beside
# them, c 2596 s beside a test suite; the report from the cached runs 250 s. Its report:
# docs/reports/transfer (the first run's: docs/reports/transfer_spline*).
#   One replicate: learn experiment experiments/transfer.yaml --out reports/transfer --replicate a
#   The report (everything cached): learn experiment experiments/transfer.yaml --out reports/transfer
name: transfer
description: synthetic (randomized, MiroCam) -> ex-vivo (PillCam) depth and pose transfer, replicated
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
    a: {source: 3101, target: 3102, target_test: 3110}  # test seeds 3110-3119
    b: {source: 3201, target: 3202, target_test: 3210}  # 3210-3219
    c: {source: 3301, target: 3302, target_test: 3310}  # 3310-3319
  test_count: 10
  train_seeds: [0, 1]
fixed_depth_from: {target_test: [target]}
train: {epochs: 6, max_steps_per_epoch: 40, size: [64, 64], batch_size: 4, lr: 3.0e-4}
runs:
  source: {variant: supervised, train_set: source}
  stats_only: {variant: endosfm, train_set: target, init: source,
               train: {epochs: 1, bn_stats_only: true, smooth_weight: 0.01}}
  pose_prior: {variant: endosfm, train_set: target, init: stats_only,
               train: {lr: 1.0e-4, depth_lr_scale: 0.0, smooth_weight: 0.01, rotation_prior_weight: 1.0,
                       translation_length_prior_weight: 1.0}}
  target_scratch: {variant: endosfm, train_set: target, train: {smooth_weight: 0.01}}
  target_supervised: {variant: supervised, train_set: target, train: {epochs: 3}}
controls: [stats_only]
max_depth_m: 0.2
real_frames: ../../shared/reference_frames
