# synth render defaults. Every key is validated against its entry in synth/config_schema.py
# (type, unit, bounds; unknown keys, wrong types and values outside the range are errors):
# `synth render --help-config` lists every key with its default, unit and allowed range.
# CLI flags override the top-level keys; `--set section.key=value` overrides any key.
# Units: metres, seconds; keys ending in _deg are degrees, _mm / _mm_s millimetres.
# Numbers must be finite (.nan and .inf are refused); 2e-5 and 1.0e-5 are both numbers; "3"
# is a string, not a number. A key given twice in one mapping is an error. Bounds that protect
# the machine (memory, disk, render time) are stated beside their keys, and a render whose
# estimated memory exceeds half the physical memory is refused before it starts
# (`synth render --max-memory GB` sets the budget).
# Sections: colon (organ shape), texture (procedural mucosa), lighting (capsule LEDs),
# trajectory (capsule motion), render (pinhole render sizing), output (encodings).
organ: colon
domain: in-vivo  # in-vivo: the closed lumen; ex-vivo: the EndoSLAM bench (opened organ on a foam scaffold)
camera: mirocam
frames: 300  # 1..100000 (bounds the trajectory held in memory, and the disk use)
seed: 0  # 0..4294967295
gl: egl
out: synth/out  # a folder (not empty: --out . for the current folder); sequences are written inside it
name: null  # null: <organ>_<camera>_seed<NNNN>; else one folder name inside `out` (no '/', not '..')
colon:
  length_m: 1.5
  diameter_m: [0.04, 0.06]
  cecum_diameter_m: 0.075
  cecum_length_m: 0.08
  path_jitter_m: 0.012  # 0..0.025 (more bends the centerline beyond repair)
  min_bend_radius_m: 0.05  # at most 5% of length_m (the path is the shipped one scaled to length_m)
  haustra_spacing_m: 0.028
  haustra_spacing_jitter: 0.2
  fold_height: 0.35
  fold_width_m: 0.0025
  fold_span: 0.8
  haustra_bulge: 0.15
  taenia_depth: 0.14
  taenia_width_rad: 0.12
  taenia_twist_rad_per_m: 1.0
  rectum_length_m: 0.12
  # mesh size: length_m / ring_spacing_m rings of segments_around vertices (~1 kB each to build)
  ring_spacing_m: 0.0012
  segments_around: 96
  texture_tile_m: 0.32
texture:
  # 16..8192 px per side and at most 4096 x 4096 px in all (8x the default: ~2.5 GB of
  # memory to generate, in each render process)
  height_px: 1024
  width_px: 2048
  # in vivo: pale salmon-pink mucosa with a faint, thin vascular pattern (issue 36, docs/look.md);
  # the previous, redder look with dense high-contrast vessels: base_color [0.9, 0.5, 0.42],
  # dark_color [0.78, 0.3, 0.26], pale_color [0.95, 0.68, 0.56], vessel_color [0.55, 0.12, 0.14],
  # vessel_density 1.0, vessel_width_px 5.0, vessel_opacity 0.5 (set them with --set)
  base_color: [0.95, 0.68, 0.56]
  dark_color: [0.88, 0.53, 0.44]
  pale_color: [0.98, 0.8, 0.7]
  color_variation: 0.6
  vessel_color: [0.62, 0.22, 0.22]
  deep_vessel_color: [0.5, 0.28, 0.4]
  vessel_density: 0.8
  vessel_width_px: 3.0
  vessel_opacity: 0.2
  bump_height_m: 4.0e-05
  texel_size_m: 0.00016
  roughness: 0.15
  specular: 0.5
  translucency: 0.3  # wrap-lighting share of the diffuse term (soft shading of translucent mucosa)
# Wet sparkle (synth/texture/sparkle.py): droplets of a mucus film whose caps mirror the LEDs,
# the small saturated glints of wet mucosa. A shading model of the film: depth and normals stay
# the wall's. density_per_cm2 is bounded by what droplets of radius_mm can pack (the error says).
# Off in vivo (no real in-vivo frames to calibrate against), on ex vivo (domain_defaults); the
# values are the ex-vivo calibration against the real PillCam, HighCam and LowCam frames (docs/look.md).
sparkle:
  enabled: false
  density_per_cm2: 8.5
  radius_mm: 0.9
  contact_angle_deg: 75.0
  roughness: 0.15
  gain: 30.0
  seed: 0
