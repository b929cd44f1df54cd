name: pillcam-cam2
description: PillCam COLON2 camera 2 (EndoSLAM paper table)
width: 256
height: 256
fx: 76.0535
fy: 75.4967
skew: 0.0
cx: 130.9419
cy: 128.4882
k1: 0.1985
k2: -0.1317
p1: 0.0
p2: 0.0
k3: 0.0
fps: 4.0  # adaptive 4-35 fps on the device; the lowest rate is the default
leds: 4
fov_deg_spec: 172.0
depth_of_field_m: null  # not given in the paper
source: EndoSLAM paper, appendix intrinsics table (pinhole assumption)
image_circle: [129.6582, 127.2425, 151.0]  # real PillCam frames: mask radius ~151 px (DESIGN.md), centred on the fisheye centre
