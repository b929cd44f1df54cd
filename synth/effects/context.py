"""Per-frame inputs of the lens and sensor effects, the fixed effect order, seeded streams.

Images inside the effects are float32 linear light, shape (H, W, 3), nominally in [0, 1]
(values above 1 are over-exposed and clip when re-encoded). Depth is z-depth in metres,
(H, W) float32, 0 = no surface. Pixels follow OpenCV (0-based, centres at integers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from synth.errors import ConfigError

# The order in which `apply_effects` applies the effects (also the field order of EffectsParams).
EFFECT_ORDER: tuple[str, ...] = (
    "vignetting",            # 1. lens: radial falloff (cos^4-like, or a calibrated polynomial profile)
    "defocus",               # 2. lens: depth-dependent thin-lens blur
    "motion_blur",           # 3. exposure: blur along the image motion of the pose change
    "chromatic_aberration",  # 4. lens: lateral R/B magnification
    "sensor_blur",           # 5. lens + sensor: constant Gaussian PSF (optics, pixel, demosaicing)
    "noise",                 # 6. sensor: shot + read noise
    "exposure",              # 7. sensor: auto-exposure gain times LED flicker
    "specular",              # 8. sensor: saturated highlights bloom to white
    "color_response",        # 9. ISP: white balance, saturation, per-channel response curve
    "compression",           # 10. codec: JPEG round trip (on the 8-bit image)
)
# Stable ids of the random streams: np.random.default_rng([seed, frame_index, EFFECT_IDS[name]]).
# Fixed numbers, not positions in EFFECT_ORDER: adding an effect never changes the draws of the others.
EFFECT_IDS: dict[str, int] = {
    "vignetting": 1, "defocus": 2, "motion_blur": 3, "chromatic_aberration": 4, "noise": 5, "exposure": 6,
    "specular": 7, "compression": 8, "sensor_blur": 9, "color_response": 10,
}


@dataclass(frozen=True, eq=False)
class EffectContext:
    """Everything about one frame that the effects may use besides the RGB image.

    frame_index, time_s (s), seed: identify the frame; every random draw comes from
        `frame_rng(seed, frame_index, effect)`, so any frame renders independently.
    depth: (H, W) float32 z-depth in metres, 0 = no surface (defocus, motion blur).
    camera: the camera model of the written image (motion blur; principal point).
    T_prev_from_cur: (4, 4) maps points in the current camera frame into the previous one
        (= inv(pose_prev) @ pose_cur for camera-to-world poses); None for frame 0 (no motion blur).
    mask: (H, W) bool, True where the image has content; pixels outside stay 0 after every effect.
    depth_of_field_m: (near, far) in metres, the in-focus range (defocus).
    normals: (H, W, 3) float32 standard normals the noise uses instead of its random stream
        (e.g. synth.effects.noise.hash_normals, the GL chain's noise); None: frame_rng.
    """

    frame_index: int = 0
    time_s: float = 0.0
    seed: int = 0
    depth: np.ndarray | None = None
    camera: Any = None
    T_prev_from_cur: np.ndarray | None = None
    mask: np.ndarray | None = None
    depth_of_field_m: tuple[float, float] | None = None
    normals: np.ndarray | None = None


def frame_rng(seed: int, frame_index: int, effect: str) -> np.random.Generator:
    """The random stream of `effect` for one frame: independent of render order."""
    return np.random.default_rng([int(seed), int(frame_index), EFFECT_IDS[effect]])


def principal_point(ctx: EffectContext, shape: tuple[int, ...]) -> tuple[float, float]:
    """(cx, cy) of ctx.camera's K if it has one, else the image centre, in pixels."""
    K = getattr(ctx.camera, "K", None)
    if K is not None:
        K = np.asarray(K, dtype=float)
        return float(K[0, 2]), float(K[1, 2])
    return (shape[1] - 1) / 2.0, (shape[0] - 1) / 2.0


def fail(message: str) -> None:
    """Raise ConfigError with this one-line message."""
    raise ConfigError(message)
