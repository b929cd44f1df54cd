name: low-modified
description: LowCam, modified resolution (EndoSLAM paper table)
width: 250
height: 250
fx: 317.6319
fy: 423.1068
skew: -0.3334
cx: 121.3764
cy: 82.5754
k1: 0.2265
k2: -0.8877
p1: 0.0
p2: 0.0
k3: 0.0
fps: 20.0
leds: 6
fov_deg_spec: 130.0
depth_of_field_m: [0.03, 0.08]
source: EndoSLAM paper, appendix intrinsics table (pinhole assumption)
# Config sections this device implies (merged over scenes.yaml, under CLI flags and --set).
# A conventional endoscope regulates brightness by its exposure, not an LED drive, and more
# slowly at its 20 fps than a capsule at 2-4 fps: two frames of lag, 35% of the log error per
# frame (a settling time of about 0.3 s; chosen, not measured).
render_defaults:
  light_control: {kind: auto-exposure, lag_frames: 2, loop_gain: 0.35}