lighting:
  ring_radius_m: 0.0045
  intensity: 2.5
  exponent: 1.5
  cone_half_angle_deg: 80.0
  cone_softness_deg: 10.0
  ambient: 0.0
  exposure: 2.0
  black_level: 0.015
  color: [1.0, 0.97, 0.92]
# Automatic light control: the LED drive of each frame from the brightness of the frame(s)
# before it (synth/light_control.py); the gain of every frame is written to frames.csv.
# The camera presets set kind/lag/loop_gain for their device (render_defaults).
light_control:
  enabled: true
  kind: alc
  target: 0.2
  loop_gain: 0.8
  lag_frames: 1
  min_gain: 0.05
  max_gain: 64.0
  probe_scale: 8
  # the estimate renders the organ and backdrops decimated to cells of this size (m; 0: the full
  # mesh). In vivo 0: the colon's own mesh is about as coarse, and its probe is occlusion-culled
  # (benchmarks/probe_lod.py: 3 mm is slower); ex vivo 2 mm (domain_defaults): 2.3x cheaper
  probe_cell_m: 0.0
trajectory:
  speed_median_mm_s: 12.0
  speed_log_sigma: 0.8
  speed_tau_s: 1.0
  jitter_mm: 0.4
  jitter_tau_s: 0.025
  lateral_fraction: 0.5
  lateral_tau_s: 3.0
  yaw_pitch_std_deg: 12.0
  yaw_pitch_tau_s: 2.0
  roll_std_deg: 25.0
  roll_tau_s: 6.0
  view_tilt_deg: 0.0  # 0..80: mean tilt of the view from the path toward the path normal (ex-vivo: down)
  clearance_m: 0.004  # 0..0.05, and small enough that the camera keeps half of it from the wall
  end_margin_m: 0.07
  turn_time_s: 4.0
  sim_rate_hz: 60.0  # 1..1000
  # The motion model (docs/motion.md): capsule (peristalsis in vivo, the default), robot (the
  # ex-vivo bench's arm, the ex-vivo default) or spline (format versions 1-3: the keys above from
  # speed_median_mm_s to turn_time_s are its own; view_tilt_deg, clearance_m, end_margin_m and
  # sim_rate_hz are every model's).
  model: capsule
  capsule:  # peristaltic propulsion; sources of every default: docs/motion.md
    burst_rate_hz: 0.016  # propulsive bursts per second at rest (about 1 a minute)
    burst_length_mm: 30.0  # median displacement of a burst (log-normal)
    burst_length_log_sigma: 0.7
    burst_speed_mm_s: 15.0  # median mean speed of a burst (log-normal)
    burst_speed_log_sigma: 0.5
    retrograde_probability: 0.2  # a burst goes backward
    tumble_probability: 0.05  # a burst ends with the capsule turned round
    contraction_rate_hz: 0.17  # mixing contractions per second (about 10 per minute)
    contraction_mm: 0.5  # median push of a contraction (out and back)
    contraction_log_sigma: 0.5
    contraction_s: 2.0  # duration of a contraction's push and return
    wall_contact: 1.0  # radial rest position, fraction of the free radius (1: on the wall)
    tilt_std_deg: 15.0  # tilt of the capsule axis from the lumen axis at rest
    roll_step_deg: 40.0  # std of the roll change per burst
    contraction_tilt_deg: 2.0  # std of the tilt change during a contraction
    tremor_mm: 0.02  # residual motion at rest (std)
    tremor_tau_s: 0.5
  robot:  # the bench's arm; fitted to the EndoSLAM colon histograms (benchmarks/motion.py; the small
  # intestine's bench has its own fit under organ_defaults)
    dwell_mean_s: 0.368  # mean dwell between travel moves (exponential)
    step_median_mm: 4.26  # median random step along the channel per move (log-normal, either way)
    step_log_sigma: 0.637
    sweep_step_mm: 1.21  # each move's mean progress along the channel
    speed_median_mm_s: 37.0  # median mean speed of a travel move (log-normal)
    speed_log_sigma: 0.298
    min_move_s: 0.347  # shortest travel move
    pose_dwell_mean_s: 0.182  # mean dwell between moves of the lateral position and view
    pose_move_median_s: 0.697  # median duration of such a move (log-normal)
    pose_move_log_sigma: 0.374
    lateral_range: 0.896  # move targets within this fraction of the free radius
    lateral_step: 1.79  # largest lateral change per move, fraction of the free radius
    pitch_std_deg: 1.91  # spread of the view's targets about the mean view
    yaw_std_deg: 0.38
    roll_std_deg: 0.541
    tremor_mm: 0.03  # std of the arm's positional tremor
    tremor_deg: 0.01
    tremor_tau_s: 0.05
    heading_window_m: 1.0  # the view follows the channel's direction averaged over this length
