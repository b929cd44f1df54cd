name: pillcam
description: PillCam COLON2 camera 1 (EndoSLAM paper table)
width: 256
height: 256
fx: 74.2002
fy: 74.4184
skew: 0.0
cx: 129.9724
cy: 129.1209
k1: 0.1994
k2: -0.1279
p1: 0.0
p2: 0.0
k3: 0.0
fps: 4.0  # adaptive 4-35 fps on the device; the lowest rate is the default
leds: 4
fov_deg_spec: 172.0
depth_of_field_m: null  # not given in the paper
source: EndoSLAM paper, appendix intrinsics table (pinhole assumption)
image_circle: [129.4839, 128.7731, 151.0]  # real PillCam frames: mask radius ~151 px (DESIGN.md), centred on the fisheye centre
