"""End-to-end rendering tests (Mesa EGL on the CPU)."""

import filecmp
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from synth.config import config_from_dict
from synth.deform.peristalsis import deformed_points, wall_coordinates
from synth.geometry.camera import circle_mask
from synth.geometry.transforms import invert_pose
from synth.io.camera_files import camera_from_meta, read_cam_txt, read_meta_json
from synth.io.frame_table import read_frame_table
from synth.io.images import read_depth_exr, read_depth_png16, read_rgb_png, read_scene_flow_exr
from synth.io.poses import read_tum, read_vrcaps_csv
from synth.io.waves_table import read_waves_csv
from synth.scene import build_scene
from tests.conftest import render_small
from tests.fakes import gl_renderer_announced
from tests.paths import REPO


def load(seq: Path, i: int):
    rgb = read_rgb_png(seq / "Frames" / f"image_{i:06d}.png").astype(np.float64)
    depth = read_depth_exr(seq / "Pixelwise Depths" / f"depth_{i:06d}.exr")
    return rgb, depth


@pytest.mark.gl
def test_sequence_files_and_conventions(small_sequence):
    seq = small_sequence
    meta = read_meta_json(seq / "meta.json")
    assert meta["status"] == "complete" and meta["frames"] == 4
    assert meta["camera"]["distortion"].keys() == {"k1", "k2", "p1", "p2", "k3"}
    K = read_cam_txt(seq / "cam.txt")
    np.testing.assert_allclose(K, meta["camera"]["K"])
    assert sorted(p.name for p in (seq / "Frames").iterdir()) == [f"image_{i:06d}.png" for i in range(4)]
    times, poses = read_vrcaps_csv(seq / "Poses" / "colon_position_rotation.csv")
    t_tum, p_tum = read_tum(seq / "Poses" / "trajectory_tum.txt")
    assert len(times) == 4
    np.testing.assert_allclose(times, np.arange(4) / meta["camera"]["fps"], atol=1e-6)
    np.testing.assert_allclose(poses, p_tum, atol=1e-9)
    for i in range(4):
        rgb, depth = load(seq, i)
        assert rgb.shape == (320, 320, 3) and depth.shape == (320, 320)
        png = read_depth_png16(seq / "Pixelwise Depths" / f"aov_image_{i:06d}.png", meta["depth_png"]["unit_m"])
        assert np.abs(png - depth).max() <= meta["depth_png"]["unit_m"] / 2 + 1e-7
        circle = circle_mask(320, 320, camera_from_meta(meta).image_circle)
        assert (depth[circle] > 0).mean() > 0.99  # a closed organ: every pixel sees wall
        assert not depth[~circle].any() and not rgb[~circle].any()  # black outside the image circle
        assert 0.003 < depth[depth > 0].min() and depth.max() < 1.0
    assert not list(seq.rglob(".tmp-*"))


@pytest.mark.gl
def test_frames_look_like_capsule_video(small_sequence):
    rgb, depth = load(small_sequence, 0)
    lum = rgb.mean(axis=2)
    seen = depth > 0  # inside the image circle
    near, far = seen & (depth < np.percentile(depth[seen], 20)), seen & (depth > np.percentile(depth[seen], 95))
    # far lumen falls to dark (the light control opens up the drive, the tone curve compresses the near wall)
    assert lum[near].mean() > 2 * lum[far].mean()
    assert lum[far].mean() < 70
    # the light control brings the frame to a real capsule's brightness (median L 95-140)
    assert 80 < np.median(lum[seen]) < 160
    assert (rgb[..., 0] >= rgb[..., 1])[seen].mean() > 0.95  # reddish tissue
    # specular highlights, well above the median (the paler in-vivo mucosa of issue 36 raised the
    # median: 1.83 x it on this frame; with texture.specular=0, 1.34 x)
    assert lum.max() > 200 and lum.max() > 1.7 * np.median(lum[seen])


def _ray_triangle_depth(origin, direction, tris):
    """Nearest hit distance along each ray (Moller-Trumbore, brute force over all triangles)."""
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    out = []
    for d in direction:
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-15
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = origin - v0
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6)
        out.append(t[hit].min() if hit.any() else np.nan)
    return np.array(out)


