# Finishes on a 2-core CPU in about 10 minutes: one training colon, one held-out colon,
# Endo-SfMLearner (self-supervised, the paper's method) and the same networks trained on the
# synthetic ground truth (`supervised`), briefly, at 128x128.
name: smoke
description: short CPU run of the transfer pipeline (render, train, evaluate, report)
render:
  train:
    - {organ: colon, camera: mirocam, seed: 11, frames: 240}
  test:
    held_out_colon:
      - {organ: colon, camera: mirocam, seed: 99, frames: 60}
train: {epochs: 3, max_steps_per_epoch: 25, size: [128, 128], batch_size: 4, lr: 3.0e-4}
variants: [endosfm, supervised]
max_depth_m: 0.2
