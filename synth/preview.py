"""One-picture summary of a rendered sequence: the organ and trajectory in 3D beside a contact sheet.

`preview_sequence` writes one PNG. Left, two off-screen pyvista views: the whole organ
(semi-transparent) with the camera path, and a cut-away close-up around the path (the half
of the wall facing the viewer removed) with the camera frustums of the sampled frames. Right,
per sampled frame: RGB, z-depth (log colour scale, shared by all rows), surface normals
computed from the depth (`synth.ground_truth.normals_from_depth`) and, where
`Masks/mask_NNNNNN.png` exist, the masks over the frame. Each row's colour tag matches its
frustum in the 3D views.

Headless rendering: VTK opens an EGL context when there is no X display. Without a DISPLAY
this module sets VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow before pyvista is imported
(otherwise VTK first tries X and prints "bad X server connection"); set it yourself to
vtkOSOpenGLRenderWindow to use OSMesa instead. pyvista is the optional `viz` dependency.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from synth.config import ConfigError
from synth.io.atomic import atomic_write_bytes
from synth.io.images import encode_rgb_png, read_depth_exr, read_depth_png16, read_rgb_png
from synth.io.poses import read_tum, read_vrcaps_csv

SEQUENCE_FORMAT = "endosynth-sequence"
DEFAULT_FILES = {
    "rgb": "Frames/image_{index:06d}.png",
    "depth_png": "Pixelwise Depths/aov_image_{index:06d}.png",
    "depth_exr": "Pixelwise Depths/depth_{index:06d}.exr",
    "tum": "Poses/trajectory_tum.txt",
}
MASK_PATTERN = "Masks/mask_{index:06d}.png"
# Row tags / frustum colours (RGB), distinguishable and visible on the pink organ.
ROW_COLOURS = [(31, 119, 180), (44, 160, 44), (255, 127, 14), (148, 103, 189), (23, 190, 207),
               (188, 189, 34), (140, 86, 75), (227, 119, 194)]
MASK_PALETTE = np.array([(0, 0, 0), (0, 255, 0), (255, 255, 0), (0, 200, 255), (255, 0, 255),
                         (255, 128, 0), (128, 128, 255), (255, 255, 255)], dtype=np.float32)
BACKGROUND = (250, 250, 250)
TEXT = (30, 30, 30)
FONT = cv2.FONT_HERSHEY_SIMPLEX


# ------------------------------------------------------------------------------- sequence access
@dataclass(frozen=True)
class SequenceFiles:
    """What the preview and video tools read from a sequence folder."""

    root: Path
    meta: dict[str, Any]
    indices: list[int]  # frames whose RGB file exists, ascending
    times: np.ndarray | None  # (N,) seconds, one per pose row
    poses: np.ndarray | None  # (N, 4, 4) camera-to-world, row i = frame i

    def path(self, kind: str, index: int) -> Path:
        pattern = self.meta.get("files", {}).get(kind, DEFAULT_FILES.get(kind, ""))
        return self.root / pattern.format(index=index)

    @property
    def fps(self) -> float:
        return float(self.meta.get("camera", {}).get("fps", 30.0))

    def rgb(self, index: int) -> np.ndarray:
        """(H, W, 3) uint8 RGB of frame `index`."""
        return read_rgb_png(self.path("rgb", index))

    def depth(self, index: int) -> np.ndarray | None:
        """(H, W) float32 z-depth in metres (EXR if present, else the 16-bit PNG), or None."""
        exr = self.path("depth_exr", index)
        if exr.is_file():
            return read_depth_exr(exr)
        png = self.path("depth_png", index)
        unit = (self.meta.get("depth_png") or {}).get("unit_m")
        if png.is_file() and unit:
            return read_depth_png16(png, float(unit))
        return None

    def mask(self, index: int) -> np.ndarray | None:
        """(H, W) integer mask of frame `index` from Masks/mask_NNNNNN.png, or None."""
        path = self.root / MASK_PATTERN.format(index=index)
        if not path.is_file():
            return None
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ConfigError(f"cannot read mask {str(path)!r}")
        return raw if raw.ndim == 2 else raw[..., 0]


def open_sequence(seq_dir: str | Path) -> SequenceFiles:
    """Index a sequence folder written by `synth render`. Raises ConfigError (one line)."""
    root = Path(seq_dir)
    if not root.is_dir():
        raise ConfigError(f"{str(root)!r} is not a folder (expected a sequence folder from synth render)")
    meta_path = root / "meta.json"
    if not meta_path.is_file():
        raise ConfigError(f"{str(root)!r} is not a synth sequence folder: it has no meta.json")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read {str(meta_path)!r}: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != SEQUENCE_FORMAT:
        raise ConfigError(f"{str(meta_path)!r} is not the meta.json of an {SEQUENCE_FORMAT}")
    files = SequenceFiles(root, meta, [], None, None)
    n = int(meta.get("frames", 0))
    indices = [i for i in range(n) if files.path("rgb", i).is_file()]
    if not indices:
        raise ConfigError(f"{str(root)!r} holds no frames (no {files.path('rgb', 0).relative_to(root)})")
    times = poses = None
    tum = files.path("tum", 0)
    csv = root / meta.get("files", {}).get("poses_csv", "")
    try:
        if tum.is_file():
            times, poses = read_tum(tum)
        elif csv.is_file() and csv != root:
            times, poses = read_vrcaps_csv(csv)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read the poses of {str(root)!r}: {exc}") from exc
    return SequenceFiles(root, meta, indices, times, poses)


def sequence_camera(meta: dict[str, Any]):
    """The sequence's camera model (its preset, rebuilt from meta.json's config)."""
    from synth.config import config_from_dict
    from synth.resources import load_camera

    cfg = config_from_dict(meta["config"])
    try:
        return load_camera(cfg.camera)
    except KeyError as exc:
        raise ConfigError(f"camera preset {cfg.camera!r} of this sequence is not installed") from exc


def _organ_mesh(scene: Any):
    """The organ surface of a pipeline Scene (with its polyps) as a trimesh.Trimesh."""
    from synth.scene import organ_trimesh

    return organ_trimesh(scene)


def rebuild_mesh(meta: dict[str, Any]):
    """(trimesh.Trimesh, camera) rebuilt deterministically from meta.json's config."""
    from synth.config import config_from_dict
    from synth.scene import build_scene

    if "config" not in meta:
        raise ConfigError("meta.json has no 'config' block: cannot rebuild the organ mesh (pass mesh=)")
    scene = build_scene(config_from_dict(meta["config"]))
    return _organ_mesh(scene), scene.camera


