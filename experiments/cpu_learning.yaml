# The longer CPU run of the self-supervised Endo-SfMLearner from random weights (smoke.yaml
# stops at 1140 steps): one training colon (480 frames), one held-out colon, 1995 steps at
# 64x64, about 19 minutes on a 2-core CPU. Measured (learn experiment ... --out /tmp/cpuA):
# depth RMSE 0.0166 vs 0.0264 for the best constant depth (-37%), AbsRel 0.160 vs 0.335;
# ATE 0.044 m (zero motion 0.090, constant velocity 0.033): depth keeps improving past the
# smoke's budget, the trajectory does not (smoke, 1140 steps: ATE 0.032 m).
# With train / test seeds 12 / 98 instead: RMSE -23.7% vs constant, ATE 0.033 (constant
# velocity 0.049).
# The pose network needs several hundred steps before depth can follow (with ground-truth
# poses depth learns in 25 steps; benchmarks/learning_curve.py --gt-pose).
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
