"""Procedural textures (seeded, no image assets)."""
