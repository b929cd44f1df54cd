# The paper's scale: about 2,039 training and 509 test colon frames per seed triple, 200 epochs,
# batch 4, Adam 1e-4, all four variants and the two baselines (SfMLearner, Monodepth2), on a GPU
# (device: cuda). Replicated like experiments/transfer.yaml: three seed triples (training colon,
# test colons), ten 51-frame test colons per triple (510 frames), two training seeds per row; every
# row compared with SC-SfMLearner (the paper's closest rival) and the baselines, with intervals and
# Holm-corrected verdicts. Seeds declared 2026-12-24; none has run yet (it needs a GPU: 6 rows x 2
# seeds x 3 triples = 36 trainings of 200 epochs).
#   learn experiment experiments/paper_gpu.yaml --out reports/paper_gpu --replicate a
name: paper_gpu
description: the paper's variants and baselines at its scale, replicated (GPU)
render:
  train:
    train_colon: [{organ: colon, camera: mirocam, frames: 2039}]
  test:
    test_colon: [{organ: colon, camera: mirocam, frames: 51}]
replicates:
  seeds:
    a: {train_colon: 4101, test_colon: 4110}
    b: {train_colon: 4201, test_colon: 4210}
    c: {train_colon: 4301, test_colon: 4310}
  test_count: 10
  train_seeds: [0, 1]
fixed_depth_from: {test_colon: [train_colon]}
train: {epochs: 200, size: [320, 320], batch_size: 4, device: cuda}
runs:
  endosfm: {variant: endosfm, train_set: train_colon}
  no-attention: {variant: no-attention, train_set: train_colon}
  no-brightness: {variant: no-brightness, train_set: train_colon}
  sc-sfmlearner: {variant: sc-sfmlearner, train_set: train_colon}
  sfmlearner: {variant: sfmlearner, train_set: train_colon}
  monodepth2: {variant: monodepth2, train_set: train_colon}
controls: [sc-sfmlearner]
max_depth_m: 0.2
real_frames: ../../shared/reference_frames
