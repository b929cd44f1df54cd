"""The artefact class codes of the Artefacts/ stream (8-bit PNG, one code per pixel).

The codes are fixed (readers rely on them), listed here and in docs/look.md. Where two
artefacts overlap, the one nearer the camera wins (lens fouling over anything behind the dome).
Every class is rendered (bubbles, fluid, residue and mucus in the scene, lens fouling on the dome).
"""

from __future__ import annotations

ARTEFACT_CLASSES: dict[str, int] = {
    "none": 0,
    "bubble": 1,
    "fluid": 2,
    "residue": 3,
    "mucus": 4,
    "lens_fouling": 5,
}
RENDERED = ("bubble", "fluid", "residue", "mucus", "lens_fouling")  # the classes a render can produce today
