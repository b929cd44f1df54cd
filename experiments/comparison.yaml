# The paper's comparison table at smoke scale, on three train / test seed pairs declared here
# before any of them was run (commit of 2026-12-17): (21, 77), (31, 87), (41, 67). Each variant
# is trained once on each training colon and evaluated on every held-out colon; report every
# result, the losing ones included, and read each training set against its own pair's test set
# (the other two test sets are extra). Settings as experiments/smoke.yaml (64x64, 12 epochs of
# 95 steps, lr 3e-4; the supervised reference 2 epochs). 21 trainings, about 4 hours on 2 CPU
# cores (a self-supervised training of these settings took 13.5 min in adaptation.yaml here).
name: comparison
description: the paper's variants and baselines on three pre-declared train/test seed pairs
render:
  train:
    train_21:
      - {organ: colon, camera: mirocam, seed: 21, frames: 480}
    train_31:
      - {organ: colon, camera: mirocam, seed: 31, frames: 480}
    train_41:
      - {organ: colon, camera: mirocam, seed: 41, frames: 480}
  test:
    test_77:
      - {organ: colon, camera: mirocam, seed: 77, frames: 60}
    test_87:
      - {organ: colon, camera: mirocam, seed: 87, frames: 60}
    test_67:
      - {organ: colon, camera: mirocam, seed: 67, frames: 60}
# Each test set's fixed-depth-map baseline is the median depth of its own pair's training colon
# (declared 2026-12-17 before any run, so that a run of one pair (`--runs`) and a run of all
# three give the same baselines).
fixed_depth_from: {test_77: [train_21], test_87: [train_31], test_67: [train_41]}
train: {epochs: 12, max_steps_per_epoch: 95, size: [64, 64], batch_size: 4, lr: 3.0e-4}
variants: [endosfm, no-attention, no-brightness, sc-sfmlearner, sfmlearner, monodepth2, supervised]
variant_train:
  supervised: {epochs: 2}
max_depth_m: 0.2
# Each model's depth on the real reference frames (a picture) and on the real checkerboards (numbers).
real_frames: ../../shared/reference_frames
