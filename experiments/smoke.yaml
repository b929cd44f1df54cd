# Finishes on a 2-core CPU in about 10 minutes: one training colon (480 frames), one held-out
# colon; the paper's self-supervised Endo-SfMLearner from random weights at 64x64 (12 epochs
# of 95 steps), and the same networks trained briefly on the synthetic ground truth
# (`supervised`, 2 epochs), each evaluated next to the trivial baselines.
# Measured from fresh clones (10 min 5 s / 10 min 40 s; 2-thread CPU training is not
# bit-reproducible): held-out depth RMSE 0.0183 / 0.0191 m (constant 0.0264, fixed depth map
# 0.0193), ATE 0.032 / 0.033 m (constant velocity 0.033, zero motion 0.090).
# With seeds 12 / 98 instead: RMSE -19.5% vs constant, ATE 0.045 (constant velocity 0.049);
# with 13 / 97 the self-supervised depth network once collapsed to a constant depth (now
# detected after the epoch and trained again from a new initialisation, see collapse_restarts;
# two later runs of that pair did not collapse: -19.8% / see the issue note), the supervised
# one reached -53%. Warm-up + cosine schedules, lr 6e-4 and lr 1e-4 were tried and did worse on 11 / 99.
# The numbers above are from before the losses moved to the normalised images (loss_images,
# 2026-12-17); with them, one run: RMSE 0.0221 (-16.2% vs constant, +14.6% vs the fixed depth
# map 0.0193, one collapse restart), ATE 0.0324 (constant velocity 0.0327); supervised 0.0100.
name: smoke
description: short CPU run of the transfer pipeline (render, train, evaluate, report)
render:
  train:
    - {organ: colon, camera: mirocam, seed: 11, frames: 480}
  test:
    held_out_colon:
      - {organ: colon, camera: mirocam, seed: 99, frames: 60}
train: {epochs: 12, max_steps_per_epoch: 95, size: [64, 64], batch_size: 4, lr: 3.0e-4}
variants: [endosfm, supervised]
variant_train:
  supervised: {epochs: 2}
max_depth_m: 0.2
# Each model's depth on the real reference frames (a picture) and on the real checkerboards (numbers).
real_frames: ../../shared/reference_frames