SEQUENCES = ["small_sequence", "small_fisheye_sequence", "small_intestine_sequence", "small_stomach_sequence",
             "small_capsule_sequence"]


@pytest.mark.gl
@pytest.mark.parametrize("which", SEQUENCES)
def test_depth_matches_ray_cast_through_the_camera_model(which, request):
    """Rendered depth at a pixel = distance to the mesh along that pixel's ray (distortion,
    pixel-centre convention and pose conventions all checked at once); for the fisheye
    camera this also checks the cube-face plan and its depth conversion."""
    small_sequence = request.getfixturevalue(which)
    meta = read_meta_json(small_sequence / "meta.json")
    scene = build_scene(config_from_dict(meta["config"]))
    cam = camera_from_meta(meta)
    _, poses = read_vrcaps_csv(small_sequence / "Poses" / f"{meta['organ']}_position_rotation.csv")
    _, depth = load(small_sequence, 1)
    rng = np.random.default_rng(0)
    inside = np.argwhere(cam.valid_pixels())[:, ::-1]
    uv = inside[rng.choice(len(inside), 80, replace=False)].astype(float)
    pts, valid = cam.unproject(uv, np.ones(len(uv)))
    pose = poses[1]
    dirs = pts @ pose[:3, :3].T  # z = 1 rays in world coordinates
    mesh = scene.organ.mesh
    vertices = mesh.vertices.astype(np.float64)
    if meta.get("peristalsis"):  # the wall as it was at frame 1's time, rebuilt from the record
        waves = read_waves_csv(small_sequence / meta["peristalsis"]["waves"])
        s, u, _ = wall_coordinates(vertices, mesh.centerline)
        vertices = deformed_points(vertices, s, u, float(read_frame_table(small_sequence / "frames.csv")["time_s"][1]),
                                   waves)
    tris = vertices[mesh.faces]
    centre = np.linalg.norm(tris.mean(1) - pose[:3, 3], axis=1) < 0.4
    t = _ray_triangle_depth(pose[:3, 3], dirs, tris[centre])  # t along a z=1 ray = z-depth
    rendered = depth[uv[:, 1].astype(int), uv[:, 0].astype(int)]
    rel = np.abs(rendered - t) / t
    assert valid.all() and np.isfinite(t).all()
    assert np.median(rel) < 0.005 and (rel < 0.02).mean() >= 0.9, rel


