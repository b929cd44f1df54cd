"""Mesh helpers of the ex-vivo scaffold: vertex grids, orientation, normals and tangents,
the foam's surfaces (heightfield top, block sides, channel ends) and exact free distances."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree
from trimesh.triangles import closest_point

from synth.organs.polyps import SurfaceMesh, merge_surfaces
from synth.organs.scaffold.params import ScaffoldParams
from synth.organs.scaffold.profile import Profile, smoothstep, unit


def grid_faces(n_i: int, n_j: int, wrap_i: bool = False) -> np.ndarray:
    """Two triangles per cell of an (n_i, n_j) vertex grid (row-major), optionally closed
    from the last row back to the first."""
    idx = np.arange(n_i * n_j).reshape(n_i, n_j)
    if wrap_i:
        idx = np.concatenate([idx, idx[:1]], axis=0)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def orient_faces(faces: np.ndarray, verts: np.ndarray, norms: np.ndarray) -> np.ndarray:
    """Faces counter-clockwise seen from the side their vertices' normals point to; faces
    of zero area are dropped."""
    v32 = verts.astype(np.float32).astype(np.float64)  # as stored and rendered
    p0, p1, p2 = v32[faces[:, 0]], v32[faces[:, 1]], v32[faces[:, 2]]
    face_n = np.cross(p1 - p0, p2 - p0)
    area2 = np.linalg.norm(face_n, axis=1)
    keep = area2 > 1e-15
    faces, face_n = faces[keep].copy(), face_n[keep]
    flip = np.sum(face_n * norms[faces].sum(axis=1), axis=-1) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return faces


def foam_surface(verts: np.ndarray, norms: np.ndarray, uv: np.ndarray, faces: np.ndarray) -> SurfaceMesh:
    faces = orient_faces(faces, verts, norms)
    used = np.unique(faces)
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return SurfaceMesh(verts[used].astype(np.float32), norms[used].astype(np.float32), uv[used].astype(np.float32),
                       remap[faces].astype(np.int32))


def grid_normals(grid: np.ndarray, hint: np.ndarray, wrap_i: bool = False) -> np.ndarray:
    """Unit normals (n_i, n_j, 3) of a displaced vertex grid, on the side of `hint`."""
    if wrap_i:
        d_i = np.roll(grid, -1, axis=0) - np.roll(grid, 1, axis=0)
    else:
        d_i = np.gradient(grid, axis=0)
    d_j = np.gradient(grid, axis=1)
    n = np.cross(d_i, d_j)
    n = np.where(np.sum(n * hint, axis=-1, keepdims=True) < 0, -n, n)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.where(norm > 1e-18, n / np.maximum(norm, 1e-30), hint)


def frame_tangents(normals: np.ndarray, du: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """(..., 4) tangents: xyz = du projected on the tangent plane, w = handedness of dv."""
    t = du - np.sum(du * normals, axis=-1, keepdims=True) * normals
    t = unit(t)
    w = np.sign(np.sum(np.cross(normals, t) * dv, axis=-1, keepdims=True))
    w[w == 0] = 1.0
    return np.concatenate([t, w], axis=-1)


def foam_grid(params: ScaffoldParams, top: float, inside_fn) -> SurfaceMesh:
    """The foam top as a heightfield grid: z = top, lowered by foam_drop_m where
    `inside_fn(xy (K, 2)) -> (K,) bool` (under the tissue); faces all of whose vertices are
    inside are left out (hidden under the tissue)."""
    bx, by = params.block_m[0], params.block_m[1]
    nx = max(int(math.ceil(bx / params.foam_cell_m)), 1)
    ny = max(int(math.ceil(by / params.foam_cell_m)), 1)
    gx, gy = np.meshgrid(np.linspace(-0.5 * bx, 0.5 * bx, nx + 1), np.linspace(-0.5 * by, 0.5 * by, ny + 1),
                         indexing="ij")
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    inside = inside_fn(xy)
    z = np.where(inside, top - params.foam_drop_m, top)
    verts = np.concatenate([xy, z[:, None]], axis=1)
    faces = grid_faces(nx + 1, ny + 1)
    faces = faces[~inside[faces].all(axis=1)]
    norms = np.tile([0.0, 0.0, 1.0], (len(verts), 1))
    return foam_surface(verts, norms, xy / params.foam_tile_m, faces)


def block_sides(params: ScaffoldParams) -> SurfaceMesh:
    """The block's four vertical side faces (outward normals), two triangles each."""
    hx, hy, h = 0.5 * params.block_m[0], 0.5 * params.block_m[1], params.block_m[2]
    parts = []
    for axis, sign in ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)):
        other = 1 - axis
        half = (hx, hy)
        corners = np.zeros((4, 3))
        corners[:, axis] = sign * half[axis]
        corners[:, other] = [-half[other], half[other], half[other], -half[other]]
        corners[:, 2] = [0.0, 0.0, h, h]
        normal = np.zeros(3)
        normal[axis] = sign
        uv = np.stack([corners[:, other], corners[:, 2]], axis=1) / params.foam_tile_m
        parts.append(foam_surface(corners, np.tile(normal, (4, 1)), uv, np.array([[0, 1, 2], [0, 2, 3]])))
    return merge_surfaces(parts)


