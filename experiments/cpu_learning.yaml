# The CPU run in which the self-supervised Endo-SfMLearner learns depth from random weights:
# one training colon (480 frames), one held-out colon, 1995 steps at 64x64 (about 25 minutes
# on an idle 2-core CPU). Measured: depth RMSE 0.0180 vs 0.0264 for the best constant depth
# (-32%), AbsRel 0.166 vs 0.335; ATE 0.049 m (zero motion 0.090, constant velocity 0.033).
# At 1425 steps (epochs: 15, 18 minutes): RMSE 0.0201 (-24%). Shorter runs stay near the
# constant-depth solution: the pose network needs several hundred steps before depth can
# follow (with ground-truth poses depth learns in 25 steps; benchmarks/learning_curve.py).
name: cpu_learning
description: self-supervised depth learning from scratch on a CPU budget
render:
  train:
    - {organ: colon, camera: mirocam, seed: 11, frames: 480}
  test:
    held_out_colon:
      - {organ: colon, camera: mirocam, seed: 99, frames: 60}
train: {epochs: 21, max_steps_per_epoch: 95, size: [64, 64], batch_size: 4, lr: 3.0e-4}
variants: [endosfm]
max_depth_m: 0.2
