# MiroCam MC1000-W with the dataset's MATLAB fisheye (Scaramuzza) calibration (docs/reference.md).
name: mirocam-omni
description: MiroCam MC1000-W capsule, Scaramuzza omnidirectional model (dataset MATLAB calibration)
model: scaramuzza
width: 320
height: 320
a0: 135.99936
a2: -5.68731e-3
a3: 5.81751e-5
a4: -2.27854e-7
cx: 162.2423
cy: 160.5344
fps: 3.0
leds: 6
fov_deg_spec: 170.0
depth_of_field_m: [0.007, 0.020]
image_circle: [159.6, 159.1, 178.0]
source: EndoSLAM dataset calibration folder, MATLAB fisheyeIntrinsics (docs/reference.md)

# Calibrated MiroCam MC1000-W response (scripts/calibrate_response.py on the 10 MiroCam
# checkerboard frames; method, spreads and assumptions in docs/calibration.md). Merged over
# scenes.yaml when this camera is chosen; CLI flags / --set override it, --effects none drops it.
render_defaults:
  effects:
    vignetting:
      enabled: true
      profile: [-0.9206, 2.2892, -1.8442]  # docs/calibration.md: white paper / LED irradiance vs radius, 10 frames (jackknife gain std <= 0.016)
      radius_px: 178.0                     # docs/calibration.md: rho = r / image-circle radius (178 px)
    sensor_blur:
      enabled: true
      sigma_px: 1.15  # docs/calibration.md: erf fits of 710 checker edges, 1.26 +- 0.04 px; JPEG and pixel aperture taken out
    noise:
      enabled: true
      gain: 1.4e-05     # docs/calibration.md: shot noise not separable from read noise (<= 3e-5 at the best fit)
      read_std: 0.024   # docs/calibration.md: flat cells through response + JPEG q75 forward model (per frame 0.018 +- 0.009)
    color_response:
      enabled: true
      white_balance: [0.633, 1.0, 1.065]  # docs/calibration.md: white paper R,B curves vs G (per frame R 0.628 +- 0.012, B 1.064 +- 0.006)
      saturation: 1.0                     # docs/calibration.md: not identifiable from a grey target (tuned on tissue later)
      gamma: [1.68, 1.05, 1.32]           # docs/calibration.md: G 1.05 +- 0.05 from white/black squares under the LED model; R, B from the paper (+- 0.04, 0.03)
      black_point: 0.064                  # docs/calibration.md: G black/white squares, 10 frames (jackknife +- 0.007)
      white_clip: 0.9  # assumed, not measured: sensor-saturated highlights render white (the ISP's clip)
    compression:
      enabled: true
      quality: 75  # docs/calibration.md: JPEG DQT of the 10 MiroCam frames (IJG quality 75 exactly, 4:2:0)
  # the calibrated black point replaces the renderer's own toe (lighting.black_level)
  lighting: {black_level: 0.0}
