"""The renderer's speed-ups are lossless: masked unread pixels, portal occlusion culling and
cached uniforms change no output pixel, while they do skip work."""

from __future__ import annotations

import numpy as np
import pytest

from synth.config import load_config
from synth.geometry.render_plan import RenderPlan, plan_render, unused_rectangles, view_sample_masks
from synth.render import gl_passes as renderer_module
from synth.render.chunks import chunk_faces
from synth.render.distortion import distort_depth, distort_labels, distort_rgb
from synth.render.occlusion import camera_chunk, guarding_portals, ring_radii, tube_portals
from synth.render.renderer import PyrenderEndoscopeRenderer
from synth.resources import load_camera
from synth.scene import build_scene

SMALL_TEXTURE = {"texture": {"height_px": 256, "width_px": 512, "texel_size_m": 0.00064}}


@pytest.mark.parametrize("camera", ["mirocam", "mirocam-fisheye"])
def test_view_sample_masks_cover_every_bilinear_footprint(camera):
    plan: RenderPlan = plan_render(load_camera(camera))
    masks = view_sample_masks(plan, margin_px=0)
    m = plan.maps
    x, y = m.map_x[m.valid], m.map_y[m.valid]
    for view, used in zip(plan.views, masks, strict=True):
        rows = np.floor(y).astype(int) - view.row_offset
        sel = (rows >= 0) & (rows < view.pinhole.height - 1)
        c = np.floor(x[sel]).astype(int)
        for dy in (0, 1):
            for dx in (0, 1):
                assert used[rows[sel] + dy, np.minimum(c + dx, view.pinhole.width - 1)].all()
        assert not used.all()  # something is left to skip
    grown = view_sample_masks(plan, margin_px=1)
    assert all((g >= u).all() and g.sum() > u.sum() for g, u in zip(grown, masks, strict=True))


def test_unused_rectangles_never_touch_used_pixels():
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[:97, :120]
    used = (xx - 60) ** 2 + (yy - 45) ** 2 < 40**2
    used[80:85, 10:12] = True
    used &= rng.random(used.shape) > 0.05  # holes inside stay unmasked, never masked
    rects = unused_rectangles(used, band_rows=8)
    covered = np.zeros_like(used)
    for x, y, w, h in rects:
        assert w > 0 and h > 0
        assert not used[y:y + h, x:x + w].any()
        covered[y:y + h, x:x + w] = True
    assert covered.sum() > 0.3 * (~used).sum()
    assert unused_rectangles(np.zeros((5, 7), bool)) == [(0, 0, 7, 5)]
    with pytest.raises(ValueError, match="band_rows"):
        unused_rectangles(used, band_rows=0)


def test_tube_portals_lie_on_the_shared_ring_planes():
    scene = build_scene(load_config(None, [SMALL_TEXTURE, {"frames": 10, "out": "/tmp/unused"}]))
    mesh = scene.organ.mesh
    chunks = chunk_faces(mesh, 0.04)
    portals, ring_chunk = tube_portals(mesh.vertices, mesh.ring, mesh.centerline.points, mesh.faces, chunks)
    assert len(portals) == len(chunks) - 1
    assert np.all(np.diff(ring_chunk) >= 0) and ring_chunk[0] == 0 and ring_chunk[-1] == len(chunks) - 1
    for k, portal in enumerate(portals):
        shared = set(mesh.faces[chunks[k]].ravel()) & set(mesh.faces[chunks[k + 1]].ravel())
        ring_vertices = {tuple(v) for v in mesh.vertices[sorted(shared)]}
        assert {tuple(v) for v in portal.vertices[1:]} <= ring_vertices  # the shared ring
        # planar: every vertex within 1 um of the plane through the centre point
        centred = portal.vertices.astype(np.float64) - portal.vertices[0]
        normal = np.linalg.svd(centred[1:])[2][-1]
        assert np.abs(centred @ normal).max() < 1e-6
        assert portal.faces.max() == len(portal.vertices) - 1


