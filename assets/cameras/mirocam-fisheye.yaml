# MiroCam MC1000-W as a true fisheye: OpenCV Kannala-Brandt (cv2.fisheye) fit with k1, k2 to
# the dataset's own chessboard images (DESIGN.md, calibration cross-check; RMS 0.70 px for the
# k1-only fit). Covers the whole frame (about 111-127 degrees across), unlike the pinhole fits.
name: mirocam-fisheye
description: MiroCam MC1000-W capsule, fisheye (Kannala-Brandt k1,k2 fit to the dataset calibration images)
model: kannala-brandt
width: 320
height: 320
fx: 142.29
fy: 141.94
cx: 162.19
cy: 162.29
k1: 0.0906
k2: -0.0167
k3: 0.0
k4: 0.0
fps: 3.0
leds: 6
fov_deg_spec: 170.0
depth_of_field_m: [0.007, 0.020]
image_circle: [159.6, 159.1, 178.0]
source: OpenCV fisheye re-fit of the EndoSLAM MiroCam calibration images (DESIGN.md)
