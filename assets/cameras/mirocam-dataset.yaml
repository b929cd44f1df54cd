# MiroCam from the EndoSLAM dataset's own calibration file (principal point near the image
# centre; the paper's table has the same focal length and distortion but cx, cy about 20 px off).
name: mirocam-dataset
description: MiroCam MC1000-W capsule (EndoSLAM dataset calibration file, pinhole + k1,k2)
width: 320
height: 320
fx: 159.5906
fy: 159.2241
skew: 0.0
cx: 160.9297
cy: 162.1686
k1: -0.23212
k2: 0.03775
p1: 0.0
p2: 0.0
k3: 0.0
fps: 3.0
leds: 6
fov_deg_spec: 170.0
depth_of_field_m: [0.007, 0.020]
source: EndoSLAM dataset Calibration folder (MATLAB pinhole calibration), see DESIGN.md
image_circle: [159.6, 159.1, 178.0]  # real MiroCam frames: black outside this circle (DESIGN.md)
