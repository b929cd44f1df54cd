"""The errors a user can cause, each with a one-line message (the CLIs print it and exit 2).

Every such error derives from `UserError`, so the command-line front ends catch exactly these
and let anything else (a bug) surface as a traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """Base of every error caused by the user's input; the message is one line."""


class ConfigError(UserError, ValueError):
    """A configuration value is invalid."""


class DataError(UserError, ValueError):
    """An input dataset or sequence folder is missing, incomplete or malformed."""


class GLPlatformError(UserError, RuntimeError):
    """No usable OpenGL platform (EGL / OSMesa) for off-screen rendering."""


class ExperimentError(UserError, ValueError):
    """An experiment file is invalid or its results cannot be produced."""
