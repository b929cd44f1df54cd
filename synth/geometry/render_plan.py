"""Planning the pinhole renders a camera frame is resampled from.

A camera whose field of view fits one pinhole frustum (the OpenCV presets) is rendered as
one pinhole view (`plan_pinhole_render`). A wide-angle camera (fisheye models) is rendered
cube-map style: up to five pinhole views looking forward, left, right, up and down, each
cropped to the part of the face that some output pixel sees, stacked into one atlas image;
every output pixel samples the face whose axis is closest to its ray. Depth rendered in a
face is the face's z-depth; `DistortionMaps.depth_scale` converts it to the camera's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from synth.geometry.camera import DistortionMaps, PinholeRender, circle_mask, plan_pinhole_render

# Camera-from-view rotations of the cube faces: forward (+z), +x, -x, +y, -y.
_FACE_ROTATIONS = {
    "front": np.eye(3),
    "right": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
    "left": np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
    "down": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "up": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
}


@dataclass(frozen=True)
class PinholeView:
    """One pinhole render: its rotation in the camera frame (camera-from-view, (3, 3)),
    its intrinsics and size, and its first row in the atlas."""

    name: str
    rotation: np.ndarray
    pinhole: PinholeRender
    row_offset: int = 0

    def pose(self, pose_c2w: np.ndarray) -> np.ndarray:
        """The view's camera-to-world pose (4, 4) for the camera pose `pose_c2w`."""
        local = np.eye(4)
        local[:3, :3] = self.rotation
        return pose_c2w @ local


@dataclass(frozen=True)
class RenderPlan:
    """The views to render and the maps from the atlas to the camera frame."""

    views: tuple[PinholeView, ...]
    maps: DistortionMaps

    @property
    def atlas_size(self) -> tuple[int, int]:
        """(width, height) of the stacked views."""
        return (max(v.pinhole.width for v in self.views),
                sum(v.pinhole.height for v in self.views))


def plan_render(camera, oversample: float = 1.0, density_quantile: float = 0.9,
                margin_px: int = 2, max_size: int = 4096) -> RenderPlan:
    """The render plan for `camera` (any camera model of synth.geometry)."""
    if camera.render_plan == "pinhole":
        pinhole, maps = plan_pinhole_render(camera, oversample, density_quantile, margin_px, max_size)
        return RenderPlan((PinholeView("front", np.eye(3), pinhole, 0),), maps)
    return plan_cube_render(camera, oversample, density_quantile, margin_px, max_size)