# The wall's own motion (docs/dynamics.md): Gaussian rings of contraction travelling along the
# centerline. On in vivo (modest: 0.6 mm at 2 cm/s, as C3VD-DEFCOL's example), off ex vivo (tissue
# on a scaffold). Depth, normals and masks are of the deformed wall at each frame's time.
peristalsis:
  enabled: true
  amplitude_mm: 0.6
  amplitude_spread: 0.3
  wavelength_mm: 40.0  # +-2 sigma of the Gaussian ring (assumption)
  speed_mm_s: 20.0
  rate_hz: 0.17  # about 10 per minute (the small intestine's contraction frequency)
  retrograde_probability: 0.0
# Frame timing: fixed (the camera preset's fps) or adaptive (PillCam presets: 4-35 fps, more
# frames when the capsule moves; docs/motion.md). Frame times are exact in frames.csv and the poses.
frame_rate:
  mode: fixed
  min_fps: 4.0
  max_fps: 35.0
  rule: motion  # motion: aim at step_mm / step_deg per frame; threshold: max_fps above the thresholds
  step_mm: 0.5
  step_deg: 1.0
  threshold_mm_s: 2.0
  threshold_deg_s: 5.0
render:
  oversample: 1.0  # 0.25..4 (render size relative to the camera's; 4 is 16x the pixels)
  density_quantile: 0.9  # 0.01..1
  znear_m: 0.0005  # 1e-5..0.05, below zfar_m
  zfar_m: 2.0
  # length of the organ pieces that are frustum- and occlusion-culled (no effect on the
  # output; fastest measured: colon 0.08, small intestine 0.04, see organ_defaults)
  chunk_length_m: 0.08
  # where the lens and sensor effects 1-9 run: gl (fragment-shader passes on the render's GL
  # context, synth/render/device_chain.py), numpy (the reference chain), auto: gl on a GPU, numpy
  # on a software rasteriser (llvmpipe runs the GL chain slower than NumPy: docs/rendering.md#speed)
  effects_backend: auto
output:
  # 1e-6..1e-4 m; 65535 units must reach the deepest view (zfar_m, or 0.3 m in the colon and small
  # intestine, the stomach's length, the ex-vivo block's diagonal): 1e-5 reaches 0.655 m
  depth_png_unit_m: 1.0e-05
  write_exr: true
  write_normals: false
  write_flow: false
  write_scene_flow: false  # SceneFlow/scene_flow_NNNNNN.exr: each pixel's surface point's 3D motion to frame i + 1
polyps:
  count: 0  # 0..1000
  pedunculated_fraction: 0.3
  diameter_mm: [4.0, 14.0]
  height_ratio: [0.35, 0.8]
  stalk_length_mm: [4.0, 10.0]
  stalk_diameter_mm: [2.0, 3.5]
  max_tilt_deg: 30.0
  lobulation: 0.12
  end_margin_m: 0.08
  max_protrusion_fraction: 0.5
  tint: [1.0, 0.82, 0.8]
