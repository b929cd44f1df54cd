"""Smooth 3D space curves sampled by arc length, with rotation-minimising frames."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, splev, splprep


@dataclass(frozen=True)
class Centerline:
    """A curve sampled at arc lengths `s` (N,) metres with points (N, 3) and frames.

    `tangent`, `normal`, `binormal` (N, 3) form a right-handed rotation-minimising frame
    (tangent x normal = binormal) that does not twist about the curve.
    """

    s: np.ndarray
    points: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    binormal: np.ndarray

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def interpolate(self, s_query: np.ndarray) -> tuple[np.ndarray, ...]:
        """Points, tangents, normals, binormals at arc lengths `s_query` (M,), each (M, 3)."""
        s_query = np.clip(np.asarray(s_query, dtype=float), 0.0, self.length)
        spline = CubicSpline(self.s, self.points, axis=0)
        pts = spline(s_query)
        tan = spline(s_query, 1)
        tan /= np.linalg.norm(tan, axis=-1, keepdims=True)
        nrm = np.stack([np.interp(s_query, self.s, self.normal[:, k]) for k in range(3)], -1)
        nrm -= np.sum(nrm * tan, axis=-1, keepdims=True) * tan
        nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
        return pts, tan, nrm, np.cross(tan, nrm)

    def curvature(self) -> np.ndarray:
        """Curvature (1/m) at each sample, (N,)."""
        spline = CubicSpline(self.s, self.points, axis=0)
        d1 = spline(self.s, 1)
        d2 = spline(self.s, 2)
        return np.linalg.norm(np.cross(d1, d2), axis=-1) / np.linalg.norm(d1, axis=-1) ** 3


def rotation_minimizing_frames(points: np.ndarray, tangents: np.ndarray) -> np.ndarray:
    """Normals (N, 3) of the double-reflection rotation-minimising frame (Wang et al. 2008)."""
    t0 = tangents[0]
    helper = np.array([0.0, 0.0, 1.0]) if abs(t0[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    r = np.cross(t0, helper)
    r /= np.linalg.norm(r)
    normals = np.empty_like(points)
    normals[0] = r
    for i in range(len(points) - 1):
        v1 = points[i + 1] - points[i]
        c1 = v1 @ v1
        r_l = r - (2.0 / c1) * (v1 @ r) * v1
        t_l = tangents[i] - (2.0 / c1) * (v1 @ tangents[i]) * v1
        v2 = tangents[i + 1] - t_l
        c2 = v2 @ v2
        r = r_l - (2.0 / c2) * (v2 @ r_l) * v2 if c2 > 1e-20 else r_l
        r -= (r @ tangents[i + 1]) * tangents[i + 1]
        r /= np.linalg.norm(r)
        normals[i + 1] = r
    return normals


def centerline_from_control_points(
    control: np.ndarray, spacing: float, smoothing: float = 0.0
) -> Centerline:
    """Fit a smooth cubic B-spline through (K, 3) control points and resample it every
    `spacing` metres of arc length."""
    tck, _ = splprep(control.T, s=smoothing, k=3)
    dense_u = np.linspace(0.0, 1.0, 20_000)
    dense = np.stack(splev(dense_u, tck), axis=-1)
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=-1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(round(arc[-1] / spacing)), 2) + 1
    s = np.linspace(0.0, arc[-1], n)
    u = np.interp(s, arc, dense_u)
    points = np.stack(splev(u, tck), axis=-1)
    deriv = np.stack(splev(u, tck, der=1), axis=-1)
    tangent = deriv / np.linalg.norm(deriv, axis=-1, keepdims=True)
    # Re-measure arc length on the resampled points so s matches the polyline closely.
    seg = np.linalg.norm(np.diff(points, axis=0), axis=-1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    normal = rotation_minimizing_frames(points, tangent)
    return Centerline(s, points, tangent, normal, np.cross(tangent, normal))


def relaxed_centerline(
    control: np.ndarray,
    length_m: float,
    accept: Callable[[Centerline], bool],
    what: str = "organ",
    spacing: float = 0.002,
    attempts: int = 60,
) -> Centerline:
    """A centerline through `control` (K, 3) scaled to `length_m`; while `accept` rejects
    it (e.g. a bend too tight), the inner control points are relaxed (Laplacian smoothing)
    and it is rebuilt. Raises RuntimeError after `attempts` tries."""
    control = np.array(control, dtype=float)
    for _ in range(attempts):
        line = centerline_from_control_points(control, spacing=spacing)
        control *= length_m / line.length
        line = centerline_from_control_points(control, spacing=spacing)
        if accept(line):
            return line
        control[1:-1] = 0.5 * control[1:-1] + 0.25 * (control[:-2] + control[2:])
    raise RuntimeError(f"could not build a {what} centerline with the requested bend radius")
