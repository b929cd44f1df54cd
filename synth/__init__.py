"""synth: procedural capsule-endoscopy scenes rendered with exact depth and pose."""

__version__ = "0.2.0"
