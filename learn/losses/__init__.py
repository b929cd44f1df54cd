"""Self-supervised losses: SSIM, brightness-aware photometric, smoothness, geometry; pose priors."""

from learn.losses.brightness import BRIGHTNESS_MODES, BrightnessAlignment, align_brightness
from learn.losses.photometric import PhotoGeometricLoss, photo_geometric_loss
from learn.losses.pose_prior import (
    RotationPrior,
    TranslationDirectionPrior,
    TranslationLengthPrior,
    rotation_prior,
    translation_direction_prior,
    translation_length_prior,
)
from learn.losses.smoothness import EdgeAwareSmoothness, edge_aware_smoothness
from learn.losses.ssim import SSIM, ssim_dissimilarity
from learn.losses.supervised import (
    RelativePoseLoss,
    ScaleInvariantLogLoss,
    relative_pose_loss,
    scale_invariant_log_loss,
)

__all__ = [
    "BRIGHTNESS_MODES", "BrightnessAlignment", "align_brightness", "PhotoGeometricLoss", "photo_geometric_loss",
    "RotationPrior", "rotation_prior", "TranslationLengthPrior", "translation_length_prior",
    "TranslationDirectionPrior", "translation_direction_prior",
    "EdgeAwareSmoothness", "edge_aware_smoothness", "SSIM", "ssim_dissimilarity",
    "RelativePoseLoss", "ScaleInvariantLogLoss", "relative_pose_loss", "scale_invariant_log_loss",
]
