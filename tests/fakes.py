"""A stand-in renderer for pipeline tests that need no pixels from GL (runs without a GL context).

`FakeRenderer` implements synth.render.interface.Renderer: deterministic layers of the right
shapes from the pose and the light gain (so the light control, streams, resume and the
parallel scheduler all run), no OpenGL. `fake_renderer` is the module-level factory the
pipeline and its spawned workers call (pickled by name).
"""

from __future__ import annotations

import numpy as np

from synth.light_pass import probe_plan


class FakeRenderer:
    def __init__(self, views, probe_views) -> None:
        self.views, self.probe_views = tuple(views), tuple(probe_views)
        self.closed = False
        self.frames = 0

    def render(self, pose_c2w: np.ndarray, light_gain: float = 1.0, probe: bool = False) -> dict[str, np.ndarray]:
        if self.closed:
            raise RuntimeError("render after close")
        views = self.probe_views if probe else self.views
        if not views:
            raise ValueError("this renderer has no probe views")
        width = max(v.pinhole.width for v in views)
        height = sum(v.pinhole.height for v in views)
        rows = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None]
        cols = np.linspace(0.0, 1.0, width, dtype=np.float32)[None, :]
        shift = float(np.sum(pose_c2w[:3, 3])) * 50.0
        depth = (0.02 + 0.01 * rows + 0.005 * cols + 0.0 * shift).astype(np.float32)
        value = np.clip(0.3 * light_gain * (0.5 + 0.5 * np.sin(6.0 * cols + 4.0 * rows + shift)), 0.0, 1.0)
        rgb = np.round(255.0 * np.stack([value, 0.7 * value, 0.6 * value], axis=-1)).astype(np.uint8)
        self.frames += not probe
        labels = (np.sin(9.0 * cols - 5.0 * rows + shift) > 0.7).astype(np.uint8)  # a few "polyp" bands
        return {"rgb": rgb, "depth": depth, "labels": labels}

    def gl_info(self) -> dict[str, str]:
        return {"renderer": "fake (tests/fakes.py)", "version": "0"}

    def close(self) -> None:
        self.closed = True


def fake_renderer(scene, timer=None, probe: bool = False) -> FakeRenderer:
    """The factory `synth.pipeline.render_sequence(..., renderer_factory=fake_renderer)` takes."""
    coarse = probe_plan(scene) if probe else None
    return FakeRenderer(scene.plan.views, coarse.views if coarse else ())


class DyingRenderer(FakeRenderer):
    """The stand-in renderer whose process dies (os._exit, as a killed worker would) after
    `DYING_AFTER_FRAMES` frames, once: the first time, it leaves a marker file in the folder named
    by the environment variable SYNTH_TEST_DIE_MARKER_DIR; with the marker there it lives."""

    def __init__(self, views, probe_views, marker) -> None:
        super().__init__(views, probe_views)
        self.marker = marker

    def render(self, pose_c2w, light_gain=1.0, probe=False):
        import os

        out = super().render(pose_c2w, light_gain, probe)
        if not probe and self.frames > DYING_AFTER_FRAMES and not self.marker.exists():
            self.marker.write_text(str(os.getpid()))
            os._exit(17)
        return out


DYING_AFTER_FRAMES = 3


def dying_fake_renderer(scene, timer=None, probe: bool = False) -> DyingRenderer:
    import os
    from pathlib import Path

    coarse = probe_plan(scene) if probe else None
    marker = Path(os.environ["SYNTH_TEST_DIE_MARKER_DIR"]) / f"died-{scene.config.sequence_name}"
    return DyingRenderer(scene.plan.views, coarse.views if coarse else (), marker)
