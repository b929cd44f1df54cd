name: highcam
description: HighCam endoscope camera (EndoSLAM paper table)
width: 640
height: 480
fx: 957.4119
fy: 959.3861
skew: 5.6242
cx: 282.1921
cy: 170.7316
k1: 0.2533
k2: -0.2085
p1: 0.0
p2: 0.0
k3: 0.0
fps: 20.0
leds: 6
fov_deg_spec: 120.0
depth_of_field_m: [0.04, 0.06]
source: EndoSLAM paper, appendix intrinsics table (pinhole assumption)
# Config sections this device implies (merged over scenes.yaml, under CLI flags and --set).
# A conventional endoscope regulates brightness by its exposure, not an LED drive, and more
# slowly at its 20 fps than a capsule at 2-4 fps: two frames of lag, 35% of the log error per
# frame (a settling time of about 0.3 s; chosen, not measured).
render_defaults:
  light_control: {kind: auto-exposure, lag_frames: 2, loop_gain: 0.35}
