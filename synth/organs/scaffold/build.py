"""Building the ex-vivo scene: the tissue lining an L/Z channel or an O bowl, and the foam."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from synth.errors import ConfigError
from synth.organs.polyps import SurfaceMesh, merge_surfaces
from synth.organs.registry import organ_spec
from synth.organs.scaffold.layout import camera_path, channel_layout
from synth.organs.scaffold.params import SHAPES, Scaffold, ScaffoldParams
from synth.organs.scaffold.profile import Profile, draw_uniform, smoothstep, unit
from synth.organs.scaffold.relief import ReliefGrid, tissue_relief
from synth.organs.scaffold.surfaces import (
    block_sides,
    channel_extension,
    end_wall,
    foam_grid,
    frame_tangents,
    free_distance,
    grid_faces,
    grid_normals,
    orient_faces,
)
from synth.organs.tube import OrganMesh


def _lap_terms(c_abs: np.ndarray, prof: Profile, lap: float, params: ScaffoldParams
               ) -> tuple[np.ndarray, np.ndarray]:
    """Tissue thickness (m) and relief gain in [0, 1] by |c| (arc length from the bottom):
    full on the wall; over the fillet and the lap the relief fades out and the thickness
    thins to the edge thickness at the cut edge."""
    t = params.tissue_thickness_m + (params.tissue_edge_thickness_m - params.tissue_thickness_m) * smoothstep(
        (c_abs - prof.c_rim) / lap)
    gain = 1.0 - smoothstep((c_abs - prof.c1) / (prof.c_rim - prof.c1 + lap))
    return t, gain


def _channel(organ: str, shape: str, params: ScaffoldParams, rng: np.random.Generator) -> Scaffold:
    top = params.block_m[2]
    radius_range = getattr(params, organ_spec(organ).bench.channel_radius)
    R = draw_uniform(rng, radius_range, "channel radius")
    lap = draw_uniform(rng, params.overlap_m, "overlap_m")
    depth = draw_uniform(rng, params.path_depth, "path_depth") * R
    prof = Profile(R, params.rim_fillet_m)
    half_width = prof.y_rim + lap
    s, axis_xy, tan_xy = channel_layout(shape, half_width, params, rng)
    n_rings = len(s)
    zeros = np.zeros((n_rings, 1))
    axis = np.concatenate([axis_xy, np.full((n_rings, 1), top)], axis=1)
    tangent = np.concatenate([tan_xy, zeros], axis=1)
    path = camera_path(s, axis - np.array([0.0, 0.0, depth]), tangent)
    lateral = path.binormal  # horizontal, perpendicular to the path
    up = np.array([0.0, 0.0, 1.0])

    m = params.segments_across
    c_max = prof.c_rim + lap
    c = np.linspace(-c_max, c_max, m + 1)
    y, z, ny, nz = prof(np.abs(c))
    sign = np.sign(c)
    y, ny = sign * y, sign * ny
    base = axis[:, None, :] + y[None, :, None] * lateral[:, None, :] + z[None, :, None] * up
    n_base = ny[None, :, None] * lateral[:, None, :] + nz[None, :, None] * up
    thick, gain = _lap_terms(np.abs(c), prof, lap, params)
    along = np.broadcast_to(s[:, None], (n_rings, m + 1))
    across = np.broadcast_to(c[None, :], (n_rings, m + 1))
    relief = tissue_relief(organ, params, rng, ReliefGrid(along, across, (-prof.c1, prof.c1), float(s[-1]),
                                                          (along, across), (along, across)))
    grid = base + (thick[None, :] + gain[None, :] * relief)[..., None] * n_base

    normals = grid_normals(grid, n_base)
    tangents = frame_tangents(normals, np.gradient(grid, axis=0), np.gradient(grid, axis=1))
    tile_u, tile_v = params.texture_tile_m
    uv = np.stack([along / tile_u, across / tile_v], axis=-1)
    verts = grid.reshape(-1, 3)
    norms = normals.reshape(-1, 3)
    faces = orient_faces(grid_faces(n_rings, m + 1), verts, norms)
    mesh = OrganMesh(
        vertices=verts.astype(np.float32), normals=norms.astype(np.float32),
        tangents=tangents.reshape(-1, 4).astype(np.float32), uv=uv.reshape(-1, 2).astype(np.float32),
        faces=faces.astype(np.int32), ring=np.repeat(np.arange(n_rings), m + 1).astype(np.int32), centerline=path,
    )

    # Foam: cut out under the tissue from just beyond the fillet (so that every foam face
    # crossing the boundary lies under the flat lap) along the channel and its bare
    # extensions, whose own rim strips cover the cut's edge there.
    cell = params.foam_cell_m
    inner = prof.y_rim + 1.5 * cell
    ext = params.channel_extension_m
    tree = cKDTree(axis_xy)

    def inside(xy: np.ndarray) -> np.ndarray:
        _, i = tree.query(xy)
        rel = xy - axis_xy[i]
        s_proj = s[i] + np.sum(rel * tan_xy[i], axis=1)
        lat = np.abs(np.sum(rel * lateral[i, :2], axis=1))
        return (lat < inner) & (s_proj >= -ext) & (s_proj <= s[-1] + ext)

    rim_width = inner - prof.y_rim + 1.5 * cell
    parts = [foam_grid(params, top, inside)]
    for origin, out, side in ((axis[0], -tangent[0], lateral[0]), (axis[-1], tangent[-1], lateral[-1])):
        parts.append(channel_extension(origin, out, side, prof, rim_width, params))
        parts.append(end_wall(origin + ext * out, side, -out, prof, params))
    if params.foam_sides:
        parts.append(block_sides(params))
    return _finish(mesh, m, merge_surfaces(parts), shape, R, top)


def _bowl(organ: str, params: ScaffoldParams, rng: np.random.Generator) -> Scaffold:
    top = params.block_m[2]
    R = draw_uniform(rng, params.bowl_radius_m, "bowl_radius_m")
    lap = draw_uniform(rng, params.overlap_m, "overlap_m")
    prof = Profile(R, params.rim_fillet_m)
    half_width = prof.y_rim + lap
    room = np.array(params.block_m[:2]) * 0.5 - params.margin_m - half_width
    if np.any(room < 0) or R + params.margin_m > top:
        raise ConfigError("ex_vivo: the block is too small for a bowl of this radius")
    centre_xy = rng.uniform(-1.0, 1.0, 2) * np.minimum(room, params.layout_jitter_m)
    centre = np.array([centre_xy[0], centre_xy[1], top])
    r_path = draw_uniform(rng, params.bowl_path_radius, "bowl_path_radius") * R
    depth = draw_uniform(rng, params.bowl_path_depth, "bowl_path_depth") * R
    arc = math.radians(draw_uniform(rng, params.bowl_arc_deg, "bowl_arc_deg"))
    psi0 = rng.uniform(0.0, 2.0 * np.pi)

    n_mer = max(int(math.ceil(2.0 * np.pi * half_width / params.ring_spacing_m)), 8)
    d_psi = 2.0 * np.pi / n_mer
    n_rings = min(int(round(arc / d_psi)) + 1, n_mer)
    psi = psi0 + d_psi * np.arange(n_mer)
    k = np.arange(n_rings)
    s = r_path * d_psi * k
    radial_p = np.stack([np.cos(psi[:n_rings]), np.sin(psi[:n_rings]), np.zeros(n_rings)], axis=1)
    circum_p = np.stack([-np.sin(psi[:n_rings]), np.cos(psi[:n_rings]), np.zeros(n_rings)], axis=1)
    path = camera_path(s, centre + r_path * radial_p - np.array([0.0, 0.0, depth]), circum_p)

    m = params.bowl_segments
    c = np.linspace(0.0, prof.c_rim + lap, m + 1)
    y, z, ny, nz = prof(c)
    radial = np.stack([np.cos(psi), np.sin(psi), np.zeros(n_mer)], axis=1)[:, None, :]
    circum = np.stack([-np.sin(psi), np.cos(psi), np.zeros(n_mer)], axis=1)[:, None, :]
    up = np.array([0.0, 0.0, 1.0])
    base = centre + y[None, :, None] * radial + z[None, :, None] * up
    n_base = ny[None, :, None] * radial + nz[None, :, None] * up
    meridian = nz[None, :, None] * radial - ny[None, :, None] * up  # d(base)/dc, unit
    thick, gain = _lap_terms(c, prof, lap, params)
    # Surface coordinates: unrolled plane (azimuthal equidistant about the pole), and for
    # folds: arc along the path's circle (seam in the middle of the arc's gap) and c.
    cos_p, sin_p = np.cos(psi)[:, None], np.sin(psi)[:, None]
    x_u, y_u = c[None, :] * cos_p, c[None, :] * sin_p
    loop = r_path * 2.0 * np.pi
    k_mid = 0.5 * (n_rings + n_mer)
    along = np.repeat((r_path * d_psi * ((np.arange(n_mer) - k_mid) % n_mer))[:, None], m + 1, axis=1)
    across = np.broadcast_to(c[None, :], (n_mer, m + 1))
    # Folds are laid along the loop: fade them out at its seam and toward the pole, where the
    # meridians meet (the relief there must not depend on the meridian).
    seam = np.minimum(along, loop - along)
    fold_gain = smoothstep(seam / 0.01) * smoothstep(across / 0.015)
    relief = tissue_relief(organ, params, rng, ReliefGrid(along, across, (0.0, prof.c1), loop, (x_u, y_u), (x_u, y_u),
                                                          fold_gain))
    grid = base + (thick[None, :] + gain[None, :] * relief)[..., None] * n_base

    normals = grid_normals(grid, n_base, wrap_i=True)
    pole = unit(normals[:, 1].mean(axis=0))
    normals[:, 0] = pole
    horiz = np.where(c > 1e-12, y / np.maximum(c, 1e-12), 1.0)[None, :, None]
    du = cos_p[..., None] * meridian - sin_p[..., None] * horiz * circum
    dv = sin_p[..., None] * meridian + cos_p[..., None] * horiz * circum
    tangents = frame_tangents(normals, du, dv)
    tile_u, tile_v = params.texture_tile_m
    uv = np.stack([x_u / tile_u, y_u / tile_v], axis=-1)
    # Ring of each meridian: its path sample, or in the arc's gap the nearer end.
    gap = np.arange(n_rings, n_mer)
    ring_of = np.concatenate([k, np.where(gap - (n_rings - 1) <= n_mer - gap, n_rings - 1, 0)])
    verts = grid.reshape(-1, 3)
    norms = normals.reshape(-1, 3)
    faces = orient_faces(grid_faces(n_mer, m + 1, wrap_i=True), verts, norms)
    mesh = OrganMesh(
        vertices=verts.astype(np.float32), normals=norms.astype(np.float32),
        tangents=tangents.reshape(-1, 4).astype(np.float32), uv=uv.reshape(-1, 2).astype(np.float32),
        faces=faces.astype(np.int32), ring=np.repeat(ring_of, m + 1).astype(np.int32), centerline=path,
    )
    inner = prof.y_rim + 1.5 * params.foam_cell_m

    def inside(xy: np.ndarray) -> np.ndarray:
        return np.linalg.norm(xy - centre_xy, axis=1) < inner

    parts = [foam_grid(params, top, inside)]
    if params.foam_sides:
        parts.append(block_sides(params))
    return _finish(mesh, m, merge_surfaces(parts), "O", R, top)


def _finish(mesh: OrganMesh, m: int, foam: SurfaceMesh, shape: str, R: float, top: float) -> Scaffold:
    """Per-ring radii over the path rings and the exact free radius along the path."""
    line = mesh.centerline
    n_rings = len(line.s)
    rings = mesh.vertices[: n_rings * (m + 1)].reshape(n_rings, m + 1, 3)[:, :m].astype(np.float64)
    radius = np.linalg.norm(rings - line.points[:, None, :], axis=-1)
    clear = free_distance(np.asarray(line.points, dtype=np.float64),
                          [(mesh.vertices, mesh.faces), (foam.vertices, foam.faces)])
    return Scaffold(mesh=mesh, radius=radius.astype(np.float32), clear_radius=clear.astype(np.float32),
                    foam=foam, shape=shape, channel_radius=float(R), top_z=float(top))


def resolve_shape(organ: str, shape: str, rng: np.random.Generator) -> str:
    """The scaffold shape for `organ`: "auto" picks from the organ's `BenchSpec.auto_shapes`
    (L or Z, one draw from `rng`, for the colon and the small intestine; O, no draw, for the
    stomach); otherwise `shape`."""
    auto = organ_spec(organ).bench.auto_shapes
    if shape not in SHAPES:
        raise ConfigError(f"unknown ex_vivo.shape {shape!r}; allowed: {', '.join(SHAPES)}")
    if shape != "auto":
        return shape
    if len(auto) == 1:
        return auto[0]
    return auto[0] if rng.random() < 0.5 else auto[1]


def build_scaffold(organ: str, params: ScaffoldParams, rng: np.random.Generator) -> Scaffold:
    """Generate the bench scene for `organ` (a name in synth.organs.registry) from `params`
    with the generator `rng` (deterministic for a given seed)."""
    if params.overlap_m[0] < 3.0 * params.foam_cell_m:
        # the foam cut-out's boundary faces must lie under the tissue's flat lap
        raise ConfigError("ex_vivo.overlap_m must be at least 3 x ex_vivo.foam_cell_m")
    shape = resolve_shape(organ, params.shape, rng)
    if shape == "O":
        return _bowl(organ, params, rng)
    return _channel(organ, shape, params, rng)
