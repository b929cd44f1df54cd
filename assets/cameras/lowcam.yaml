name: lowcam
description: LowCam endoscope camera (EndoSLAM paper table)
width: 640
height: 480
fx: 816.8598
fy: 814.8223
skew: 0.2072
cx: 308.2864
cy: 158.3971
k1: 0.2345
k2: -0.7908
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
