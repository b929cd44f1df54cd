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


def short(value: object, limit: int = 80) -> str:
    """repr(value) cut to at most `limit` characters, in bounded time and memory.

    For the values quoted in error messages: a hostile config can hold a huge or deeply
    shared structure (a YAML alias bomb expands to billions of items), whose full repr would
    take minutes and gigabytes. Containers are shown a few items and levels deep ('...' for
    the rest), long strings are cut."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: max(limit - 3, 0)] + "..."


def _bounded_repr():
    import reprlib

    r = reprlib.Repr()
    r.maxlevel = 3
    r.maxtuple = r.maxlist = r.maxarray = r.maxdict = r.maxset = r.maxfrozenset = r.maxdeque = 4
    r.maxstring = r.maxother = r.maxlong = 80
    return r


_REPR = _bounded_repr()
