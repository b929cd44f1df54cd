"""Every organ with every camera preset renders (two small frames each)."""

import dataclasses

import numpy as np
import pytest

from synth.config import ORGANS, load_config, parse_assignment
from synth.geometry.render_plan import plan_render
from synth.render.distortion import distort_depth, distort_rgb
from synth.render.frames import make_renderer
from synth.resources import camera_names, load_camera, load_rig
from synth.scene import build_scene

pytestmark = [pytest.mark.gl, pytest.mark.slow]

SMALL = ["texture.height_px=256", "texture.width_px=512", "texture.texel_size_m=0.00064"]


@pytest.mark.parametrize("organ", ORGANS)
def test_every_camera_renders_every_organ(organ):
    cfg = load_config(overrides=[{"organ": organ, "frames": 3}, *(parse_assignment(a) for a in SMALL)])
    base = build_scene(cfg)
    failures = []
    for name in camera_names():
        camera = load_camera(name)
        if load_rig(name) is not None:
            continue  # rigs are the same presets as their cameras (tested in test_streams)
        scene = dataclasses.replace(base, camera=camera, plan=plan_render(camera),
                                    config=dataclasses.replace(cfg, camera=name))
        renderer = make_renderer(scene)
        try:
            frames = [tuple(renderer.render(scene.trajectory.poses[i]).values()) for i in (0, 2)]
        finally:
            renderer.close()
        valid = camera.valid_pixels()
        for i, (rgb, depth, _) in zip((0, 2), frames, strict=True):
            rgb, depth = distort_rgb(rgb, scene.plan.maps), distort_depth(depth, scene.plan.maps)
            seen = (depth[valid] > 0).mean()
            lit = (rgb[valid].max(axis=-1) > 10).mean()
            if rgb.shape != (camera.height, camera.width, 3) or seen < 0.99 or lit < 0.3 or depth[~valid].any():
                failures.append((name, i, rgb.shape, round(float(seen), 3), round(float(lit), 3)))
    assert not failures, failures
    assert np.isfinite(depth).all()
