# The paper's transfer question across organs: train on synthetic colon, test on a held-out
# colon, a small intestine and a stomach (their own shapes, textures and motion).
name: cross_organ
description: train synthetic colon; test held-out colon, small intestine, stomach
render:
  train:
    - {organ: colon, camera: mirocam, seed: 21, frames: 1500}
    - {organ: colon, camera: mirocam, seed: 22, frames: 1500}
  test:
    colon_held_out: [{organ: colon, camera: mirocam, seed: 91, frames: 300}]
    small_intestine: [{organ: small-intestine, camera: mirocam, seed: 91, frames: 300}]
    stomach: [{organ: stomach, camera: mirocam, seed: 91, frames: 300}]
train: {epochs: 20, size: [256, 256], batch_size: 4}
variants: [endosfm, no-attention, no-brightness, sc-sfmlearner, sfmlearner, monodepth2, supervised]
max_depth_m: 0.2