def _tangent(rays: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    local = rays @ rotation  # camera -> view coordinates (rotation is orthonormal)
    z = local[..., 2]
    safe = np.where(z > 1e-9, z, 1e-9)
    return local[..., :2] / safe[..., None], z


def plan_cube_render(camera, oversample: float = 1.0, density_quantile: float = 0.9,
                     margin_px: int = 2, max_size: int = 4096) -> RenderPlan:
    """Cube-map style plan for a wide-angle camera (see the module docstring).

    Each face's focal length is the `density_quantile` quantile, over the output pixels it
    serves, of the render density that samples them without loss (1 / smallest singular
    value of d(tangent)/d(pixel)), times `oversample`.
    """
    uv = camera.pixel_grid()
    rays, valid = camera.pixel_rays(uv)
    valid = valid & circle_mask(camera.width, camera.height, camera.image_circle) & (rays[..., 2] > 1e-6)
    if not valid.any():
        raise ValueError(f"camera {camera.name!r}: no pixel inside the camera model's range")
    names = list(_FACE_ROTATIONS)
    axes = np.stack([_FACE_ROTATIONS[n][:, 2] for n in names])
    face = np.argmax(rays @ axes.T, axis=-1)
    # Rays half a pixel to each side, for the local density and the bilinear footprint.
    offsets = ((0.5, 0.0), (-0.5, 0.0), (0.0, 0.5), (0.0, -0.5))
    side_rays = [camera.pixel_rays(uv + np.array(o))[0] for o in offsets]
    views, offset = [], 0
    map_x = np.full(valid.shape, -1.0, dtype=np.float64)
    map_y = np.full(valid.shape, -1.0, dtype=np.float64)
    depth_scale = np.zeros(valid.shape, dtype=np.float64)
    for k, name in enumerate(names):
        sel = valid & (face == k)
        if not sel.any():
            continue
        rot = _FACE_ROTATIONS[name]
        t, z_view = _tangent(rays[sel], rot)
        ts = [_tangent(r[sel], rot)[0] for r in side_rays]
        du, dv = ts[0] - ts[1], ts[2] - ts[3]  # d(tangent) per pixel along u and v
        a, b, c, d = du[:, 0], dv[:, 0], du[:, 1], dv[:, 1]
        s1 = a * a + b * b + c * c + d * d
        s2 = np.sqrt(np.maximum((a * a + b * b - c * c - d * d) ** 2 + 4 * (a * c + b * d) ** 2, 0.0))
        sigma_min = np.sqrt(np.maximum(0.5 * (s1 - s2), 1e-18))
        f = float(np.quantile(1.0 / sigma_min, density_quantile)) * oversample
        pts = np.concatenate([t, *ts])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        width = int(math.ceil((hi[0] - lo[0]) * f)) + 1 + 2 * margin_px
        height = int(math.ceil((hi[1] - lo[1]) * f)) + 1 + 2 * margin_px
        if max(width, height) > max_size:
            raise ValueError(f"camera {camera.name!r}: face {name!r} needs {width}x{height} px (limit {max_size})")
        pinhole = PinholeRender(width, height, f, margin_px - lo[0] * f, margin_px - lo[1] * f)
        views.append(PinholeView(name, rot, pinhole, offset))
        map_x[sel] = t[:, 0] * f + pinhole.cx
        map_y[sel] = t[:, 1] * f + pinhole.cy + offset
        depth_scale[sel] = rays[sel][:, 2] / z_view
        offset += height
    maps = DistortionMaps(map_x.astype(np.float32), map_y.astype(np.float32), valid,
                          depth_scale.astype(np.float32))
    return RenderPlan(tuple(views), maps)


def view_sample_masks(plan: RenderPlan, margin_px: int = 1) -> list[np.ndarray]:
    """Per view, the (h, w) bool mask of its pixels that some output pixel reads: the 2x2
    bilinear footprint of every valid map sample, grown by `margin_px` pixels. Pixels
    outside it never reach the output frame, so the renderer need not shade them."""
    m = plan.maps
    x, y = m.map_x[m.valid].astype(np.float64), m.map_y[m.valid].astype(np.float64)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    masks = []
    for view in plan.views:
        h, w = view.pinhole.height, view.pinhole.width
        used = np.zeros((h, w), dtype=bool)
        rows = y0 - view.row_offset
        sel = (rows >= -1) & (rows < h)  # samples of this view (footprint rows r, r + 1)
        for dy in (0, 1):
            for dx in (0, 1):
                r, c = rows[sel] + dy, x0[sel] + dx
                ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
                used[r[ok], c[ok]] = True
        for _ in range(margin_px):  # numpy buffers overlapping in-place operands
            used[1:] |= used[:-1]
            used[:-1] |= used[1:]
            used[:, 1:] |= used[:, :-1]
            used[:, :-1] |= used[:, 1:]
        masks.append(used)
    return masks


def unused_rectangles(used: np.ndarray, band_rows: int = 16) -> list[tuple[int, int, int, int]]:
    """Rectangles (x, y, w, h) in image coordinates (y down) that cover only pixels outside
    `used` (h, w) bool: in each band of `band_rows` rows, the columns left and right of the
    band's used span (the whole band where it uses none). Conservative: no used pixel lies
    in any rectangle."""
    if band_rows < 1:
        raise ValueError(f"band_rows must be >= 1, got {band_rows}")
    h, w = used.shape
    rects = []
    for top in range(0, h, band_rows):
        rows = min(band_rows, h - top)
        cols = np.nonzero(used[top:top + rows].any(axis=0))[0]
        if cols.size == 0:
            rects.append((0, top, w, rows))
            continue
        if cols[0] > 0:
            rects.append((0, top, int(cols[0]), rows))
        if cols[-1] + 1 < w:
            rects.append((int(cols[-1]) + 1, top, w - int(cols[-1]) - 1, rows))
    return rects


def coarse_plan(plan: RenderPlan, scale: int) -> RenderPlan:
    """The plan rendered at 1/`scale` of its size and sampled at every `scale`-th output pixel
    (rows and columns scale // 2, scale // 2 + scale, ...): a cheap preview of the same frame,
    e.g. for the light control's brightness estimate. Each view keeps its rotation; its focal
    length and principal point scale with the pixel grid (pixel centres at integers:
    c' = (c + 0.5) / scale - 0.5)."""
    if scale < 1:
        raise ValueError(f"scale must be a positive integer, got {scale}")
    views, offsets, offset = [], [], 0
    for v in plan.views:
        p = v.pinhole
        pin = PinholeRender(int(math.ceil(p.width / scale)), int(math.ceil(p.height / scale)), p.f / scale,
                            (p.cx + 0.5) / scale - 0.5, (p.cy + 0.5) / scale - 0.5)
        views.append(PinholeView(v.name, v.rotation, pin, offset))
        offsets.append((v.row_offset, v.row_offset + p.height, offset))
        offset += pin.height
    m = plan.maps
    rows = slice(scale // 2, None, scale)
    x = m.map_x[rows, rows].astype(np.float64)
    y = m.map_y[rows, rows].astype(np.float64)
    valid = m.valid[rows, rows].copy()
    new_x = np.where(valid, (x + 0.5) / scale - 0.5, -1.0)
    new_y = np.full_like(y, -1.0)
    for start, stop, new_start in offsets:
        sel = valid & (y >= start - 0.5) & (y < stop - 0.5)
        new_y[sel] = (y[sel] - start + 0.5) / scale - 0.5 + new_start
    depth_scale = None if m.depth_scale is None else m.depth_scale[rows, rows].copy()
    maps = DistortionMaps(new_x.astype(np.float32), new_y.astype(np.float32), valid, depth_scale)
    return RenderPlan(tuple(views), maps)