randomize:
  enabled: false
  domains: []  # e.g. [in-vivo, ex-vivo]: each sequence's domain drawn from its seed
  artefacts: [lens_fouling, bubbles, fluid, residue, mucus]  # each on in a sequence with artefact_probability (its own block's parameters)
  artefact_probability: 0.3
  texture_families: []
  color_jitter: 0.08
  vessel_density_scale: [0.5, 1.6]
  bump_scale: [0.6, 1.5]
  roughness_scale: [0.7, 1.5]
  led_intensity_scale: [0.6, 1.6]
  exposure_scale: [0.75, 1.35]
  led_counts: []
  intrinsics_jitter: 0.02
  principal_point_jitter_px: 3.0
  effect_strength: [0.5, 1.5]
# Lens and sensor effects on RGB only (depth, masks, normals, flow stay exact), applied in this
# order: vignetting, defocus, motion blur, chromatic aberration, sensor blur, noise, exposure
# (auto-exposure + LED flicker), specular saturation, colour response, compression. All off
# here; the capsule presets switch on their calibrated response (assets/cameras/*.yaml,
# render_defaults; docs/calibration.md); `--effects realistic` switches on the preset in
# synth/effects/params.py (REALISTIC), `--effects none` switches every effect off.
effects:
  vignetting: {enabled: false, corner_factor: 0.6, profile: [], radius_px: 0.0}
  defocus: {enabled: false, coc_at_limits_px: 2.0, max_sigma_px: 5.0, layers: 6}
  motion_blur: {enabled: false, exposure_fraction: 0.1, samples: 9, max_length_px: 40.0}
  chromatic_aberration: {enabled: false, k: 0.004}
  sensor_blur: {enabled: false, sigma_px: 0.8}
  noise: {enabled: false, gain: 0.0003, read_std: 0.004}
  exposure:
    enabled: false
    ae_strength: 0.7
    target_mean: 0.12
    min_gain: 0.25
    max_gain: 4.0
    flicker_amplitude: 0.05
    flicker_frequencies_hz: [0.23, 0.71, 1.9]
    flicker_jitter: 0.02
  specular: {enabled: false, threshold: 0.9, softness: 0.1, halo_sigma_px: 2.0, halo_strength: 0.3}
  color_response: {enabled: false, white_balance: [1.0, 1.0, 1.0], saturation: 1.0, gamma: [2.2, 2.2, 2.2],
    black_point: 0.0, white_clip: 0.0}
  compression: {enabled: false, quality: 85}
# Shape of the other organs (used with --organ small-intestine / stomach).
small_intestine:
  length_m: 0.8
  diameter_m: [0.025, 0.04]
  # must hold the tube: every side at least diameter_m[1] + 2 x min_bend_radius_m and
  # min_separation_m / 0.75, and length_m x pi (min_separation_m / 2)^2 at most 4 x the volume
  box_m: [0.22, 0.16, 0.22]
  bend_radius_m: 0.05
  bend_tau_m: 0.05
  min_bend_radius_m: 0.025
  min_separation_m: 0.07  # more than diameter_m[1] (closer loops pass through each other)
  fold_spacing_m: [0.005, 0.009]
  fold_spacing_jitter: 0.25
  fold_height: [0.32, 0.22]
  fold_width_m: 0.003
  fold_span: [0.5, 0.67]
  fold_wave_m: 0.0015
  ring_spacing_m: 0.0006
  segments_around: 72
  texture_tile_m: 0.2
stomach:
  length_m: 0.28
  fundus_diameter_m: [0.085, 0.1]
  body_diameter_m: [0.075, 0.09]
  antrum_diameter_m: [0.04, 0.055]
  pylorus_diameter_m: 0.006
  path_jitter_m: 0.005
  min_bend_radius_m: 0.05
  max_bend_ratio: 0.8
  rugae_count: 22
  rugae_height_m: 0.005
  rugae_width_m: [0.003, 0.005]
  rugae_wave_m: 0.003
  rugae_wavelength_m: 0.05
  rugae_oblique: 0.15
  rugae_fundus_gain: 0.3
  rugae_lesser_gain: 0.3
  ring_spacing_m: 0.0015
  segments_around: 320
  texture_tile_m: 0.56
