# The shortest CPU run measured in which the self-supervised Endo-SfMLearner learns depth from
# random weights: one training colon (480 frames), one held-out colon, 1425 steps at 64x64,
# 18 minutes on a 2-core CPU. Measured: depth RMSE 0.0201 vs 0.0264 for the best constant
# depth (-24%), AbsRel 0.195 vs 0.335; ATE 0.050 m (zero motion 0.090, constant velocity
# 0.033). Shorter runs stay near the constant-depth solution: the pose network needs several
# hundred steps before depth can follow (with ground-truth poses depth learns in 25 steps).
name: cpu_learning
description: self-supervised depth learning from scratch on a CPU budget
render:
  train:
    - {organ: colon, camera: mirocam, seed: 11, frames: 480}
  test:
    held_out_colon:
      - {organ: colon, camera: mirocam, seed: 99, frames: 60}
train: {epochs: 15, max_steps_per_epoch: 95, size: [64, 64], batch_size: 4, lr: 3.0e-4}
variants: [endosfm]
max_depth_m: 0.2
