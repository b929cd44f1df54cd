"""Rendering a sequence end to end: scene from the seed, renderer, distortion, writers."""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.metadata
import multiprocessing as mp
import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from queue import Empty

import numpy as np
from tqdm import tqdm

from synth import __version__
from synth.config import ORGAN_SECTIONS, ConfigError, RenderConfig, config_from_dict
from synth.effects import EffectContext, apply_effects
from synth.geometry.render_plan import RenderPlan, plan_render, view_sample_masks
from synth.geometry.transforms import invert_pose
from synth.ground_truth import forward_flow, normals_from_depth
from synth.io.atomic import TMP_PREFIX, atomic_write_bytes
from synth.io.camera_files import read_meta_json, write_cam_txt, write_meta_json
from synth.io.frame_table import FRAME_TABLE_COLUMNS, write_frame_table
from synth.io.gt_files import FLOW_PNG_ENCODING, NORMALS_PNG_ENCODING, encode_flow_png, encode_normals_png
from synth.io.images import encode_depth_exr, encode_depth_png16, encode_mask_png, encode_rgb_png
from synth.io.poses import write_tum, write_vrcaps_csv
from synth.light_pass import controlled_scene, probe_frame, probe_plan, stored_light_control, with_light_control
from synth.organs.colon import Colon, build_colon
from synth.organs.polyps import Polyp, SurfaceMesh, clear_radius_with_polyps, merge_surfaces, sample_polyps
from synth.organs.scaffold import build_scaffold
from synth.organs.small_intestine import build_small_intestine
from synth.organs.stomach import build_stomach
from synth.profiling import StageTimer
from synth.randomize import (
    randomize_camera,
    randomize_effects,
    randomize_lighting,
    randomize_texture,
    sample_randomization,
)
from synth.render.distortion import distort_depth, distort_labels, distort_rgb
from synth.render.renderer import PyrenderEndoscopeRenderer, Renderer
from synth.resources import Rig, load_camera, load_rig
from synth.sequence import FORMAT, FORMAT_VERSION, INDEX_WIDTH, SequenceLayout
from synth.texture.families import ORGAN_FAMILY
from synth.texture.foam import make_foam_material
from synth.texture.mucosa import MucosaTexture, make_mucosa
from synth.trajectory import Trajectory, min_wall_distance, motion_statistics, sample_trajectory

MESH_FORMATS = (".ply", ".obj")
ORGAN_BUILDERS = {"colon": build_colon, "small-intestine": build_small_intestine, "stomach": build_stomach}
BACK_STREAM_DIR = "BackCamera"
EFFECT_SEED_STREAM_OFFSET = 1_000_003  # effect noise of the rig's back stream
FLOW_MAX_PX = 511.0  # range of the KITTI flow encoding


@dataclass(frozen=True)
class Scene:
    """Everything a sequence is rendered from, generated deterministically from the seed."""

    config: RenderConfig
    camera: object  # CameraModel, KannalaBrandtCamera or ScaramuzzaCamera
    organ: Colon
    polyps: tuple[Polyp, ...]
    texture: MucosaTexture
    trajectory: Trajectory
    plan: RenderPlan
    # capsule-to-camera transform (4, 4): identity unless the camera sits on a two-camera rig
    offset: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))
    rig: Rig | None = None
    back: Scene | None = None  # the rig's second (backward-looking) stream
    randomization: dict = dataclasses.field(default_factory=dict)  # the sampled values ({}: off)
    # surfaces with their own material around the organ (ex-vivo: the foam scaffold)
    backdrops: tuple[tuple[SurfaceMesh, MucosaTexture], ...] = ()
    # per frame, the light control's gain and measured luminance ((N,) each; None until
    # `with_light_control` has run: every frame at gain 1)
    light_gains: np.ndarray | None = None
    light_luminance: np.ndarray | None = None

    @property
    def effects(self):
        """The lens and sensor effects after domain randomization."""
        return randomize_effects(self.config.effects, self.randomization)

    @property
    def lighting(self):
        """The lighting after domain randomization."""
        return randomize_lighting(self.config.lighting, self.randomization)

    @property
    def clear_radius(self) -> np.ndarray:
        """Free radius around the centerline (N,), reduced next to polyps."""
        if not self.polyps:
            return self.organ.clear_radius
        line = self.organ.mesh.centerline
        return clear_radius_with_polyps(line.s, self.organ.clear_radius, self.organ.radius.min(axis=1),
                                        list(self.polyps))

    @property
    def surface_vertices(self) -> np.ndarray:
        """Every rendered vertex (organ, polyps, backdrops), for wall-distance checks."""
        return np.concatenate([self.organ.mesh.vertices, *(p.mesh.vertices for p in self.polyps),
                               *(b.vertices for b, _ in self.backdrops)])