# The ex-vivo bench (--domain ex-vivo; EndoSLAM's set-up): the opened organ sewn into a
# 30 x 30 x 17 cm white foam block's channel (L or Z for colon and small intestine, an O-shaped
# bowl for the stomach), dark room, camera on a robot arm. Every key: synth/organs/scaffold.py.
ex_vivo:
  shape: auto # "auto": L or Z (drawn) for colon and small intestine, O for the stomach
  block_m: [0.3, 0.3, 0.17] # foam block x, y, z size
  margin_m: 0.015 # least foam between the tissue's footprint and the block's sides
  layout_jitter_m: 0.01 # extra random inset of each channel end and run
  colon_radius_m: [0.02, 0.035] # channel radius R (colon; stomach in L/Z)
  small_intestine_radius_m: [0.012, 0.02]
  bowl_radius_m: [0.06, 0.09] # O bowl radius R (any organ)
  bend_radius_m: [0.055, 0.08] # channel axis bends (L, Z)
  min_bend_ratio: 1.2 # bend radius >= this x the tissue's half-width (no folding)
  rim_fillet_m: 0.003 # radius of the rounded foam edge at the channel's rim
  overlap_m: [0.005, 0.01] # tissue lap onto the foam top beyond the rim
  tissue_thickness_m: 0.001 # tissue over the foam (channel wall and rim)
  tissue_edge_thickness_m: 0.0002 # at the tissue's outer (cut) edge on the foam top
  path_depth: [0.25, 0.4] # camera path below the top plane, fraction of R (L, Z)
  bowl_path_radius: [0.5, 0.6] # horizontal radius of the camera circle / R (O)
  bowl_path_depth: [0.3, 0.4] # camera circle below the top plane / R (O)
  bowl_arc_deg: [270.0, 320.0] # camera arc length (O), degrees
  colon_fold_spacing_m: [0.02, 0.04] # transverse folds along the path
  colon_fold_height_m: [0.002, 0.005]
  colon_fold_width_m: 0.002 # Gaussian sigma along the path
  colon_fold_span: [0.45, 0.9] # fraction of the wall's width
  small_intestine_fold_spacing_m: [0.004, 0.008] # circular folds
  small_intestine_fold_height_m: [0.001, 0.0025]
  small_intestine_fold_width_m: 0.0012
  small_intestine_fold_span: [0.6, 1.0]
  fold_bow_m: 0.004 # largest along-path bow of a fold across its span
  rugae_spacing_m: [0.008, 0.014] # stomach rugae: ridge spacing
  rugae_height_m: [0.002, 0.005]
  rugae_width_m: 0.002 # ridge Gaussian sigma
  rugae_wave_m: 0.004 # sideways waviness amplitude
  rugae_wavelength_m: [0.03, 0.06] # waviness wavelength along a ruga
  rugae_segment_m: 0.05 # typical length of a continuous ruga
  wrinkle_spacing_m: [0.005, 0.009] # longitudinal wrinkles, across spacing
  wrinkle_height_m: 0.0005
  bump_height_m: 0.0012 # low-frequency bumps, largest height
  bump_wavelength_m: [0.02, 0.06]
  # crumpled micro-folds of the opened organ (real geometry: depth and normals carry them); the
  # mesh (ring_spacing_m, segments_across) must resolve them: about a tenth of the shorter wavelength
  crumple_height_m: 0.0012
  crumple_wavelength_m: [0.006, 0.014]
  crumple_sharpness: 2.0
  ring_spacing_m: 0.0006 # L/Z: along the path; O: between meridians at the tissue's outer edge
  segments_across: 160 # L/Z: tissue segments from one lap edge to the other
  bowl_segments: 120 # O: tissue segments along a meridian, pole to lap edge
  texture_tile_m: [0.32, 0.16] # tissue surface per texture repeat along u, v
  channel_extension_m: 0.015 # bare foam channel beyond each tissue end, then a foam end wall (L, Z)
  foam_cell_m: 0.0015 # foam heightfield grid spacing, at most overlap_m[0] / 3
  foam_drop_m: 0.002 # foam under the tissue lap sinks this far below the top
  foam_tile_m: 0.08 # foam surface per foam-texture repeat
  foam_sides: true # add the block's four vertical side faces
