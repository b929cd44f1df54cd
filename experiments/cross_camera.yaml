# Train on MiroCam renders, test on HighCam and LowCam renders of held-out colons.
name: cross_camera
render:
  train:
    - {organ: colon, camera: mirocam, seed: 21, frames: 1500}
    - {organ: colon, camera: mirocam, seed: 22, frames: 1500}
  test:
    mirocam_held_out: [{organ: colon, camera: mirocam, seed: 91, frames: 300}]
    highcam: [{organ: colon, camera: highcam, seed: 91, frames: 300}]
    lowcam: [{organ: colon, camera: lowcam, seed: 91, frames: 300}]
train: {epochs: 20, size: [256, 256], batch_size: 4}
variants: [endosfm, no-attention, no-brightness, sc-sfmlearner, sfmlearner, monodepth2]
max_depth_m: 0.2