def _brightness_aligned(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(K, 3) pixels `src` mapped per channel by a src + c to the mean and std of `dst`."""
    src, dst = src.astype(np.float64), dst.astype(np.float64)
    a = dst.std(axis=0) / np.maximum(src.std(axis=0), 1e-9)
    return a * src + (dst.mean(axis=0) - a * src.mean(axis=0))


@pytest.mark.gl
@pytest.mark.parametrize("which", SEQUENCES)
def test_ground_truth_warp_is_consistent(which, request):
    """Frame i's depth moved into frame i+1 matches frame i+1's depth; warping frame i+1's
    RGB into frame i with the true geometry reproduces frame i. Where the wall moves
    (peristalsis), each point moves by its scene flow as well; without it the check fails."""
    small_sequence = request.getfixturevalue(which)
    meta = read_meta_json(small_sequence / "meta.json")
    cam = camera_from_meta(meta)
    _, poses = read_vrcaps_csv(small_sequence / "Poses" / f"{meta['organ']}_position_rotation.csv")
    for i in range(3):
        rgb0, d0 = load(small_sequence, i)
        rgb1, d1 = load(small_sequence, i + 1)
        uv = cam.pixel_grid().reshape(-1, 2)
        pts0, valid = cam.unproject(uv, d0.reshape(-1))
        flow3d = small_sequence / "SceneFlow" / f"scene_flow_{i:06d}.exr"
        if flow3d.exists():
            pts0 = pts0 + read_scene_flow_exr(flow3d).reshape(-1, 3)
        rel = invert_pose(poses[i + 1]) @ poses[i]
        pts1 = pts0 @ rel[:3, :3].T + rel[:3, 3]
        uv1, ok = cam.project(pts1)
        w, h = cam.width - 1, cam.height - 1
        inside = valid & ok & (uv1[:, 0] >= 0) & (uv1[:, 0] <= w) & (uv1[:, 1] >= 0) & (uv1[:, 1] <= h)
        ui = np.round(uv1[inside]).astype(int)
        d1_at = d1[ui[:, 1], ui[:, 0]]
        covis = d1_at > 0
        z_moved = pts1[inside, 2][covis]
        agree = np.abs(z_moved - d1_at[covis]) / d1_at[covis] < 0.02
        assert covis.sum() > 0.3 * (d0 > 0).sum()
        assert agree.mean() >= 0.9, (i, agree.mean())
        # Photometric check on the co-visible pixels that agree in depth (not occluded).
        map_xy = uv1[inside][covis][agree]
        warped = np.stack([map_coordinates(rgb1[..., c], [map_xy[:, 1], map_xy[:, 0]], order=1)
                           for c in range(3)], axis=-1)
        target = rgb0.reshape(-1, 3)[inside][covis][agree]
        unwarped = rgb1.reshape(-1, 3)[inside][covis][agree]
        # The light control changes the LED drive between frames: compare after the per-channel
        # affine brightness alignment Endo-SfMLearner uses (a = std_t / std_s, c = mean_t - a mean_s).
        err_warp = np.abs(_brightness_aligned(warped, target) - target).mean()
        err_none = np.abs(_brightness_aligned(unwarped, target) - target).mean()
        # What the geometry cannot explain remains: view-dependent specular, and the LED falloff
        # that moves with the capsule. In the stomach the capsule moves ~2 mm per frame at 4-8 cm
        # from the wall, so the unwarped frames are already close and the lighting change weighs more.
        # (0.85: measured 0.80 once the light control opens the LED drive up to 64x in the stomach's
        # wide sac, where more of the frame is specular and near saturation)
        bound = 0.85 if meta["organ"] == "stomach" else 0.6
        # a capsule at rest: the frames already agree within a grey level, and the bilinear
        # resampling of the warp costs more than the motion; the depth check above still holds
        if err_none > 1.0:
            assert err_warp < bound * err_none, (i, err_warp, err_none)


@pytest.mark.gl
def test_same_seed_gives_identical_files_and_resume_completes_identically(small_sequence, tmp_path):
    out = tmp_path / "again"
    assert render_small(out, frames=2) == 0
    seq = out / small_sequence.name
    # A 2-frame run shares the first 2 frames' pixels with the 4-frame run (same seed).
    for i in range(2):
        assert filecmp.cmp(seq / "Frames" / f"image_{i:06d}.png",
                           small_sequence / "Frames" / f"image_{i:06d}.png", shallow=False)
    # Interrupt a 4-frame run: remove frames, leave a temp file; resume; compare every file.
    assert render_small(out, frames=4, extra=["--overwrite"]) == 0
    (seq / "Frames" / "image_000002.png").unlink()
    (seq / "Pixelwise Depths" / "depth_000003.exr").unlink()
    (seq / "Frames" / ".tmp-abc.png").write_bytes(b"partial")
    assert render_small(out, frames=4, extra=["--resume"]) == 0
    ours = sorted(p.relative_to(seq) for p in seq.rglob("*") if p.is_file())
    ref = sorted(p.relative_to(small_sequence) for p in small_sequence.rglob("*") if p.is_file())
    assert ours == ref
    for rel in ref:
        assert filecmp.cmp(seq / rel, small_sequence / rel, shallow=False), rel


@pytest.mark.gl
def test_one_worker_writes_the_same_bytes_as_two(small_sequence, tmp_path):
    out = tmp_path / "w1"
    assert render_small(out, frames=4, extra=["--workers", "1"]) == 0  # the fixture used 2 workers
    seq = out / small_sequence.name
    ref = sorted(p.relative_to(small_sequence) for p in small_sequence.rglob("*") if p.is_file())
    assert sorted(p.relative_to(seq) for p in seq.rglob("*") if p.is_file()) == ref
    for rel in ref:
        assert filecmp.cmp(seq / rel, small_sequence / rel, shallow=False), rel


@pytest.mark.gl
def test_non_empty_folder_refused_and_resume_checks_settings(small_sequence, tmp_path, capsys):
    out = tmp_path / "o"
    assert render_small(out, frames=1) == 0
    capsys.readouterr()
    assert render_small(out, frames=1) == 2
    assert "--overwrite or --resume" in capsys.readouterr().err
    assert render_small(out, frames=1, extra=["--resume", "--set", "lighting.exposure=3.0"]) == 2
    assert "lighting" in capsys.readouterr().err


@pytest.mark.gl
def test_export_mesh(tmp_path):
    out = tmp_path / "o"
    assert render_small(out, frames=1, extra=["--export-mesh", str(tmp_path / "colon.ply")]) == 0
    assert (tmp_path / "colon.ply").stat().st_size > 1_000_000


def _subprocess_render(tmp_path, gl, env=None):
    code = (
        "import sys; from tests.conftest import render_small; from pathlib import Path;"
        f"sys.exit(render_small(Path({str(tmp_path)!r}), frames=1, extra=['--gl', {gl!r}]))"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, env={**os.environ, **(env or {})})


@pytest.mark.gl
def test_osmesa_renders_like_egl(small_sequence, tmp_path):
    import ctypes.util

    if ctypes.util.find_library("OSMesa") is None:
        pytest.skip("libOSMesa is not installed (Debian: libosmesa6; .ci/run installs it)")
    res = _subprocess_render(tmp_path, "osmesa")
    assert res.returncode == 0, res.stderr
    a = read_rgb_png(tmp_path / small_sequence.name / "Frames" / "image_000000.png").astype(float)
    b = read_rgb_png(small_sequence / "Frames" / "image_000000.png").astype(float)
    assert np.abs(a - b).mean() < 2.0


@pytest.mark.gl
def test_gl_failure_is_a_clear_error(tmp_path):
    res = _subprocess_render(tmp_path, "egl", env={"EGL_DEVICE_ID": "99"})
    assert res.returncode == 3
    assert "cannot start OpenGL with --gl egl" in res.stderr and "--gl osmesa" in res.stderr
    assert not (tmp_path / "colon_mirocam_seed0003").exists()


def test_claimed_frames_hand_out_every_frame_once():
    import multiprocessing as mp

    from synth.render.parallel import claimed_frames, frame_chunk

    todo = [3, 5, 6, 7, 10, 11, 12, 20, 21, 22, 23]
    counter = mp.get_context("spawn").Value("q", 0)
    chunk = frame_chunk(len(todo), 2)
    assert chunk == 2 and frame_chunk(2000, 2) == 8 and frame_chunk(1, 4) == 1
    a, b = claimed_frames(todo, counter, chunk), claimed_frames(todo, counter, chunk)
    got = []
    for _ in range(3):  # two consumers taking turns, as the parent and a worker would
        got.append(("a", next(a)))
        got.append(("b", next(b)))
    got += [("a", i) for i in a] + [("b", i) for i in b]
    assert sorted(i for _, i in got) == todo
    assert [i for _, i in got[:4]] == [3, 6, 5, 7]  # a claims 3, 5; b claims 6, 7
    assert {who for who, _ in got} == {"a", "b"}


class _SlowRenderer:
    """The parent's renderer, slowed down so that the spawned worker claims frames too; with
    `wait_for`, its first render also waits (at most 120 s) until that file exists."""

    def __init__(self, inner, delay_s: float, probe_delay_s: float = 0.0, wait_for: Path | None = None) -> None:
        self.inner, self.delay_s, self.probe_delay_s = inner, delay_s, probe_delay_s
        self.frames = self.probes = 0
        self.wait_for = wait_for

    def render(self, pose_c2w, light_gain=1.0, probe=False, time_s=0.0):
        import time

        deadline = time.monotonic() + 120
        while self.wait_for is not None and not self.wait_for.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        self.wait_for = None
        if probe:  # the light control's coarse probe pass
            time.sleep(self.probe_delay_s)
            self.probes += 1
        else:
            time.sleep(self.delay_s)
            self.frames += 1
        return self.inner.render(pose_c2w, light_gain, probe)

    def close(self) -> None:
        self.inner.close()


@pytest.mark.gl
def test_parent_and_spawned_worker_frames_are_byte_identical(small_sequence, tmp_path, monkeypatch):
    """Frames rendered and light-control probes taken by the spawned worker equal the
    single-process ones (the 4-frame fixture is too short for its worker to get a frame or a
    probe: the parent renders and probes slowly here, and waits until the worker's renderer
    is up, however long spawning takes on a loaded machine)."""
    import dataclasses

    from synth.pipeline import _write_stream
    from synth.profiling import StageTimer
    from synth.render.frames import make_renderer
    from synth.sequence import SequenceLayout

    meta = read_meta_json(small_sequence / "meta.json")
    cfg = dataclasses.replace(config_from_dict(meta["config"]), out=str(tmp_path))
    scene = build_scene(cfg)
    layout = SequenceLayout(tmp_path / small_sequence.name, cfg.organ)
    layout.root.mkdir()
    ready = tmp_path / "worker_ready"
    monkeypatch.setenv("WORKER_READY_FILE", str(ready))  # the spawned worker inherits it
    renderer = _SlowRenderer(make_renderer(scene, probe=True), delay_s=1.0, probe_delay_s=2.0, wait_for=ready)
    try:
        _write_stream(scene, layout, {}, 2, False, StageTimer(), renderer, factory=gl_renderer_announced)
    finally:
        renderer.close()
    assert 1 <= renderer.frames < cfg.frames, "the spawned worker rendered no frame"
    assert 1 <= renderer.probes < cfg.frames, "the spawned worker took no light-control probe"
    ref = sorted(p.relative_to(small_sequence) for p in small_sequence.rglob("*") if p.is_file()
                 and p.name != "meta.json")
    assert ref and all(filecmp.cmp(layout.root / rel, small_sequence / rel, shallow=False) for rel in ref)


def _explode_in_worker(parent_pid: int, how: str) -> None:
    """Unpickled in the spawned worker with its scene: fail there, do nothing in the parent."""
    if os.getpid() == parent_pid:
        return None
    if how == "exit":
        os._exit(3)  # a hard crash: no error report reaches the parent
    raise ValueError("boom in the worker")


class _WorkerBomb:
    def __init__(self, how: str) -> None:
        self.how = how

    def __reduce__(self):
        return _explode_in_worker, (os.getpid(), self.how)


@pytest.mark.gl
@pytest.mark.parametrize(("how", "message"), [("raise", "render worker failed: ValueError: boom in the worker"),
                                              ("exit", "render worker died with exit code 3")])
def test_a_failing_render_worker_stops_the_parent_with_its_error(small_sequence, tmp_path, how, message):
    """A worker that raises reports its error; one that dies without a word (killed, a driver
    fault) is noticed too: the parent raises instead of waiting for frames that never come."""
    import dataclasses

    from tqdm import tqdm

    from synth.profiling import StageTimer
    from synth.render.frames import make_renderer
    from synth.render.parallel import render_parallel
    from synth.sequence import SequenceLayout

    meta = read_meta_json(small_sequence / "meta.json")
    cfg = dataclasses.replace(config_from_dict(meta["config"]), out=str(tmp_path))
    scene = build_scene(cfg)
    layout = SequenceLayout(tmp_path / small_sequence.name, cfg.organ)
    for d in (layout.frames_dir, layout.depth_dir):
        d.mkdir(parents=True)
    bombed = dataclasses.replace(scene)
    object.__setattr__(bombed, "_test_bomb", _WorkerBomb(how))  # pickled with the scene for the worker
    renderer = _SlowRenderer(make_renderer(scene, probe=True), delay_s=0.5)
    try:
        with pytest.raises(RuntimeError, match=message), tqdm(disable=True) as bar:
            render_parallel(bombed, layout, list(range(cfg.frames)), 2, bar, StageTimer(), renderer)
    finally:
        renderer.close()