def _streams(seed: int) -> list[np.random.SeedSequence]:
    """Independent seed streams for the organ, the texture, the trajectory, the polyps, the
    domain randomization and the backdrop texture (a SeedSequence's children depend only on
    their index: the first ones are those of earlier format versions, so sequences reproduce)."""
    return np.random.SeedSequence(seed).spawn(6)


def _build_organ(cfg: RenderConfig, rng: np.random.Generator, backdrop_rng: np.random.Generator
                 ) -> tuple[Colon, tuple[tuple[SurfaceMesh, MucosaTexture], ...]]:
    """The organ surface (in-vivo: the closed lumen; ex-vivo: the opened organ lining a foam
    scaffold's channel, whose centerline is the camera path) and its backdrop surfaces."""
    if cfg.domain == "ex-vivo":
        try:
            bench = build_scaffold(cfg.organ, cfg.ex_vivo, rng)
        except ValueError as exc:
            raise ConfigError(str(exc) if str(exc).startswith("ex_vivo") else f"ex_vivo: {exc}") from None
        return Colon(bench.mesh, bench.radius, bench.clear_radius), ((bench.foam, make_foam_material(backdrop_rng)),)
    return ORGAN_BUILDERS[cfg.organ](getattr(cfg, ORGAN_SECTIONS[cfg.organ]), rng), ()


def build_scene(cfg: RenderConfig) -> Scene:
    """Organ, texture, trajectory and polyps each draw from their own stream of the seed."""
    organ_seq, texture_seq, traj_seq, polyp_seq, random_seq, backdrop_seq = _streams(cfg.seed)
    randomization = sample_randomization(cfg.randomize, np.random.default_rng(random_seq))
    camera = randomize_camera(load_camera(cfg.camera), randomization)
    section = ORGAN_SECTIONS[cfg.organ]
    organ, backdrops = _build_organ(cfg, np.random.default_rng(organ_seq), np.random.default_rng(backdrop_seq))
    polyps = tuple(sample_polyps(organ.mesh, organ.radius, cfg.polyps, np.random.default_rng(polyp_seq)))
    family = randomization.get("texture_family") or cfg.texture_family or ORGAN_FAMILY[section]
    texture = make_mucosa(randomize_texture(cfg.texture, randomization), np.random.default_rng(texture_seq),
                          family=family)
    plan = plan_render(camera, oversample=cfg.render.oversample, density_quantile=cfg.render.density_quantile)
    rig = load_rig(cfg.camera)
    offset = rig.front_offset if rig else np.eye(4)
    scene = Scene(cfg, camera, organ, polyps, texture, None, plan, offset, rig,  # type: ignore[arg-type]
                  randomization=randomization, backdrops=backdrops)
    capsule = _sample_capsule_trajectory(scene, cfg.frames, camera.fps)
    scene = dataclasses.replace(scene, trajectory=Trajectory(capsule.times, capsule.poses @ offset))
    if rig is None:
        return scene
    back_camera = randomize_camera(load_camera(rig.back_camera), randomization)
    back_plan = plan_render(back_camera, oversample=cfg.render.oversample,
                            density_quantile=cfg.render.density_quantile)
    back = dataclasses.replace(scene, camera=back_camera, plan=back_plan, offset=rig.back_offset,
                               trajectory=Trajectory(capsule.times, capsule.poses @ rig.back_offset))
    return dataclasses.replace(scene, back=back)


def _sample_capsule_trajectory(scene: Scene, n: int, rate_hz: float) -> Trajectory:
    """The capsule's motion from the seed's trajectory stream; on a rig the capsule centre
    keeps the clearance plus half the rig's baseline from the wall."""
    cfg = scene.config
    params = cfg.trajectory
    if scene.rig is not None:
        params = dataclasses.replace(params, clearance_m=params.clearance_m + 0.5 * scene.rig.baseline_m)
    return sample_trajectory(scene.organ.mesh.centerline, scene.clear_radius, n, rate_hz, params,
                             np.random.default_rng(_streams(cfg.seed)[2]))