texture_family: null  # null: the organ's own family (colon, small-intestine, stomach)
# Clinical artefacts (synth/artefacts/, docs/look.md), each off by default; a render with any of
# them on also writes Artefacts/artefact_NNNNNN.png, the per-pixel class codes (docs/look.md).
artefacts:
  # bubbles: clusters on the wall and floating above it, real geometry shaded as clear films
  bubbles: {enabled: false, clusters_per_cm2: 0.08, per_cluster: [3, 25], radius_m: [0.0003, 0.002], spread_m: 0.003,
    embed: 0.3, floating_fraction: 0.15, float_height_m: [0.0005, 0.003], clearance_m: 0.004, end_margin_m: 0.02,
    roughness: 0.1, rim: 1.6, magnification: 0.7}
  # pools of green-yellow fluid lying in the lumen: attenuate and scatter the light (depth unchanged)
  fluid: {enabled: false, pools_per_m: 3.0, length_m: [0.02, 0.08], level: [-0.6, 0.2],
    extinction_per_m: [25.0, 18.0, 70.0], albedo: [0.55, 0.6, 0.18], scatter_gain: 0.1, up: [0.0, 1.0, 0.0],
    mask_min_path_m: 0.0005, end_margin_m: 0.05, lateral: 1.5}
  # flakes and particles of residue on the wall: real geometry, rough brown-olive matter
  residue: {enabled: false, clusters_per_cm2: 0.05, per_cluster: [5, 40], size_m: [0.0002, 0.0015], spread_m: 0.004,
    flatness: [0.15, 0.4], jitter: 0.25, embed: 0.3, roughness: 0.8, clearance_m: 0.003, end_margin_m: 0.02,
    color: [0.3, 0.16, 0.05], color_jitter: 0.5}
  # strands of mucus arching between points of the wall: real geometry, pale and glossy
  mucus: {enabled: false, strands_per_cm2: 0.02, span_m: [0.004, 0.02], radius_m: [0.0002, 0.0008],
    lift_m: [0.001, 0.005], color: [0.8, 0.62, 0.35], roughness: 0.2, clearance_m: 0.003, end_margin_m: 0.02}
  # smears and droplets of mucus or water on the dome: blur, attenuation and a veil of LED light
  lens_fouling: {enabled: false, count: 2, radius_frac: [0.08, 0.25], edge_frac: 0.3, blur_px: 4.0,
    transmission: 0.85, haze: 0.12, tint: [1.0, 0.97, 0.85]}
# Per-domain defaults, merged over the organ defaults when that domain is chosen.
domain_defaults:
  ex-vivo:
    # the probe's mesh at 2 mm: 36 -> 15 ms per probe, gains within 2.8% (p95) of the full mesh's
    # (benchmarks/probe_lod.py --domain ex-vivo, 60 frames)
    light_control: {probe_cell_m: 0.002}
    # cleaned porcine tissue: paler pink-mauve to white, little visible vasculature, wet
    texture:
      base_color: [0.86, 0.66, 0.66]
      dark_color: [0.74, 0.52, 0.56]
      pale_color: [0.95, 0.85, 0.82]
      color_variation: 0.7
      vessel_density: 0.25
      vessel_opacity: 0.12
      vessel_width_px: 5.0  # (the ex-vivo calibration's vessels, kept when the in-vivo look changed)
      vessel_color: [0.55, 0.12, 0.14]
      # smoother and more translucent than the in-vivo default, glossier (benchmarks/realism.py)
      bump_height_m: 2.0e-05
      roughness: 0.2
      specular: 2.0
      translucency: 0.5
    # a robot arm: slower, steadier motion and little roll; the channel is open above, so the
    # camera may come closer to the tissue (the small intestine's channel is 12-20 mm wide)
    # The view tilts 25 degrees down at the tissue. Dark pixels (gray < 10 / < 25) inside the
    # image circle, seed 32, 40 frames, against the real bench frames (shared reference_frames):
    # PillCam 0.34 / 0.36 at 0 degrees, 0.16 / 0.18 at 25 (real 0.10 / 0.26-0.29: the dim room
    # shows above the tissue); HighCam 0.25 / 0.25 at 0, 0.003 / 0.006 at 25 (real 0.003-0.005 /
    # 0.02-0.05; LowCam 0 / 0). Looking straight along the open channel, too much dark room.
    # the opened organ's wet film glints (the sparkle section; its crumpled folds: the ex_vivo section)
    sparkle: {enabled: true}
    # the bench's up is +z (the channel opens above); liquid pools in the bottom of the channel
    artefacts: {fluid: {up: [0.0, 0.0, 1.0], level: [-0.9, -0.6]}}
    peristalsis: {enabled: false}  # tissue on a scaffold does not contract
    trajectory: {model: robot, speed_median_mm_s: 8.0, roll_std_deg: 10.0, jitter_mm: 0.2, clearance_m: 0.002,
      end_margin_m: 0.03, lateral_fraction: 0.4, view_tilt_deg: 25.0}