# ------------------------------------------------------------------------------------ colouring
def depth_range(depths: list[np.ndarray]) -> tuple[float, float]:
    """(near, far) metres for a shared colour scale: 1st and 99th percentile of valid depth."""
    valid = np.concatenate([d[d > 0] for d in depths]) if depths else np.zeros(0)
    if valid.size == 0:
        return 0.01, 0.1
    lo, hi = (float(x) for x in np.percentile(valid, [1, 99]))
    return lo, max(hi, lo * 1.01)


def colorize_depth(depth: np.ndarray, near: float, far: float) -> np.ndarray:
    """(H, W) z-depth in metres -> (H, W, 3) uint8 RGB, turbo colour map on log depth
    (near = red, far = blue), black where depth is 0."""
    valid = depth > 0
    d = np.log(np.clip(np.where(valid, depth, near), near, far))
    t = (np.log(far) - d) / max(np.log(far) - np.log(near), 1e-9)
    idx = np.round(t * 255).astype(np.uint8)
    rgb = cv2.applyColorMap(idx, cv2.COLORMAP_TURBO)[..., ::-1]
    return np.where(valid[..., None], rgb, 0).astype(np.uint8)


def colorize_normals(normals: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Camera-frame normals (H, W, 3) -> (H, W, 3) uint8, RGB = (n_x, -n_y, -n_z) mapped from [-1, 1]
    (the usual normal-map look: surfaces facing the camera are lavender), black where invalid."""
    n = normals * np.array([1.0, -1.0, -1.0])
    rgb = np.round((np.clip(n, -1, 1) + 1.0) * 127.5).astype(np.uint8)
    return np.where(valid[..., None], rgb, 0).astype(np.uint8)


def colorize_mask(mask: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """Mask labels (H, W) over the dimmed frame: label k > 0 tinted with palette colour k."""
    labels = mask.astype(np.int64)
    if labels.max(initial=0) > len(MASK_PALETTE) - 1:  # e.g. 0/255 masks: any non-zero is label 1
        uniq = np.unique(labels)
        labels = np.searchsorted(uniq, labels) % (len(MASK_PALETTE) - 1) + (uniq[0] != 0)
        labels[mask == 0] = 0
    colour = MASK_PALETTE[labels]
    base = rgb.astype(np.float32) * 0.55
    out = np.where((labels > 0)[..., None], 0.45 * rgb + 0.55 * colour, base)
    return np.clip(out, 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------------------- drawing
def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.5, colour=TEXT, thick: int = 1) -> None:
    cv2.putText(img, text, org, FONT, scale, colour, thick, cv2.LINE_AA)


def _fit(img: np.ndarray, size: int) -> np.ndarray:
    """Scale an (H, W, 3) image so that its longer side is `size` px."""
    h, w = img.shape[:2]
    s = size / max(h, w)
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_NEAREST
    return cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=interp)


def _depth_colourbar(width: int, near: float, far: float) -> np.ndarray:
    bar_h, pad = 12, 16
    img = np.full((bar_h + pad + 4, width, 3), BACKGROUND, np.uint8)
    depth = np.exp(np.linspace(np.log(near), np.log(far), width - 8))[None, :].repeat(bar_h, 0)
    img[2:2 + bar_h, 4:width - 4] = colorize_depth(depth.astype(np.float32), near, far)
    _text(img, f"{near * 1000:.0f} mm", (4, bar_h + pad), 0.4)
    label = f"{far * 1000:.0f} mm (log)"
    (tw, _), _ = cv2.getTextSize(label, FONT, 0.4, 1)
    _text(img, label, (width - tw - 4, bar_h + pad), 0.4)
    return img


def contact_sheet(files: SequenceFiles, indices: list[int], camera: Any, tile: int = 256) -> np.ndarray:
    """(H, W, 3) uint8 RGB grid: one row per frame index, columns RGB, depth, normals[, masks]."""
    from synth.ground_truth import normals_from_depth

    rgbs = [files.rgb(i) for i in indices]
    depths = [files.depth(i) for i in indices]
    masks = [files.mask(i) for i in indices]
    near, far = depth_range([d for d in depths if d is not None])
    has_masks = any(m is not None for m in masks)
    columns = ["RGB", "z-depth", "normals (from depth)"] + (["masks"] if has_masks else [])
    gap, tag_w, head_h, label_h = 6, 14, 26, 20
    width = tag_w + len(columns) * (tile + gap) + gap
    rows = []
    header = np.full((head_h, width, 3), BACKGROUND, np.uint8)
    for c, name in enumerate(columns):
        _text(header, name, (tag_w + gap + c * (tile + gap), head_h - 8), 0.55, thick=1)
    rows.append(header)
    for r, (i, rgb, depth, mask) in enumerate(zip(indices, rgbs, depths, masks, strict=True)):
        h, w = rgb.shape[:2]
        blank = np.zeros((h, w, 3), np.uint8)
        tiles = [rgb]
        if depth is not None and depth.shape == (h, w):
            normals, nvalid = normals_from_depth(depth, camera)
            tiles += [colorize_depth(depth, near, far), colorize_normals(normals, nvalid)]
        else:
            tiles += [blank, blank]
        if has_masks:
            tiles.append(colorize_mask(mask, rgb) if mask is not None and mask.shape == (h, w) else blank)
        scaled = [_fit(t, tile) for t in tiles]
        th = max(s.shape[0] for s in scaled)
        row = np.full((label_h + th + gap, width, 3), BACKGROUND, np.uint8)
        colour = ROW_COLOURS[r % len(ROW_COLOURS)]
        row[label_h:label_h + th, 2:tag_w - 2] = colour
        for c, s in enumerate(scaled):
            x = tag_w + gap + c * (tile + gap)
            row[label_h:label_h + s.shape[0], x:x + s.shape[1]] = s
        info = f"frame {i}"
        if files.times is not None and i < len(files.times):
            info += f"   t = {files.times[i]:.2f} s"
        if depth is not None and (depth > 0).any():
            dv = depth[depth > 0]
            info += f"   depth {dv.min() * 1000:.1f}-{dv.max() * 1000:.1f} mm, median {np.median(dv) * 1000:.1f} mm"
        _text(row, info, (tag_w + gap, label_h - 6), 0.45, colour=tuple(int(0.7 * c) for c in colour))
        rows.append(row)
    bar = np.full((0, width, 3), BACKGROUND, np.uint8)
    if any(d is not None for d in depths):
        cb = _depth_colourbar(tile, near, far)
        bar = np.full((cb.shape[0] + 4, width, 3), BACKGROUND, np.uint8)
        x = tag_w + gap + tile + gap
        bar[:cb.shape[0], x:x + tile] = cb
    return np.concatenate(rows + [bar], axis=0)


# --------------------------------------------------------------------------------------- 3D views
def _pyvista():
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    try:
        import pyvista as pv
    except ImportError as exc:
        raise ConfigError("synth preview needs pyvista (pip install 'endosynth[viz]')") from exc
    pv.OFF_SCREEN = True
    return pv


def _polydata(pv, vertices: np.ndarray, faces: np.ndarray):
    cells = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces.astype(np.int64)]).ravel()
    return pv.PolyData(np.asarray(vertices, dtype=np.float64), cells)


def _decimate(pv, mesh, max_faces: int):
    """Quadric clustering (fast, ~0.1 s for 240k faces) down to about `max_faces` faces."""
    if mesh.n_cells <= max_faces:
        return mesh
    from vtkmodules.vtkFiltersCore import vtkQuadricClustering

    divisions = int(np.clip(np.sqrt(max_faces / 2.0) * 1.3, 16, 512))
    lengths = np.array(mesh.bounds[1::2]) - np.array(mesh.bounds[0::2])
    dims = np.maximum(2, np.round(divisions * lengths / max(lengths.max(), 1e-12))).astype(int)
    qc = vtkQuadricClustering()
    qc.SetInputData(mesh)
    qc.SetNumberOfDivisions(*(int(d) for d in dims))
    qc.Update()
    return pv.wrap(qc.GetOutput())


def frustum_lines(camera: Any, pose: np.ndarray, size_m: float, samples: int = 6) -> tuple[np.ndarray, list[list[int]]]:
    """World-space frustum of `camera` at `pose` (camera-to-world), `size_m` deep along z.

    Returns points (P, 3) and polylines (lists of point indices): the image border traced at
    z = size_m (valid lens samples only, so fisheye and distorted borders look right) and
    four edges from the optical centre to the border corners.
    """
    grid = camera.pixel_grid()
    h, w = grid.shape[:2]
    us = np.linspace(0, w - 1, samples)
    vs = np.linspace(0, h - 1, samples)
    border = np.concatenate([
        np.stack([us, np.zeros_like(us)], -1), np.stack([np.full_like(vs, w - 1), vs], -1),
        np.stack([us[::-1], np.full_like(us, h - 1)], -1), np.stack([np.zeros_like(vs), vs[::-1]], -1),
    ])
    pts, valid = camera.unproject(border, np.full(len(border), size_m))
    if not np.any(valid):  # corners outside the lens model (wide fisheye): shrink toward the centre
        centre = np.array([(w - 1) / 2, (h - 1) / 2])
        for shrink in (0.9, 0.8, 0.7, 0.6, 0.5):
            pts, valid = camera.unproject(centre + (border - centre) * shrink, np.full(len(border), size_m))
            if np.any(valid):
                break
    pts = pts[valid]
    world = np.vstack([pose[:3, 3], pts @ pose[:3, :3].T + pose[:3, 3]])
    n = len(pts)
    lines = [list(range(1, n + 1)) + [1]] if n > 1 else []
    for k in np.linspace(0, n - 1, 4, endpoint=False).astype(int) if n else []:
        lines.append([0, int(k) + 1])
    return world, lines


def _lines_polydata(pv, points: np.ndarray, lines: list[list[int]]):
    cells = np.concatenate([[len(line)] + line for line in lines]).astype(np.int64) if lines else np.zeros(0, np.int64)
    return pv.PolyData(np.asarray(points, dtype=np.float64), lines=cells)


def _view_axes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(view direction from the scene toward the viewer, view-up): the organ's thinnest
    principal axis, and world +z (cranial) projected off it (or the longest axis)."""
    centred = vertices - vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(centred[:: max(1, len(centred) // 20000)], full_matrices=False)
    view = vt[2] / np.linalg.norm(vt[2])
    up = np.array([0.0, 0.0, 1.0])
    if abs(view @ up) > 0.9:
        up = vt[0]
    up = up - (up @ view) * view
    if view[1] < 0:  # look from anterior (+y) when the organ allows, like an anatomy atlas
        view = -view
    return view, up / np.linalg.norm(up)


def render_3d(
    mesh: Any,
    poses: np.ndarray,
    frame_indices: list[int],
    camera: Any,
    size: tuple[int, int],
    max_faces: int = 150_000,
) -> np.ndarray:
    """(H, W, 3) uint8 RGB, H = size[1]: organ overview (top) and cut-away close-up (bottom).

    mesh: trimesh.Trimesh in world metres; poses: (N, 4, 4) camera-to-world of every frame;
    frame_indices: the frames whose frustums are drawn, coloured like the contact-sheet rows.
    """
    pv = _pyvista()
    width, height = size
    full = _polydata(pv, mesh.vertices, mesh.faces)
    positions = poses[:, :3, 3]
    view, up = _view_axes(np.asarray(mesh.vertices))
    diag = float(np.linalg.norm(np.array(full.bounds[1::2]) - np.array(full.bounds[0::2])))
    from scipy.spatial import cKDTree

    wall = float(np.median(cKDTree(np.asarray(mesh.vertices)).query(positions)[0]))
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    margin = max(3.0 * wall, 0.015)
    box_lo, box_hi = lo - margin, hi + margin
    centre = 0.5 * (box_lo + box_hi)

    plotter = pv.Plotter(off_screen=True, shape=(2, 1), window_size=(width, height), border=False)
    plotter.set_background("white")
    path = pv.lines_from_points(positions) if len(positions) > 1 else pv.PolyData(positions)

    # Overview: the whole organ, translucent, path in red, the close-up box outlined.
    plotter.subplot(0, 0)
    # No depth peeling: with Mesa llvmpipe over EGL it renders translucent meshes as nothing.
    plotter.add_mesh(_decimate(pv, full, max_faces // 3), color=(0.86, 0.55, 0.52), opacity=0.22,
                     smooth_shading=True, specular=0.2)
    plotter.add_mesh(path, color="red", line_width=4, render_lines_as_tubes=False)
    plotter.add_mesh(pv.Box(bounds=(box_lo[0], box_hi[0], box_lo[1], box_hi[1], box_lo[2], box_hi[2])),
                     style="wireframe", color=(0.25, 0.25, 0.25), line_width=1)
    plotter.add_mesh(pv.Sphere(radius=0.008 * diag, center=positions[0]), color=(0.1, 0.7, 0.1))
    plotter.add_text("organ + camera path (start: green)", font_size=9, color="black", position="upper_left")
    plotter.camera_position = [tuple(full.center + view * diag * 1.6), tuple(full.center), tuple(up)]
    plotter.reset_camera()
    plotter.camera.zoom(1.15)

    # Close-up: the organ inside the box, the wall half facing the viewer cut away.
    plotter.subplot(1, 0)
    local = full.clip_box((box_lo[0], box_hi[0], box_lo[1], box_hi[1], box_lo[2], box_hi[2]), invert=False)
    local = local.extract_surface(algorithm="dataset_surface") if local.n_cells else local
    if local.n_cells:
        # Cut along the path, not one plane: each point of the wall is kept if it lies behind
        # (as seen from the viewer) the nearest camera position, so curved paths stay visible.
        nearest = cKDTree(positions).query(np.asarray(local.points))[1]
        local["behind"] = (np.asarray(local.points) - positions[nearest]) @ view
        cut = local.clip_scalar(scalars="behind", value=0.0, invert=True)
        if cut.n_cells:
            local = cut.extract_surface(algorithm="dataset_surface")
        local = _decimate(pv, local, max_faces)
        plotter.add_mesh(local, color=(0.90, 0.62, 0.58), smooth_shading=True, specular=0.3,
                         specular_power=20, ambient=0.25, scalars=None)
    plotter.add_mesh(path, color="red", line_width=3)
    extent = float(np.linalg.norm(box_hi - box_lo))
    fr_size = float(np.clip(0.04 * extent, 0.003, max(0.7 * wall, 0.003)))
    for r, i in enumerate(frame_indices):
        if i >= len(poses):
            continue
        pts, lines = frustum_lines(camera, poses[i], fr_size)
        colour = tuple(c / 255 for c in ROW_COLOURS[r % len(ROW_COLOURS)])
        if lines:
            plotter.add_mesh(_lines_polydata(pv, pts, lines), color=colour, line_width=3)
        plotter.add_mesh(pv.Sphere(radius=0.12 * fr_size, center=poses[i][:3, 3]), color=colour)
    plotter.add_text(f"cut-away close-up ({extent * 100:.1f} cm box), frustums of the frames at right",
                     font_size=9, color="black", position="upper_left")
    plotter.camera_position = [tuple(centre + view * extent * 1.5), tuple(centre), tuple(up)]
    plotter.reset_camera()
    plotter.camera.zoom(1.15)
    try:
        img = plotter.screenshot(return_img=True)
    finally:
        plotter.close()
    return np.ascontiguousarray(img[..., :3]).astype(np.uint8)


# ---------------------------------------------------------------------------------------- preview
def pick_frames(indices: list[int], count: int) -> list[int]:
    """`count` frame indices spread evenly over `indices` (first and last included)."""
    if count < 1:
        raise ConfigError(f"--frames must be a positive integer, got {count}")
    if len(indices) <= count:
        return list(indices)
    picks = np.round(np.linspace(0, len(indices) - 1, count)).astype(int)
    return [indices[k] for k in picks]


def _title(files: SequenceFiles, width: int) -> np.ndarray:
    meta = files.meta
    cam = meta.get("camera", {})
    img = np.full((54, width, 3), BACKGROUND, np.uint8)
    _text(img, files.root.name, (10, 22), 0.65, thick=2)
    facts = [f"organ {meta.get('organ', '?')}",
             f"camera {cam.get('preset', '?')} {cam.get('width')}x{cam.get('height')}",
             f"{len(files.indices)}/{meta.get('frames', '?')} frames at {files.fps:g} fps",
             f"seed {meta.get('seed', '?')}"]
    if files.poses is not None and len(files.poses) > 1:
        pos = files.poses[:, :3, 3]
        facts.append(f"path {np.linalg.norm(np.diff(pos, axis=0), axis=1).sum() * 100:.1f} cm")
    if "min_wall_distance_m" in meta:
        facts.append(f"min wall distance {meta['min_wall_distance_m'] * 1000:.1f} mm")
    if meta.get("status") not in (None, "complete"):
        facts.append(f"status: {meta['status']}")
    _text(img, "   |   ".join(facts), (10, 44), 0.45)
    return img


def preview_sequence(
    seq_dir: str | Path,
    out_png: str | Path | None = None,
    mesh: Any | None = None,
    frames: int = 4,
    tile: int = 256,
    max_faces: int = 150_000,
) -> Path:
    """Write one PNG summarising the sequence in `seq_dir`; returns its path.

    out_png: default <seq_dir>/preview.png. mesh: the organ as a trimesh.Trimesh (world
    metres); default: rebuilt from meta.json's config with `synth.pipeline.build_scene` (about
    1-2 s). frames: how many frames the contact sheet shows (spread over the sequence); tile:
    their size in pixels. max_faces: the mesh is decimated (quadric clustering) for display
    beyond this. Raises ConfigError for a folder that is not a synth sequence.
    """
    files = open_sequence(seq_dir)
    out = Path(out_png) if out_png is not None else files.root / "preview.png"
    if out.suffix.lower() != ".png":
        raise ConfigError(f"preview output must end in .png, got {str(out)!r}")
    if not out.parent.is_dir():
        raise ConfigError(f"output folder {str(out.parent)!r} does not exist")
    chosen = pick_frames(files.indices, frames)
    if mesh is None:
        mesh, camera = rebuild_mesh(files.meta)
    else:
        camera = sequence_camera(files.meta)
    sheet = contact_sheet(files, chosen, camera, tile)
    height = sheet.shape[0]
    side = int(np.clip(height * 0.55, 360, 900)) // 2 * 2
    if files.poses is not None and len(files.poses):
        view3d = render_3d(mesh, files.poses, chosen, camera, (side, height), max_faces)
    else:
        view3d = np.full((height, side, 3), BACKGROUND, np.uint8)
        _text(view3d, "no poses found", (20, 40), 0.7)
    body = np.concatenate([view3d, np.full((height, 8, 3), BACKGROUND, np.uint8), sheet], axis=1)
    image = np.concatenate([_title(files, body.shape[1]), body], axis=0)
    atomic_write_bytes(out, encode_rgb_png(image))
    return out


# -------------------------------------------------------------------------------------------- CLI
def add_preview_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `synth preview SEQ [--out PNG] [--frames N] [--tile PX]`."""
    parser.add_argument("seq", metavar="SEQ", help="sequence folder written by synth render")
    parser.add_argument("--out", metavar="PNG", help="output PNG (default SEQ/preview.png)")
    parser.add_argument("--frames", type=int, default=4, help="frames on the contact sheet (default 4)")
    parser.add_argument("--tile", type=int, default=256, help="contact-sheet tile size in pixels (default 256)")


def run_preview(args: argparse.Namespace) -> Path:
    """Run `synth preview` from parsed arguments; returns the PNG path. Raises ConfigError."""
    if args.tile < 32:
        raise ConfigError(f"--tile must be at least 32 pixels, got {args.tile}")
    return preview_sequence(args.seq, args.out, frames=args.frames, tile=args.tile)
