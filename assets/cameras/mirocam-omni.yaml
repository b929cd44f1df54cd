# MiroCam MC1000-W with the dataset's MATLAB fisheye (Scaramuzza) calibration (DESIGN.md).
name: mirocam-omni
description: MiroCam MC1000-W capsule, Scaramuzza omnidirectional model (dataset MATLAB calibration)
model: scaramuzza
width: 320
height: 320
a0: 135.99936
a2: -5.68731e-3
a3: 5.81751e-5
a4: -2.27854e-7
cx: 162.2423
cy: 160.5344
fps: 3.0
leds: 6
fov_deg_spec: 170.0
depth_of_field_m: [0.007, 0.020]
image_circle: [159.6, 159.1, 178.0]
source: EndoSLAM dataset calibration folder, MATLAB fisheyeIntrinsics (DESIGN.md)
