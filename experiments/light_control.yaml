# Does Endo-SfMLearner's brightness alignment matter on light-controlled sequences? The
# smoke's training and test colons (rendered with the default automatic light control: the
# LED drive of every frame follows the brightness of the frame before it, frames.csv) and its
# schedule (12 epochs of 95 steps), trained with the paper's brightness-aware photometric loss (endosfm) and without
# the alignment (no-brightness). About 17 minutes on a 2-core CPU.
name: light_control
description: endosfm vs no-brightness on sequences with automatic light control (ALC)
render:
  train:
    - {organ: colon, camera: mirocam, seed: 11, frames: 480}
  test:
    held_out_colon:
      - {organ: colon, camera: mirocam, seed: 99, frames: 60}
train: {epochs: 12, max_steps_per_epoch: 95, size: [64, 64], batch_size: 4, lr: 3.0e-4}
variants: [endosfm, no-brightness]
max_depth_m: 0.2
