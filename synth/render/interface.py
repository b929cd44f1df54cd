"""The renderer interface the pipeline uses (backend-free; synth.render.renderer implements it)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

# The layers every render returns, in this order (see Renderer.render).
RENDER_LAYERS = ("rgb", "depth", "labels")
# The "labels" layer: the surface label in the low bits, FLUID_BIT where the view crosses fluid.
SURFACE_WALL, SURFACE_POLYP, SURFACE_BUBBLE, SURFACE_RESIDUE, SURFACE_MUCUS = 0, 1, 2, 3, 4
SURFACE_MASK, FLUID_BIT = 0x0F, 0x10


class Renderer(Protocol):
    """Renders undistorted pinhole frames of a fixed scene from camera poses."""

    def render(self, pose_c2w: np.ndarray, light_gain: float = 1.0, probe: bool = False,
               time_s: float = 0.0) -> dict[str, np.ndarray]:
        """(4, 4) OpenCV camera-to-world pose -> the atlas of the plan's views (with
        probe=True: of the probe views, a coarse copy for brightness estimates), the scene as
        it is at `time_s` seconds (a peristaltic wall moves), as layers:
        "rgb" (H, W, 3) uint8, "depth" each view's z-depth (H, W) float32 metres (0 where no
        surface), "labels" (H, W) uint8 (surface: 0 wall, 1 polyp, 2 bubble, 3 residue, 4 mucus;
        plus FLUID_BIT where the view crosses fluid). light_gain scales the LED drive (light
        control)."""

    def gl_info(self) -> dict[str, str]:
        """{"renderer": ..., "version": ...} of the backend (recorded in meta.json)."""

    def close(self) -> None:
        """Release the GL context; calling it twice is harmless."""
