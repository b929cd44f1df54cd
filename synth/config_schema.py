"""The render configuration's schema: every leaf key of RenderConfig, its type, unit, bounds
and meaning, in one table (`SCHEMA`), with the checks between keys and the
memory estimate in synth.config_checks. synth.config validates with it and only it.

How the bounds were chosen: physically meaningful ranges (organ sizes from anatomy, colours and
fractions in [0, 1], angles below what the code can use, e.g. a spot light's cone at most 90
degrees), wide enough for every shipped value (scenes.yaml with its organ_defaults and
domain_defaults, every camera preset's render_defaults, the effects preset REALISTIC, the
experiment files and the tests) and tight where the code breaks down: a fraction of a radius
that reaches 1 turns the wall inside out, a jitter of 1 makes fold gaps vanish, a zero width
divides by zero, a colon centerline whose bends cannot be relaxed raises. The dataclasses' own
checks (synth.light_control, synth.effects) stay as a second line; every bound here is at least
as tight, so this table's one-line message is the one a user sees.

The entry type and its machinery are in synth.config_keys.
"""

from __future__ import annotations

from typing import Any

from synth.config_keys import (  # noqa: F401  (re-exported: the schema's public names)
    DOMAINS,
    MAX_FRAMES,
    MAX_NAME_LENGTH,
    MAX_PATH_LENGTH,
    MAX_POLYPS,
    MAX_SEED,
    MAX_TEXTURE_PIXELS,
    MAX_TEXTURE_PX,
    Bounds,
    Key,
    _artefacts,
    _cameras,
    _check_name,
    _check_out,
    _domains,
    _effects_backends,
    _families,
    _k,
    _light_kinds,
    _organs,
    _platforms,
    _shapes,
    fmt,
    interval,
    type_name,
)

# ---------------------------------------------------------------------------------------------
# The table
from synth.config_schema_artefacts import ARTEFACT_KEYS  # noqa: E402
from synth.config_schema_motion import MOTION_KEYS  # noqa: E402

F, INT, B, S = float, int, bool, str  # the types of the entries, short
F2, F3 = tuple[float, float], tuple[float, float, float]
FN, IN, SN = tuple[float, ...], tuple[int, ...], tuple[str, ...]
OS = str | None


COLOR = "[0, 1]"  # sRGB or linear colour channels, albedos and their factors

