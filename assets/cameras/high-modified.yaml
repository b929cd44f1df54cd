name: high-modified
description: HighCam, modified resolution (EndoSLAM paper table)
width: 400
height: 400
fx: 603.5105
fy: 807.6887
skew: 4.2831
cx: 173.7160
cy: 133.7022
k1: 0.2645
k2: -0.4186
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
