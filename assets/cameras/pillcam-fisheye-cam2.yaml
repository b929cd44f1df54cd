# PillCam COLON2 camera 2 (back) with the dataset's Scaramuzza fisheye calibration (DESIGN.md).
name: pillcam-fisheye-cam2
description: PillCam COLON2 camera 2 (back), Scaramuzza fisheye (dataset MATLAB calibration)
model: scaramuzza
width: 256
height: 256
a0: 71.71425
a2: 7.04094e-3
a3: -8.85719e-5
a4: 1.42617e-7
cx: 129.6582
cy: 127.2425
fps: 4.0
leds: 4
fov_deg_spec: 172.0
depth_of_field_m: null
image_circle: [129.6582, 127.2425, 151.0]
source: EndoSLAM dataset calibration folder, MATLAB fisheyeIntrinsics, Cam2 (DESIGN.md)