# Per-organ defaults merged over the top-level sections when that organ is chosen (CLI flags and
# --set still win): each organ's texture family colours and its motion.
organ_defaults:
  small-intestine:
    texture:
      # yellower and brighter than the colon, fewer vessels (before issue 36's paler in-vivo look:
      # base [0.94, 0.58, 0.42], dark [0.86, 0.42, 0.29], pale [0.97, 0.74, 0.54], vessels 0.6 / 0.18)
      base_color: [0.96, 0.75, 0.53]
      dark_color: [0.9, 0.6, 0.42]
      pale_color: [0.98, 0.84, 0.66]
      color_variation: 0.5
      vessel_density: 0.45
      vessel_opacity: 0.1
      bump_height_m: 3.0e-05
      texel_size_m: 0.0001
      roughness: 0.22
      specular: 0.4
    trajectory:
      lateral_fraction: 0.5
      yaw_pitch_std_deg: 15.0
      clearance_m: 0.004
      end_margin_m: 0.05
      # the robot on the small intestine's bench, fitted to the EndoSLAM intestine histograms
      # (benchmarks/motion.py; in vivo the capsule model ignores this block)
      robot:
        dwell_mean_s: 0.438
        step_median_mm: 5.46
        step_log_sigma: 0.474
        sweep_step_mm: 0.877
        speed_median_mm_s: 49.8
        speed_log_sigma: 0.377
        min_move_s: 0.328
        pose_dwell_mean_s: 0.119
        pose_move_median_s: 0.405
        pose_move_log_sigma: 0.407
        lateral_range: 0.95
        lateral_step: 2.0
        pitch_std_deg: 1.21
        yaw_std_deg: 0.28
        roll_std_deg: 0.344
    # the meandering segment hides more behind its bends: shorter pieces cull better (11% faster)
    render: {chunk_length_m: 0.04}
  stomach:
    texture:
      # paler orange than the colon, few vessels (before issue 36's paler in-vivo look: base
      # [0.94, 0.56, 0.44], dark [0.86, 0.38, 0.32], pale [0.97, 0.71, 0.6], vessels 0.4 / 0.15)
      base_color: [0.97, 0.72, 0.58]
      dark_color: [0.91, 0.58, 0.47]
      pale_color: [0.99, 0.82, 0.71]
      color_variation: 0.5
      vessel_density: 0.3
      vessel_opacity: 0.08
      texel_size_m: 0.00028
      roughness: 0.12
      specular: 0.6
    trajectory: {speed_median_mm_s: 6.0, lateral_fraction: 1.5, lateral_tau_s: 6.0,
      yaw_pitch_std_deg: 35.0, yaw_pitch_tau_s: 3.0, clearance_m: 0.006, end_margin_m: 0.05}
    # walls 4-8 cm away instead of 2-3 cm: the capsule's auto-exposure opens up (measured by eye)
    lighting: {exposure: 7.0}