def _trajectory_at_rate(scene: Scene, rate_hz: float) -> Trajectory | None:
    """The sequence's motion (same seed stream, same continuous processes) sampled at
    `rate_hz`, e.g. 20 Hz to compare with the EndoSLAM motion tables."""
    n = int(scene.trajectory.times[-1] * rate_hz) + 1
    if n < 3:
        return None
    capsule = _sample_capsule_trajectory(scene, n, rate_hz)
    return Trajectory(capsule.times, capsule.poses @ scene.offset)


def make_renderer(scene: Scene, timer: StageTimer | None = None, probe: bool = False) -> Renderer:
    """The scene's renderer; with `probe`, it also holds the coarse probe views."""
    cfg = scene.config
    coarse = probe_plan(scene) if probe else None
    return PyrenderEndoscopeRenderer(
        scene.organ.mesh, scene.texture, scene.plan.views, scene.lighting, scene.camera.leds,
        platform=cfg.gl, znear=cfg.render.znear_m, zfar=cfg.render.zfar_m,
        chunk_length_m=cfg.render.chunk_length_m, timer=timer,
        extra_surfaces=[p.mesh for p in scene.polyps], extra_tint=cfg.polyps.tint,
        used_pixels=view_sample_masks(scene.plan), probe_views=coarse.views if coarse else (),
        backdrops=scene.backdrops,
        # portal culling needs a closed lumen; the ex-vivo channel is open above
        occlusion_culling=cfg.domain == "in-vivo",
    )


def check_output_dir(out: Path) -> None:
    """Raise ConfigError unless `out` is (or can be created as) a writable folder."""
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"output folder {str(out)!r} is not writable: {str(probe)!r} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"output folder {str(out)!r} is not writable (no write permission on {str(probe)!r})")


def _versions() -> dict[str, str]:
    out = {"synth": __version__}
    for dist in ("numpy", "scipy", "trimesh", "pyrender2", "PyOpenGL", "opencv-python-headless", "OpenEXR"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _gl_info() -> dict[str, str]:
    from OpenGL.GL import GL_RENDERER, GL_VERSION, glGetString

    return {k: (glGetString(e) or b"").decode() for k, e in (("renderer", GL_RENDERER), ("version", GL_VERSION))}


def build_meta(scene: Scene, layout: SequenceLayout, status: str, gl: dict[str, str], min_wall_m: float) -> dict:
    cfg, cam, traj = scene.config, scene.camera, scene.trajectory
    pos = traj.poses[:, :3, 3]
    fine = _trajectory_at_rate(scene, 20.0)
    unit = cfg.output.depth_png_unit_m
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "status": status,
        "frames": cfg.frames,
        "index_width": INDEX_WIDTH,
        "files": layout.file_patterns(),
        "organ": cfg.organ,
        "seed": cfg.seed,
        "camera": {
            "preset": cam.name,
            "description": cam.description,
            **cam.meta_dict(),
            "width": cam.width,
            "height": cam.height,
            "fps": cam.fps,
            "leds": cam.leds,
            "image_circle": (None if cam.image_circle is None else
                             {"cx": cam.image_circle.cx, "cy": cam.image_circle.cy, "radius": cam.image_circle.radius}),
            "depth_of_field_m": list(cam.depth_of_field_m) if cam.depth_of_field_m else None,
            "source": cam.source,
        },
        "units": {"length": "m", "time": "s", "angle": "rad (degrees only where a key ends in _deg)"},
        "conventions": {
            "world": "right-handed; x patient left, y anterior, z cranial (procedural organ frame)",
            "camera": "OpenCV: x right, y down, z forward along the optical axis",
            "pose": "camera-to-world transform of the camera's optical centre",
            "quaternion": "x, y, z, w; unit norm; w >= 0",
            "pixels": "0-based, pixel centres at integer coordinates (OpenCV)",
            "depth": "z-depth (along the optical axis) in metres per pixel of the distorted image, "
                     "aligned with the RGB frame; 0 = no surface",
            "distortion": "the camera model (camera.model: opencv radial-tangential, kannala-brandt or "
                          "scaramuzza) applied to RGB (bilinear) and depth (nearest) with the same map; "
                          "pixels outside the model's valid range or the image circle are 0 in RGB and depth",
            "masks": "Masks/mask_NNNNNN.png: 8-bit, 255 = polyp, 0 = wall or no surface (only with polyps)",
            "normals": "Normals/normal_NNNNNN.png (output.write_normals): see normals_png",
            "flow": "Flow/flow_NNNNNN.png (output.write_flow): forward flow frame i -> i + 1 from depth and "
                    "poses (no occlusion test; last frame has none); see flow_png",
            "pose_rows": "row i of the pose files is frame i (time = i / fps)",
        },
        "depth_png": {"dtype": "uint16", "unit_m": unit, "max_m": 65535 * unit,
                      "saturated": 65535, "no_surface": 0},
        "depth_exr": {"channel": "Z", "dtype": "float32", "unit": "m"} if cfg.output.write_exr else None,
        "normals_png": NORMALS_PNG_ENCODING if cfg.output.write_normals else None,
        "flow_png": FLOW_PNG_ENCODING if cfg.output.write_flow else None,
        "render": {
            "views": [{"name": v.name, "rotation_camera_from_view": v.rotation.tolist(),
                       "width": v.pinhole.width, "height": v.pinhole.height,
                       "f": v.pinhole.f, "cx": v.pinhole.cx, "cy": v.pinhole.cy} for v in scene.plan.views],
            "gl": gl,
        },
        "polyps": [{"kind": p.kind, "base_m": p.base.tolist(), "normal": p.normal.tolist(), "s_m": p.s,
                    "protrusion_m": p.protrusion_m} for p in scene.polyps],
        "motion_statistics": {
            "at_frame_rate": motion_statistics(traj.times, pos),
            "at_20hz": motion_statistics(fine.times, fine.poses[:, :3, 3]) if fine else {},
        },
        "min_wall_distance_m": min_wall_m,
        "rig": None if scene.rig is None else {
            "stream": "front" if scene.back is not None else "back",
            "cameras": {"front": cfg.camera, "back": scene.rig.back_camera},
            "baseline_m": scene.rig.baseline_m,
            "capsule_to_camera": scene.offset.tolist(),
            "back_stream": "BackCamera/" if scene.back is not None else None,
            "synchronized": "frame i of both streams is taken at the same time i / fps",
        },
        "domain": cfg.domain,
        "light_control": {
            **dataclasses.asdict(cfg.light_control),
            "model": "log-domain loop: log g_i = log g_(i-1) + loop_gain * (log target - log m_(i-lag)), clipped to "
                     "[min_gain, max_gain]; frames before the lag use the gain that brings frame 0 to the target; "
                     "m = mean linear luminance inside the image circle of a 1/probe_scale render at the "
                     "frame's gain through the device's vignetting and colour response (synth/light_control.py)",
            "applies_to": "LED drive" if cfg.light_control.kind == "alc" else "sensor exposure",
            "file": layout.file_patterns()["frames_csv"],
            "columns": FRAME_TABLE_COLUMNS,
            "gain_range": None if scene.light_gains is None else [float(np.min(scene.light_gains)),
                                                                 float(np.max(scene.light_gains))],
        },
        "randomization": scene.randomization or None,
        "config": _config_key(cfg.to_dict()),
        "versions": _versions(),
    }


