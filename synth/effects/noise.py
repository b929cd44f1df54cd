"""6. Sensor noise in linear units: shot noise (Poisson-like) plus Gaussian read noise.

Per pixel and channel, x' = x + sqrt(gain * x + read_std^2) * n, n ~ N(0, 1): the Gaussian
limit of Poisson photon noise with `gain` linear units per photo-electron (variance
gain * x, i.e. a full well of 1 / gain electrons at x = 1) plus read noise of std read_std.
Drawn from frame_rng(seed, frame_index, "noise") (`frame_normals`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtri

from synth.effects.context import EffectContext, fail, frame_rng


@dataclass(frozen=True)
class NoiseParams:
    """gain: linear units per electron (shot-noise variance = gain * signal); read_std: read
    noise std in linear units."""

    enabled: bool = False
    gain: float = 3.0e-4
    read_std: float = 0.004

    def __post_init__(self) -> None:
        if not self.gain >= 0:
            fail(f"'effects.noise.gain' must be >= 0, got {self.gain!r}")
        if not self.read_std >= 0:
            fail(f"'effects.noise.read_std' must be >= 0, got {self.read_std!r}")


def noise_std(lin: np.ndarray, p: NoiseParams) -> np.ndarray:
    """Noise std (same shape as `lin`) of the model at linear signal `lin`."""
    return np.sqrt(np.float32(p.gain) * np.maximum(lin, 0.0) + np.float32(p.read_std**2))


# Standard normal quantiles at the centres of 65536 equal-probability bins: a frame's normals
# are this table indexed by 16-bit words of its random stream (3x faster than
# Generator.standard_normal at 320 x 320 x 3; the tails end at 4.3 sigma, probability 1.5e-5).
_NORMAL_TABLE = ndtri((np.arange(65536, dtype=np.float64) + 0.5) / 65536.0).astype(np.float32)


def frame_normals(seed: int, frame_index: int, shape: tuple[int, ...]) -> np.ndarray:
    """`shape` float32 standard normals of one frame's noise, from frame_rng(seed, frame_index,
    "noise") through the quantile table."""
    n = int(np.prod(shape))
    words = np.frombuffer(frame_rng(seed, frame_index, "noise").bytes(2 * n), dtype=np.uint16)
    return np.take(_NORMAL_TABLE, words).reshape(shape)


def apply_noise(lin: np.ndarray, ctx: EffectContext, p: NoiseParams) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 3) linear plus noise (a new array)."""
    if p.gain == 0 and p.read_std == 0:
        return lin
    n = ctx.normals if ctx.normals is not None else frame_normals(ctx.seed, ctx.frame_index, lin.shape)
    std = np.maximum(lin, np.float32(0.0))
    std *= np.float32(p.gain)
    std += np.float32(p.read_std**2)
    np.sqrt(std, out=std)
    std *= n
    std += lin
    return std


# The noise the GL device chain draws (synth/render/shaders/device_chain.frag): a counter-based
# hash of (pixel, frame key), so that any GPU or CPU driver draws the same numbers for a pixel
# without a random stream. `hash_normals` is its NumPy twin (the tested reference).
_PCG_MUL, _PCG_INC = np.uint32(1664525), np.uint32(1013904223)
_HASH_SALT = np.array([0x9E3779B9, 0x85EBCA6B, 0xC2B2AE35], dtype=np.uint32)


def gl_noise_key(seed: int, frame_index: int) -> int:
    """The 32-bit key of one frame's hash noise, from frame_rng(seed, frame_index, "noise")."""
    return int(frame_rng(seed, frame_index, "noise").integers(0, 2**32, dtype=np.uint64))


def _pcg3d(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """pcg3d (Jarzynski and Olano 2020) on uint32 arrays, wrapping as GLSL's uint does."""
    with np.errstate(over="ignore"):
        x, y, z = x * _PCG_MUL + _PCG_INC, y * _PCG_MUL + _PCG_INC, z * _PCG_MUL + _PCG_INC
        x = x + y * z
        y = y + z * x
        z = z + x * y
        x, y, z = x ^ (x >> np.uint32(16)), y ^ (y >> np.uint32(16)), z ^ (z >> np.uint32(16))
        x = x + y * z
        y = y + z * x
        z = z + x * y
    return x, y, z


def hash_normals(height: int, width: int, key: int) -> np.ndarray:
    """(height, width, 3) float32 standard normals of the GL chain's noise for frame key `key`
    (`gl_noise_key`): pcg3d of (column, row, key), Box-Muller on 24-bit uniforms."""
    rows, cols = np.mgrid[0:height, 0:width].astype(np.uint32)
    a = _pcg3d(cols, rows, np.full_like(cols, np.uint32(key)))
    b = _pcg3d(*(a[i] ^ _HASH_SALT[i] for i in range(3)))
    scale = np.float32(1.0 / 16777216.0)
    u = [((v >> np.uint32(8)).astype(np.float32) + np.float32(0.5)) * scale for v in (a[0], a[1], a[2], b[0])]
    two_pi = np.float32(2.0 * np.pi)
    r1, r2 = np.sqrt(np.float32(-2.0) * np.log(u[0])), np.sqrt(np.float32(-2.0) * np.log(u[2]))
    return np.stack([r1 * np.cos(two_pi * u[1]), r1 * np.sin(two_pi * u[1]), r2 * np.cos(two_pi * u[3])], axis=-1)
