"""The 3-D half of the preview: the organ and camera path in two off-screen pyvista views.

Top, the whole organ (semi-transparent) with the camera path; bottom, a cut-away close-up
around the path (the half of the wall facing the viewer removed) with the camera frustums of
the sampled frames, coloured like their contact-sheet rows. World coordinates in metres.

The organ mesh is rebuilt from meta.json's config (deterministic); the camera is always the
one stored in meta.json (`Sequence.camera`), never the config's preset, so resized,
resampled or randomized cameras draw the frustums they were taken with.

Headless rendering: VTK opens an EGL context when there is no X display. Without a DISPLAY
this module sets VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow before pyvista is imported
(otherwise VTK first tries X and prints "bad X server connection"); set it yourself to
vtkOSOpenGLRenderWindow to use OSMesa instead. pyvista is the optional `viz` dependency.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from synth.errors import ConfigError, DataError
from synth.preview.colour import ROW_COLOURS


def organ_mesh(meta: dict[str, Any]) -> Any:
    """The organ surface (with its polyps) as a trimesh.Trimesh in world metres, rebuilt
    deterministically from meta.json's config. Raises DataError without a config block."""
    from synth.config import config_from_dict
    from synth.scene import build_scene, organ_trimesh

    if "config" not in meta:
        raise DataError("meta.json has no 'config' block: cannot rebuild the organ mesh (pass mesh=)")
    return organ_trimesh(build_scene(config_from_dict(meta["config"])))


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



__all__ = ["frustum_lines", "organ_mesh", "render_3d"]