# Settings that change how fast frames are rendered, not what is rendered (tested: the
# files are identical), so a sequence may be resumed with other values.
SPEED_ONLY_KEYS = {"render": ("chunk_length_m",)}


def _config_key(d: dict) -> dict:
    """The config that determines the files' content (the output location and the
    speed-only settings do not)."""
    key = {k: v for k, v in d.items() if k != "out"}
    for section, names in SPEED_ONLY_KEYS.items():
        if isinstance(key.get(section), dict):
            key[section] = {k: v for k, v in key[section].items() if k not in names}
    return key


def sequence_state(cfg: RenderConfig) -> str:
    """What <out>/<sequence name> holds for a cache deciding whether to reuse it: 'absent'
    (nothing there), 'complete' or 'partial' (a finished or interrupted render of this synth's
    format with `cfg`'s content settings: reuse or resume), or 'stale' (anything else)."""
    root = Path(cfg.out) / cfg.sequence_name
    if not root.exists():
        return "absent"
    try:
        meta = read_meta_json(root / "meta.json")
        same = (meta.get("format") == FORMAT and meta.get("format_version") == FORMAT_VERSION
                and _config_key(config_from_dict(meta["config"]).to_dict()) == _config_key(cfg.to_dict()))
    except (OSError, ValueError, KeyError, TypeError):
        return "stale"
    if not same:
        return "stale"
    return {"complete": "complete", "rendering": "partial"}.get(meta.get("status"), "stale")


def _clear_temp_files(root: Path) -> None:
    for tmp in root.rglob(f"{TMP_PREFIX}*"):
        tmp.unlink(missing_ok=True)


