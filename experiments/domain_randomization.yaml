# Domain randomization off / on: the same colons rendered with the fixed default look and
# with randomized textures (all three families), lighting, intrinsics and lens/sensor effects;
# both tested on the training domain and on a shifted domain (stomach texture family, LED
# flicker with auto-exposure, strong motion blur, noise) of a held-out colon.
name: domain_randomization
description: train fixed vs randomized domains; test the default and a shifted domain
render:
  train:
    fixed:
      - {organ: colon, camera: mirocam, seed: 31, frames: 1500}
      - {organ: colon, camera: mirocam, seed: 32, frames: 1500}
    randomized:
      - {organ: colon, camera: mirocam, seed: 31, frames: 1500, set: &randomized {
          randomize.enabled: true, randomize.texture_families: [colon, small-intestine, stomach],
          effects.vignetting.enabled: true, effects.noise.enabled: true, effects.exposure.enabled: true,
          effects.motion_blur.enabled: true, effects.chromatic_aberration.enabled: true}}
      - {organ: colon, camera: mirocam, seed: 32, frames: 1500, set: *randomized}
  test:
    default_domain: [{organ: colon, camera: mirocam, seed: 91, frames: 300}]
    shifted_domain:
      - {organ: colon, camera: mirocam, seed: 91, frames: 300, set: {
          texture_family: stomach, effects.exposure.enabled: true, effects.exposure.flicker_amplitude: 0.15,
          effects.motion_blur.enabled: true, effects.motion_blur.exposure_fraction: 0.4,
          effects.noise.enabled: true}}
train: {epochs: 20, size: [256, 256], batch_size: 4}
variants: [endosfm, sc-sfmlearner, supervised]
max_depth_m: 0.2
