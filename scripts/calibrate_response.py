"""Calibrate the capsule cameras' response from their real checkerboard frames.

Measures, per device (MiroCam MC1000-W from its 10 calibration JPEGs, PillCam COLON2 camera 1
from its one PNG; see ../shared/reference_frames/README.md): JPEG quality, the radial
vignetting profile (after dividing out the capsule LEDs' irradiance on the board, recovered by
PnP), the colour response (white-balance gains, per-channel response exponents, black point),
signal-dependent noise (shot + read, in the units of synth.effects.noise) and the sensor blur
(Gaussian sigma from the checker edges, MTF50). The method and the results are described in
docs/calibration.md; the camera presets' `render_defaults: {effects: ...}` hold the values.

    python scripts/calibrate_response.py [--reference DIR] [--devices mirocam pillcam] [--fast]

Prints one summary line per measurement, then everything as JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares, minimize
from scipy.special import erf

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from synth.effects.color import GAMMA, to_uint8  # noqa: E402
from synth.effects.color_response import ColorResponseParams, apply_color_response  # noqa: E402
from synth.effects.compression import jpeg_roundtrip  # noqa: E402
from synth.effects.context import EffectContext  # noqa: E402
from synth.effects.noise import NoiseParams, noise_std  # noqa: E402
from synth.geometry.board import board_coordinates, board_pose, find_corners  # noqa: E402

REFERENCE_DIR = Path(os.environ.get("SYNTH_REFERENCE_FRAMES",
                                    Path(__file__).resolve().parents[2] / "shared" / "reference_frames"))
SATURATED = 250  # 8-bit level from which a channel counts as clipped
DARK = 8  # 8-bit level below which a channel counts as clipped at black (noise, response fits)


@dataclass(frozen=True)
class Device:
    """A device's calibration frames and what is known about them."""

    name: str
    files: tuple[str, ...]
    pose_cameras: tuple[str, ...]  # presets tried for the board pose; the lowest PnP RMS wins
    pattern: tuple[int, int]  # inner corners (columns, rows)
    square_m: float  # board square size (metres)
    n_leds: int
    margin_px: int  # pixels next to a square's edge left out of its flat interior


DEVICES: dict[str, Device] = {
    "mirocam": Device("mirocam", tuple(f"mirocam_checkerboard_{i}.jpg" for i in range(1, 11)),
                      ("mirocam-dataset",), (7, 6), 0.002, 6, 4),
    # square size: the PillCam board is assumed to be the same 2 mm board (only the LED
    # irradiance's shape depends on it, through the distance relative to the LED ring)
    "pillcam": Device("pillcam", ("pillcam_cam1_checkerboard.png",), ("pillcam-fisheye", "pillcam"), (6, 5),
                      0.002, 4, 3),
}

# ---------------------------------------------------------------------------------------------
# JPEG: quantisation tables from the DQT markers, IJG quality, block artefacts of decoded frames
# ---------------------------------------------------------------------------------------------

# IJG / JPEG Annex K standard luminance table, natural (row-major) order.
STD_LUMA_TABLE = np.array([
    16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55, 14, 13, 16, 24, 40, 57, 69, 56,
    14, 17, 22, 29, 51, 87, 80, 62, 18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64, 81, 104, 113, 92,
    49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99], dtype=np.int64).reshape(8, 8)
# ZIGZAG[k] = natural (row-major) index of the k-th coefficient in zigzag order.
ZIGZAG = np.array([
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5, 12, 19, 26, 33, 40, 48, 41, 34, 27, 20, 13, 6, 7, 14,
    21, 28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51, 58, 59, 52, 45, 38, 31, 39, 46, 53, 60,
    61, 54, 47, 55, 62, 63])


def _segments(data: bytes):
    """(marker, payload) of the JPEG header segments, up to the start of scan."""
    if data[:2] != b"\xff\xd8":
        raise ValueError("not a JPEG file (no SOI marker)")
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            raise ValueError(f"corrupt JPEG header at byte {i}")
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        length = struct.unpack(">H", data[i + 2:i + 4])[0]
        yield marker, data[i + 4:i + 2 + length]
        if marker == 0xDA:  # start of scan: entropy-coded data follows
            return
        i += 2 + length


def jpeg_quant_tables(data: bytes) -> dict[int, np.ndarray]:
    """JPEG file bytes -> {table id: (8, 8) int quantisation table in natural order} (DQT markers)."""
    tables: dict[int, np.ndarray] = {}
    for marker, seg in _segments(data):
        if marker != 0xDB:
            continue
        j = 0
        while j < len(seg):
            precision, tid = seg[j] >> 4, seg[j] & 15
            n = 128 if precision else 64
            raw = seg[j + 1:j + 1 + n]
            values = np.frombuffer(raw, dtype=">u2" if precision else np.uint8).astype(np.int64)
            table = np.zeros(64, dtype=np.int64)
            table[ZIGZAG] = values
            tables[tid] = table.reshape(8, 8)
            j += 1 + n
    return tables


def jpeg_sampling(data: bytes) -> str:
    """Chroma subsampling of a JPEG ('4:2:0', '4:2:2', '4:4:4' or 'h1xv1,...') from its SOF marker."""
    for marker, seg in _segments(data):
        if marker in (0xC0, 0xC1, 0xC2):
            n = seg[5]
            factors = [(seg[6 + 3 * k + 1] >> 4, seg[6 + 3 * k + 1] & 15) for k in range(n)]
            if n == 3 and factors[1] == factors[2] == (1, 1):
                return {(2, 2): "4:2:0", (2, 1): "4:2:2", (1, 1): "4:4:4"}.get(factors[0], str(factors))
            return ",".join(f"{h}x{v}" for h, v in factors)
    raise ValueError("no SOF marker")