def prepare_sequence_dir(cfg: RenderConfig, overwrite: bool, resume: bool) -> SequenceLayout:
    """Validate the target folder without writing anything. Raises ConfigError."""
    if overwrite and resume:
        raise ConfigError("--overwrite and --resume exclude each other; choose one")
    out = Path(cfg.out)
    check_output_dir(out)
    layout = SequenceLayout(out / cfg.sequence_name, cfg.organ)
    root = layout.root
    if root.exists() and not root.is_dir():
        raise ConfigError(f"sequence path {str(root)!r} exists and is not a folder")
    if root.is_dir() and any(root.iterdir()):
        if not (overwrite or resume):
            raise ConfigError(f"sequence folder {str(root)!r} is not empty; use --overwrite or --resume")
        if not layout.meta.is_file():
            raise ConfigError(f"refusing to reuse {str(root)!r}: it holds no meta.json of a synth sequence")
        meta = read_meta_json(layout.meta)
        if meta.get("format") != FORMAT:
            raise ConfigError(f"refusing to reuse {str(root)!r}: meta.json is not a {FORMAT}")
        if resume and meta.get("format_version") != FORMAT_VERSION:
            raise ConfigError(f"cannot --resume {str(root)!r}: written as format version {meta.get('format_version')}, "
                              f"this synth writes version {FORMAT_VERSION}; use --overwrite")
        if resume and meta.get("augmentation"):
            raise ConfigError(f"cannot --resume {str(root)!r}: it was written by synth augment, not rendered")
        if resume:
            old = _config_key(config_from_dict(meta["config"]).to_dict())
            new = _config_key(cfg.to_dict())
            if old != new:
                diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                raise ConfigError(
                    f"cannot --resume {str(root)!r}: it was rendered with different settings ({', '.join(diff)})"
                )
    return layout


def _frame_blobs(scene: Scene, i: int, rgb: np.ndarray, depth: np.ndarray, labels: np.ndarray | None
                 ) -> list[tuple[str, bytes]]:
    out = scene.config.output
    blobs = [("depth_png", encode_depth_png16(depth, out.depth_png_unit_m)), ("rgb", encode_rgb_png(rgb))]
    if out.write_exr:
        blobs.insert(0, ("depth_exr", encode_depth_exr(depth)))
    if scene.polyps:
        blobs.insert(0, ("mask", encode_mask_png(labels > 0)))
    if out.write_normals:
        normals, valid = normals_from_depth(depth, scene.camera)
        blobs.insert(0, ("normals", encode_normals_png(normals, valid)))
    if out.write_flow and i + 1 < len(scene.trajectory.poses):
        poses = scene.trajectory.poses
        flow, valid = forward_flow(depth, poses[i], poses[i + 1], scene.camera)
        valid &= np.abs(flow).max(axis=-1) < FLOW_MAX_PX
        blobs.insert(0, ("flow", encode_flow_png(np.where(valid[..., None], flow, 0.0).astype(np.float32), valid)))
    return blobs


def _effect_context(scene: Scene, i: int, depth: np.ndarray) -> EffectContext:
    """Per-frame inputs of the lens and sensor effects (stateless: any frame alone)."""
    poses, times = scene.trajectory.poses, scene.trajectory.times
    stream = 1 if scene.rig is not None and scene.back is None else 0  # the rig's back stream
    return EffectContext(
        frame_index=i, time_s=float(times[i]), seed=scene.config.seed + stream * EFFECT_SEED_STREAM_OFFSET,
        depth=depth, camera=scene.camera,
        T_prev_from_cur=invert_pose(poses[i - 1]) @ poses[i] if i > 0 else None,
        mask=scene.plan.maps.valid, depth_of_field_m=scene.camera.depth_of_field_m,
    )


def _expected_files(scene: Scene, layout: SequenceLayout, i: int) -> list[Path]:
    out = scene.config.output
    files = layout.frame_files(i, out.write_exr, bool(scene.polyps))
    if out.write_normals:
        files.append(layout.normals(i))
    if out.write_flow and i + 1 < scene.config.frames:
        files.append(layout.flow(i))
    return files


