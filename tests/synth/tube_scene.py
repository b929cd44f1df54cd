"""A small GL scene for the artefact tests: a straight tube (radius R) along z and a 96 x 96
pinhole camera on its axis, rendered with the real renderer, and the unprojection of its depth."""

from __future__ import annotations

import math

import numpy as np

R = 0.01  # tube radius (m)
SIZE, FOCAL = 96, 40.0  # the camera's square image (px) and focal length (px)


def straight_tube(radius: float = R, length: float = 0.2):
    """A closed tube along +z from -0.05 m to `length` (256 vertices around)."""
    from synth.geometry.centerline import centerline_from_control_points
    from synth.organs.tube import tube_mesh

    line = centerline_from_control_points(np.array([[0, 0, z] for z in np.linspace(-0.05, length, 6)]), 0.0005)
    return tube_mesh(line, np.full((len(line.s), 256), radius), 0.02)


def side_pose(angle_deg: float = 60.0, z: float = 0.05) -> np.ndarray:
    """A camera at (0, 0, z) on the axis, turned `angle_deg` about y toward the wall."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    pose = np.eye(4)
    pose[:3, :3] = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    pose[2, 3] = z
    return pose


def render_tube(tube, pose: np.ndarray, texture=None, **renderer_kwargs) -> dict[str, np.ndarray]:
    """The layers of one frame of `tube` from `pose` (a 64 x 128 mucosa texture by default)."""
    from synth.geometry.camera import PinholeRender
    from synth.geometry.render_plan import PinholeView
    from synth.render.lighting import LightingParams
    from synth.render.renderer import PyrenderEndoscopeRenderer
    from synth.texture.mucosa import MucosaParams, make_mucosa

    view = PinholeView("front", np.eye(3), PinholeRender(SIZE, SIZE, FOCAL, (SIZE - 1) / 2, (SIZE - 1) / 2))
    texture = texture or make_mucosa(MucosaParams(height_px=64, width_px=128), np.random.default_rng(0))
    r = PyrenderEndoscopeRenderer(tube, texture, [view], LightingParams(), 4, zfar=1.0, occlusion_culling=False,
                                  **renderer_kwargs)
    try:
        return r.render(pose)
    finally:
        r.close()


def unproject(depth: np.ndarray, pose: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) world points of the pixels of `mask` (default: every pixel with depth)."""
    mask = depth > 0 if mask is None else mask
    v, u = np.nonzero(mask)
    z = depth[mask]
    cam = np.stack([(u - (SIZE - 1) / 2) / FOCAL * z, (v - (SIZE - 1) / 2) / FOCAL * z, z], axis=-1)
    return cam @ pose[:3, :3].T + pose[:3, 3]
