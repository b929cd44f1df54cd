"""Choosing the OpenGL platform (EGL or OSMesa) for headless rendering, lazily.

PyOpenGL fixes its platform when OpenGL is first imported, so `select_platform` must run
before anything imports pyrender or OpenGL; a process can use only one platform.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import TypeVar

from synth.errors import GLPlatformError

__all__ = ["PLATFORMS", "GLPlatformError", "select_platform"]

T = TypeVar("T")

PLATFORMS = ("egl", "osmesa")


def select_platform(name: str) -> None:
    """Make PyOpenGL use `name` ('egl' or 'osmesa'). Raises ValueError for other names and
    GLPlatformError if OpenGL was already loaded with another platform."""
    if name not in PLATFORMS:
        raise ValueError(f"unknown GL platform {name!r}; allowed: {', '.join(PLATFORMS)}")
    current = os.environ.get("PYOPENGL_PLATFORM")
    if "OpenGL" in sys.modules and current != name:
        raise GLPlatformError(
            f"OpenGL is already loaded with platform {current!r} in this process; "
            f"cannot switch to {name!r}"
        )
    os.environ["PYOPENGL_PLATFORM"] = name


def open_context(platform: str, make: Callable[[], T]) -> T:
    """Select `platform`, then call `make` (which creates the GL context); any failure
    becomes a GLPlatformError that names the platform, the cause and what to install."""
    select_platform(platform)
    try:
        return make()
    except Exception as exc:  # noqa: BLE001 - any failure here means: no context
        other = [p for p in PLATFORMS if p != platform][0]
        hint = {
            "egl": "EGL needs libEGL with a Mesa or NVIDIA driver (Debian: libegl1 libegl-mesa0)",
            "osmesa": "OSMesa needs libOSMesa (Debian: libosmesa6) and PyOpenGL >= 3.1.5",
        }[platform]
        raise GLPlatformError(
            f"cannot start OpenGL with --gl {platform}: {type(exc).__name__}: {exc}. "
            f"{hint}; or try --gl {other}"
        ) from exc
