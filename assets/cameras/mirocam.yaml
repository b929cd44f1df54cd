# MiroCam MC1000-W, pinhole + radial distortion, from the EndoSLAM paper's intrinsics table.
# Pixel coordinates: OpenCV convention (0-based, pixel centres at integers).
name: mirocam
description: MiroCam MC1000-W capsule (EndoSLAM paper table, pinhole + k1,k2)
width: 320
height: 320
fx: 156.0418
fy: 155.7529
skew: 0.0
cx: 178.5604
cy: 181.8043
k1: -0.2486
k2: 0.0614
p1: 0.0
p2: 0.0
k3: 0.0
fps: 3.0
leds: 6
fov_deg_spec: 170.0
depth_of_field_m: [0.007, 0.020]
source: EndoSLAM paper, appendix intrinsics table (pinhole assumption)
image_circle: [159.6, 159.1, 178.0]  # real MiroCam frames: black outside this circle (DESIGN.md)
