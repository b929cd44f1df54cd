"""`synth augment`: derive a new sequence from a rendered one (EndoSLAM-style augmentations).

The new folder has the same layout as `synth render` writes (Frames/, Pixelwise Depths/,
Masks/ when present, Poses/, cam.txt, meta.json), with the intrinsics, the distortion, the
frame rate and the pose files rewritten consistently. Operations, applied in the fixed
order APPLY_ORDER whatever the order on the command line:

  fps FPS        keep every k-th frame, k = source_fps / FPS (an integer); new frame i is source
                 frame i*k, pose row i is source row i*k, time = i / FPS.
  fisheye S      S in (0, 1]: resample into a camera with stronger barrel distortion, exactly:
                 every output pixel goes through new-camera unproject -> source-camera project
                 (RGB bilinear, depth and masks nearest, so values stay exact and aligned).
                 The new OpenCV model is the source's with k1 += dk1, dk1 = -S * dk1_max, where
                 dk1_max is the largest extra barrel k1 that keeps the model one-to-one out to
                 1.05x the frame's farthest corner ray (radial slope >= 5 % of the centre's);
                 fx, fy (and skew) are scaled by m = rho_c / (rho_c + dk1 r_c^3) (rho_c, r_c:
                 distorted and undistorted normalised radius of that corner) so the corner keeps
                 its ray: the frame stays filled, the centre is magnified by m and the periphery
                 compressed. OpenCV-model sources only.
  resize W|WxH   new size (W alone keeps the aspect ratio): K scaled exactly, with sx = W'/W,
                 sy = H'/H: fx*sx, skew*sx, fy*sy, cx' = (cx + 0.5) sx - 0.5, cy' likewise;
                 RGB cv2.INTER_AREA; depth and masks nearest (the source pixel containing the
                 output pixel's centre).
  vignette F     lens vignetting with corner factor F (synth.effects vignetting).
  dof N,F[,C]    depth-dependent defocus for the in-focus range [N, F] metres, CoC C px at
                 the limits (default 2) (synth.effects defocus).
  blur K[,S[,R]] Gaussian blur of the 8-bit RGB frame as in EndoSLAM's blur script: kernel
                 K x K (odd), sigma S px (0 or omitted: OpenCV's default for K), applied R
                 times (default 1); "7,20,5" = 7x7 kernel, sigma 20 px, 5 passes. Pixels outside
                 the content mask are excluded from the average and stay black.

Depth (PNG and EXR) and masks are copied byte for byte when no geometric op (fisheye,
resize) is given, and resampled nearest-neighbour otherwise (every value is a source value).
Every op is validated before anything is written; files are written atomically.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from synth import __version__
from synth.config import ConfigError
from synth.effects import DefocusParams, EffectContext, EffectsParams, VignettingParams, apply_effects
from synth.geometry.camera import CameraModel, max_monotonic_radius, undistort
from synth.io.atomic import TMP_PREFIX, atomic_write_bytes, atomic_write_text
from synth.io.camera_files import camera_from_meta, read_meta_json, write_cam_txt, write_meta_json
from synth.io.images import encode_depth_exr, encode_rgb_png, read_depth_exr, read_rgb_png
from synth.io.png import encode_png
from synth.io.poses import read_tum, read_vrcaps_csv
from synth.sequence import FORMAT, SequenceLayout, StreamOptions

APPLY_ORDER = ("fps", "fisheye", "resize", "vignette", "dof", "blur")
GEOMETRIC_OPS = ("fisheye", "resize")
MAX_SIZE_PX = 8192
FISHEYE_MARGIN = 1.05  # the strongest fisheye stays one-to-one out to 1.05x the corner ray ...
FISHEYE_MIN_SLOPE = 0.05  # ... with a radial slope d(r_d)/dr of at least 5 % of the centre's
# meta.json "files" entries this module writes; others (e.g. ground-truth extras) are dropped.
CARRIED_FILES = ("rgb", "depth_png", "depth_exr", "mask", "poses_csv", "tum", "cam")


@dataclass(frozen=True)
class BlurOp:
    """Gaussian blur: kernel ksize x ksize (odd px), sigma_px (0: OpenCV default), repeat passes."""

    ksize: int
    sigma_px: float = 0.0
    repeat: int = 1


@dataclass(frozen=True)
class DofOp:
    """Defocus with the in-focus range [near_m, far_m] metres (see synth.effects.defocus)."""

    near_m: float
    far_m: float
    coc_at_limits_px: float = DefocusParams.coc_at_limits_px


@dataclass(frozen=True)
class AugmentOps:
    """The requested operations (None: not requested); applied in APPLY_ORDER."""

    fps: float | None = None
    fisheye: float | None = None
    resize: tuple[int, int | None] | None = None  # (width, height or None = keep the aspect ratio)
    vignette: float | None = None
    dof: DofOp | None = None
    blur: BlurOp | None = None

    @property
    def requested(self) -> tuple[str, ...]:
        return tuple(name for name in APPLY_ORDER if getattr(self, name) is not None)


# ----------------------------------------------------------------------------- parsing

def _numbers(flag: str, text: str, n_min: int, n_max: int, usage: str) -> list[float]:
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if not n_min <= len(values) <= n_max or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{flag} expects {usage}, got {text!r}")
    return values


def parse_resize(text: str) -> tuple[int, int | None]:
    usage = "W or WxH in pixels (e.g. 200 or 256x192)"
    parts = str(text).lower().split("x")
    try:
        sizes = [int(p) for p in parts]
    except ValueError:
        sizes = []
    if len(sizes) not in (1, 2) or any(not 1 <= s <= MAX_SIZE_PX for s in sizes):
        raise ConfigError(f"--resize expects {usage}, each 1..{MAX_SIZE_PX}, got {text!r}")
    return (sizes[0], sizes[1] if len(sizes) == 2 else None)


def parse_blur(text: str) -> BlurOp:
    usage = "KSIZE[,SIGMA_PX[,REPEAT]] (e.g. 7,20,5: 7x7 kernel, sigma 20 px, 5 passes)"
    v = _numbers("--blur", text, 1, 3, usage)
    k, sigma, repeat = v[0], v[1] if len(v) > 1 else 0.0, v[2] if len(v) > 2 else 1.0
    if k != int(k) or int(k) < 1 or int(k) % 2 == 0 or int(k) > 255:
        raise ConfigError(f"--blur kernel size must be an odd integer 1..255, got {text!r}")
    if sigma < 0:
        raise ConfigError(f"--blur sigma must be >= 0 px, got {text!r}")
    if repeat != int(repeat) or not 1 <= repeat <= 100:
        raise ConfigError(f"--blur repeat count must be an integer 1..100, got {text!r}")
    return BlurOp(int(k), float(sigma), int(repeat))


def parse_fisheye(text: str) -> float:
    s = _numbers("--fisheye", text, 1, 1, "a strength in (0, 1]")[0]
    if not 0.0 < s <= 1.0:
        raise ConfigError(f"--fisheye strength must be in (0, 1], got {text!r}")
    return s


def parse_vignette(text: str) -> float:
    f = _numbers("--vignette", text, 1, 1, "a corner brightness factor in (0, 1]")[0]
    if not 0.0 < f <= 1.0:
        raise ConfigError(f"--vignette corner factor must be in (0, 1], got {text!r}")
    return f


def parse_dof(text: str) -> DofOp:
    v = _numbers("--dof", text, 2, 3, "NEAR,FAR[,COC_PX] in metres (e.g. 0.007,0.02)")
    if not 0.0 < v[0] < v[1]:
        raise ConfigError(f"--dof needs 0 < NEAR < FAR metres, got {text!r}")
    if len(v) > 2 and not v[2] > 0:
        raise ConfigError(f"--dof circle of confusion must be positive px, got {text!r}")
    return DofOp(v[0], v[1], v[2] if len(v) > 2 else DefocusParams.coc_at_limits_px)


def parse_fps(text: str) -> float:
    f = _numbers("--fps", text, 1, 1, "a frame rate in Hz")[0]
    if not f > 0:
        raise ConfigError(f"--fps must be positive, got {text!r}")
    return f


_PARSERS = {"fps": parse_fps, "fisheye": parse_fisheye, "resize": parse_resize, "vignette": parse_vignette,
            "dof": parse_dof, "blur": parse_blur}
_METAVARS = {"fps": "FPS", "fisheye": "STRENGTH", "resize": "W|WxH", "vignette": "CORNER_FACTOR",
             "dof": "NEAR,FAR[,COC_PX]", "blur": "KSIZE[,SIGMA[,REPEAT]]"}
_HELP = {
    "fps": "keep every k-th frame for this rate (source fps / integer)",
    "fisheye": "resample into a stronger barrel-distortion camera, strength in (0, 1]",
    "resize": "new size in pixels (W keeps the aspect ratio); K scaled exactly",
    "vignette": "lens vignetting: corner brightness relative to the centre, in (0, 1]",
    "dof": "depth-of-field blur for the in-focus range NEAR..FAR metres",
    "blur": "Gaussian blur: odd kernel size, sigma px (0: from the kernel), passes",
}


def parse_ops(argv: Sequence[str]) -> AugmentOps:
    """['--resize', '200', '--blur=7,20,5', ...] -> AugmentOps. Raises ConfigError."""
    values: dict[str, Any] = {}
    tokens = list(argv)
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        name, _, inline = tok[2:].partition("=") if tok.startswith("--") else ("", "", "")
        if name not in _PARSERS:
            raise ConfigError(f"unknown augment operation {tok!r}; allowed: {', '.join('--' + n for n in APPLY_ORDER)}")
        if name in values:
            raise ConfigError(f"--{name} given twice")
        if inline:
            raw = inline
        elif i + 1 < len(tokens):
            i += 1
            raw = tokens[i]
        else:
            raise ConfigError(f"--{name} expects a value ({_METAVARS[name]})")
        values[name] = _PARSERS[name](raw)
        i += 1
    return AugmentOps(**values)


def ops_from_args(args: argparse.Namespace) -> AugmentOps:
    """AugmentOps from the namespace of `add_augment_arguments` (values still strings)."""
    return AugmentOps(**{name: _PARSERS[name](getattr(args, name)) for name in APPLY_ORDER
                         if getattr(args, name, None) is not None})


def add_augment_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the `synth augment` arguments to `parser` (a subparser)."""
    parser.add_argument("sequence", metavar="SEQ", help="sequence folder written by `synth render`")
    parser.add_argument("--out", required=True, metavar="OUT", help="new sequence folder to write")
    for name in APPLY_ORDER:
        parser.add_argument(f"--{name}", metavar=_METAVARS[name], help=_HELP[name])
    parser.add_argument("--overwrite", action="store_true", help="replace OUT if it holds a sequence")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run_augment(args: argparse.Namespace) -> Path:
    """Run `synth augment` from parsed arguments; returns the new sequence folder."""
    return augment_sequence(args.sequence, args.out, ops_from_args(args), overwrite=args.overwrite,
                            progress=not args.no_progress)