def render_frames(
    scene: Scene,
    layout: SequenceLayout,
    indices: Iterable[int],
    timer: StageTimer,
    on_frame: Callable[[int], None] = lambda i: None,
    renderer: Renderer | None = None,
) -> None:
    """Render and write frames `indices` of `scene` into `layout` with one GL context
    (`renderer`, or a new one that is closed at the end)."""
    own = renderer is None
    renderer = renderer or make_renderer(scene, timer)
    paths = {"rgb": layout.rgb, "depth_png": layout.depth_png, "depth_exr": layout.depth_exr, "mask": layout.mask,
             "normals": layout.normals, "flow": layout.flow}
    maps = scene.plan.maps
    effects = scene.effects
    gains = scene.light_gains
    try:
        for i in indices:
            gain = 1.0 if gains is None else float(gains[i])
            atlas_rgb, atlas_depth, atlas_labels = renderer.render(scene.trajectory.poses[i], gain)
            with timer("distortion"):
                rgb, depth = distort_rgb(atlas_rgb, maps), distort_depth(atlas_depth, maps)
                labels = distort_labels(atlas_labels, maps) if scene.polyps else None
            if effects.enabled:
                with timer("effects"):
                    rgb = apply_effects(rgb, _effect_context(scene, i, depth), effects)
            with timer("encoding"):
                blobs = _frame_blobs(scene, i, rgb, depth, labels)
            with timer("disk"):
                for kind, data in blobs:
                    atomic_write_bytes(paths[kind](i), data)
            on_frame(i)
    finally:
        if own:
            renderer.close()


