"""Ex-vivo scaffold parameters and result: `ScaffoldParams`, `Scaffold`, the shapes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.organs.geometry import OrganGeometry
from synth.organs.polyps import SurfaceMesh
from synth.organs.registry import ORGANS
from synth.organs.tube import OrganMesh

SHAPES = ("auto", "L", "Z", "O")

# Suggested synth.trajectory.TrajectoryParams overrides for the bench scenes: the free
# radius along the path is 3-10 mm in small-intestine channels (1.5-2.5 cm in the others),
# and the path starts and ends at the tissue's cut edges.
TRAJECTORY_OVERRIDES: dict[str, float] = {
    "clearance_m": 0.002,
    "end_margin_m": 0.03,
}
ORGAN_KINDS = ORGANS  # the organs a scaffold can carry (every registered organ)



@dataclass(frozen=True)
class ScaffoldParams:
    """Scaffold, channel, tissue relief and mesh parameters (metres unless stated).

    (low, high) tuples are ranges drawn uniformly per scaffold. Fractions of R refer to the
    channel (L, Z) or bowl (O) radius.
    """

    shape: str = "auto"  # "auto": L or Z (drawn) for colon and small intestine, O for the stomach
    block_m: tuple[float, float, float] = (0.30, 0.30, 0.17)  # foam block x, y, z size
    margin_m: float = 0.015  # least foam between the tissue's footprint and the block's sides
    layout_jitter_m: float = 0.01  # extra random inset of each channel end and run
    colon_radius_m: tuple[float, float] = (0.02, 0.035)  # channel radius R (colon; stomach in L/Z)
    small_intestine_radius_m: tuple[float, float] = (0.012, 0.02)
    bowl_radius_m: tuple[float, float] = (0.06, 0.09)  # O bowl radius R (any organ)
    bend_radius_m: tuple[float, float] = (0.055, 0.08)  # channel axis bends (L, Z)
    min_bend_ratio: float = 1.2  # bend radius >= this x the tissue's half-width (no folding)
    rim_fillet_m: float = 0.003  # radius of the rounded foam edge at the channel's rim
    overlap_m: tuple[float, float] = (0.005, 0.01)  # tissue lap onto the foam top beyond the rim
    tissue_thickness_m: float = 0.001  # tissue over the foam (channel wall and rim)
    tissue_edge_thickness_m: float = 0.0002  # at the tissue's outer (cut) edge on the foam top
    path_depth: tuple[float, float] = (0.25, 0.4)  # camera path below the top plane, fraction of R (L, Z)
    bowl_path_radius: tuple[float, float] = (0.5, 0.6)  # horizontal radius of the camera circle / R (O)
    bowl_path_depth: tuple[float, float] = (0.3, 0.4)  # camera circle below the top plane / R (O)
    bowl_arc_deg: tuple[float, float] = (270.0, 320.0)  # camera arc length (O), degrees
    colon_fold_spacing_m: tuple[float, float] = (0.02, 0.04)  # transverse folds along the path
    colon_fold_height_m: tuple[float, float] = (0.002, 0.005)
    colon_fold_width_m: float = 0.002  # Gaussian sigma along the path
    colon_fold_span: tuple[float, float] = (0.45, 0.9)  # fraction of the wall's width
    small_intestine_fold_spacing_m: tuple[float, float] = (0.004, 0.008)  # circular folds
    small_intestine_fold_height_m: tuple[float, float] = (0.001, 0.0025)
    small_intestine_fold_width_m: float = 0.0012
    small_intestine_fold_span: tuple[float, float] = (0.6, 1.0)
    fold_bow_m: float = 0.004  # largest along-path bow of a fold across its span
    rugae_spacing_m: tuple[float, float] = (0.008, 0.014)  # stomach rugae: ridge spacing
    rugae_height_m: tuple[float, float] = (0.002, 0.005)
    rugae_width_m: float = 0.002  # ridge Gaussian sigma
    rugae_wave_m: float = 0.004  # sideways waviness amplitude
    rugae_wavelength_m: tuple[float, float] = (0.03, 0.06)  # waviness wavelength along a ruga
    rugae_segment_m: float = 0.05  # typical length of a continuous ruga
    wrinkle_spacing_m: tuple[float, float] = (0.005, 0.009)  # longitudinal wrinkles, across spacing
    wrinkle_height_m: float = 0.0005
    bump_height_m: float = 0.0012  # low-frequency bumps, largest height
    bump_wavelength_m: tuple[float, float] = (0.02, 0.06)
    crumple_height_m: float = 0.0012  # crumpled micro-folds of the opened organ: crest height (0: none)
    crumple_wavelength_m: tuple[float, float] = (0.006, 0.014)  # their noise wavelengths (crests ~1/4 apart)
    crumple_sharpness: float = 2.0  # crest sharpness (exponent of the ridged noise)
    ring_spacing_m: float = 0.0006  # L/Z: along the path; O: between meridians at the tissue's outer edge
    segments_across: int = 160  # L/Z: tissue segments from one lap edge to the other
    bowl_segments: int = 120  # O: tissue segments along a meridian, pole to lap edge
    texture_tile_m: tuple[float, float] = (0.32, 0.16)  # tissue surface per texture repeat along u, v
    channel_extension_m: float = 0.015  # bare foam channel beyond each tissue end, then a foam end wall (L, Z)
    foam_cell_m: float = 0.0015  # foam heightfield grid spacing
    foam_drop_m: float = 0.002  # foam under the tissue lap sinks this far below the top
    foam_tile_m: float = 0.08  # foam surface per foam-texture repeat
    foam_sides: bool = True  # add the block's four vertical side faces


@dataclass(frozen=True)
class Scaffold:
    """A generated bench scene.

    mesh: the tissue; mesh.centerline is the camera path, one sample per ring. Tissue
    vertex (i, j) is vertex i * (M + 1) + j for path rings i < N (the layout of
    `tube_mesh`; O appends the gap meridians after them). radius: (N, M) float32 distance
    (m) from path sample i to tissue vertex (i, j), j < M (M = segments across; the last
    column, the far lap edge, is left out as tube_mesh leaves out its seam duplicate), so
    `sample_polyps` works on it. clear_radius: (N,) float32 exact distance (m) from each
    path sample to the nearest tissue or foam triangle. foam: the foam's visible surfaces.
    shape: "L", "Z" or "O"; channel_radius: R (m); top_z: the block's top plane (m).
    """

    mesh: OrganMesh
    radius: np.ndarray
    clear_radius: np.ndarray
    foam: SurfaceMesh
    shape: str
    channel_radius: float = 0.0
    top_z: float = 0.0

    def organ_geometry(self) -> OrganGeometry:
        """The tissue as the generic organ result (mesh, per-ring radii, free radius)."""
        return OrganGeometry(self.mesh, self.radius, self.clear_radius)
