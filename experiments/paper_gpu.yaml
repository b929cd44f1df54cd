# The paper's scale: about 2,039 training and 509 validation colon frames, 200 epochs,
# batch 4, Adam 1e-4, all four variants and the two baselines (SfMLearner, Monodepth2). Run on a GPU: add `device: cuda` (below).
name: paper_gpu
render:
  train:
    - {organ: colon, camera: mirocam, seed: 1, frames: 2039}
  test:
    held_out_colon: [{organ: colon, camera: mirocam, seed: 2, frames: 509}]
train: {epochs: 200, size: [320, 320], batch_size: 4, device: cuda}
variants: [endosfm, no-attention, no-brightness, sc-sfmlearner, sfmlearner, monodepth2]
max_depth_m: 0.2
