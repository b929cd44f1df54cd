"""The generic result of every organ builder: the surface and the wall description the
trajectory uses to keep the camera off the wall."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.organs.tube import OrganMesh


@dataclass(frozen=True)
class OrganGeometry:
    """A generated organ: its mesh and the analytic wall description around its centerline.

    mesh: the renderable surface (mesh.centerline is the camera path, one sample per ring);
    radius: (N, M) wall radius in metres per ring and angle (or column across the tissue);
    clear_radius: (N,) free radius in metres around the centerline near each ring.
    """

    mesh: OrganMesh
    radius: np.ndarray
    clear_radius: np.ndarray
