"""meta.json of a sequence: building it from a scene, reading and checking it.

meta.json documents a sequence completely (format, camera, units, conventions, file patterns,
encodings, light control, the config that produced it); `config_key` is the part of the config
that decides the files' content, which resume and the experiment cache compare.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
from pathlib import Path
from typing import Any

import numpy as np

from synth import __version__
from synth.errors import DataError
from synth.io.camera_files import read_meta_json, write_meta_json
from synth.io.frame_table import FRAME_TABLE_COLUMNS
from synth.sequence.layout import BACK_STREAM_DIR, FORMAT, FORMAT_VERSION, SequenceLayout
from synth.sequence.streams import INDEX_WIDTH, STREAMS, StreamOptions

# Settings that change how fast frames are rendered, not what is rendered (tested: the
# files are identical), so a sequence may be resumed with other values.
SPEED_ONLY_KEYS = {"render": ("chunk_length_m",)}
VERSIONED_DISTRIBUTIONS = ("numpy", "scipy", "trimesh", "pyrender2", "PyOpenGL", "opencv-python-headless", "OpenEXR")

CONVENTIONS = {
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
            "poses, and the wall's own motion under peristalsis (no occlusion test; last frame has none); "
            "see flow_png",
    "scene_flow": "SceneFlow/scene_flow_NNNNNN.exr (output.write_scene_flow): each pixel's surface point's "
                  "own 3D motion to frame i + 1 in camera i's axes (last frame has none); see scene_flow_exr",
    "pose_rows": ("row i of the pose files is frame i, at its timestamp (i / fps at a fixed frame rate; "
                  "frame_rate.mode adaptive: the capture time)"),
}
PERISTALSIS_MODEL = (
    "wall point p0 with arc length s and outward radial unit vector u (from its centerline point) moves to "
    "p(t) = p0 - d(s, t) u, d(s, t) = sum_k A_k exp(-((s - (s0_k + c_k (t - t0_k))) / sigma)^2 / 2) over the "
    "waves started (t0_k <= t); depth, normals and masks are of the deformed wall at each frame's time_s"
)
LIGHT_CONTROL_MODEL = (
    "log-domain loop: log g_i = log g_(i-1) + loop_gain * (log target - log m_(i-lag)), clipped to "
    "[min_gain, max_gain]; frames before the lag use the gain that brings frame 0 to the target; "
    "m = mean linear luminance inside the image circle of a 1/probe_scale render at the "
    "frame's gain through the device's vignetting and colour response (synth/light_control.py)"
)


def versions() -> dict[str, str]:
    """Versions of synth and of the libraries that shape the output."""
    out = {"synth": __version__}
    for dist in VERSIONED_DISTRIBUTIONS:
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def config_key(d: dict) -> dict:
    """The config (as a dict) that determines the files' content: without the output location
    and the speed-only settings."""
    key = {k: v for k, v in d.items() if k != "out"}
    for section, names in SPEED_ONLY_KEYS.items():
        if isinstance(key.get(section), dict):
            key[section] = {k: v for k, v in key[section].items() if k not in names}
    return key


def stream_options(cfg: Any, polyps: bool) -> StreamOptions:
    """The streams a render of `cfg` writes (RenderConfig's `output`; masks with polyps)."""
    out = cfg.output
    return StreamOptions(write_exr=out.write_exr, write_normals=out.write_normals, write_flow=out.write_flow,
                         write_scene_flow=out.write_scene_flow, polyps=polyps,
                         artefacts=cfg.artefacts.enabled)


def build_meta(scene: Any, layout: SequenceLayout, status: str, gl: dict[str, str], min_wall_m: float,
               motion: dict[str, dict], effects_backend: str | None = None) -> dict:
    """meta.json of `scene` (a synth.scene.Scene) rendered into `layout`; `motion`: the
    motion statistics at the frame rate and at 20 Hz; `effects_backend`: where effects 1-9 run
    (synth.render.frames.effects_backend_used; None: no effect is on)."""
    cfg = scene.config
    unit = cfg.output.depth_png_unit_m
    options = stream_options(cfg, bool(scene.polyps))
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "status": status,
        "frames": cfg.frames,
        "index_width": INDEX_WIDTH,
        "files": layout.file_patterns(),
        "organ": cfg.organ,
        "seed": cfg.seed,
        "camera": scene.camera.meta_block(),
        "units": {"length": "m", "time": "s", "angle": "rad (degrees only where a key ends in _deg)"},
        "conventions": dict(CONVENTIONS),
        "depth_png": {"dtype": "uint16", "unit_m": unit, "max_m": 65535 * unit, "saturated": 65535, "no_surface": 0},
    }
    for s in STREAMS:
        if s.meta_key:
            meta[s.meta_key] = s.encoding(options) if s.enabled(options) else None
    meta.update({
        "render": {
            "views": [{"name": v.name, "rotation_camera_from_view": v.rotation.tolist(),
                       "width": v.pinhole.width, "height": v.pinhole.height,
                       "f": v.pinhole.f, "cx": v.pinhole.cx, "cy": v.pinhole.cy} for v in scene.plan.views],
            "gl": gl,
            # where effects 1-9 ran (synth.render.frames.effects_backend_used)
            "effects_backend": effects_backend,
        },
        "polyps": [{"kind": p.kind, "base_m": p.base.tolist(), "normal": p.normal.tolist(), "s_m": p.s,
                    "protrusion_m": p.protrusion_m} for p in scene.polyps],
        "motion_statistics": motion,
        "peristalsis": None if getattr(scene, "waves", None) is None else {
            "model": PERISTALSIS_MODEL, "waves": "Deformation/waves.csv", "per_frame": "Deformation/frames.csv",
            "waves_count": int(len(scene.waves.t0)), "sigma_m": float(scene.waves.sigma),
            "rebuild": "synth.deform.peristalsis.deformed_points(rest vertices, *wall_coordinates(rest vertices, "
                       "centerline)[:2], time_s, synth.io.waves_table.read_waves_csv(waves))",
        },
        "min_wall_distance_m": min_wall_m,
        "rig": None if scene.rig is None else {
            "stream": "front" if scene.back is not None else "back",
            "cameras": {"front": cfg.camera, "back": scene.rig.back_camera},
            "baseline_m": scene.rig.baseline_m,
            "capsule_to_camera": scene.offset.tolist(),
            "back_stream": BACK_STREAM_DIR + "/" if scene.back is not None else None,
            "synchronized": "frame i of both streams is taken at the same time (frames.csv time_s)",
        },
        "domain": cfg.domain,
        "light_control": {
            **dataclasses.asdict(cfg.light_control),
            "model": LIGHT_CONTROL_MODEL,
            "applies_to": "LED drive" if cfg.light_control.kind == "alc" else "sensor exposure",
            "file": layout.file_patterns()["frames_csv"],
            "columns": FRAME_TABLE_COLUMNS,
            "gain_range": None if scene.light_gains is None else [float(np.min(scene.light_gains)),
                                                                 float(np.max(scene.light_gains))],
        },
        "randomization": scene.randomization or None,
        "config": config_key(cfg.to_dict()),
        "versions": versions(),
    })
    return meta


def read_meta(root: str | Path) -> dict:
    """meta.json of the sequence folder `root`, checked to be one of this format.
    Raises DataError (one line) for a missing, unreadable or foreign file."""
    path = Path(root) / "meta.json"
    if not path.is_file():
        raise DataError(f"{str(Path(root))!r} is not a synth sequence folder: it has no meta.json")
    try:
        meta = read_meta_json(path)
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read {str(path)!r}: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise DataError(f"{str(path)!r} is not the meta.json of an {FORMAT}")
    return meta


__all__ = ["SPEED_ONLY_KEYS", "build_meta", "config_key", "read_meta", "stream_options", "versions",
           "write_meta_json"]
