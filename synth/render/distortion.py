"""Applying a camera's lens distortion to pinhole renders with precomputed maps."""

from __future__ import annotations

import cv2
import numpy as np

from synth.geometry.camera import DistortionMaps


def distort_rgb(rgb: np.ndarray, maps: DistortionMaps) -> np.ndarray:
    """Resample a pinhole RGB render (h, w, 3) uint8 into the distorted frame (H, W, 3),
    bilinear; pixels outside the camera model are 0."""
    out = cv2.remap(rgb, maps.map_x, maps.map_y, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    out[~maps.valid] = 0
    return out


def distort_depth(depth: np.ndarray, maps: DistortionMaps) -> np.ndarray:
    """Resample a pinhole z-depth render (h, w) float32 into the distorted frame (H, W) with
    nearest-neighbour lookup (never blends across depth edges), converted to the camera's
    z-depth for cube-face renders; 0 where invalid."""
    out = cv2.remap(depth, maps.map_x, maps.map_y, cv2.INTER_NEAREST,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    if maps.depth_scale is not None:
        out *= maps.depth_scale  # a face's z-depth -> the camera's z-depth
    out[~maps.valid] = 0
    return out


def distort_labels(labels: np.ndarray, maps: DistortionMaps) -> np.ndarray:
    """Resample a pinhole label image (h, w) uint8 (e.g. the polyp mask) with
    nearest-neighbour lookup; 0 where invalid."""
    out = cv2.remap(labels, maps.map_x, maps.map_y, cv2.INTER_NEAREST,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    out[~maps.valid] = 0
    return out


# How each render layer is resampled into the distorted frame (a new layer adds its entry).
LAYER_RESAMPLERS = {"rgb": distort_rgb, "depth": distort_depth, "labels": distort_labels}


def distort_layers(layers: dict[str, np.ndarray], maps: DistortionMaps, names: tuple[str, ...] | None = None
                   ) -> dict[str, np.ndarray]:
    """Resample the render layers `names` (default: all) into the distorted frame, each with its
    resampler from LAYER_RESAMPLERS (RGB bilinear, depth and labels nearest)."""
    names = tuple(layers) if names is None else names
    return {k: LAYER_RESAMPLERS[k](layers[k], maps) for k in names}