_TABLE: tuple[Key, ...] = (
    # -- top level ----------------------------------------------------------------------------
    _k("organ", S, "", None, "organ to render", choices=_organs),
    _k("domain", S, "", None, "in-vivo: the closed lumen; ex-vivo: the EndoSLAM bench (opened organ on foam)",
       choices=_domains),
    _k("camera", S, "", None, "camera preset (assets/cameras/<name>.yaml)", choices=_cameras),
    _k("frames", INT, "", f"[1, {MAX_FRAMES}]", "number of frames (bounds the trajectory in memory and the disk use)"),
    _k("seed", INT, "", f"[0, {MAX_SEED}]", "random seed: the same seed gives identical files"),
    _k("gl", S, "", None, "OpenGL platform for off-screen rendering", choices=_platforms),
    _k("out", S, "", None, "folder holding the sequence folders", check=_check_out),
    _k("name", OS, "", None, "sequence folder name inside out (null: <organ>_<camera>_seed<NNNN>)",
       check=_check_name),
    _k("texture_family", OS, "", None, "mucosa texture family (null: the organ's own)", choices=_families),
    # -- colon (synth/organs/colon.py) --------------------------------------------------------
    _k("colon.length_m", F, "m", "[0.2, 2.5]", "centerline length, cecum to rectum (adult colon ~1.5 m)"),
    _k("colon.diameter_m", F2, "m", "[0.015, 0.12]", "lumen diameter range, drawn at 12 knots along the colon",
       ordered=True),
    _k("colon.cecum_diameter_m", F, "m", "[0.01, 0.15]", "diameter of the cecal pouch at the start"),
    _k("colon.cecum_length_m", F, "m", "[0.01, 0.3]", "length of the cecal widening (half of it: the end dome)"),
    _k("colon.path_jitter_m", F, "m", "[0, 0.025]", "std of the random offset of the path's control points "
       "(larger ones bend the centerline beyond repair)"),
    _k("colon.min_bend_radius_m", F, "m", "[0, 0.1]", "tightest centerline bend (at most 5% of length_m)"),
    _k("colon.haustra_spacing_m", F, "m", "[0.005, 0.2]", "mean distance between haustral folds"),
    _k("colon.haustra_spacing_jitter", F, "fraction", "[0, 0.9]", "relative +- jitter of the fold spacing"),
    _k("colon.fold_height", F, "fraction", "[0, 0.9]", "largest fold height, fraction of the local radius"),
    _k("colon.fold_width_m", F, "m", "[0.0002, 0.02]", "fold thickness (Gaussian sigma along the axis)"),
    _k("colon.fold_span", F, "fraction", "[0, 1]", "part of its sector between two taeniae a fold spans"),
    _k("colon.haustra_bulge", F, "fraction", "[0, 1]", "outward bulge of the haustral sacs, fraction of the radius"),
    _k("colon.taenia_depth", F, "fraction", "[0, 0.9]", "inward groove of the three taeniae, fraction of the radius"),
    _k("colon.taenia_width_rad", F, "rad", "[0.01, 1]", "angular width (Gaussian sigma) of a taenia"),
    _k("colon.taenia_twist_rad_per_m", F, "rad/m", "[-10, 10]", "twist of the taeniae about the axis"),
    _k("colon.rectum_length_m", F, "m", "[0, 0.5]", "fold-free length at the rectal end"),
    _k("colon.ring_spacing_m", F, "m", "[0.0001, 0.02]", "mesh ring spacing along the centerline"),
    _k("colon.segments_around", INT, "", "[8, 2048]", "mesh vertices around each ring"),
    _k("colon.texture_tile_m", F, "m", "[0.01, 5]", "length of wall per texture repeat along the colon"),
    # -- small intestine (synth/organs/small_intestine.py) --------------------------------------
    _k("small_intestine.length_m", F, "m", "[0.1, 3]", "length of the rendered segment (the whole bowel is ~6 m)"),
    _k("small_intestine.diameter_m", F2, "m", "[0.01, 0.06]", "lumen diameter range, drawn every 10 cm",
       ordered=True),
    _k("small_intestine.box_m", F3, "m", "[0.05, 1]", "size x, y, z of the region the loops stay in (must hold "
       "the tube)"),
    _k("small_intestine.bend_radius_m", F, "m", "[0.01, 0.5]", "typical bend radius of the meander"),
    _k("small_intestine.bend_tau_m", F, "m", "[0.005, 1]", "correlation length of the meander's curvature"),
    _k("small_intestine.min_bend_radius_m", F, "m", "[0.005, 0.06]", "tightest bend of the centerline"),
    _k("small_intestine.min_separation_m", F, "m", "[0.02, 0.15]", "closest approach of loops far apart along the "
       "bowel (more than the largest diameter)"),
    _k("small_intestine.fold_spacing_m", F2, "m", "[0.001, 0.05]", "plicae spacing (proximal, distal)"),
    _k("small_intestine.fold_spacing_jitter", F, "fraction", "[0, 0.9]", "relative +- jitter of the plicae spacing"),
    _k("small_intestine.fold_height", F2, "fraction", "[0, 0.9]", "plica height (proximal, distal), fraction of "
       "the radius"),
    _k("small_intestine.fold_width_m", F, "m", "[0.0005, 0.02]", "plica thickness (full width at half height)"),
    _k("small_intestine.fold_span", F2, "fraction", "[0.05, 1]", "part of the circumference a plica spans "
       "(range drawn from)", ordered=True),
    _k("small_intestine.fold_wave_m", F, "m", "[0, 0.01]", "axial waviness of each plica around the circumference"),
    _k("small_intestine.ring_spacing_m", F, "m", "[0.0001, 0.02]", "mesh ring spacing along the centerline"),
    _k("small_intestine.segments_around", INT, "", "[8, 2048]", "mesh vertices around each ring"),
    _k("small_intestine.texture_tile_m", F, "m", "[0.01, 5]", "length of wall per texture repeat along the bowel"),
    # -- stomach (synth/organs/stomach.py) ----------------------------------------------------
    _k("stomach.length_m", F, "m", "[0.1, 0.6]", "centerline length, fundus apex to pylorus"),
    _k("stomach.fundus_diameter_m", F2, "m", "[0.02, 0.2]", "fundus diameter range", ordered=True),
    _k("stomach.body_diameter_m", F2, "m", "[0.02, 0.2]", "body diameter range", ordered=True),
    _k("stomach.antrum_diameter_m", F2, "m", "[0.01, 0.15]", "antrum diameter range", ordered=True),
    _k("stomach.pylorus_diameter_m", F, "m", "[0.001, 0.03]", "diameter of the pyloric opening (the end dome)"),
    _k("stomach.path_jitter_m", F, "m", "[0, 0.03]", "std of the random offset of the path's control points"),
    _k("stomach.min_bend_radius_m", F, "m", "[0, 0.3]", "tightest centerline bend"),
    _k("stomach.max_bend_ratio", F, "fraction", "[0.1, 1]", "largest wall radius x centerline curvature (below 1: "
       "rings never cross)"),
    _k("stomach.rugae_count", INT, "", "[0, 100]", "number of gastric rugae"),
    _k("stomach.rugae_height_m", F, "m", "[0, 0.02]", "largest ruga height (at most a third of the radius)"),
    _k("stomach.rugae_width_m", F2, "m", "[0.0005, 0.03]", "ruga thickness range (full width at half height)",
       ordered=True),
    _k("stomach.rugae_wave_m", F, "m", "[0, 0.02]", "amplitude of the rugae's sideways waviness"),
    _k("stomach.rugae_wavelength_m", F, "m", "[0.005, 0.5]", "wavelength of that waviness"),
    _k("stomach.rugae_oblique", F, "m/m", "[0, 1]", "std of the rugae's sideways drift"),
    _k("stomach.rugae_fundus_gain", F, "fraction", "[0, 1]", "rugae strength in the fundus relative to the antrum"),
    _k("stomach.rugae_lesser_gain", F, "fraction", "[0, 1]", "strength at the lesser curvature relative to the "
       "greater"),
    _k("stomach.ring_spacing_m", F, "m", "[0.0001, 0.02]", "mesh ring spacing along the wall"),
    _k("stomach.segments_around", INT, "", "[8, 2048]", "mesh vertices around each ring"),
    _k("stomach.texture_tile_m", F, "m", "[0.01, 5]", "length of wall per texture repeat"),
    # -- ex-vivo bench (synth/organs/scaffold) ------------------------------------------------
    _k("ex_vivo.shape", S, "", None, "channel shape: auto (L or Z; O for the stomach), L, Z or O bowl",
       choices=_shapes),
    _k("ex_vivo.block_m", F3, "m", "[0.05, 1]", "foam block size x, y, z"),
    _k("ex_vivo.margin_m", F, "m", "[0, 0.1]", "least foam between the tissue and the block's sides"),
    _k("ex_vivo.layout_jitter_m", F, "m", "[0, 0.05]", "extra random inset of each channel end and run"),
    _k("ex_vivo.colon_radius_m", F2, "m", "[0.005, 0.1]", "channel radius range (colon; stomach in L/Z)",
       ordered=True),
    _k("ex_vivo.small_intestine_radius_m", F2, "m", "[0.005, 0.1]", "channel radius range (small intestine)",
       ordered=True),
    _k("ex_vivo.bowl_radius_m", F2, "m", "[0.01, 0.2]", "O bowl radius range", ordered=True),
    _k("ex_vivo.bend_radius_m", F2, "m", "[0.01, 0.3]", "channel axis bend radius range (L, Z)", ordered=True),
    _k("ex_vivo.min_bend_ratio", F, "factor", "[1, 5]", "bend radius at least this x the tissue's half-width"),
    _k("ex_vivo.rim_fillet_m", F, "m", "[0, 0.02]", "radius of the rounded foam edge at the channel's rim"),
    _k("ex_vivo.overlap_m", F2, "m", "[0.001, 0.05]", "tissue lap onto the foam top beyond the rim (range; "
       "at least 3 x foam_cell_m)", ordered=True),
    _k("ex_vivo.tissue_thickness_m", F, "m", "[0, 0.01]", "tissue thickness over the foam"),
    _k("ex_vivo.tissue_edge_thickness_m", F, "m", "[0, 0.01]", "tissue thickness at its cut edge"),
    _k("ex_vivo.path_depth", F2, "fraction", "[0, 0.9]", "camera path below the top plane, fraction of R (L, Z)",
       ordered=True),
    _k("ex_vivo.bowl_path_radius", F2, "fraction", "[0.1, 0.95]", "horizontal radius of the camera circle / R (O)",
       ordered=True),
    _k("ex_vivo.bowl_path_depth", F2, "fraction", "[0, 0.9]", "camera circle below the top plane / R (O)",
       ordered=True),
    _k("ex_vivo.bowl_arc_deg", F2, "deg", "[30, 360]", "arc length of the camera path in the bowl (O)",
       ordered=True),
    _k("ex_vivo.colon_fold_spacing_m", F2, "m", "[0.002, 0.2]", "colon: spacing of the transverse folds",
       ordered=True),
    _k("ex_vivo.colon_fold_height_m", F2, "m", "[0, 0.02]", "colon: fold height range", ordered=True),
    _k("ex_vivo.colon_fold_width_m", F, "m", "[0.0002, 0.02]", "colon: fold width (Gaussian sigma)"),
    _k("ex_vivo.colon_fold_span", F2, "fraction", "[0.05, 1]", "colon: fold span, fraction of the wall's width",
       ordered=True),
    _k("ex_vivo.small_intestine_fold_spacing_m", F2, "m", "[0.001, 0.1]", "small intestine: circular fold spacing",
       ordered=True),
    _k("ex_vivo.small_intestine_fold_height_m", F2, "m", "[0, 0.02]", "small intestine: fold height range",
       ordered=True),
    _k("ex_vivo.small_intestine_fold_width_m", F, "m", "[0.0002, 0.02]", "small intestine: fold width (sigma)"),
    _k("ex_vivo.small_intestine_fold_span", F2, "fraction", "[0.05, 1]", "small intestine: fold span",
       ordered=True),
    _k("ex_vivo.fold_bow_m", F, "m", "[0, 0.05]", "largest along-path bow of a fold across its span"),
    _k("ex_vivo.rugae_spacing_m", F2, "m", "[0.002, 0.1]", "stomach rugae: ridge spacing range", ordered=True),
    _k("ex_vivo.rugae_height_m", F2, "m", "[0, 0.02]", "stomach rugae: height range", ordered=True),
    _k("ex_vivo.rugae_width_m", F, "m", "[0.0002, 0.02]", "stomach rugae: ridge width (sigma)"),
    _k("ex_vivo.rugae_wave_m", F, "m", "[0, 0.05]", "stomach rugae: sideways waviness amplitude"),
    _k("ex_vivo.rugae_wavelength_m", F2, "m", "[0.005, 0.5]", "stomach rugae: waviness wavelength range",
       ordered=True),
    _k("ex_vivo.rugae_segment_m", F, "m", "[0.005, 0.5]", "stomach rugae: typical length of a continuous ruga"),
    _k("ex_vivo.wrinkle_spacing_m", F2, "m", "[0.001, 0.05]", "longitudinal wrinkles: spacing range",
       ordered=True),
    _k("ex_vivo.wrinkle_height_m", F, "m", "[0, 0.005]", "longitudinal wrinkles: height"),
    _k("ex_vivo.bump_height_m", F, "m", "[0, 0.01]", "low-frequency bumps: largest height"),
    _k("ex_vivo.bump_wavelength_m", F2, "m", "[0.002, 0.5]", "low-frequency bumps: wavelength range", ordered=True),
    _k("ex_vivo.crumple_height_m", F, "m", "[0, 0.005]", "crumpled micro-folds of the opened organ: crest height"),
    _k("ex_vivo.crumple_wavelength_m", F2, "m", "[0.001, 0.1]", "their noise wavelengths (crests ~1/4 apart)",
       ordered=True),
    _k("ex_vivo.crumple_sharpness", F, "", "[0.5, 8]", "crest sharpness (exponent of the ridged noise)"),
    _k("ex_vivo.ring_spacing_m", F, "m", "[0.0001, 0.02]", "mesh spacing along the path (O: between meridians)"),
    _k("ex_vivo.segments_across", INT, "", "[4, 2048]", "L/Z: tissue segments from one lap edge to the other"),
    _k("ex_vivo.bowl_segments", INT, "", "[4, 2048]", "O: tissue segments along a meridian"),
    _k("ex_vivo.texture_tile_m", F2, "m", "[0.01, 5]", "tissue surface per texture repeat along u, v"),
    _k("ex_vivo.channel_extension_m", F, "m", "[0, 0.1]", "bare foam channel beyond each tissue end (L, Z)"),
    _k("ex_vivo.foam_cell_m", F, "m", "[0.0002, 0.015]", "foam heightfield grid spacing (at most overlap_m[0] / 3)"),
    _k("ex_vivo.foam_drop_m", F, "m", "[0, 0.02]", "foam under the tissue lap sinks this far below the top"),
    _k("ex_vivo.foam_tile_m", F, "m", "[0.005, 1]", "foam surface per foam-texture repeat"),
    _k("ex_vivo.foam_sides", B, "", None, "add the block's four vertical side faces"),
    # -- polyps (synth/organs/polyps.py) ------------------------------------------------------
    _k("polyps.count", INT, "", f"[0, {MAX_POLYPS}]", "number of polyps (writes Masks/)"),
    _k("polyps.pedunculated_fraction", F, "fraction", "[0, 1]", "share of stalked polyps"),
    _k("polyps.diameter_mm", F2, "mm", "[0.5, 50]", "sessile base / pedunculated head diameter range", ordered=True),
    _k("polyps.height_ratio", F2, "fraction", "[0.05, 2]", "sessile protrusion / base diameter range", ordered=True),
    _k("polyps.stalk_length_mm", F2, "mm", "[0.5, 50]", "stalk length range", ordered=True),
    _k("polyps.stalk_diameter_mm", F2, "mm", "[0.5, 20]", "stalk diameter range", ordered=True),
    _k("polyps.max_tilt_deg", F, "deg", "[0, 90]", "largest tilt of a stalk from the wall normal"),
    _k("polyps.lobulation", F, "fraction", "[0, 0.3]", "relative radial bumpiness of the surface"),
    _k("polyps.end_margin_m", F, "m", "[0, 1.5]", "no polyps this close to either end of the organ"),
    _k("polyps.max_protrusion_fraction", F, "fraction", "[0, 0.9]", "largest protrusion, fraction of the lumen "
       "radius"),
    _k("polyps.tint", F3, "factor", COLOR, "albedo factor of the polyp surface (R, G, B)"),
    # -- texture (synth/texture/mucosa.py) ----------------------------------------------------
    _k("texture.height_px", INT, "px", f"[16, {MAX_TEXTURE_PX}]", "mucosa texture rows (around the organ)"),
    _k("texture.width_px", INT, "px", f"[16, {MAX_TEXTURE_PX}]", "mucosa texture columns (along the organ)"),
    _k("texture.base_color", F3, "", COLOR, "mucosa base albedo, sRGB"),
    _k("texture.dark_color", F3, "", COLOR, "darker mucosa albedo, sRGB"),
    _k("texture.pale_color", F3, "", COLOR, "paler mucosa albedo, sRGB"),
    _k("texture.color_variation", F, "factor", "[0, 2]", "strength of the low-frequency colour variation"),
    _k("texture.vessel_color", F3, "", COLOR, "superficial vessel albedo, sRGB"),
    _k("texture.deep_vessel_color", F3, "", COLOR, "deep vessel albedo, sRGB"),
    _k("texture.vessel_density", F, "factor", "[0, 5]", "vessel trees per 60000 texels"),
    _k("texture.vessel_width_px", F, "px", "[0.5, 50]", "width of a vessel tree's root"),
    _k("texture.vessel_opacity", F, "fraction", "[0, 1]", "opacity of the superficial vessels"),
    _k("texture.bump_height_m", F, "m", "[0, 0.001]", "height of the mucosal micro-relief (bump map)"),
    _k("texture.texel_size_m", F, "m", "[1e-05, 0.005]", "wall size of one texel (family relief sizes)"),
    _k("texture.roughness", F, "fraction", "[0, 1]", "surface roughness of the shading model"),
    _k("texture.specular", F, "factor", "[0, 4]", "specular strength (wet mucosa)"),
    _k("texture.translucency", F, "fraction", "[0, 1)", "wrap-lighting share of the diffuse term (0: Lambert)"),
    # -- sparkle (synth/texture/sparkle.py): the wet film's droplet glints ------------------------
    _k("sparkle.enabled", B, "", None, "droplets of a mucus film that mirror the LEDs (glints)"),
    _k("sparkle.density_per_cm2", F, "1/cm^2", "(0, 400]", "droplets per cm^2 of wall (at most what radius_mm packs)"),
    _k("sparkle.radius_mm", F, "mm", "[0.02, 5]", "largest droplet radius (radii are U[0.5, 1] x this)"),
    _k("sparkle.contact_angle_deg", F, "deg", "(0, 90]", "contact angle of the droplet caps"),
    _k("sparkle.roughness", F, "fraction", "(0, 1]", "GGX roughness of the film (perceptual)"),
    _k("sparkle.gain", F, "factor", "(0, 1000]", "the caps' specular over the wall's (calibrated, docs/look.md)"),
    _k("sparkle.seed", INT, "", f"[0, {MAX_SEED}]", "offset of the droplet hash (the sequence seed is added)"),
    # -- lighting (synth/render/lighting.py) --------------------------------------------------
    _k("lighting.ring_radius_m", F, "m", "[0, 0.02]", "radius of the LED ring around the lens"),
    _k("lighting.intensity", F, "", "(0, 100]", "total LED intensity (at 1 cm; 0 gives black frames)"),
    _k("lighting.exponent", F, "", "[0, 20]", "LED lobe cos^exponent"),
    _k("lighting.cone_half_angle_deg", F, "deg", "(0, 90]", "LED cone half angle (a spot light's is at most 90)"),
    _k("lighting.cone_softness_deg", F, "deg", "[0, 90]", "angular width of the cone's soft edge"),
    _k("lighting.ambient", F, "", "[0, 1]", "ambient light (linear)"),
    _k("lighting.exposure", F, "factor", "(0, 100]", "sensor exposure scale"),
    _k("lighting.black_level", F, "", "[0, 0.5]", "sensor black level subtracted (linear)"),
    _k("lighting.color", F3, "", COLOR, "LED colour (linear R, G, B)"),
    # -- light control (synth/light_control.py) -----------------------------------------------
    _k("light_control.enabled", B, "", None, "scale the LED drive per frame from earlier frames' brightness"),
    _k("light_control.kind", S, "", None, "alc (capsule LED drive) or auto-exposure (endoscope)",
       choices=_light_kinds),
    _k("light_control.target", F, "fraction", "(0, 1)", "mean linear luminance the loop aims for"),
    _k("light_control.loop_gain", F, "", "(0, 2)", "fraction of the log error corrected per frame"),
    _k("light_control.lag_frames", INT, "", "[1, 100]", "frames between a measurement and the gain it sets"),
    _k("light_control.min_gain", F, "factor", "(0, 1]", "lowest LED drive relative to lighting.intensity"),
    _k("light_control.max_gain", F, "factor", "[1, 10000)", "highest LED drive relative to lighting.intensity"),
    _k("light_control.probe_scale", INT, "", "[1, 32]", "brightness estimate at 1/probe_scale of the render size"),
    _k("light_control.probe_cell_m", F, "m", "[0, 0.02]", "the estimate's organ mesh decimated to this cell (0: "
       "full mesh)"),
    *MOTION_KEYS,  # trajectory.* and frame_rate.* (synth.config_schema_motion)
    # -- render sizing (synth/geometry/render_plan.py) ----------------------------------------
    _k("render.oversample", F, "factor", "[0.25, 4]", "render size relative to the camera's (4: 16x the pixels)"),
    _k("render.density_quantile", F, "fraction", "[0.01, 1]", "quantile of the distortion's pixel density matched"),
    _k("render.znear_m", F, "m", "[1e-05, 0.05]", "near clip plane (below zfar_m)"),
    _k("render.zfar_m", F, "m", "[0.05, 100]", "far clip plane"),
    _k("render.chunk_length_m", F, "m", "[0.01, 1]", "length of the culled organ pieces (speed only)"),
    _k("render.effects_backend", S, "", None, "where effects 1-9 run: gl (passes on the render context), numpy "
       "(the reference chain), auto (gl on a GPU, numpy on a software rasteriser)", choices=_effects_backends),
    # -- output -------------------------------------------------------------------------------
    _k("output.depth_png_unit_m", F, "m", "[1e-06, 0.0001]", "depth PNG unit (65535 units must reach the deepest "
       "view)"),
    _k("output.write_exr", B, "", None, "write float32 depth EXR files"),
    _k("output.write_normals", B, "", None, "write 16-bit normal PNGs"),
    _k("output.write_flow", B, "", None, "write KITTI 16-bit optical flow PNGs"),
    _k("output.write_scene_flow", B, "", None, "write float32 scene-flow EXRs (3D surface motion, frame i -> i + 1)"),
    # -- lens and sensor effects (synth/effects) ----------------------------------------------
    _k("effects.vignetting.enabled", B, "", None, "radial brightness falloff"),
    _k("effects.vignetting.corner_factor", F, "fraction", "[0.05, 1]", "brightness at the reference radius (cos^4)"),
    _k("effects.vignetting.profile", FN, "", "[-10, 10]", "calibrated even polynomial c1..cn in rho^2 (empty: "
       "cos^4)", length="[0, 8]"),
    _k("effects.vignetting.radius_px", F, "px", "[0, 4096]", "normalising radius of the profile (0: the frame's)"),
    _k("effects.defocus.enabled", B, "", None, "depth-dependent thin-lens blur"),
    _k("effects.defocus.coc_at_limits_px", F, "px", "[0.1, 20]", "circle of confusion at the depth-of-field limits"),
    _k("effects.defocus.max_sigma_px", F, "px", "[0.1, 50]", "largest blur (Gaussian std)"),
    _k("effects.defocus.layers", INT, "", "[2, 32]", "blur levels blended"),
    _k("effects.motion_blur.enabled", B, "", None, "blur along the image motion of the pose change"),
    _k("effects.motion_blur.exposure_fraction", F, "fraction", "[0, 1]", "shutter time / frame interval"),
    _k("effects.motion_blur.samples", INT, "", "[2, 128]", "samples along each streak"),
    _k("effects.motion_blur.max_length_px", F, "px", "[1, 500]", "streaks clipped to this length"),
    _k("effects.chromatic_aberration.enabled", B, "", None, "lateral chromatic aberration"),
    _k("effects.chromatic_aberration.k", F, "", "[-0.03, 0.03]", "R (+k) and B (-k) magnification versus G "
       "(x randomize.effect_strength stays below 0.1)"),
    _k("effects.sensor_blur.enabled", B, "", None, "constant Gaussian PSF"),
    _k("effects.sensor_blur.sigma_px", F, "px", "[0, 20]", "PSF std"),
    _k("effects.noise.enabled", B, "", None, "shot and read noise"),
    _k("effects.noise.gain", F, "", "[0, 0.05]", "linear units per electron (shot noise)"),
    _k("effects.noise.read_std", F, "", "[0, 0.2]", "read noise std (linear)"),
    _k("effects.exposure.enabled", B, "", None, "auto-exposure and LED flicker"),
    _k("effects.exposure.ae_strength", F, "fraction", "[0, 1]", "0: no correction, 1: reaches the target"),
    _k("effects.exposure.target_mean", F, "fraction", "(0, 1)", "linear luminance the AE aims for"),
    _k("effects.exposure.min_gain", F, "factor", "(0, 1]", "lowest AE gain"),
    _k("effects.exposure.max_gain", F, "factor", "[1, 100]", "highest AE gain"),
    _k("effects.exposure.flicker_amplitude", F, "fraction", "[0, 0.3]", "peak relative LED flicker (x "
       "randomize.effect_strength stays below 1)"),
    _k("effects.exposure.flicker_frequencies_hz", F3, "Hz", "[0, 100]", "the flicker's three frequencies"),
    _k("effects.exposure.flicker_jitter", F, "fraction", "[0, 0.3]", "std of the per-frame brightness change"),
    _k("effects.specular.enabled", B, "", None, "saturated highlights bloom to white"),
    _k("effects.specular.threshold", F, "fraction", "(0, 1]", "linear level where saturation starts"),
    _k("effects.specular.softness", F, "fraction", "[0.001, 1]", "range over which a highlight turns white"),
    _k("effects.specular.halo_sigma_px", F, "px", "[0, 50]", "halo Gaussian std"),
    _k("effects.specular.halo_strength", F, "factor", "[0, 5]", "halo gain"),
    _k("effects.color_response.enabled", B, "", None, "the device's white balance, saturation and response curve"),
    _k("effects.color_response.white_balance", F3, "factor", "[0.1, 10]", "linear gains R, G, B"),
    _k("effects.color_response.saturation", F, "factor", "[0, 4]", "chroma scale about the luminance"),
    _k("effects.color_response.gamma", F3, "", "[0.2, 10]", "per-channel encoding exponent R, G, B"),
    _k("effects.color_response.black_point", F, "fraction", "[0, 0.5]", "encoded level mapped to black"),
    _k("effects.color_response.white_clip", F, "fraction", "[0, 1)", "sensor saturation level (0: off)"),
    _k("effects.compression.enabled", B, "", None, "JPEG round trip"),
    _k("effects.compression.quality", INT, "", "[1, 100]", "JPEG quality"),
    *ARTEFACT_KEYS,  # artefacts.* (synth.config_schema_artefacts)
    # -- domain randomization (synth/randomize.py) --------------------------------------------
    _k("randomize.enabled", B, "", None, "per-sequence variation drawn from the seed"),
    _k("randomize.domains", SN, "", None, "domains to draw each sequence's from (empty: keep domain)",
       choices=_domains, length="[0, 16]"),
    _k("randomize.texture_families", SN, "", None, "texture families to draw from (empty: the organ's)",
       choices=_families, length="[0, 16]"),
    _k("randomize.artefacts", SN, "", None, "artefacts each sequence may draw (each on with artefact_probability)",
       choices=_artefacts, length="[0, 16]"),
    _k("randomize.artefact_probability", F, "fraction", "[0, 1]", "chance that each of those is on in a sequence"),
    _k("randomize.color_jitter", F, "", "[0, 1]", "log-normal std of the texture colours' factors"),
    _k("randomize.vessel_density_scale", F2, "factor", "[0, 3]", "range of the vessel density multiplier",
       ordered=True),
    _k("randomize.bump_scale", F2, "factor", "[0, 3]", "range of the bump height multiplier", ordered=True),
    _k("randomize.roughness_scale", F2, "factor", "[0, 3]", "range of the roughness multiplier", ordered=True),
    _k("randomize.led_intensity_scale", F2, "factor", "[0.05, 10]", "range of the LED intensity multiplier",
       ordered=True),
    _k("randomize.exposure_scale", F2, "factor", "[0.05, 10]", "range of the exposure multiplier", ordered=True),
    _k("randomize.led_counts", IN, "", "[1, 16]", "LED counts to draw from (empty: the preset's)",
       length="[0, 16]"),
    _k("randomize.intrinsics_jitter", F, "fraction", "[0, 0.2]", "relative std of the focal lengths"),
    _k("randomize.principal_point_jitter_px", F, "px", "[0, 50]", "std of the principal point shift"),
    _k("randomize.effect_strength", F2, "factor", "[0.05, 3]", "range of the effects' strength multiplier",
       ordered=True),
)

SCHEMA: dict[str, Key] = {k.name: k for k in _TABLE}
if len(SCHEMA) != len(_TABLE):
    raise RuntimeError("synth.config_schema: a key is listed twice")


def validate(dotted: str, value: Any) -> Any:
    """`value` of config key `dotted`, coerced and checked (ConfigError, one line)."""
    return SCHEMA[dotted].validate(value)
