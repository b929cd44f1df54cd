"""Evaluation metrics: trajectory (ATE, RPE after Umeyama alignment) and depth (Eigen set, SimCol3D).

Pure numpy; evo is used only by the tests, as a reference implementation.
"""

from learn.metrics.depth import depth_metrics, median_depth_prior, median_scaled_errors, simcol_metrics
from learn.metrics.trajectory import (
    align_trajectory,
    associate,
    ate,
    constant_velocity_baseline,
    rpe,
    umeyama_alignment,
    zero_motion_baseline,
)

__all__ = [
    "align_trajectory",
    "associate",
    "ate",
    "constant_velocity_baseline",
    "depth_metrics",
    "median_depth_prior",
    "median_scaled_errors",
    "rpe",
    "simcol_metrics",
    "umeyama_alignment",
    "zero_motion_baseline",
]
