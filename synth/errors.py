"""The errors a user can cause, each with a one-line message (the CLI prints it and exits 2)."""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration value is invalid; the message is one line for the user."""
