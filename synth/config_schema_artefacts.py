"""The schema's entries for the clinical artefacts: `artefacts.*` (synth.artefacts: bubbles,
turbid fluid, residue, lens fouling). Part of synth.config_schema's table."""

from __future__ import annotations

from synth.config_keys import Key, _k

F, INT, B = float, int, bool
F2, F3 = tuple[float, float], tuple[float, float, float]
I2 = tuple[int, int]
COLOR = "[0, 1]"  # linear colour channels and albedos


ARTEFACT_KEYS: tuple[Key, ...] = (
    # -- artefacts (synth/artefacts/): clinical artefacts, with their class map ------------------
    _k("artefacts.bubbles.enabled", B, "", None, "clusters of gas bubbles on and above the wall (geometry, class 1)"),
    _k("artefacts.bubbles.clusters_per_cm2", F, "1/cm^2", "[0, 10]", "clusters per cm^2 of wall (Poisson mean)"),
    _k("artefacts.bubbles.per_cluster", I2, "", "[1, 200]", "bubbles per cluster, low and high",
       ordered=True),
    _k("artefacts.bubbles.radius_m", F2, "m", "[0.00005, 0.01]", "bubble radius range (log-uniform)", ordered=True),
    _k("artefacts.bubbles.spread_m", F, "m", "[0, 0.05]", "sd of a cluster's bubbles along the wall"),
    _k("artefacts.bubbles.embed", F, "fraction", "[0, 0.5]", "share of a wall bubble's diameter below the wall"),
    _k("artefacts.bubbles.floating_fraction", F, "fraction", "[0, 1]", "share of clusters floating above the wall"),
    _k("artefacts.bubbles.float_height_m", F2, "m", "[0, 0.02]", "height of a floating cluster above the wall",
       ordered=True),
    _k("artefacts.bubbles.clearance_m", F, "m", "[0, 0.05]", "no bubble nearer the camera path than this + radius"),
    _k("artefacts.bubbles.end_margin_m", F, "m", "[0, 1]", "no cluster this close to the organ's ends"),
    _k("artefacts.bubbles.roughness", F, "", "[0.01, 1]", "GGX roughness of the film's highlight"),
    _k("artefacts.bubbles.rim", F, "factor", "[0, 10]", "brightness of the rim's reflection of the wall"),
    _k("artefacts.bubbles.magnification", F, "factor", "[0, 2]", "footprint of the wall seen through a bubble, "
       "of its radius"),
    _k("artefacts.fluid.enabled", B, "", None, "pools of turbid fluid in the lumen (a medium in the shader, class 2)"),
    _k("artefacts.fluid.pools_per_m", F, "1/m", "[0, 200]", "pools per metre of centerline (Poisson mean, at most "
       "16)"),
    _k("artefacts.fluid.length_m", F2, "m", "[0.001, 1]", "pool length range along the centerline", ordered=True),
    _k("artefacts.fluid.level", F2, "fraction", "[-2, 2]", "pool surface above the centerline, of the wall radius",
       ordered=True),
    _k("artefacts.fluid.extinction_per_m", F3, "1/m", "[0, 100000]", "extinction coefficient R, G, B"),
    _k("artefacts.fluid.albedo", F3, "", COLOR, "single-scattering colour (linear R, G, B)"),
    _k("artefacts.fluid.scatter_gain", F, "factor", "[0, 10]", "share of the LED light scattered back"),
    _k("artefacts.fluid.up", F3, "", "[-1, 1]", "world up (gravity is -up); in vivo +y, ex vivo +z"),
    _k("artefacts.fluid.mask_min_path_m", F, "m", "[0, 1]", "path through fluid from which a pixel is class 2"),
    _k("artefacts.fluid.end_margin_m", F, "m", "[0, 1]", "no pool this close to the organ's ends"),
    _k("artefacts.fluid.lateral", F, "factor", "[0.1, 10]", "pool half width across the centerline, of the wall "
       "radius"),
    _k("artefacts.residue.enabled", B, "", None, "flakes and particles of residue on the wall (geometry, class 3)"),
    _k("artefacts.residue.clusters_per_cm2", F, "1/cm^2", "[0, 10]", "clusters per cm^2 of wall (Poisson mean)"),
    _k("artefacts.residue.per_cluster", I2, "", "[1, 500]", "flakes per cluster, low and high",
       ordered=True),
    _k("artefacts.residue.size_m", F2, "m", "[0.00005, 0.01]", "flake half length range (log-uniform)",
       ordered=True),
    _k("artefacts.residue.spread_m", F, "m", "[0, 0.05]", "sd of a cluster's flakes along the wall"),
    _k("artefacts.residue.flatness", F2, "fraction", "[0.01, 1]", "thickness of a flake, of its half length",
       ordered=True),
    _k("artefacts.residue.jitter", F, "fraction", "[0, 0.9]", "irregularity of a flake's outline"),
    _k("artefacts.residue.embed", F, "fraction", "[0, 0.5]", "share of a flake's thickness below the wall"),
    _k("artefacts.residue.roughness", F, "", "[0.01, 1]", "GGX roughness of the dry flakes"),
    _k("artefacts.residue.clearance_m", F, "m", "[0, 0.05]", "no flake nearer the camera path than this + size"),
    _k("artefacts.residue.end_margin_m", F, "m", "[0, 1]", "no cluster this close to the organ's ends"),
    _k("artefacts.residue.color", F3, "", COLOR, "mean albedo of the flakes (linear R, G, B)"),
    _k("artefacts.residue.color_jitter", F, "", "[0, 2]", "log spread of the four shades about it"),
    _k("artefacts.mucus.enabled", B, "", None, "strands of mucus arching between points of the wall (geometry, "
       "class 4)"),
    _k("artefacts.mucus.strands_per_cm2", F, "1/cm^2", "[0, 10]", "strands per cm^2 of wall (Poisson mean)"),
    _k("artefacts.mucus.span_m", F2, "m", "[0.0005, 0.1]", "distance between a strand's two ends", ordered=True),
    _k("artefacts.mucus.radius_m", F2, "m", "[0.00001, 0.005]", "strand radius at its ends (log-uniform)",
       ordered=True),
    _k("artefacts.mucus.lift_m", F2, "m", "[0, 0.05]", "height of the strand's arch above the wall", ordered=True),
    _k("artefacts.mucus.color", F3, "", COLOR, "albedo of the strands (linear R, G, B)"),
    _k("artefacts.mucus.roughness", F, "", "[0.01, 1]", "GGX roughness of the wet strands"),
    _k("artefacts.mucus.clearance_m", F, "m", "[0, 0.05]", "no strand nearer the camera path than this + radius"),
    _k("artefacts.mucus.end_margin_m", F, "m", "[0, 1]", "no strand this close to the organ's ends"),
    _k("artefacts.lens_fouling.enabled", B, "", None, "smears and droplets on the dome (image space, class 5)"),
    _k("artefacts.lens_fouling.count", INT, "", "[1, 20]", "deposits on the dome"),
    _k("artefacts.lens_fouling.radius_frac", F2, "fraction", "[0.01, 1]", "deposit radius range, of the image "
       "circle's radius", ordered=True),
    _k("artefacts.lens_fouling.edge_frac", F, "fraction", "[0.01, 2]", "soft edge width, of a deposit's radius"),
    _k("artefacts.lens_fouling.blur_px", F, "px", "[0, 30]", "Gaussian std of the blur through a deposit"),
    _k("artefacts.lens_fouling.transmission", F, "fraction", "[0.05, 1]", "light through a deposit"),
    _k("artefacts.lens_fouling.haze", F, "", "[0, 1]", "scattered LED light a deposit adds (linear)"),
    _k("artefacts.lens_fouling.tint", F3, "", COLOR, "colour of that light (linear R, G, B)"),
)
