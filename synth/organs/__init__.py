"""Procedural organ geometry (backend-free meshes)."""