def end_wall(origin: np.ndarray, lateral: np.ndarray, normal: np.ndarray, prof: Profile,
              params: ScaffoldParams) -> SurfaceMesh:
    """A vertical foam wall closing the channel at `origin` (the axis point in the top
    plane): the region between the foam's cross-section and the top plane, facing `normal`."""
    n_c = max(int(math.ceil(2.0 * prof.c_rim / params.foam_cell_m)), 2)
    c = np.linspace(-prof.c_rim, prof.c_rim, n_c + 1)
    y, z, _, _ = prof(np.abs(c))
    y = np.sign(c) * y
    n_r = max(int(math.ceil(prof.R / params.foam_cell_m)), 1)
    f = np.linspace(0.0, 1.0, n_r + 1)[:, None]
    zz = f * z[None, :]  # rows from the top plane (f = 0) down to the profile (f = 1)
    yy = np.broadcast_to(y[None, :], zz.shape)
    verts = origin + yy[..., None] * lateral + zz[..., None] * np.array([0.0, 0.0, 1.0])
    verts = verts.reshape(-1, 3)
    uv = np.stack([yy.ravel(), zz.ravel()], axis=1) / params.foam_tile_m
    faces = grid_faces(n_r + 1, n_c + 1)
    return foam_surface(verts, np.tile(normal, (len(verts), 1)), uv, faces)


def channel_extension(origin: np.ndarray, direction: np.ndarray, lateral: np.ndarray, prof: Profile,
                       rim_width: float, params: ScaffoldParams) -> SurfaceMesh:
    """The bare foam channel beyond a tissue end: the foam's cross-section swept from
    `origin` (the axis point of the tissue's end ring, in the top plane) along `direction`
    (away from the tissue) for channel_extension_m, starting 3 mm under the tissue, with a
    flat rim strip `rim_width` wide on each side, 0.05 mm above the top face, that covers
    the edge of the heightfield's cut-out."""
    cell = params.foam_cell_m
    length = params.channel_extension_m
    under = min(0.003, 0.5 * length)
    n_t = max(int(math.ceil((length + under) / cell)), 1)
    t = np.linspace(-under, length, n_t + 1)
    c_max = prof.c_rim + rim_width
    n_c = max(int(math.ceil(2.0 * c_max / cell)), 2)
    c = np.linspace(-c_max, c_max, n_c + 1)
    y, z, ny, nz = prof(np.abs(c))
    y, ny = np.sign(c) * y, np.sign(c) * ny
    z = z + 5e-5 * smoothstep((np.abs(c) - prof.c_rim) / cell)
    up = np.array([0.0, 0.0, 1.0])
    verts = (origin + t[:, None, None] * direction + y[None, :, None] * lateral
             + z[None, :, None] * up).reshape(-1, 3)
    norms = np.broadcast_to(ny[None, :, None] * lateral + nz[None, :, None] * up, (n_t + 1, n_c + 1, 3)).reshape(-1, 3)
    uv = np.stack(np.meshgrid(t, c, indexing="ij"), axis=-1).reshape(-1, 2) / params.foam_tile_m
    return foam_surface(verts, norms, uv, grid_faces(n_t + 1, n_c + 1))


def free_distance(points: np.ndarray, surfaces: list[tuple[np.ndarray, np.ndarray]],
                   coarse_edge_m: float = 0.01) -> np.ndarray:
    """Exact distance (m) from each of `points` (N, 3) to the nearest triangle of the
    (vertices, faces) surfaces. Triangles with edges under `coarse_edge_m` are searched
    near the nearest vertex (every triangle within reach has a vertex within the nearest
    vertex's distance plus its longest edge / sqrt 3), the others exhaustively."""
    offsets = np.cumsum([0] + [len(v) for v, _ in surfaces[:-1]])
    verts = np.concatenate([v for v, _ in surfaces]).astype(np.float64)
    faces = np.concatenate([f + o for (_, f), o in zip(surfaces, offsets, strict=True)])
    tri = verts[faces]
    edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=-1), axis=1)
    fine = edge <= coarse_edge_m
    best = np.full(len(points), np.inf)
    coarse = np.nonzero(~fine)[0]
    if len(coarse):
        pi = np.repeat(np.arange(len(points)), len(coarse))
        fi = np.tile(coarse, len(points))
        d = np.linalg.norm(closest_point(tri[fi], points[pi]) - points[pi], axis=1)
        np.minimum.at(best, pi, d)
    fine_faces = np.nonzero(fine)[0]
    if len(fine_faces):
        reach = edge[fine_faces].max() / math.sqrt(3.0) + 1e-9
        tree = cKDTree(verts)
        d1, _ = tree.query(points)
        # vertex -> fine faces (CSR)
        flat = faces[fine_faces].ravel()
        order = np.argsort(flat, kind="stable")
        face_of = np.repeat(fine_faces, 3)[order]
        starts = np.searchsorted(flat[order], np.arange(len(verts) + 1))
        pairs_p, pairs_f = [], []
        for i, cand in enumerate(tree.query_ball_point(points, d1 + reach)):
            cand = np.asarray(cand, dtype=np.int64)
            lo, hi = starts[cand], starts[cand + 1]
            counts = hi - lo
            if counts.sum() == 0:
                continue
            idx = np.repeat(lo - np.cumsum(np.r_[0, counts[:-1]]), counts) + np.arange(counts.sum())
            f = np.unique(face_of[idx])
            pairs_p.append(np.full(len(f), i))
            pairs_f.append(f)
        if pairs_p:
            pi, fi = np.concatenate(pairs_p), np.concatenate(pairs_f)
            d = np.linalg.norm(closest_point(tri[fi], points[pi]) - points[pi], axis=1)
            np.minimum.at(best, pi, d)
    return best

