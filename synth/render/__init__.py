"""Rendering: the GL platform, the pyrender-backed endoscope renderer, lens distortion."""