# ----------------------------------------------------------------------------- source

@dataclass(frozen=True)
class _Source:
    root: Path
    meta: dict
    layout: SequenceLayout
    frames: int
    fps: float
    width: int
    height: int
    unit_m: float
    has_exr: bool
    has_masks: bool
    camera: Any


def _load_source(src_dir: str | Path) -> _Source:
    root = Path(src_dir)
    if not root.is_dir():
        raise ConfigError(f"source sequence {str(root)!r} is not a folder")
    meta_path = root / "meta.json"
    if not meta_path.is_file():
        raise ConfigError(f"{str(root)!r} holds no meta.json: not a sequence written by synth render")
    try:
        meta = read_meta_json(meta_path)
    except ValueError as exc:
        raise ConfigError(f"{str(meta_path)!r} is not valid JSON ({exc})") from exc
    if meta.get("format") != FORMAT:
        raise ConfigError(f"{str(meta_path)!r} is not a {FORMAT} meta.json")
    if meta.get("status") != "complete":
        raise ConfigError(f"source sequence {str(root)!r} is not complete (status {meta.get('status')!r})")
    try:
        frames, cam = int(meta["frames"]), meta["camera"]
        fps, width, height = float(cam["fps"]), int(cam["width"]), int(cam["height"])
        unit = float(meta["depth_png"]["unit_m"])
        camera = camera_from_meta(meta)
        layout = SequenceLayout(root, str(meta["organ"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{str(meta_path)!r} lacks or has a bad camera/frames/depth entry ({exc})") from exc
    has_exr = bool(meta.get("depth_exr"))
    has_masks = frames > 0 and layout.mask(0).is_file()
    options = StreamOptions(write_exr=has_exr, write_normals=False, write_flow=False, polyps=has_masks)
    missing = [p for i in range(frames) for p in layout.frame_files(options, i, frames) if not p.is_file()]
    missing += [p for p in (layout.poses_csv, layout.tum, layout.cam_txt) if not p.is_file()]
    if frames < 1 or missing:
        what = f"{len(missing)} files missing, e.g. {str(missing[0])!r}" if missing else "no frames"
        raise ConfigError(f"source sequence {str(root)!r} is incomplete: {what}")
    for path, reader in ((layout.poses_csv, read_vrcaps_csv), (layout.tum, read_tum)):
        try:
            n = len(reader(path)[0])
        except (ValueError, OSError) as exc:
            raise ConfigError(f"cannot read poses {str(path)!r}: {exc}") from exc
        if n != frames:
            raise ConfigError(f"{str(path)!r} has {n} rows for {frames} frames")
    return _Source(root, meta, layout, frames, fps, width, height, unit, has_exr, has_masks, camera)


# ----------------------------------------------------------------------------- planning

@dataclass(frozen=True)
class _Remap:
    """One geometric op: where each output pixel samples the previous image."""

    width: int
    height: int
    map_x: np.ndarray | None  # (H, W) float32 bilinear source column (fisheye), None for resize
    map_y: np.ndarray | None
    index_y: np.ndarray  # (H, W) int nearest source row
    index_x: np.ndarray  # (H, W) int nearest source column
    valid: np.ndarray  # (H, W) bool, False where the output pixel sees nothing of the source


@dataclass(frozen=True)
class _Plan:
    keep_every: int
    indices: list[int]
    remaps: list[_Remap]
    camera_meta: dict
    ops_meta: list[dict]
    effects: EffectsParams
    dof: tuple[float, float] | None
    blur: BlurOp | None


def fps_stride(src_fps: float, fps: float, frames: int) -> int:
    """k with src_fps / k == fps, or ConfigError naming the allowed rates."""
    k = round(src_fps / fps)
    if k >= 1 and abs(src_fps / k - fps) <= 1e-6 * src_fps:
        return k
    allowed = ", ".join(f"{src_fps / j:g}" for j in range(1, min(frames, 8) + 1))
    raise ConfigError(f"--fps {fps:g} is not the source rate {src_fps:g} divided by an integer; allowed: {allowed}"
                      + (", ..." if frames > 8 else ""))


def fisheye_camera(src: CameraModel, strength: float) -> tuple[CameraModel, float, float]:
    """The stronger barrel-distortion camera of `--fisheye strength` (see the module doc):
    (camera, extra k1, focal scale m). Raises ConfigError if the source model cannot take it."""
    w, h = src.width, src.height
    corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])
    xy_d = src.pixels_to_normalized(corners)
    c = int(np.argmax(np.linalg.norm(xy_d, axis=-1)))
    xy_u, ok = undistort(xy_d[c], src.distortion)
    if not ok:
        raise ConfigError(f"--fisheye: the source camera model folds before the frame corner {corners[c].tolist()}; "
                          "it needs a model that covers the whole frame")
    rho_c, r_c = float(np.linalg.norm(xy_d[c])), float(np.linalg.norm(xy_u))
    d = src.distortion
    r = np.linspace(1e-3, FISHEYE_MARGIN * r_c, 4000)
    # d(r * radial(r))/dr >= FISHEYE_MIN_SLOPE
    #   <=>  dk1 >= -((1 - FISHEYE_MIN_SLOPE) / (3 r^2) + k1 + 5/3 k2 r^2 + 7/3 k3 r^4)
    dk1_max = float(np.min((1.0 - FISHEYE_MIN_SLOPE) / (3 * r * r) + d.k1 + 5.0 / 3.0 * d.k2 * r * r
                           + 7.0 / 3.0 * d.k3 * r**4))
    if not dk1_max > 0:
        raise ConfigError("--fisheye: the source distortion already folds within the frame; no stronger barrel fits")
    dk1 = -strength * dk1_max
    m = rho_c / (rho_c + dk1 * r_c**3)
    new = replace(src, fx=src.fx * m, fy=src.fy * m, skew=src.skew * m, distortion=replace(d, k1=d.k1 + dk1),
                  image_circle=None)
    if max_monotonic_radius(new.distortion) < r_c:
        raise ConfigError(f"--fisheye {strength:g} folds the distortion model inside the frame; use a smaller strength")
    return new, dk1, m


def _nearest(coord: np.ndarray, size: int) -> np.ndarray:
    return np.clip(np.floor(coord + 0.5), 0, size - 1).astype(np.intp)


def _fisheye_remap(src: CameraModel, new: CameraModel) -> _Remap:
    grid = new.pixel_grid()
    points, ok_new = new.unproject(grid, np.ones(grid.shape[:2]))
    uv, ok_src = src.project(points)
    u, v = uv[..., 0], uv[..., 1]
    inside = (u > -0.5) & (u < src.width - 0.5) & (v > -0.5) & (v < src.height - 0.5)
    valid = ok_new & ok_src & inside & np.all(np.isfinite(uv), axis=-1)
    u, v = np.where(valid, u, -1.0), np.where(valid, v, -1.0)
    return _Remap(new.width, new.height, u.astype(np.float32), v.astype(np.float32),
                  _nearest(v, src.height), _nearest(u, src.width), valid)


def _resize_remap(width: int, height: int, new_w: int, new_h: int) -> _Remap:
    ix = np.minimum(((np.arange(new_w) + 0.5) * (width / new_w)).astype(np.intp), width - 1)
    iy = np.minimum(((np.arange(new_h) + 0.5) * (height / new_h)).astype(np.intp), height - 1)
    index_y, index_x = np.meshgrid(iy, ix, indexing="ij")
    return _Remap(new_w, new_h, None, None, index_y, index_x, np.ones((new_h, new_w), bool))


def resize_intrinsics(K: np.ndarray, sx: float, sy: float) -> np.ndarray:
    """K of an image resized by (sx, sy) (pixel centres at integers): fx sx, skew sx, fy sy,
    cx' = (cx + 0.5) sx - 0.5, cy' = (cy + 0.5) sy - 0.5."""
    K = np.asarray(K, dtype=float)
    out = K.copy()
    out[0, 0], out[0, 1], out[0, 2] = K[0, 0] * sx, K[0, 1] * sx, (K[0, 2] + 0.5) * sx - 0.5
    out[1, 1], out[1, 2] = K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5
    return out


def _plan(src: _Source, ops: AugmentOps) -> _Plan:
    if not ops.requested:
        raise ConfigError(f"no augment operation given; use one or more of {', '.join('--' + n for n in APPLY_ORDER)}")
    cam_meta = copy.deepcopy(src.meta["camera"])
    model = cam_meta.get("model", "opencv")
    ops_meta: list[dict] = []
    k = 1
    if ops.fps is not None:
        k = fps_stride(src.fps, ops.fps, src.frames)
        cam_meta["fps"] = src.fps / k
        ops_meta.append({"op": "fps", "fps": src.fps / k, "keep_every": k})
    indices = list(range(0, src.frames, k))
    remaps: list[_Remap] = []
    width, height = src.width, src.height
    if ops.fisheye is not None:
        if model != "opencv" or not isinstance(src.camera, CameraModel):
            raise ConfigError(f"--fisheye needs a source camera with the OpenCV model; this sequence uses {model!r}")
        new, dk1, m = fisheye_camera(src.camera, ops.fisheye)
        remaps.append(_fisheye_remap(src.camera, new))
        cam_meta["K"] = new.K.tolist()
        cam_meta["distortion"] = new.distortion.as_dict()
        if "image_circle" in cam_meta:
            cam_meta["image_circle"] = None  # not a circle after resampling: black pixels mark it
        ops_meta.append({"op": "fisheye", "strength": ops.fisheye, "extra_k1": dk1, "focal_scale": m,
                         "valid_fraction": float(remaps[-1].valid.mean())})
    if ops.resize is not None:
        new_w, new_h = ops.resize
        if new_h is None:
            new_h = max(1, round(height * new_w / width))
        sx, sy = new_w / width, new_h / height
        if model == "scaramuzza" and abs(sx - sy) > 1e-12:
            raise ConfigError("--resize of a scaramuzza-model sequence must keep the aspect ratio")
        remaps.append(_resize_remap(width, height, new_w, new_h))
        cam_meta["K"] = resize_intrinsics(np.array(cam_meta["K"]), sx, sy).tolist()
        if model == "scaramuzza":
            s = dict(cam_meta["scaramuzza"])
            s.update(a0=s["a0"] * sx, a2=s["a2"] / sx, a3=s["a3"] / sx**2, a4=s["a4"] / sx**3,
                     cx=(s["cx"] + 0.5) * sx - 0.5, cy=(s["cy"] + 0.5) * sy - 0.5)
            cam_meta["scaramuzza"] = s
        circle = cam_meta.get("image_circle")
        if circle:
            cam_meta["image_circle"] = ({"cx": (circle["cx"] + 0.5) * sx - 0.5, "cy": (circle["cy"] + 0.5) * sy - 0.5,
                                         "radius": circle["radius"] * sx} if abs(sx - sy) < 1e-12 else None)
        ops_meta.append({"op": "resize", "width": new_w, "height": new_h, "scale_x": sx, "scale_y": sy})
        width, height = new_w, new_h
    cam_meta["width"], cam_meta["height"] = width, height
    effects = EffectsParams(
        vignetting=VignettingParams(enabled=ops.vignette is not None, corner_factor=ops.vignette or 1.0),
        defocus=DefocusParams(enabled=ops.dof is not None,
                              coc_at_limits_px=ops.dof.coc_at_limits_px if ops.dof else 2.0),
    )
    if ops.vignette is not None:
        ops_meta.append({"op": "vignette", "corner_factor": ops.vignette})
    if ops.dof is not None:
        ops_meta.append({"op": "dof", "near_m": ops.dof.near_m, "far_m": ops.dof.far_m,
                         "coc_at_limits_px": ops.dof.coc_at_limits_px,
                         "max_sigma_px": effects.defocus.max_sigma_px})
    if ops.blur is not None:
        ops_meta.append({"op": "blur", "ksize": ops.blur.ksize, "sigma_px": ops.blur.sigma_px,
                         "repeat": ops.blur.repeat})
    dof = (ops.dof.near_m, ops.dof.far_m) if ops.dof else None
    return _Plan(k, indices, remaps, cam_meta, ops_meta, effects, dof, ops.blur)


# ----------------------------------------------------------------------------- frames

@dataclass
class _Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_png: np.ndarray  # (H, W) uint16 counts of unit_m
    depth_exr: np.ndarray | None  # (H, W) float32 metres
    mask: np.ndarray | None  # (H, W) uint8 polyp mask
    content: np.ndarray  # (H, W) bool: pixels that show the scene


def _read_raw(path: Path, dtype: type) -> np.ndarray:
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.dtype != dtype or raw.ndim != 2:
        raise ConfigError(f"{str(path)!r} is not a single-channel {np.dtype(dtype).name} PNG")
    return raw


def _read_frame(src: _Source, j: int) -> _Frame:
    """Source frame j; its content mask is every pixel with a surface or any colour (synth
    writes 0 in RGB and depth outside the image circle and the camera model's range)."""
    lay = src.layout
    rgb = read_rgb_png(lay.rgb(j))
    depth_png = _read_raw(lay.depth_png(j), np.uint16)
    depth_exr = read_depth_exr(lay.depth_exr(j)) if src.has_exr else None
    mask = _read_raw(lay.mask(j), np.uint8) if src.has_masks else None
    if rgb.shape[:2] != (src.height, src.width) or depth_png.shape != rgb.shape[:2]:
        raise ConfigError(f"frame {j} of {str(src.root)!r} is {rgb.shape[1]}x{rgb.shape[0]}, "
                          f"meta.json says {src.width}x{src.height}")
    return _Frame(rgb, depth_png, depth_exr, mask, (depth_png > 0) | rgb.any(axis=-1))


def _apply_remap(f: _Frame, r: _Remap) -> _Frame:
    def pick(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else np.where(r.valid, a[r.index_y, r.index_x], 0).astype(a.dtype)

    if r.map_x is not None:
        rgb = cv2.remap(f.rgb, r.map_x, r.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    else:
        rgb = cv2.resize(f.rgb, (r.width, r.height), interpolation=cv2.INTER_AREA)
    content = pick(f.content)
    rgb[~content] = 0
    return _Frame(rgb, pick(f.depth_png), pick(f.depth_exr), pick(f.mask), content)


def _blur(rgb: np.ndarray, content: np.ndarray, op: BlurOp) -> np.ndarray:
    """Normalised Gaussian blur over the content pixels, `op.repeat` passes, on 8-bit values."""
    img = rgb.astype(np.float32)
    m = content.astype(np.float32)
    k = (op.ksize, op.ksize)
    den = np.maximum(cv2.GaussianBlur(m, k, op.sigma_px, borderType=cv2.BORDER_REFLECT), 1e-6)[..., None]
    for _ in range(op.repeat):
        img = cv2.GaussianBlur(img * m[..., None], k, op.sigma_px, borderType=cv2.BORDER_REFLECT) / den
    out = np.clip(img + 0.5, 0, 255).astype(np.uint8)
    out[~content] = 0
    return out


def _process(src: _Source, plan: _Plan, camera: Any, i: int, j: int) -> _Frame:
    f = _read_frame(src, j)
    for r in plan.remaps:
        f = _apply_remap(f, r)
    if plan.effects.enabled:
        depth_m = f.depth_exr if f.depth_exr is not None else (f.depth_png * src.unit_m).astype(np.float32)
        ctx = EffectContext(frame_index=i, time_s=i / float(plan.camera_meta["fps"]), seed=int(src.meta.get("seed", 0)),
                            depth=depth_m, camera=camera, mask=f.content, depth_of_field_m=plan.dof)
        f.rgb = apply_effects(f.rgb, ctx, plan.effects)
    if plan.blur is not None:
        f.rgb = _blur(f.rgb, f.content, plan.blur)
    return f


def _write_frame(src: _Source, out: SequenceLayout, plan: _Plan, i: int, j: int, f: _Frame) -> None:
    lay = src.layout
    geometric = bool(plan.remaps)
    rgb_same = not geometric and not plan.effects.enabled and plan.blur is None

    def put(dst: Path, src_path: Path, encode) -> None:
        atomic_write_bytes(dst, src_path.read_bytes() if not geometric else encode())

    if src.has_exr:
        put(out.depth_exr(i), lay.depth_exr(j), lambda: encode_depth_exr(f.depth_exr))
    put(out.depth_png(i), lay.depth_png(j), lambda: encode_png(f.depth_png))
    if src.has_masks:
        put(out.mask(i), lay.mask(j), lambda: encode_png(f.mask))
    atomic_write_bytes(out.rgb(i), lay.rgb(j).read_bytes() if rgb_same else encode_rgb_png(f.rgb))


# ----------------------------------------------------------------------------- poses, meta

def _pose_lines(path: Path, keep: list[int], fps: float, csv: bool) -> str:
    """The pose file's text with only the rows `keep` (row i <- source row keep[i]) and
    time = i / fps; every other field is copied verbatim."""
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    if csv:
        head, rows, sep, time_col = lines[:1], lines[1:], ",", -1
    else:
        head = [ln for ln in lines if ln.lstrip().startswith("#")]
        rows, sep, time_col = [ln for ln in lines if not ln.lstrip().startswith("#")], " ", 0
    out = []
    for i, j in enumerate(keep):
        fields = rows[j].split(sep)
        fields[time_col] = f"{i / fps:.6f}"
        out.append(sep.join(fields))
    return "\n".join(head + out) + "\n"


def _check_out_dir(src: _Source, out: Path, overwrite: bool) -> None:
    src_r, out_r = src.root.resolve(), out.resolve()
    if out_r == src_r or src_r in out_r.parents or out_r in src_r.parents:
        raise ConfigError(f"output folder {str(out)!r} must lie outside the source sequence (and not contain it)")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"output path {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ConfigError(f"output folder {str(out)!r} is not empty; use --overwrite")
        meta = out / "meta.json"
        try:
            ok = meta.is_file() and read_meta_json(meta).get("format") == FORMAT
        except ValueError:
            ok = False
        if not ok:
            raise ConfigError(f"refusing to overwrite {str(out)!r}: it holds no meta.json of a synth sequence")
    probe = out
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"output folder {str(out)!r} is not writable (checked {str(probe)!r})")


def _out_meta(src: _Source, plan: _Plan) -> dict:
    from synth.trajectory import motion_statistics

    meta = copy.deepcopy(src.meta)
    meta["status"] = "augmenting"
    meta["frames"] = len(plan.indices)
    meta["camera"] = plan.camera_meta
    files = dict(meta.get("files", {}))
    dropped = sorted(k for k in files if k not in CARRIED_FILES)
    meta["files"] = {k: v for k, v in files.items() if k in CARRIED_FILES}
    if plan.keep_every > 1:
        times, poses = read_vrcaps_csv(src.layout.poses_csv)
        keep = plan.indices
        stats = meta.setdefault("motion_statistics", {})
        stats["at_frame_rate"] = motion_statistics(np.arange(len(keep)) / plan.camera_meta["fps"],
                                                   poses[keep, :3, 3])
    meta["augmentation"] = {
        "source": {"path": str(src.root.resolve()), "frames": src.frames, "fps": src.fps,
                   "camera": src.meta["camera"], "augmentation": src.meta.get("augmentation")},
        "ops": plan.ops_meta,
        "order": list(APPLY_ORDER),
        "frame_map": f"frame i = source frame i * {plan.keep_every}",
        "depth": ("copied byte for byte" if not plan.remaps else
                  "resampled nearest-neighbour with the RGB map (every value is a source value)"),
        "config": "the 'config' block describes the source render, not these files",
        "dropped_files": dropped,
        "synth_version": __version__,
    }
    return meta


# ----------------------------------------------------------------------------- entry point

def augment_sequence(src_dir: str | Path, out_dir: str | Path, ops: AugmentOps, overwrite: bool = False,
                     progress: bool = True) -> Path:
    """Write the augmented copy of the sequence `src_dir` into the sequence folder `out_dir`
    (see the module doc for the ops). Everything is validated, and the first frame processed,
    before anything is written; raises ConfigError with a one-line message. Returns out_dir."""
    src = _load_source(src_dir)
    out = Path(out_dir)
    _check_out_dir(src, out, overwrite)
    plan = _plan(src, ops)
    layout = SequenceLayout(out, src.layout.organ)
    meta = _out_meta(src, plan)
    camera = camera_from_meta(meta)
    first = _process(src, plan, camera, 0, plan.indices[0])  # fails before writing on bad input
    if first.rgb.shape[:2] != (plan.camera_meta["height"], plan.camera_meta["width"]):
        raise RuntimeError(f"augmented frame is {first.rgb.shape}, expected {plan.camera_meta}")

    if overwrite and out.exists():
        shutil.rmtree(out)
    for d in (layout.frames_dir, layout.depth_dir, layout.poses_dir) + ((layout.masks_dir,) if src.has_masks else ()):
        d.mkdir(parents=True, exist_ok=True)
    fps = float(plan.camera_meta["fps"])
    keep = plan.indices
    copy_only = not plan.remaps and not plan.effects.enabled and plan.blur is None  # files copied verbatim
    if plan.keep_every == 1:
        atomic_write_bytes(layout.poses_csv, src.layout.poses_csv.read_bytes())
        atomic_write_bytes(layout.tum, src.layout.tum.read_bytes())
    else:
        atomic_write_text(layout.poses_csv, _pose_lines(src.layout.poses_csv, keep, fps, csv=True))
        atomic_write_text(layout.tum, _pose_lines(src.layout.tum, keep, fps, csv=False))
    write_cam_txt(layout.cam_txt, np.array(plan.camera_meta["K"], dtype=float))
    write_meta_json(layout.meta, meta)
    with tqdm(total=len(keep), unit="frame", desc=out.name, disable=not progress, dynamic_ncols=True) as bar:
        for i, j in enumerate(keep):
            f = first if i == 0 or copy_only else _process(src, plan, camera, i, j)
            _write_frame(src, layout, plan, i, j, f)
            bar.update(1)
    for tmp in out.rglob(f"{TMP_PREFIX}*"):
        tmp.unlink(missing_ok=True)
    meta["status"] = "complete"
    write_meta_json(layout.meta, meta)
    return out


__all__ = [
    "APPLY_ORDER", "AugmentOps", "BlurOp", "DofOp", "add_augment_arguments", "augment_sequence", "fisheye_camera",
    "fps_stride", "ops_from_args", "parse_ops", "resize_intrinsics", "run_augment",
]
