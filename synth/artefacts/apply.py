"""The artefacts of one frame: `ArtefactsParams` (one block per artefact) and `render_artefacts`,
which turns a rendered frame into the frame with its artefacts and their class map."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from synth.artefacts.bubbles import BubbleParams
from synth.artefacts.classes import ARTEFACT_CLASSES
from synth.artefacts.fluid import FluidParams
from synth.artefacts.lens_fouling import LensFoulingParams, apply_lens_fouling, fouling_coverage, fouling_mask
from synth.artefacts.mucus import MucusParams
from synth.artefacts.residue import ResidueParams
from synth.effects.color import to_linear, to_uint8


@dataclass(frozen=True)
class ArtefactsParams:
    """The clinical artefacts (config section `artefacts`); all off by default."""

    bubbles: BubbleParams = field(default_factory=BubbleParams)
    fluid: FluidParams = field(default_factory=FluidParams)
    residue: ResidueParams = field(default_factory=ResidueParams)
    mucus: MucusParams = field(default_factory=MucusParams)
    lens_fouling: LensFoulingParams = field(default_factory=LensFoulingParams)

    @property
    def enabled(self) -> bool:
        return any(getattr(self, f.name).enabled for f in fields(self))


def content_circle(valid: np.ndarray) -> tuple[float, float, float]:
    """(cx, cy, radius) px of the image content: its centroid and the radius of a disc of its area."""
    ys, xs = np.nonzero(valid)
    if len(xs) == 0:
        raise ValueError("the frame has no content pixels")
    return float(xs.mean()), float(ys.mean()), math.sqrt(len(xs) / math.pi)


def render_artefacts(rgb: np.ndarray, valid: np.ndarray, params: ArtefactsParams, seed: int,
                     circle: tuple[float, float, float] | None = None, labels: np.ndarray | None = None
                     ) -> dict[str, np.ndarray]:
    """(H, W, 3) uint8 frame and its (H, W) bool content mask -> {"rgb": the frame with the
    image-space artefacts (uint8; unchanged where none lies), "artefacts": (H, W) uint8 class codes
    (synth.artefacts.classes; 0 outside the content)}. Deterministic in `seed`. `circle`: the
    mask's `content_circle`, when the caller has it (it is the same for every frame). `labels`:
    the render's surface labels (synth.render.interface), which mark the bubbles (rendered in the
    scene, in the frame already)."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3 or valid.shape != rgb.shape[:2]:
        raise ValueError(f"need an (H, W, 3) uint8 frame and its (H, W) mask, got {rgb.shape} {rgb.dtype}, "
                         f"{valid.shape}")
    classes = np.zeros(rgb.shape[:2], np.uint8)
    if labels is not None:  # the fluid lies in front of the surface, the dome in front of both
        from synth.render import interface as surf

        surface = labels & surf.SURFACE_MASK
        for label, name in ((surf.SURFACE_BUBBLE, "bubble"), (surf.SURFACE_RESIDUE, "residue"),
                            (surf.SURFACE_MUCUS, "mucus")):
            classes[(surface == label) & valid] = ARTEFACT_CLASSES[name]
        classes[((labels & surf.FLUID_BIT) > 0) & valid] = ARTEFACT_CLASSES["fluid"]
    out = rgb
    if params.lens_fouling.enabled:
        circle = circle if circle is not None else content_circle(valid)
        coverage = fouling_coverage(rgb.shape[:2], circle, params.lens_fouling, seed) * valid
        touched = coverage > 0
        if touched.any():
            lin = apply_lens_fouling(to_linear(rgb), coverage, params.lens_fouling)
            out = rgb.copy()
            out[touched] = to_uint8(lin[touched][None])[0]
        classes[fouling_mask(coverage) & valid] = ARTEFACT_CLASSES["lens_fouling"]
    return {"rgb": out, "artefacts": classes}