def _lp_threads(workers: int) -> str:
    return str(max(1, (os.cpu_count() or 1) // workers))


@contextlib.contextmanager
def _llvmpipe_threads(workers: int):
    """Give GL contexts created inside the block llvmpipe's share of cores for `workers`
    rendering processes (Mesa reads LP_NUM_THREADS when the context's screen is created)."""
    saved = os.environ.get("LP_NUM_THREADS")
    os.environ["LP_NUM_THREADS"] = _lp_threads(workers)
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("LP_NUM_THREADS", None)
        else:
            os.environ["LP_NUM_THREADS"] = saved


# Frames are handed out in chunks of up to this many on demand, so that a process that
# started later or renders slower frames takes fewer of them (the files do not depend on who
# renders which frame).
FRAME_CHUNK = 8


def frame_chunk(n_frames: int, workers: int) -> int:
    """Chunk size for `n_frames` shared by `workers` processes: FRAME_CHUNK, less for short
    renders so that every process can get at least two chunks."""
    return max(1, min(FRAME_CHUNK, n_frames // (2 * workers)))


def _claimed_frames(todo: list[int], next_chunk, chunk: int) -> Iterator[int]:
    """Frames of `todo`, `chunk` at a time, as claimed from the shared counter `next_chunk`
    (a multiprocessing Value holding the next unclaimed position in `todo`)."""
    while True:
        with next_chunk.get_lock():
            start = next_chunk.value
            next_chunk.value = start + chunk
        if start >= len(todo):
            return
        yield from todo[start:start + chunk]


WORKER_POLL_S = 1.0  # how often the waiting parent checks whether a worker has died


def _worker(scenes, root: str, todo: list[int], next_chunk, chunk: int, workers: int, queue, next_probe) -> None:
    """Worker process: the parent's scene (pickled, from the queue `scenes`), its own GL
    context. If the scene has no light-control gains yet, it first probes the chunks of
    frames it claims from `next_probe` and reports them, then takes the gains from `scenes`;
    then it renders the chunks of `todo` it claims and reports frames and its stage timer."""
    try:
        scene = scenes.get()
        timer = StageTimer()
        layout = SequenceLayout(Path(root), scene.config.organ)
        with _llvmpipe_threads(workers):
            renderer = make_renderer(scene, timer, probe=scene.light_gains is None)
        try:
            if scene.light_gains is None:
                coarse = probe_plan(scene)
                n = len(scene.trajectory.poses)
                for i in _claimed_frames(list(range(n)), next_probe, frame_chunk(n, workers)):
                    queue.put(("probe", (i, probe_frame(scene, renderer, coarse, i))))
                gains, luminance = scenes.get()
                scene = dataclasses.replace(scene, light_gains=gains, light_luminance=luminance)
            render_frames(scene, layout, _claimed_frames(todo, next_chunk, chunk), timer,
                          lambda i: queue.put(("frame", i)), renderer)
        finally:
            renderer.close()
        queue.put(("done", dict(timer.seconds)))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises
        queue.put(("error", f"{type(exc).__name__}: {exc}"))


def _render_parallel(scene: Scene, layout: SequenceLayout, todo: list[int], workers: int,
                     bar: tqdm, timer: StageTimer, renderer: Renderer,
                     on_gains: Callable[[Scene], None] = lambda scene: None) -> None:
    """Render `todo` with `workers` processes: the parent (with its open `renderer`, so it
    starts at once) and workers - 1 spawned workers, all claiming chunks of frames.

    A scene without light-control gains is first probed by all of them (every frame's coarse
    render, chunks claimed the same way); the parent runs the controller over the probes in
    frame order, calls `on_gains` with the scene that has them (it writes frames.csv and
    meta.json before any frame), and hands the gains to the workers."""
    ctx = mp.get_context("spawn")  # fresh interpreters: GL contexts are not fork-safe
    queue, scenes = ctx.Queue(), ctx.Queue()
    next_chunk, chunk = ctx.Value("q", 0), frame_chunk(len(todo), workers)
    next_probe = ctx.Value("q", 0)
    procs = [ctx.Process(target=_worker, args=(scenes, str(layout.root), todo, next_chunk, chunk, workers, queue,
                                               next_probe), daemon=True) for _ in range(workers - 1)]
    for p in procs:
        p.start()
        # Through a queue, whose feeder thread writes the ~20 MB while this process renders
        # (as a Process argument it would block start() until the child has imported synth).
        scenes.put(scene)
    remaining = len(procs)
    n = len(scene.trajectory.poses)
    probes: list[np.ndarray | None] = [None] * n
    missing = n if scene.light_gains is None else 0

    def handle(block: bool, until=lambda: not remaining) -> None:
        nonlocal remaining, missing
        while not until():
            try:
                kind, payload = queue.get(timeout=WORKER_POLL_S) if block else queue.get(block=False)
            except Empty:
                # A worker that crashed (killed, out of memory, a fault in the GL driver) never
                # reports; the frames it had claimed are missing, so stop rather than wait.
                if dead := [p.exitcode for p in procs if p.exitcode not in (None, 0)]:
                    raise RuntimeError(f"render worker died with exit code {dead[0]} before finishing its frames"
                                       ) from None
                if block:
                    continue
                return
            if kind == "frame":
                bar.update(1)
            elif kind == "probe":
                probes[payload[0]] = payload[1]
                missing -= 1
            elif kind == "done":
                remaining -= 1
                for stage, sec in payload.items():
                    timer.add(stage, sec)
            else:
                raise RuntimeError(f"render worker failed: {payload}")

    def on_frame(i: int) -> None:
        bar.update(1)
        handle(block=False)

    try:
        if missing:
            with timer("light_control"):
                coarse = probe_plan(scene)
                for i in _claimed_frames(list(range(n)), next_probe, frame_chunk(n, workers)):
                    probes[i] = probe_frame(scene, renderer, coarse, i)
                    missing -= 1
                    handle(block=False, until=lambda: False)
                handle(block=True, until=lambda: not missing)
                scene = controlled_scene(scene, probes)
            on_gains(scene)
            for _ in procs:
                scenes.put((scene.light_gains, scene.light_luminance))
        render_frames(scene, layout, _claimed_frames(todo, next_chunk, chunk), timer, on_frame, renderer)
        handle(block=True)
    finally:
        for p in procs:
            if p.is_alive() and remaining:
                p.terminate()
            p.join()


def render_sequence(
    cfg: RenderConfig,
    overwrite: bool = False,
    resume: bool = False,
    export_mesh: str | None = None,
    progress: bool = True,
    workers: int | None = None,
    timer: StageTimer | None = None,
) -> Path:
    """Render `cfg` into <out>/<sequence name>; returns the sequence folder.

    workers: processes rendering the frames in parallel, this one and workers - 1 spawned
    ones, each with its own GL context and share of llvmpipe threads, claiming chunks of
    frames as they go (default: one per CPU core); the files are identical for any count.
    """
    workers = workers or default_workers()
    if workers < 1:
        raise ConfigError(f"--workers must be a positive integer, got {workers}")
    if export_mesh is not None:
        if Path(export_mesh).suffix.lower() not in MESH_FORMATS:
            raise ConfigError(f"--export-mesh must end in one of {', '.join(MESH_FORMATS)}, got {export_mesh!r}")
        check_output_dir(Path(export_mesh).parent)
    layout = prepare_sequence_dir(cfg, overwrite, resume)
    timer = timer if timer is not None else StageTimer()
    with timer("setup"):
        scene = build_scene(cfg)
        for s in (scene, scene.back):
            if s is not None and cfg.effects.defocus.enabled and s.camera.depth_of_field_m is None:
                raise ConfigError(f"effects.defocus needs the camera's depth of field; preset {s.camera.name!r} "
                                  "has none (depth_of_field_m: null): disable effects.defocus")
        # Starting GL here checks the platform before anything is written.
        with _llvmpipe_threads(workers):
            renderer = make_renderer(scene, timer, probe=True)
        gl = _gl_info()
    try:
        _write_sequence(cfg, scene, layout, overwrite, export_mesh, gl, workers, progress, timer, renderer)
    finally:
        renderer.close()
    return layout.root


def _write_sequence(cfg: RenderConfig, scene: Scene, layout: SequenceLayout, overwrite: bool,
                    export_mesh: str | None, gl: dict, workers: int, progress: bool, timer: StageTimer,
                    renderer: Renderer) -> None:
    root = layout.root
    if overwrite and root.exists():
        shutil.rmtree(root)
    root.mkdir(parents=True, exist_ok=True)
    _clear_temp_files(root)
    if export_mesh is not None:
        export_organ_mesh(scene, export_mesh)
    _write_stream(cfg, scene, layout, gl, workers, progress, timer, renderer)
    if scene.back is not None:
        renderer.close()  # one EGL context at a time: closing a second one would end the display of both
        back_layout = SequenceLayout(root / BACK_STREAM_DIR, cfg.organ)
        with _llvmpipe_threads(workers):
            back_renderer = make_renderer(scene.back, timer, probe=True)
        try:
            _write_stream(cfg, scene.back, back_layout, gl, workers, progress, timer, back_renderer)
        finally:
            back_renderer.close()


def _write_stream(cfg: RenderConfig, scene: Scene, layout: SequenceLayout, gl: dict, workers: int,
                  progress: bool, timer: StageTimer, renderer: Renderer) -> None:
    out = cfg.output
    wall = float(min_wall_distance(scene.surface_vertices, scene.trajectory.poses[:, :3, 3]).min())
    if wall < 0.5 * cfg.trajectory.clearance_m:
        raise RuntimeError(f"trajectory comes {wall:.4f} m from the wall")
    todo = [i for i in range(cfg.frames) if not all(p.is_file() for p in _expected_files(scene, layout, i))]
    parallel = workers > 1 and len(todo) >= 2
    scene = stored_light_control(scene, layout) or scene
    if scene.light_gains is None and (probe_plan(scene) is None or not parallel):
        with timer("light_control"):
            scene = with_light_control(scene, renderer, layout)
    extra = [d for d, on in ((layout.masks_dir, bool(scene.polyps)), (layout.normals_dir, out.write_normals),
                             (layout.flow_dir, out.write_flow)) if on]
    for d in (layout.frames_dir, layout.depth_dir, layout.poses_dir, *extra):
        d.mkdir(parents=True, exist_ok=True)
    write_cam_txt(layout.cam_txt, scene.camera.K)
    write_vrcaps_csv(layout.poses_csv, scene.trajectory.times, scene.trajectory.poses)
    write_tum(layout.tum, scene.trajectory.times, scene.trajectory.poses)
    meta: dict = {}

    def on_gains(lit: Scene) -> None:
        """frames.csv and meta.json, before any frame is rendered with these gains."""
        write_frame_table(layout.frames_csv, lit.trajectory.times, lit.light_gains, lit.light_luminance)
        meta.update(build_meta(lit, layout, "rendering", gl, wall))
        write_meta_json(layout.meta, meta)

    if scene.light_gains is not None:
        on_gains(scene)
    desc = cfg.sequence_name + ("/" + BACK_STREAM_DIR if scene.back is None and scene.rig else "")
    bar = tqdm(total=cfg.frames, initial=cfg.frames - len(todo), unit="frame",
               desc=desc, disable=not progress, dynamic_ncols=True)
    with bar:
        if not parallel:
            render_frames(scene, layout, todo, timer, lambda i: bar.update(1), renderer)
        else:
            _render_parallel(scene, layout, todo, min(workers, len(todo)), bar, timer, renderer, on_gains)
    meta["status"] = "complete"
    write_meta_json(layout.meta, meta)


def organ_trimesh(scene: Scene):
    """The organ surface with its polyps and backdrops as one trimesh.Trimesh (world metres)."""
    import trimesh

    mesh = scene.organ.mesh.to_trimesh()
    extra = [p.mesh for p in scene.polyps] + [b for b, _ in scene.backdrops]
    if extra:
        more = merge_surfaces(extra)
        mesh = trimesh.util.concatenate([mesh, trimesh.Trimesh(more.vertices, more.faces, process=False)])
    return mesh


def export_organ_mesh(scene: Scene, path: str | Path) -> None:
    """Write the organ surface (and its polyps) as PLY or OBJ (format from the suffix)."""
    organ_trimesh(scene).export(str(path))


def default_workers() -> int:
    """One render process per CPU core (see benchmarks/render.py for the measurement)."""
    return max(1, os.cpu_count() or 1)
