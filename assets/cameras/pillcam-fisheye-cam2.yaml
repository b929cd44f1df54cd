# PillCam COLON2 camera 2 (back) with the dataset's Scaramuzza fisheye calibration (docs/reference.md).
name: pillcam-fisheye-cam2
description: PillCam COLON2 camera 2 (back), Scaramuzza fisheye (dataset MATLAB calibration)
model: scaramuzza
width: 256
height: 256
a0: 71.71425
a2: 7.04094e-3
a3: -8.85719e-5
a4: 1.42617e-7
cx: 129.6582
cy: 127.2425
fps: 4.0
leds: 4
fov_deg_spec: 172.0
depth_of_field_m: null
image_circle: [129.6582, 127.2425, 151.0]
source: EndoSLAM dataset calibration folder, MATLAB fisheyeIntrinsics, Cam2 (docs/reference.md)

# Calibrated PillCam COLON2 response (scripts/calibrate_response.py on the camera-1 checkerboard
# frame; camera 2 has no calibration frame and shares these values). Method, assumptions and
# what one frame cannot identify: docs/calibration.md. CLI flags / --set override it.
render_defaults:
  # PillCam COLON 2 adapts its frame rate: 4 fps at rest, up to 35 fps when it moves (Medtronic's
  # specification); the rule and its steps are ours (docs/motion.md)
  frame_rate: {mode: adaptive, min_fps: 4.0, max_fps: 35.0}
  effects:
    vignetting:
      enabled: true
      profile: [0.0192, -0.2574]  # docs/calibration.md: white squares / LED irradiance vs radius, 1 frame, 22-117 px only (weak)
      radius_px: 151.0            # docs/calibration.md: rho = r / image-circle radius (151 px)
    sensor_blur:
      enabled: true
      sigma_px: 0.45  # docs/calibration.md: erf fits of 49 checker edges, 0.47 px; pixel aperture taken out
    noise:
      enabled: true
      gain: 0.00044   # docs/calibration.md: 14 flat cells at 165-239 DN through response + JPEG q88 forward model
      read_std: 0.0   # docs/calibration.md: not identifiable (no dark flat cells); the gain carries the measured noise
    color_response:
      enabled: true
      white_balance: [0.901, 1.0, 1.085]  # docs/calibration.md: white squares' R,B curves vs G, 1 frame
      saturation: 1.0                     # docs/calibration.md: not identifiable from a grey target (tuned on tissue later)
      gamma: [2.05, 2.2, 2.0]             # docs/calibration.md: G 2.2 assumed (not identifiable from 1 frame); R, B relative to G from the paper
      black_point: 0.0                    # docs/calibration.md: not identifiable from 1 frame
      white_clip: 0.9  # assumed, not measured: sensor-saturated highlights render white (the ISP's clip)
    specular:  # sensor bloom: saturated glints spread into their neighbours (calibrated, docs/look.md)
      enabled: true
      threshold: 0.85  # the ex-vivo glint count and near-white share near the real range (docs/look.md)
    compression:
      enabled: true
      quality: 88  # docs/calibration.md: PNG with 8x8 block artefacts; IJG quality whose artefacts match (no IJG table dip)
