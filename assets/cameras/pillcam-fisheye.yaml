# PillCam COLON2 camera 1 (front) with the dataset's Scaramuzza fisheye calibration (DESIGN.md).
# The pinhole fit folds back at ~94 px radius; this model describes the whole image circle.
name: pillcam-fisheye
description: PillCam COLON2 camera 1 (front), Scaramuzza fisheye (dataset MATLAB calibration)
model: scaramuzza
width: 256
height: 256
a0: 71.02909
a2: 7.41389e-3
a3: -9.21513e-5
a4: 1.34439e-7
cx: 129.4839
cy: 128.7731
fps: 4.0  # adaptive 4-35 fps on the device; the lowest rate is the default
leds: 4
fov_deg_spec: 172.0
depth_of_field_m: null
image_circle: [129.4839, 128.7731, 151.0]
source: EndoSLAM dataset calibration folder, MATLAB fisheyeIntrinsics, Cam1 (DESIGN.md)
# PillCam COLON2 carries a second camera looking backward: written as a synchronized second
# stream in <sequence>/BackCamera/. Baseline: the lenses sit at the two domes of the 31.5 mm
# capsule; 26 mm between the lens centres is an estimate (not a calibrated value).
rig:
  back_camera: pillcam-fisheye-cam2
  baseline_m: 0.026
