"""The `synth augment` operations: their dataclasses, parsing and command-line arguments.

`AugmentOps` holds the requested operations; they are applied in the fixed order
APPLY_ORDER whatever the order on the command line (see synth.augment for what each does).
Every parser raises ConfigError with a one-line message naming the flag and what it expects.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from synth.effects import DefocusParams
from synth.errors import ConfigError

APPLY_ORDER = ("fps", "fisheye", "resize", "vignette", "dof", "blur")
GEOMETRIC_OPS = ("fisheye", "resize")
MAX_SIZE_PX = 8192


@dataclass(frozen=True)
class BlurOp:
    """Gaussian blur: kernel ksize x ksize (odd px), sigma_px (0: OpenCV default), repeat passes."""

    ksize: int
    sigma_px: float = 0.0
    repeat: int = 1


@dataclass(frozen=True)
class DofOp:
    """Defocus with the in-focus range [near_m, far_m] metres (see synth.effects.defocus)."""

    near_m: float
    far_m: float
    coc_at_limits_px: float = DefocusParams.coc_at_limits_px


@dataclass(frozen=True)
class AugmentOps:
    """The requested operations (None: not requested); applied in APPLY_ORDER."""

    fps: float | None = None
    fisheye: float | None = None
    resize: tuple[int, int | None] | None = None  # (width, height or None = keep the aspect ratio)
    vignette: float | None = None
    dof: DofOp | None = None
    blur: BlurOp | None = None

    @property
    def requested(self) -> tuple[str, ...]:
        return tuple(name for name in APPLY_ORDER if getattr(self, name) is not None)


def _numbers(flag: str, text: str, n_min: int, n_max: int, usage: str) -> list[float]:
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if not n_min <= len(values) <= n_max or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{flag} expects {usage}, got {text!r}")
    return values


def parse_resize(text: str) -> tuple[int, int | None]:
    """Text W or WxH -> (width px, height px or None = keep the aspect ratio)."""
    usage = "W or WxH in pixels (e.g. 200 or 256x192)"
    parts = str(text).lower().split("x")
    try:
        sizes = [int(p) for p in parts]
    except ValueError:
        sizes = []
    if len(sizes) not in (1, 2) or any(not 1 <= s <= MAX_SIZE_PX for s in sizes):
        raise ConfigError(f"--resize expects {usage}, each 1..{MAX_SIZE_PX}, got {text!r}")
    return (sizes[0], sizes[1] if len(sizes) == 2 else None)


def parse_blur(text: str) -> BlurOp:
    """Text K[,SIGMA[,REPEAT]] -> BlurOp (odd kernel px, sigma px, passes)."""
    usage = "KSIZE[,SIGMA_PX[,REPEAT]] (e.g. 7,20,5: 7x7 kernel, sigma 20 px, 5 passes)"
    v = _numbers("--blur", text, 1, 3, usage)
    k, sigma, repeat = v[0], v[1] if len(v) > 1 else 0.0, v[2] if len(v) > 2 else 1.0
    if k != int(k) or int(k) < 1 or int(k) % 2 == 0 or int(k) > 255:
        raise ConfigError(f"--blur kernel size must be an odd integer 1..255, got {text!r}")
    if sigma < 0:
        raise ConfigError(f"--blur sigma must be >= 0 px, got {text!r}")
    if repeat != int(repeat) or not 1 <= repeat <= 100:
        raise ConfigError(f"--blur repeat count must be an integer 1..100, got {text!r}")
    return BlurOp(int(k), float(sigma), int(repeat))


def _unit_fraction(flag: str, text: str, usage: str, name: str) -> float:
    """One number in (0, 1]; `usage` and `name` word the error messages."""
    v = _numbers(flag, text, 1, 1, f"{usage} in (0, 1]")[0]
    if not 0.0 < v <= 1.0:
        raise ConfigError(f"{flag} {name} must be in (0, 1], got {text!r}")
    return v


def parse_fisheye(text: str) -> float:
    """Fisheye strength in (0, 1]."""
    return _unit_fraction("--fisheye", text, "a strength", "strength")


def parse_vignette(text: str) -> float:
    """Vignetting corner brightness factor in (0, 1]."""
    return _unit_fraction("--vignette", text, "a corner brightness factor", "corner factor")


def parse_dof(text: str) -> DofOp:
    """Text NEAR,FAR[,COC_PX] (metres, px) -> DofOp."""
    v = _numbers("--dof", text, 2, 3, "NEAR,FAR[,COC_PX] in metres (e.g. 0.007,0.02)")
    if not 0.0 < v[0] < v[1]:
        raise ConfigError(f"--dof needs 0 < NEAR < FAR metres, got {text!r}")
    if len(v) > 2 and not v[2] > 0:
        raise ConfigError(f"--dof circle of confusion must be positive px, got {text!r}")
    return DofOp(v[0], v[1], v[2] if len(v) > 2 else DefocusParams.coc_at_limits_px)


def parse_fps(text: str) -> float:
    """Target frame rate in Hz (> 0)."""
    f = _numbers("--fps", text, 1, 1, "a frame rate in Hz")[0]
    if not f > 0:
        raise ConfigError(f"--fps must be positive, got {text!r}")
    return f


_PARSERS = {"fps": parse_fps, "fisheye": parse_fisheye, "resize": parse_resize, "vignette": parse_vignette,
            "dof": parse_dof, "blur": parse_blur}
_METAVARS = {"fps": "FPS", "fisheye": "STRENGTH", "resize": "W|WxH", "vignette": "CORNER_FACTOR",
             "dof": "NEAR,FAR[,COC_PX]", "blur": "KSIZE[,SIGMA[,REPEAT]]"}
_HELP = {
    "fps": "keep every k-th frame for this rate (source fps / integer)",
    "fisheye": "resample into a stronger barrel-distortion camera, strength in (0, 1]",
    "resize": "new size in pixels (W keeps the aspect ratio); K scaled exactly",
    "vignette": "lens vignetting: corner brightness relative to the centre, in (0, 1]",
    "dof": "depth-of-field blur for the in-focus range NEAR..FAR metres",
    "blur": "Gaussian blur: odd kernel size, sigma px (0: from the kernel), passes",
}


def parse_ops(argv: Sequence[str]) -> AugmentOps:
    """['--resize', '200', '--blur=7,20,5', ...] -> AugmentOps. Raises ConfigError."""
    values: dict[str, Any] = {}
    tokens = list(argv)
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        name, _, inline = tok[2:].partition("=") if tok.startswith("--") else ("", "", "")
        if name not in _PARSERS:
            raise ConfigError(f"unknown augment operation {tok!r}; allowed: {', '.join('--' + n for n in APPLY_ORDER)}")
        if name in values:
            raise ConfigError(f"--{name} given twice")
        if inline:
            raw = inline
        elif i + 1 < len(tokens):
            i += 1
            raw = tokens[i]
        else:
            raise ConfigError(f"--{name} expects a value ({_METAVARS[name]})")
        values[name] = _PARSERS[name](raw)
        i += 1
    return AugmentOps(**values)


def ops_from_args(args: argparse.Namespace) -> AugmentOps:
    """AugmentOps from the namespace of `add_augment_arguments` (values still strings)."""
    return AugmentOps(**{name: _PARSERS[name](getattr(args, name)) for name in APPLY_ORDER
                         if getattr(args, name, None) is not None})


def add_augment_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the `synth augment` arguments to `parser` (a subparser)."""
    parser.add_argument("sequence", metavar="SEQ", help="sequence folder written by `synth render`")
    parser.add_argument("--out", required=True, metavar="OUT", help="new sequence folder to write")
    for name in APPLY_ORDER:
        parser.add_argument(f"--{name}", metavar=_METAVARS[name], help=_HELP[name])
    parser.add_argument("--overwrite", action="store_true", help="replace OUT if it holds a sequence")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


__all__ = ["APPLY_ORDER", "GEOMETRIC_OPS", "MAX_SIZE_PX", "AugmentOps", "BlurOp", "DofOp", "add_augment_arguments",
           "ops_from_args", "parse_blur", "parse_dof", "parse_fisheye", "parse_fps", "parse_ops", "parse_resize",
           "parse_vignette"]