def test_camera_chunk_is_the_nearest_rings_unless_distant_loops_are_as_near():
    # A U-shaped centerline: 30 rings along +x at y = 0, then back along -x at y = 0.05 m.
    x = np.linspace(0.0, 0.29, 30)
    centres = np.concatenate([np.stack([x, np.zeros(30), np.zeros(30)], 1),
                              np.stack([x[::-1], np.full(30, 0.05), np.zeros(30)], 1)])
    ring_chunk = np.arange(60) // 10  # six chunks of ten rings
    radii = np.full(60, 0.02)
    assert camera_chunk(np.array([0.105, 0.0, 0.01]), centres, radii, ring_chunk, 0.01) == 1
    assert camera_chunk(np.array([0.285, 0.045, 0.0]), centres, radii, ring_chunk, 0.01) == 3
    # between the two arms, within reach of both: ambiguous, nothing may be culled
    assert camera_chunk(np.array([0.10, 0.024, 0.0]), centres, radii, ring_chunk, 0.01) is None
    assert guarding_portals(6, None) == {}


def test_ring_radii_are_the_largest_vertex_distance_per_ring():
    centres = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    verts = np.array([[0.0, 1, 0], [0.0, 0, 2], [1.0, 3, 0], [5.0, 5, 5]])
    np.testing.assert_allclose(ring_radii(verts, np.array([0, 0, 1, -1]), centres), [2.0, 3.0])


def test_guarding_portals_sit_between_camera_and_chunk():
    guard = guarding_portals(8, camera_chunk=3)
    assert set(guard) == {0, 1, 5, 6, 7}
    assert guard[5] == 4 and guard[7] == 6 and guard[1] == 1 and guard[0] == 0
    assert guarding_portals(3, camera_chunk=1) == {}


def _render_all(scene, poses, **kwargs):
    renderer = PyrenderEndoscopeRenderer(
        scene.organ.mesh, scene.texture, scene.plan.views, scene.lighting, scene.camera.leds,
        extra_surfaces=[p.mesh for p in scene.polyps], **kwargs,
    )
    try:
        frames = []
        for pose in poses:
            rgb, depth, labels = renderer.render(pose).values()
            maps = scene.plan.maps
            frames.append((distort_rgb(rgb, maps), distort_depth(depth, maps), distort_labels(labels, maps)))
        return frames, dict(renderer.chunk_stats)
    finally:
        renderer.close()


@pytest.mark.parametrize("overrides", [
    {},
    {"camera": "mirocam-fisheye", "polyps": {"count": 6}},
    {"organ": "small-intestine"},
])
@pytest.mark.gl
def test_masking_culling_and_uniform_caching_change_no_output_pixel(overrides, monkeypatch):
    cfg = load_config(None, [SMALL_TEXTURE, overrides, {"frames": 600, "out": "/tmp/unused"}])
    scene = build_scene(cfg)
    poses = scene.trajectory.poses[np.linspace(0, 599, 10).astype(int)]
    with monkeypatch.context() as m:
        m.setattr(renderer_module, "_cache_uniforms", lambda program: None)
        reference, _ = _render_all(scene, poses, used_pixels=None, occlusion_culling=False)
    fast, stats = _render_all(scene, poses, used_pixels=view_sample_masks(scene.plan), occlusion_culling=True)
    for (rgb0, d0, l0), (rgb1, d1, l1) in zip(reference, fast, strict=True):
        np.testing.assert_array_equal(rgb1, rgb0)
        np.testing.assert_array_equal(d1, d0)
        np.testing.assert_array_equal(l1, l0)
    assert stats["culled"] > 0, stats  # the culling did skip chunks


@pytest.mark.gl
def test_resume_accepts_another_chunk_length_and_completes_identically(tmp_path):
    from tests.conftest import render_small

    out = tmp_path / "o"
    assert render_small(out, frames=3) == 0
    seq = out / "colon_mirocam_seed0003"
    frame = seq / "Frames" / "image_000001.png"
    depth = seq / "Pixelwise Depths" / "depth_000001.exr"
    before = frame.read_bytes(), depth.read_bytes()
    frame.unlink()
    depth.unlink()
    # chunk length changes how fast frames render, not what they hold
    assert render_small(out, frames=3, extra=["--resume", "--set", "render.chunk_length_m=0.03"]) == 0
    assert (frame.read_bytes(), depth.read_bytes()) == before