def ijg_table(quality: int, base: np.ndarray = STD_LUMA_TABLE) -> np.ndarray:
    """The (8, 8) table libjpeg writes at `quality` 1..100 (jpeg_quality_scaling, baseline clamp)."""
    scale = 5000 // quality if quality < 50 else 200 - 2 * quality
    return np.clip((base * scale + 50) // 100, 1, 255)


def ijg_quality(table: np.ndarray, base: np.ndarray = STD_LUMA_TABLE) -> tuple[int, float]:
    """The IJG quality whose table is closest to `table` ((8, 8), natural order) and the mean
    absolute difference of the entries (0.0: the table is exactly IJG's at that quality)."""
    errors = [float(np.abs(ijg_table(q, base) - table).mean()) for q in range(1, 101)]
    q = int(np.argmin(errors)) + 1
    return q, errors[q - 1]


def _luma(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2YCrCb).astype(np.float64)


def blockiness(channel: np.ndarray) -> float:
    """(H, W) image -> mean |difference| across the 8-px block boundaries of the image grid
    divided by the mean elsewhere (1.0: no block artefacts; JPEG at quality 75 gives ~1.2 in luma)."""
    c = np.asarray(channel, dtype=np.float64)
    dx, dy = np.abs(np.diff(c, axis=1)), np.abs(np.diff(c, axis=0))
    ratios = []
    for d in (dx, dy.T):
        per_phase = np.array([d[:, k::8].mean() for k in range(8)])
        ratios.append(per_phase[7] / np.delete(per_phase, 7).mean())
    return float(np.mean(ratios))


def recompression_errors(rgb: np.ndarray, qualities: range) -> np.ndarray:
    """Mean squared luma change when `rgb` ((H, W, 3) uint8) is re-encoded at each quality:
    a JPEG decoded at quality Q shows a sharp dip at Q (its coefficients requantise unchanged)."""
    y0 = _luma(rgb)[..., 0]
    return np.array([np.mean((_luma(jpeg_roundtrip(rgb, q))[..., 0] - y0) ** 2) for q in qualities])


def recompression_dip(rgb: np.ndarray, lo: int = 30, hi: int = 97) -> int | None:
    """The IJG quality at which re-encoding `rgb` changes it far less than at qualities 2 away
    (the frame was JPEG-encoded at that quality with IJG tables), or None."""
    qualities = range(lo - 2, hi + 3)
    e = recompression_errors(rgb, qualities)
    ratio = e[2:-2] / np.maximum(np.maximum(e[:-4], e[4:]), 1e-12)
    k = int(np.argmin(ratio))
    return lo + k if ratio[k] < 0.2 else None


def blockiness_quality(rgb: np.ndarray, qualities: range = range(50, 101, 1)) -> tuple[int, dict[str, float]]:
    """Equivalent IJG quality of a decoded frame stored losslessly (PNG): the quality at which a
    de-blocked copy of the frame (Gaussian sigma 1.2 px plus 1.5 DN noise) re-encoded with
    OpenCV shows the frame's own luma and chroma block artefacts (least squares on log ratios)."""
    target = np.array([blockiness(_luma(rgb)[..., c]) for c in range(3)])
    rng = np.random.default_rng(0)
    clean = cv2.GaussianBlur(rgb.astype(np.float64), (0, 0), 1.2) + rng.normal(0.0, 1.5, rgb.shape)
    clean = np.clip(clean + 0.5, 0, 255).astype(np.uint8)
    best, cost = 0, np.inf
    for q in qualities:
        ycc = _luma(jpeg_roundtrip(clean, q))
        got = np.array([blockiness(ycc[..., c]) for c in range(3)])
        c = float(np.sum(np.log(got / target) ** 2))
        if c < cost:
            best, cost = q, c
    return best, {"luma": float(target[0]), "cr": float(target[1]), "cb": float(target[2])}


# ---------------------------------------------------------------------------------------------
# Board geometry: corners, PnP pose, per-pixel board coordinates, LED irradiance
# ---------------------------------------------------------------------------------------------


def led_irradiance(points: np.ndarray, normal: np.ndarray, n_leds: int) -> np.ndarray:
    """(..., 3) camera-frame surface points (metres) with a common plane normal -> (...) relative
    irradiance from the capsule LEDs of the renderer's model (synth.render.renderer
    LightingParams defaults: ring radius, cos^exponent lobe, cone, inverse square; as in
    synth/render/shaders/endoscope.frag), 1 = one LED on axis at 1 cm."""
    from synth.render.renderer import LightingParams, led_positions

    lp = LightingParams()
    outer = np.radians(lp.cone_half_angle_deg)
    inner = max(outer - np.radians(lp.cone_softness_deg), 0.0)
    scale = 1.0 / max(0.001, np.cos(inner) - np.cos(outer))
    offset = -np.cos(outer) * scale
    n = np.asarray(normal, dtype=np.float64)
    if n @ -np.mean(points.reshape(-1, 3), axis=0) < 0:  # face the camera
        n = -n
    e = np.zeros(points.shape[:-1])
    for led in led_positions(n_leds, lp.ring_radius_m):
        to_led = led - points
        d = np.linalg.norm(to_led, axis=-1)
        lv = to_led / d[..., None]
        cos_t = np.maximum(-lv[..., 2], 0.0)  # LED axis: +z (the optical axis)
        cone = np.clip(cos_t * scale + offset, 0.0, 1.0)
        e += cos_t**lp.exponent * cone * np.maximum(lv @ n, 0.0) * (0.01 / d) ** 2
    return e


@dataclass
class BoardFrame:
    """One calibration frame with its board geometry (arrays are (H, W) unless noted)."""

    name: str
    rgb: np.ndarray  # (H, W, 3) uint8
    corners: np.ndarray  # (N, 2) px
    R: np.ndarray
    t: np.ndarray
    rms_px: float
    camera_name: str
    radius: np.ndarray  # distance from the principal point, px
    irradiance: np.ndarray  # LED irradiance, relative
    cell: np.ndarray  # int cell id (-1: none)
    white: np.ndarray  # bool: interior of white paper (white squares and the margin around the board)
    black: np.ndarray  # bool: interior of black squares
    content: np.ndarray  # bool: inside the camera's image circle

    @property
    def distance_mm(self) -> float:
        """Distance of the board plane from the lens (mm)."""
        return float(abs(self.t @ self.R[:, 2]) * 1e3)

    @property
    def tilt_deg(self) -> float:
        """Angle between the board normal and the optical axis (degrees)."""
        return float(np.degrees(np.arccos(min(1.0, abs(self.R[2, 2])))))


def load_board_frame(path: Path, device: Device, paper_ring: int = 1) -> BoardFrame:
    """Read one calibration frame, find the board and its pose, label the paper and the squares."""
    from synth.resources import load_camera

    rgb = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if rgb is None:
        raise FileNotFoundError(f"cannot read {path}")
    rgb = np.ascontiguousarray(rgb[..., ::-1])
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    best = None
    for cam_name in device.pose_cameras:
        camera = load_camera(cam_name)
        for corners in find_corners(gray, device.pattern):
            R, t, rms = board_pose(camera, corners, device.pattern, device.square_m)
            if best is None or rms < best[3]:
                best = (corners, R, t, rms, cam_name, camera)
    if best is None:
        raise RuntimeError(f"{path.name}: no {device.pattern} checkerboard found")
    corners, R, t, rms, cam_name, camera = best
    points, q, valid = board_coordinates(camera, R, t, device.square_m)
    content = valid & camera.valid_pixels()
    ci, cj = np.floor(q[..., 0]).astype(np.int64), np.floor(q[..., 1]).astype(np.int64)
    nx, ny = device.pattern
    lo, hi_i, hi_j = -1 - paper_ring, nx + paper_ring - 1, ny + paper_ring - 1
    known = content & (ci >= lo) & (ci <= hi_i) & (cj >= lo) & (cj <= hi_j)
    cell = np.where(known, (ci - lo) * 1000 + (cj - lo), -1)
    k = 2 * device.margin_px + 1
    interior = known & (ndimage.minimum_filter(cell, k) == cell) & (ndimage.maximum_filter(cell, k) == cell)
    on_board = (ci >= -1) & (ci <= nx - 1) & (cj >= -1) & (cj <= ny - 1)
    parity = (ci + cj) % 2
    g = rgb[..., 1].astype(np.float64)
    m0, m1 = (np.median(g[interior & on_board & (parity == p)]) for p in (0, 1))
    white_parity = 0 if m0 > m1 else 1
    white = interior & (~on_board | (parity == white_parity))
    black = interior & on_board & (parity != white_parity)
    # ink on the paper (the board's label, dirt): darker than 0.7 x its cell's median
    white &= ~_darker_than_cell(g, cell, white, 0.7)
    cx, cy = (float(v) for v in camera.K[:2, 2])
    uv = camera.pixel_grid()
    radius = np.hypot(uv[..., 0] - cx, uv[..., 1] - cy)
    irr = led_irradiance(points, R[:, 2], device.n_leds)
    return BoardFrame(path.name, rgb, corners, R, t, rms, cam_name, radius, irr, cell, white, black, content)


def _darker_than_cell(g: np.ndarray, cell: np.ndarray, sel: np.ndarray, factor: float) -> np.ndarray:
    ids = cell[sel]
    if not ids.size:
        return np.zeros_like(sel)
    uniq, inv = np.unique(ids, return_inverse=True)
    med = np.array([np.median(g[sel][inv == k]) for k in range(len(uniq))])
    out = np.zeros_like(sel)
    out[sel] = g[sel] < factor * med[inv]
    return out


# ---------------------------------------------------------------------------------------------
# Vignetting: radial profile of the white paper's linear level over the LED irradiance
# ---------------------------------------------------------------------------------------------


def radial_bins(radius: np.ndarray, values: np.ndarray, frame: np.ndarray, bin_px: float = 4.0,
                min_count: int = 15) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame and radius bin of `bin_px`: (frame ids, median radius, median value) of bins
    holding at least `min_count` samples (robust to noise, JPEG and leftover ink)."""
    out_f, out_r, out_v = [], [], []
    b = np.floor(radius / bin_px).astype(np.int64)
    for f in np.unique(frame):
        mf = frame == f
        for k in np.unique(b[mf]):
            m = mf & (b == k)
            if m.sum() >= min_count:
                out_f.append(f)
                out_r.append(np.median(radius[m]))
                out_v.append(np.median(values[m]))
    return np.array(out_f, dtype=np.int64), np.array(out_r), np.array(out_v)


def polynomial_gain(rho: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """1 + sum_k c_k rho^(2k) (the vignetting effect's profile, without its clamp at 0)."""
    rho2 = np.asarray(rho, dtype=np.float64) ** 2
    return 1.0 + sum(c * rho2 ** (k + 1) for k, c in enumerate(coeffs))


def fit_vignetting(frame: np.ndarray, radius: np.ndarray, value: np.ndarray, radius_norm: float, n_terms: int,
                   monotone: bool = True) -> tuple[np.ndarray, np.ndarray, float]:
    """Fit value = s_frame * (1 + sum_k c_k (r / radius_norm)^(2k)) to binned samples (frame ids,
    radii px, linear levels) in the linear domain (robust loss); `monotone`: a penalty keeps the
    profile non-increasing on rho in [0, 1] (a lens never brightens outward). Returns the
    coefficients (n_terms,), the per-frame scales (n_frames,) and the RMS relative residual."""
    frames = np.unique(frame)
    idx = np.searchsorted(frames, frame)
    rho = radius / radius_norm
    nf = len(frames)
    rho_check = np.linspace(0.0, 1.0, 101)

    def residual(p: np.ndarray) -> np.ndarray:
        fit = (np.exp(p[idx]) * polynomial_gain(rho, p[nf:]) - value) / np.exp(p[idx])
        if not monotone:
            return fit
        rise = np.maximum(np.diff(polynomial_gain(rho_check, p[nf:])), 0.0)
        return np.r_[fit, 100.0 * rise]

    scale0 = np.log(np.array([np.max(value[idx == k]) for k in range(nf)]))
    sol = least_squares(residual, np.r_[scale0, np.zeros(n_terms)], loss="soft_l1", f_scale=0.05)
    fit = sol.fun[:len(value)]
    return sol.x[nf:], np.exp(sol.x[:nf]), float(np.sqrt(np.mean(fit**2)))


def fit_cos4(frame: np.ndarray, radius: np.ndarray, value: np.ndarray, radius_norm: float) -> tuple[float, float]:
    """The existing cos^4-like model g = 1 / (1 + a rho^2)^2 fitted like fit_vignetting:
    (corner_factor = g(rho = 1), RMS relative residual)."""
    frames = np.unique(frame)
    idx = np.searchsorted(frames, frame)
    rho2 = (radius / radius_norm) ** 2
    nf = len(frames)

    def res(p: np.ndarray) -> np.ndarray:
        return (np.exp(p[idx]) / (1.0 + np.exp(p[nf]) * rho2) ** 2 - value) / np.exp(p[idx])

    scale0 = np.log(np.array([np.max(value[idx == k]) for k in range(nf)]))
    sol = least_squares(res, np.r_[scale0, 0.0], loss="soft_l1", f_scale=0.05)
    return float(1.0 / (1.0 + np.exp(sol.x[nf])) ** 2), float(np.sqrt(np.mean(sol.fun**2)))


def vignetting_samples(frames: list[BoardFrame], gamma: float = GAMMA, black_point: float = 0.0,
                       use_led: bool = True, stride: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Binned (frame ids, radius px, G-channel linear level / LED irradiance) of the white paper;
    G is decoded with the device's tone curve (gamma, black point)."""
    fr, rr, vv = [], [], []
    for k, f in enumerate(frames):
        g = f.rgb[..., 1]
        sel = f.white & (g < SATURATED) & (g > DARK)  # G only: the reference channel of the response
        lin = device_decode(g[sel], 1.0, gamma, black_point)
        if use_led:
            lin = lin / f.irradiance[sel]
        fr.append(np.full(lin.size, k)[::stride])
        rr.append(f.radius[sel][::stride])
        vv.append(lin[::stride])
    return radial_bins(np.concatenate(rr), np.concatenate(vv), np.concatenate(fr))


def calibrate_vignetting(frames: list[BoardFrame], radius_norm: float, gamma: float = GAMMA, black_point: float = 0.0,
                         max_terms: int = 4) -> dict[str, Any]:
    """The radial profile (coefficients in rho = r / radius_norm, non-increasing up to rho = 1):
    the number of terms (1..max_terms) with the least leave-one-frame-out error (one frame: 2);
    its jackknife spread; the cos^4 fit and the fit without the LED model for comparison."""
    f, r, v = vignetting_samples(frames, gamma, black_point)
    rho_report = np.array([0.25, 0.5, 0.75, 0.9])
    result: dict[str, Any] = {"radius_px": radius_norm, "support_px": [float(r.min()), float(r.max())],
                              "rho_report": rho_report.tolist()}
    nf = len(np.unique(f))
    cv = {}
    if nf >= 3:
        for n in range(1, max_terms + 1):
            errs = []
            for k in np.unique(f):
                c, _, _ = fit_vignetting(f[f != k], r[f != k], v[f != k], radius_norm, n)
                held = f == k
                pred = polynomial_gain(r[held] / radius_norm, c)
                s = np.median(v[held] / np.maximum(pred, 1e-6))  # the held-out frame's own exposure
                errs.append(np.mean((v[held] - s * pred) ** 2) / s**2)
            cv[n] = float(np.sqrt(np.mean(errs)))
        n_terms = min(cv, key=lambda n: cv[n])
    else:  # one frame: no cross-validation
        n_terms = 2
    coeffs, scales, rel_rms = fit_vignetting(f, r, v, radius_norm, n_terms)
    result.update(n_terms=n_terms, profile=[float(c) for c in coeffs], rel_rms=rel_rms,
                  gain_at_rho=polynomial_gain(rho_report, coeffs).tolist(),
                  loo_rel_error={str(k): e for k, e in cv.items()})
    if nf >= 3:
        loo = np.array([polynomial_gain(rho_report, fit_vignetting(f[f != k], r[f != k], v[f != k], radius_norm,
                                                                    n_terms)[0]) for k in np.unique(f)])
        result["gain_at_rho_loo_std"] = (loo.std(axis=0) * np.sqrt(nf - 1)).tolist()  # jackknife std
    cf, cos4_rms = fit_cos4(f, r, v, radius_norm)
    result.update(cos4_corner_factor=cf, cos4_rel_rms=cos4_rms)
    f0, r0, v0 = vignetting_samples(frames, gamma, black_point, use_led=False)
    c0, _, rms0 = fit_vignetting(f0, r0, v0, radius_norm, n_terms)
    result["without_led"] = {"profile": [float(c) for c in c0], "rel_rms": rms0,
                             "gain_at_rho": polynomial_gain(rho_report, c0).tolist()}
    return result


# ---------------------------------------------------------------------------------------------
# Colour response: per-channel curves of the neutral white paper (G is the reference)
# ---------------------------------------------------------------------------------------------


def device_encode(x: np.ndarray, gain: float, gamma: float, black_point: float = 0.0) -> np.ndarray:
    """Linear level -> the device's 8-bit value (float) of the colour-response model:
    255 * clip(((gain x)^(1/gamma) - black_point) / (1 - black_point), 0, 1)."""
    e = np.power(np.maximum(gain * np.asarray(x, dtype=np.float64), 0.0), 1.0 / gamma)
    return 255.0 * np.clip((e - black_point) / (1.0 - black_point), 0.0, 1.0)


def device_decode(v8: np.ndarray, gain: float, gamma: float, black_point: float = 0.0) -> np.ndarray:
    """Inverse of device_encode on (0, 255): 8-bit value -> linear level."""
    e = black_point + (1.0 - black_point) * np.asarray(v8, dtype=np.float64) / 255.0
    return np.power(e, gamma) / gain


def tone_curve_cells(frame: BoardFrame, frame_id: int, r_max: float) -> tuple[np.ndarray, np.ndarray]:
    """(white, black) cell medians (K, 4): frame id, radius px, LED irradiance, G 8-bit, of the
    white paper (G unclipped) and black squares within r_max px of the principal point."""
    g = frame.rgb[..., 1].astype(np.float64)
    out = []
    for sel in (frame.white & (g < SATURATED) & (frame.radius < r_max), frame.black & (frame.radius < r_max)):
        ids = frame.cell[sel]
        rows = []
        for k in np.unique(ids):
            m = ids == k
            if m.sum() >= 10:
                rows.append((frame_id, np.median(frame.radius[sel][m]), np.median(frame.irradiance[sel][m]),
                             np.median(g[sel][m])))
        out.append(np.array(rows).reshape(-1, 4))
    return out[0], out[1]


def fit_tone_curve(white: np.ndarray, black: np.ndarray, radius_norm: float, n_terms: int = 2,
                   gamma: float | None = None, black_point: float | None = None) -> dict[str, Any]:
    """The G channel's response from white-paper and black-square cells (tone_curve_cells rows)
    under the LED irradiance E: G8 = device_encode(s_frame V(r) E, 1, gamma, black_point) for the
    paper and device_encode(rho s_frame V(r) E, ...) for the ink (reflectance ratio rho), V the
    polynomial vignetting profile (a nuisance here). gamma / black_point None: fitted (else
    fixed). Returns gamma, black_point, ink_reflectance, profile, rms_dn, at_bound."""
    fw, fb = white[:, 0].astype(np.int64), black[:, 0].astype(np.int64)
    frames = np.unique(np.r_[fw, fb])
    iw, ib = np.searchsorted(frames, fw), np.searchsorted(frames, fb)
    nf = len(frames)
    free = [gamma is None, black_point is None]
    lo_free = [b for b, f in zip((0.4, 0.0), free, strict=True) if f]
    hi_free = [b for b, f in zip((5.0, 0.4), free, strict=True) if f]
    bounds_lo = lo_free + [-12.0] + [-10.0] * nf + [-50.0] * n_terms
    bounds_hi = hi_free + [0.0] + [3.0] * nf + [50.0] * n_terms

    def unpack(p: np.ndarray) -> tuple[float, float, float, np.ndarray, np.ndarray]:
        i = 0
        gam = gamma if gamma is not None else p[i]
        i += gamma is None
        bp = black_point if black_point is not None else p[i]
        i += black_point is None
        return float(gam), float(bp), float(np.exp(p[i])), np.exp(p[i + 1:i + 1 + nf]), p[i + 1 + nf:]

    def residual(p: np.ndarray) -> np.ndarray:
        gam, bp, rho, scale, a = unpack(p)
        w = device_encode(scale[iw] * polynomial_gain(white[:, 1] / radius_norm, a) * white[:, 2], 1.0, gam, bp)
        b = device_encode(rho * scale[ib] * polynomial_gain(black[:, 1] / radius_norm, a) * black[:, 2], 1.0, gam, bp)
        return np.r_[w - white[:, 3], b - black[:, 3]]

    best = None
    for g0 in ((1.0, GAMMA) if gamma is None else (gamma,)):
        p0 = ([g0] if gamma is None else []) + ([0.02] if black_point is None else []) + [np.log(0.05)]
        p0 += [np.log(0.5)] * nf + [0.0] * n_terms
        sol = least_squares(residual, np.array(p0), bounds=(bounds_lo, bounds_hi), loss="soft_l1", f_scale=3.0)
        if best is None or sol.cost < best.cost:
            best = sol
    gam, bp, rho, _, a = unpack(best.x)
    n_free = int(sum(free))
    at_bound = bool(np.any(np.isclose(best.x[:n_free], np.array(bounds_lo[:n_free]), atol=1e-3))
                    or np.any(np.isclose(best.x[:n_free], np.array(bounds_hi[:n_free]), atol=1e-3)))
    return {"gamma": gam, "black_point": bp, "ink_reflectance": rho, "profile": a.tolist(),
            "rms_dn": float(np.sqrt(np.mean(best.fun**2))), "at_bound": at_bound}


def calibrate_tone_curve(frames: list[BoardFrame], radius_norm: float) -> dict[str, Any]:
    """fit_tone_curve on all frames (cells within 0.85 radius_norm: the image circle's sharp
    edge is left to the vignetting fit), jackknife over frames, and the plain 2.2 power law for
    comparison. `identified`: at least 3 frames, no parameter at a bound and a jackknife std of
    gamma below 0.2; otherwise gamma 2.2 and black point 0 are assumed (`used`)."""
    cells = [tone_curve_cells(f, k, 0.85 * radius_norm) for k, f in enumerate(frames)]
    white = np.concatenate([c[0] for c in cells])
    black = np.concatenate([c[1] for c in cells])
    fit = fit_tone_curve(white, black, radius_norm)
    out: dict[str, Any] = {"fit": fit, "cells": [len(white), len(black)]}
    out["power_2.2"] = fit_tone_curve(white, black, radius_norm, gamma=GAMMA, black_point=0.0)
    out["power_2.2_black_point"] = fit_tone_curve(white, black, radius_norm, gamma=GAMMA)
    identified = False
    if len(frames) >= 3:
        jack = [fit_tone_curve(white[white[:, 0] != k], black[black[:, 0] != k], radius_norm)
                for k in range(len(frames))]
        n = len(frames)
        for key in ("gamma", "black_point"):
            vals = np.array([j[key] for j in jack])
            out[f"{key}_jackknife_std"] = float(np.sqrt((n - 1) / n * np.sum((vals - vals.mean()) ** 2)))
        identified = not fit["at_bound"] and out["gamma_jackknife_std"] < 0.2
    out["identified"] = identified
    out["used"] = {"gamma": fit["gamma"] if identified else GAMMA,
                   "black_point": fit["black_point"] if identified else 0.0}
    return out


def fit_color_response(white: np.ndarray, gamma_g: float = GAMMA, black_point: float = 0.0) -> dict[str, Any]:
    """Per-channel curves from 8-bit RGB samples of a neutral white surface ((N, 3), unclipped):
    channel c = device_encode(x, g_c, gamma_c, black_point) for a common linear level x, with G
    the reference (g_G = 1, gamma_G = gamma_g, e.g. from calibrate_tone_curve). Fits g_R, g_B,
    gamma_R, gamma_B. Returns white_balance (3,), gamma (3,), black_point, rms_dn."""
    white = np.asarray(white, dtype=np.float64)
    x = device_decode(white[:, 1], 1.0, gamma_g, black_point)

    def unpack(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.array([np.exp(p[0]), 1.0, np.exp(p[1])]), np.array([p[2], gamma_g, p[3]])

    def residual(p: np.ndarray) -> np.ndarray:
        gains, gammas = unpack(p)
        return np.concatenate([device_encode(x, gains[c], gammas[c], black_point) - white[:, c] for c in (0, 2)])

    sol = least_squares(residual, np.r_[0.0, 0.0, gamma_g, gamma_g],
                        bounds=([-3.0, -3.0, 0.3, 0.3], [3.0, 3.0, 9.0, 9.0]), loss="soft_l1", f_scale=3.0)
    gains, gammas = unpack(sol.x)
    return {"white_balance": gains.tolist(), "gamma": gammas.tolist(), "black_point": float(black_point),
            "rms_dn": float(np.sqrt(np.mean(sol.fun**2)))}


def white_samples(frame: BoardFrame, stride: int = 4) -> np.ndarray:
    """(N, 3) 8-bit RGB of white paper pixels with no channel clipped."""
    px = frame.rgb[frame.white].astype(np.float64)
    ok = (px.max(axis=1) < SATURATED) & (px.min(axis=1) > DARK)
    return px[ok][::stride]


def mid_level_cast(white: np.ndarray) -> list[float]:
    """Linear (gamma 2.2) R/G, 1, B/G of the white paper at its median G level (+-10 DN)."""
    g = white[:, 1]
    sel = np.abs(g - np.median(g)) <= 10
    lin = (white[sel] / 255.0) ** GAMMA
    return [float(np.median(lin[:, 0] / lin[:, 1])), 1.0, float(np.median(lin[:, 2] / lin[:, 1]))]


# ---------------------------------------------------------------------------------------------
# Noise: detrended std of flat patches, fitted through a forward model of the effects chain
# ---------------------------------------------------------------------------------------------


def _quadratic_design(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    u = u - u.mean()
    v = v - v.mean()
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=1)


def detrended_std(values: np.ndarray, u: np.ndarray, v: np.ndarray) -> float:
    """Std of `values` (N,) after removing a quadratic surface in the pixel coordinates (u, v),
    with the 6 fitted parameters taken out of the degrees of freedom."""
    A = _quadratic_design(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    coef, *_ = np.linalg.lstsq(A, values, rcond=None)
    r = values - A @ coef
    return float(np.sqrt(np.sum(r**2) / max(len(values) - 6, 1)))


def cell_geometry(cell: np.ndarray, sel: np.ndarray, min_pixels: int = 40) -> list[tuple[np.ndarray, ...]]:
    """Flat cells for the noise measurement: per cell of `cell` inside `sel` with at least
    min_pixels pixels, (rows, cols, A, pinv(A)) of its quadratic-surface design matrix A."""
    v, u = np.nonzero(sel)
    ids = cell[v, u]
    out = []
    for k in np.unique(ids):
        m = ids == k
        if m.sum() >= min_pixels:
            A = _quadratic_design(u[m].astype(np.float64), v[m].astype(np.float64))
            out.append((v[m], u[m], A, np.linalg.pinv(A)))
    return out


def measure_cells(rgb: np.ndarray, geometry: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3) mean 8-bit RGB and (K, 3) detrended std (8-bit) of the cells of cell_geometry;
    NaN std for a channel with a clipped pixel (0 or >= SATURATED) in the cell."""
    means, stds = np.zeros((len(geometry), 3)), np.full((len(geometry), 3), np.nan)
    for k, (v, u, A, P) in enumerate(geometry):
        px = rgb[v, u].astype(np.float64)
        means[k] = px.mean(axis=0)
        r = px - A @ (P @ px)
        std = np.sqrt(np.sum(r**2, axis=0) / (len(v) - 6))
        ok = (px.max(axis=0) < SATURATED) & (px.min(axis=0) > 0)
        stds[k, ok] = std[ok]
    return means, stds


def flat_patch_stats(rgb: np.ndarray, cell: np.ndarray, sel: np.ndarray, min_pixels: int = 40
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Per cell of `cell` inside `sel`: (K, 3) mean 8-bit RGB and (K, 3) detrended std (8-bit)
    of each channel; NaN std for a channel with a clipped pixel (0 or >= SATURATED) in the cell."""
    return measure_cells(rgb, cell_geometry(cell, sel, min_pixels))


@dataclass
class NoiseTwin:
    """A noise-free twin of a measured frame: its pre-response linear image ((H, W, 3) float32:
    cell interiors replaced by their quadratic fits, the rest 3x3-median filtered, decoded with
    the device response) and its flat cells, so that the noise measurement can be repeated on
    frames made by the effects chain (edges, gradients, JPEG ringing included)."""

    clean: np.ndarray
    geometry: list[tuple[np.ndarray, ...]]


def make_twin(rgb: np.ndarray, geometry: list[tuple[np.ndarray, ...]], response: ColorResponseParams) -> NoiseTwin:
    """The NoiseTwin of an (H, W, 3) uint8 frame with the cells of cell_geometry."""
    smooth = cv2.medianBlur(np.ascontiguousarray(rgb), 3).astype(np.float64)
    for v, u, A, P in geometry:
        px = rgb[v, u].astype(np.float64)
        smooth[v, u] = A @ (P @ px)
    smooth = np.clip(smooth, 0.0, 255.0)
    clean = np.empty(smooth.shape, np.float32)
    for c in range(3):
        clean[..., c] = device_decode(smooth[..., c], response.white_balance[c], response.gamma[c],
                                      response.black_point)
    return NoiseTwin(clean, geometry)


def simulate_twin_std(twins: list[NoiseTwin], gain: float, read_std: float, response: ColorResponseParams,
                      quality: int | None, seed: int = 0) -> np.ndarray:
    """The chain on each twin: noise(gain, read_std) -> colour response -> 8-bit -> JPEG at
    `quality` (None: none) -> measure_cells. (K, 3) stds of all twins' cells, in order."""
    p = NoiseParams(enabled=True, gain=gain, read_std=read_std)
    out = []
    for k, twin in enumerate(twins):
        n = np.random.default_rng([seed, k]).standard_normal(twin.clean.shape, dtype=np.float32)
        img = to_uint8(apply_color_response(twin.clean + noise_std(twin.clean, p) * n, EffectContext(), response))
        if quality is not None:
            img = jpeg_roundtrip(img, quality)
        out.append(measure_cells(img, twin.geometry)[1])
    return np.concatenate(out) if out else np.zeros((0, 3))


def _pre_response_level(mean8: np.ndarray, response: ColorResponseParams) -> np.ndarray:
    """(K, 3) mean 8-bit output -> (K, 3) linear level before the colour response (noise's input)."""
    out = np.empty_like(mean8, dtype=np.float64)
    for c in range(3):
        out[:, c] = device_decode(mean8[:, c], response.white_balance[c], response.gamma[c], response.black_point)
    return out


def simulate_patch_std(mean8: np.ndarray, gain: float, read_std: float, response: ColorResponseParams,
                       quality: int | None, size: int = 16, seed: int = 0) -> np.ndarray:
    """Forward model of the effects chain on flat patches: linear level (before the colour
    response) -> noise(gain, read_std) -> colour response -> 8-bit -> JPEG at `quality` (None: no
    JPEG) -> detrended std. Returns (K, 3) 8-bit stds for the (K, 3) mean 8-bit outputs. The
    patches are tiles of one mosaic (size + 16 px: whole JPEG MCUs, so tiles share no block), the
    std is taken on each tile's central size x size pixels; fixed seed (common random numbers)."""
    levels = _pre_response_level(np.asarray(mean8, dtype=np.float64), response).astype(np.float32)
    k = len(levels)
    pad = 8
    tile = size + 2 * pad
    cols = int(np.ceil(np.sqrt(k)))
    rows = int(np.ceil(k / cols))
    grid = np.zeros((rows * cols, 3), np.float32)
    grid[:k] = levels
    lin = np.repeat(np.repeat(grid.reshape(rows, cols, 3), tile, axis=0), tile, axis=1)
    p = NoiseParams(enabled=True, gain=gain, read_std=read_std)
    n = np.random.default_rng(seed).standard_normal(lin.shape, dtype=np.float32)
    img = to_uint8(apply_color_response(lin + noise_std(lin, p) * n, EffectContext(), response))
    if quality is not None:
        img = jpeg_roundtrip(img, quality)
    crops = img.reshape(rows, tile, cols, tile, 3)[:, pad:pad + size, :, pad:pad + size, :]
    y = crops.transpose(1, 3, 0, 2, 4).reshape(size * size, rows * cols * 3)[:, :k * 3].astype(np.float64)
    vv, uu = np.mgrid[0:size, 0:size]
    A = _quadratic_design(uu.ravel().astype(np.float64), vv.ravel().astype(np.float64))
    r = y - A @ (np.linalg.pinv(A) @ y)
    return np.sqrt(np.sum(r**2, axis=0) / (size * size - 6)).reshape(k, 3)


def fit_noise_grid(measured: np.ndarray, simulate, fast: bool = False, read_std: float | None = None
                   ) -> dict[str, Any]:
    """(gain, read_std) of synth.effects.noise whose simulated stds (simulate(gain, read_std) ->
    (K,), same cells as `measured` (K,), NaN = unused) best match the measured ones: least
    squares on log std (each cell's term capped at 1) over a log grid (gain 0 and 1e-7..1e-2,
    read_std 0 and 1e-4..1e-1; read_std fixed when given), refined around the best. gain_range /
    read_std_range: the coarse-grid values whose best cost is within 10 % of the minimum (how
    well each is determined)."""
    ok = np.isfinite(measured) & (measured > 0)
    target = np.log(measured[ok])

    def cost(g: float, r: float) -> float:
        d2 = (np.log(np.maximum(simulate(g, r)[ok], 1e-3)) - target) ** 2
        return float(np.sum(np.where(np.isfinite(d2), np.minimum(d2, 1.0), 1.0)))

    n = 8 if fast else 11
    gains = np.r_[0.0, np.geomspace(1e-7, 1e-2, n)]
    reads = np.r_[0.0, np.geomspace(1e-4, 1e-1, n)] if read_std is None else np.array([read_std])
    grid = np.array([[cost(g, r) for r in reads] for g in gains])
    i, j = np.unravel_index(np.argmin(grid), grid.shape)
    g, r, best = float(gains[i]), float(reads[j]), float(grid[i, j])
    # refine: Nelder-Mead in log(gain), log(read_std) from the grid's best (gain and read_std trade
    # off along a narrow valley that a grid misses); a value below the grid's smallest is kept as 0
    lo_g, lo_r = float(gains[1]), float(reads[1]) if read_std is None else 0.0
    x0 = [np.log(max(g, lo_g))] + ([np.log(max(r, lo_r))] if read_std is None else [])

    def cost_log(x: np.ndarray) -> float:
        gg = float(np.exp(x[0])) if x[0] > np.log(lo_g) else 0.0
        rr = (float(np.exp(x[1])) if x[1] > np.log(lo_r) else 0.0) if read_std is None else read_std
        return cost(gg, rr)

    sol = minimize(cost_log, np.array(x0), method="Nelder-Mead",
                   options={"xatol": 0.02, "fatol": 1e-4, "maxfev": 60 if fast else 150})
    if sol.fun < best:
        best = float(sol.fun)
        g = float(np.exp(sol.x[0])) if sol.x[0] > np.log(lo_g) else 0.0
        if read_std is None:
            r = float(np.exp(sol.x[1])) if sol.x[1] > np.log(lo_r) else 0.0
    tol = 1.1 * best

    def within(values: np.ndarray, costs: np.ndarray, value: float) -> list[float]:
        near = values[costs <= tol]
        return [float(min(near.min(), value)), float(max(near.max(), value))] if near.size else [value, value]

    return {"gain": g, "read_std": r, "cells": int(ok.sum()), "rms_log_std": float(np.sqrt(best / ok.sum())),
            "gain_range": within(gains, grid.min(axis=1), g), "read_std_range": within(reads, grid.min(axis=0), r),
            "read_std_fixed": read_std is not None}


def fit_noise(mean8: np.ndarray, std8: np.ndarray, response: ColorResponseParams, quality: int | None,
              channel: int = 1, fast: bool = False) -> dict[str, Any]:
    """fit_noise_grid with flat synthetic patches (simulate_patch_std) at the measured mean
    levels (K, 3) for the measured stds (K, 3) of `channel`."""
    return fit_noise_grid(std8[:, channel],
                          lambda g, r: simulate_patch_std(mean8, g, r, response, quality)[:, channel], fast)


# ---------------------------------------------------------------------------------------------
# Blur: edge spread across the checker edges -> Gaussian sigma, MTF50
# ---------------------------------------------------------------------------------------------


def edge_samples(lin: np.ndarray, corners: np.ndarray, pattern: tuple[int, int], max_half_width: float = 6.0
                 ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """For every edge between neighbouring inner corners: (d, s, value) of the pixels within the
    middle half of the segment (s: along it from its midpoint, px) and within a strip of half
    width min(max_half_width, 0.4 x length) across it (d: signed distance, px). lin: (H, W)."""
    nx, ny = pattern
    grid = corners.reshape(ny, nx, 2)
    h, w = lin.shape
    out = []
    for j in range(ny):
        for i in range(nx):
            for di, dj in ((1, 0), (0, 1)):
                if i + di >= nx or j + dj >= ny:
                    continue
                a, b = grid[j, i], grid[j + dj, i + di]
                length = float(np.linalg.norm(b - a))
                if length < 8.0:
                    continue
                half = min(max_half_width, 0.4 * length)
                t_dir = (b - a) / length
                n_dir = np.array([-t_dir[1], t_dir[0]])
                mid = 0.5 * (a + b)
                lo = np.floor(np.minimum(a, b) - half - 1).astype(int)
                hi = np.ceil(np.maximum(a, b) + half + 1).astype(int)
                u0, v0 = max(lo[0], 0), max(lo[1], 0)
                u1, v1 = min(hi[0], w - 1), min(hi[1], h - 1)
                vv, uu = np.mgrid[v0:v1 + 1, u0:u1 + 1]
                rel = np.stack([uu - mid[0], vv - mid[1]], axis=-1).astype(np.float64)
                s = rel @ t_dir
                d = rel @ n_dir
                m = (np.abs(s) <= 0.25 * length) & (np.abs(d) <= half)
                if m.sum() >= 20:
                    out.append((d[m], s[m], lin[vv[m], uu[m]].astype(np.float64)))
    return out


def fit_edge(d: np.ndarray, s: np.ndarray, value: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Erf edge model value = a + b Phi((d - d0 - beta s - kappa s^2) / sigma) (Phi: the normal
    CDF; the offset, tilt and curvature absorb corner and distortion errors). Returns (sigma px,
    step b, residuals)."""
    lo, hi = np.percentile(value, [5, 95])
    sign = 1.0 if np.mean(value[d > 0]) > np.mean(value[d < 0]) else -1.0

    def model(p: np.ndarray) -> np.ndarray:
        x = (d - p[2] - p[3] * s - p[4] * s * s) / (np.sqrt(2.0) * abs(p[5]))
        return p[0] + p[1] * 0.5 * (1.0 + erf(x))

    p0 = np.array([lo if sign > 0 else hi, sign * (hi - lo), 0.0, 0.0, 0.0, 1.0])
    sol = least_squares(lambda p: model(p) - value, p0, loss="soft_l1", f_scale=0.05 * (hi - lo + 1e-9))
    return float(abs(sol.x[5])), float(sol.x[1]), sol.fun


def edge_sigma(lin: np.ndarray, corners: np.ndarray, pattern: tuple[int, int]) -> dict[str, Any]:
    """Gaussian edge sigma (px) of a checkerboard image ((H, W) linear light; corners (N, 2)):
    median over the edges of the erf fits, their spread and the count."""
    sigmas = []
    for d, s, v in edge_samples(lin, corners, pattern):
        if np.ptp(v) <= 0:
            continue
        sigma, step, _ = fit_edge(d, s, v)
        if 0.05 < sigma < 6.0 and abs(step) > 0.2 * np.ptp(v):
            sigmas.append(sigma)
    sig = np.array(sigmas)
    if not sig.size:
        raise RuntimeError("no usable checkerboard edges")
    q1, q3 = np.percentile(sig, [25, 75])
    return {"sigma_px": float(np.median(sig)), "iqr_px": [float(q1), float(q3)], "edges": int(sig.size)}


def mtf50_gaussian(sigma_px: float) -> float:
    """MTF50 (cycles/px) of a Gaussian PSF of std sigma_px: MTF(f) = exp(-2 pi^2 sigma^2 f^2)."""
    return float(np.sqrt(np.log(2.0) / 2.0) / (np.pi * sigma_px))


def synthetic_checkerboard(size: int = 160, square_px: float = 18.0, angle_deg: float = 7.0,
                           sigma_px: float = 1.0, white: float = 0.5, black: float = 0.02,
                           pattern: tuple[int, int] = (5, 4), oversample: int = 9,
                           centre: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A rotated checkerboard in linear light, blurred by a Gaussian of sigma_px (continuous
    blur, then point-sampled at the pixel centres): ((size, size) float32, (N, 2) inner corners
    row-major like find_corners)."""
    os_ = int(oversample) | 1  # odd, so a pixel centre is a high-resolution sample
    cx, cy = centre if centre is not None else ((size - 1) / 2.0, (size - 1) / 2.0)
    ang = np.radians(angle_deg)
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    n = size * os_
    coords = (np.arange(n) - (os_ - 1) / 2.0) / os_
    uu, vv = np.meshgrid(coords, coords)
    rel = np.stack([uu - cx, vv - cy], axis=-1) @ rot  # board axes
    q = rel / square_px + np.array([(pattern[0] - 1) / 2.0, (pattern[1] - 1) / 2.0])
    par = (np.floor(q[..., 0]) + np.floor(q[..., 1])) % 2
    hi = np.where(par == 0, white, black).astype(np.float32)
    if sigma_px > 0:
        s = sigma_px * os_
        k = 2 * int(np.ceil(4 * s)) + 1
        hi = cv2.GaussianBlur(hi, (k, k), s, borderType=cv2.BORDER_REFLECT)
    img = hi[(os_ - 1) // 2::os_, (os_ - 1) // 2::os_].copy()
    grid = np.array([[i, j] for j in range(pattern[1]) for i in range(pattern[0])], dtype=np.float64)
    board = (grid - np.array([(pattern[0] - 1) / 2.0, (pattern[1] - 1) / 2.0])) * square_px
    corners = board @ rot.T + np.array([cx, cy])
    return img, corners


def jpeg_sigma_map(quality: int | None, sigmas: np.ndarray, white: float, black: float,
                   response: ColorResponseParams | None = None) -> np.ndarray:
    """The edge sigma that edge_sigma measures on synthetic boards (linear levels white / black,
    before the colour response) blurred continuously by each true sigma, passed through the
    colour response, encoded to 8-bit, JPEG-compressed at `quality` (None: no JPEG) and decoded
    with the response's G curve: the codec's own effect on edges, to be undone from a measured sigma."""
    response = response or ColorResponseParams()
    out = []
    for sigma in sigmas:
        vals = []
        for angle in (4.0, 13.0, 27.0):
            img, corners = synthetic_checkerboard(160, 20.0, angle, float(sigma), white, black, (5, 4), oversample=9)
            rgb = to_uint8(apply_color_response(np.repeat(img[..., None], 3, axis=-1), EffectContext(), response))
            if quality is not None:
                rgb = jpeg_roundtrip(rgb, quality)
            g = device_decode(rgb[..., 1], response.white_balance[1], response.gamma[1], response.black_point)
            vals.append(edge_sigma(g, corners, (5, 4))["sigma_px"])
        out.append(np.median(vals))
    return np.array(out)


def kernel_sigma(sigma_px: float) -> float:
    """Std (px) of the discrete kernel the sensor_blur effect applies for sigma_px (OpenCV samples
    the Gaussian at integer offsets: below ~0.8 px its std is smaller than sigma_px)."""
    if sigma_px <= 0:
        return 0.0
    k = 2 * int(np.ceil(3.0 * sigma_px)) + 1
    w = cv2.getGaussianKernel(k, sigma_px).ravel()
    x = np.arange(k) - k // 2
    return float(np.sqrt(np.sum(w * x * x)))


def effect_sigma(device_sigma: float, render_sigma: float = float(np.sqrt(1.0 / 12.0))) -> float:
    """sensor_blur sigma_px that adds a device's (pre-codec) edge blur to a render whose own edges
    already have std render_sigma (default: the box pixel aperture, 1/sqrt(12) px): the kernel
    std equals sqrt(device^2 - render^2)."""
    target = np.sqrt(max(device_sigma**2 - render_sigma**2, 0.0))
    if target == 0:
        return 0.0
    grid = np.linspace(0.05, 6.0, 1192)
    ks = np.array([kernel_sigma(g) for g in grid])
    return float(np.interp(target, np.maximum.accumulate(ks), grid))


# ---------------------------------------------------------------------------------------------
# Per device
# ---------------------------------------------------------------------------------------------


def _mean_std(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=np.float64)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0, "n": int(a.size)}


def calibrate_device(device: Device, reference: Path, fast: bool = False, max_frames: int | None = None,
                     log=print) -> dict[str, Any]:
    """All measurements of one device (see the module doc) from its first max_frames frames (None:
    all); `log` gets one line per result."""
    from synth.resources import load_camera

    paths = [reference / f for f in device.files[:max_frames]]
    frames = [load_board_frame(p, device) for p in paths]
    res: dict[str, Any] = {"frames": [f.name for f in frames]}
    res["pose"] = {"camera": frames[0].camera_name, "rms_px": [f.rms_px for f in frames],
                   "distance_mm": [f.distance_mm for f in frames], "tilt_deg": [f.tilt_deg for f in frames],
                   "principal_point_px": [float(v) for v in load_camera(frames[0].camera_name).K[:2, 2]]}
    log(f"{device.name}: board pose with {frames[0].camera_name}: RMS {np.mean(res['pose']['rms_px']):.2f} px, "
        f"distance {np.min(res['pose']['distance_mm']):.1f}-{np.max(res['pose']['distance_mm']):.1f} mm, "
        f"tilt {np.min(res['pose']['tilt_deg']):.0f}-{np.max(res['pose']['tilt_deg']):.0f} deg")

    # JPEG
    if all(p.suffix.lower() in (".jpg", ".jpeg") for p in paths):
        per = []
        for p in paths:
            data = p.read_bytes()
            q, err = ijg_quality(jpeg_quant_tables(data)[0])
            per.append({"quality": q, "table_mean_abs_diff": err, "sampling": jpeg_sampling(data)})
        qs = [d["quality"] for d in per]
        res["jpeg"] = {"quality": int(np.median(qs)), "method": "DQT luminance table vs IJG tables",
                       "exact": all(d["table_mean_abs_diff"] == 0 for d in per), "per_frame": qs,
                       "sampling": per[0]["sampling"],
                       "recompression_dip": recompression_dip(frames[0].rgb)}
    else:
        dip = recompression_dip(frames[0].rgb)
        q, ratios = blockiness_quality(frames[0].rgb)
        res["jpeg"] = {"quality": int(dip if dip is not None else q),
                       "method": "IJG re-compression dip" if dip is not None else
                       "block-artefact match (no IJG re-compression dip)",
                       "exact": False, "recompression_dip": dip, "blockiness_quality": q, "blockiness": ratios}
    log(f"{device.name}: JPEG quality {res['jpeg']['quality']} ({res['jpeg']['method']})")
    quality = res["jpeg"]["quality"]

    # response of the reference channel G (gamma, black point), then the per-channel curves
    circle = load_camera(frames[0].camera_name).image_circle
    radius_norm = float(circle.radius) if circle is not None else float(np.max(frames[0].radius[frames[0].content]))
    tone = calibrate_tone_curve(frames, radius_norm)
    gamma_g, black_point = tone["used"]["gamma"], tone["used"]["black_point"]
    log(f"{device.name}: G response gamma {tone['fit']['gamma']:.3f}, black point {tone['fit']['black_point']:.3f} "
        f"(RMS {tone['fit']['rms_dn']:.1f} DN; plain 2.2: {tone['power_2.2']['rms_dn']:.1f} DN) -> "
        f"{'identified' if tone['identified'] else 'not identified, assumed'}: gamma {gamma_g:.3f}, "
        f"black point {black_point:.3f}")
    whites = [white_samples(f, stride=8 if fast else 4) for f in frames]
    allw = np.concatenate(whites)
    resp = fit_color_response(allw, gamma_g, black_point)
    resp["tone_curve"] = tone
    resp["mid_level_cast"] = mid_level_cast(allw)
    if len(frames) > 1:
        per = [fit_color_response(w, gamma_g, black_point) for w in whites]
        resp["per_frame"] = {key: [_mean_std([p[key][c] for p in per]) for c in range(3)]
                             for key in ("white_balance", "gamma")}
    res["color_response"] = resp
    log(f"{device.name}: white balance {np.round(resp['white_balance'], 3).tolist()}, gamma "
        f"{np.round(resp['gamma'], 3).tolist()} (G reference), RMS {resp['rms_dn']:.1f} DN; "
        f"mid-level linear cast (gamma 2.2) {np.round(resp['mid_level_cast'], 3).tolist()}")
    response = ColorResponseParams(enabled=True, white_balance=tuple(resp["white_balance"]),
                                   gamma=tuple(resp["gamma"]), black_point=black_point)

    # vignetting, in the device's linear domain
    res["vignetting"] = calibrate_vignetting(frames, radius_norm, gamma_g, black_point)
    vg = res["vignetting"]
    if tone["identified"]:  # what the presets would hold with the plain 2.2 assumption instead
        alt_v = calibrate_vignetting(frames, radius_norm)
        alt_c = fit_color_response(allw)
        res["alternative_power_2.2"] = {"white_balance": alt_c["white_balance"], "gamma": alt_c["gamma"],
                                        "color_rms_dn": alt_c["rms_dn"], "vignetting_profile": alt_v["profile"],
                                        "vignetting_gain_at_rho": alt_v["gain_at_rho"]}
    log(f"{device.name}: vignetting profile {np.round(vg['profile'], 4).tolist()} in r / {radius_norm:g} px "
        f"(gain {np.round(vg['gain_at_rho'], 3).tolist()} at rho {vg['rho_report']}), rel. RMS {vg['rel_rms']:.3f}; "
        f"cos^4 corner_factor {vg['cos4_corner_factor']:.3f} (rel. RMS {vg['cos4_rel_rms']:.3f})")

    # noise: the measurement repeated on noise-free twins of the frames through the chain
    geoms = [cell_geometry(f.cell, f.white | f.black) for f in frames]
    measured = [measure_cells(f.rgb, g) for f, g in zip(frames, geoms, strict=True)]
    twins = [make_twin(f.rgb, g, response) for f, g in zip(frames, geoms, strict=True)]
    mean8 = np.concatenate([m[0] for m in measured])
    std8 = np.concatenate([m[1] for m in measured])
    std_g = np.where(mean8[:, 1] > DARK, std8[:, 1], np.nan)

    def simulate(gain: float, read_std: float, which: list[NoiseTwin] = twins) -> np.ndarray:
        return simulate_twin_std(which, gain, read_std, response, quality)[:, 1]

    ok = np.isfinite(std_g)
    # shot and read noise separate only over a range of levels: below a factor 3 in linear level
    # (e.g. a frame of bright cells only) the read noise is set to 0 and the gain carries all
    lin_g = device_decode(mean8[ok, 1], 1.0, gamma_g, black_point)
    fixed_read = 0.0 if lin_g.max() < 3.0 * lin_g.min() else None
    noise = fit_noise_grid(std_g, simulate, fast=fast, read_std=fixed_read)
    sim = simulate_twin_std(twins, noise["gain"], noise["read_std"], response, quality)
    noise["measured_over_model"] = [float(np.nanmedian(std8[:, c] / sim[:, c])) for c in range(3)]
    noise["levels_dn"] = [float(mean8[ok, 1].min()), float(mean8[ok, 1].max())]
    noise["jpeg_quality_in_model"] = quality
    if len(frames) > 1:
        per = []
        for twin, (m, sd) in zip(twins, measured, strict=True):
            sg = np.where(m[:, 1] > DARK, sd[:, 1], np.nan)
            if np.isfinite(sg).sum() >= 8:
                per.append(fit_noise_grid(sg, lambda g, r, t=twin: simulate(g, r, [t]), fast=True, read_std=fixed_read))
        noise["per_frame"] = {"gain": _mean_std([p["gain"] for p in per]),
                              "read_std": _mean_std([p["read_std"] for p in per])}
    res["noise"] = noise
    log(f"{device.name}: noise gain {noise['gain']:.3g} (range {noise['gain_range']}), read_std "
        f"{noise['read_std']:.3g} (range {noise['read_std_range']}) in linear units, {noise['cells']} flat cells, "
        f"G {noise['levels_dn'][0]:.0f}-{noise['levels_dn'][1]:.0f} DN, model JPEG quality {quality}")

    # blur
    per_sigma, edges, levels = [], 0, []
    for f in frames:
        lin_g = device_decode(f.rgb[..., 1], 1.0, gamma_g, black_point)
        e = edge_sigma(lin_g, f.corners, device.pattern)
        per_sigma.append(e["sigma_px"])
        edges += e["edges"]
        levels.append((np.median(lin_g[f.white]), np.median(lin_g[f.black])))
    measured = float(np.median(per_sigma))
    white_lin, black_lin = (float(np.median([lv[k] for lv in levels])) for k in (0, 1))
    grid = np.arange(0.2, 3.01, 0.4 if fast else 0.1)
    mapped = jpeg_sigma_map(quality, grid, white_lin, black_lin, response)
    mono = np.maximum.accumulate(mapped)
    device_sigma = float(np.interp(measured, mono, grid))
    sensor_sigma = effect_sigma(device_sigma)
    res["blur"] = {"sigma_px_measured": measured, "sigma_px_device": device_sigma, "sigma_px_effect": sensor_sigma,
                   "mtf50_cy_per_px": mtf50_gaussian(measured), "edges": edges,
                   "per_frame": _mean_std(per_sigma), "jpeg_quality_in_model": quality,
                   "jpeg_map": {"true": grid.round(3).tolist(), "measured": mapped.round(4).tolist()}}
    log(f"{device.name}: edge sigma {measured:.3f} px measured ({edges} edges; MTF50 {mtf50_gaussian(measured):.3f} "
        f"cy/px), {device_sigma:.3f} px before JPEG, sensor_blur sigma_px {sensor_sigma:.3f}")

    res["render_defaults"] = {"effects": {
        "vignetting": {"enabled": True, "profile": [round(c, 4) for c in vg["profile"]], "radius_px": radius_norm},
        "sensor_blur": {"enabled": True, "sigma_px": round(sensor_sigma, 2)},
        "noise": {"enabled": True, "gain": float(f"{noise['gain']:.2g}"),
                  "read_std": float(f"{noise['read_std']:.2g}")},
        "color_response": {"enabled": True, "white_balance": [round(g, 3) for g in resp["white_balance"]],
                           "saturation": 1.0, "gamma": [round(g, 2) for g in resp["gamma"]],
                           "black_point": round(black_point, 3)},
        "compression": {"enabled": True, "quality": int(quality)},
    }}
    return res


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", type=Path, default=REFERENCE_DIR, help="folder of the reference frames")
    parser.add_argument("--devices", nargs="+", choices=sorted(DEVICES), default=sorted(DEVICES))
    parser.add_argument("--fast", action="store_true", help="coarser grids and fewer samples (for tests)")
    parser.add_argument("--max-frames", type=int, default=None, help="use only each device's first N frames")
    args = parser.parse_args(argv)
    if args.max_frames is not None and args.max_frames < 1:
        parser.error("--max-frames must be at least 1")
    if not args.reference.is_dir():
        print(f"error: reference folder {args.reference} not found", file=sys.stderr)
        return 2
    cv2.setNumThreads(1)
    results = {name: calibrate_device(DEVICES[name], args.reference, fast=args.fast, max_frames=args.max_frames)
               for name in args.devices}
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
