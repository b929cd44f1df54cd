"""The camera path of the ex-vivo scaffold's L and Z channels: straight runs and bends."""

from __future__ import annotations

import math

import numpy as np

from synth.errors import ConfigError
from synth.geometry.centerline import Centerline, rotation_minimizing_frames
from synth.organs.scaffold.params import ScaffoldParams
from synth.organs.scaffold.profile import unit


def _sample_runs(pieces: list[tuple], spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample a planar path of ("line", start (2,), direction (2,), length) and ("arc",
    centre (2,), radius, start angle, signed sweep) pieces every ~`spacing` metres of arc
    length: s (N,), points (N, 2), unit tangents (N, 2)."""
    lengths = np.array([p[3] if p[0] == "line" else p[2] * abs(p[4]) for p in pieces])
    ends = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(ends[-1])
    s = np.linspace(0.0, total, max(int(math.ceil(total / spacing)), 2) + 1)
    pts = np.empty((len(s), 2))
    tan = np.empty((len(s), 2))
    which = np.clip(np.searchsorted(ends, s, side="right") - 1, 0, len(pieces) - 1)
    for k, piece in enumerate(pieces):
        sel = which == k
        local = s[sel] - ends[k]
        if piece[0] == "line":
            _, start, direction, _ = piece
            pts[sel] = start + local[:, None] * direction
            tan[sel] = direction
        else:
            _, centre, radius, a0, sweep = piece
            sign = math.copysign(1.0, sweep)
            ang = a0 + sign * local / radius
            pts[sel] = centre + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            tan[sel] = sign * np.stack([-np.sin(ang), np.cos(ang)], axis=1)
    return s, pts, tan


def channel_layout(shape: str, half_width: float, params: ScaffoldParams, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The channel axis in the top plane (xy): s (N,), points (N, 2), tangents (N, 2).

    half_width: the tissue footprint's half-width (m). L: a run along +x near one side, a
    90-degree left bend, a run along +y; Z: runs along +x, +y, +x with a left then a right
    bend. Then a random symmetry of the block (mirrors, a quarter turn if square) and a
    random direction."""
    hx, hy = 0.5 * params.block_m[0], 0.5 * params.block_m[1]
    m, jit = params.margin_m, params.layout_jitter_m
    inset = m + half_width
    end = m + params.channel_extension_m  # room for the bare channel and its end wall
    j = rng.uniform(0.0, jit, 4)
    lo_bend = max(params.bend_radius_m[0], params.min_bend_ratio * half_width)
    if shape == "L":
        y0 = -hy + inset + j[0]
        x1 = hx - inset - j[1]
        x_start, y_end = -hx + end + j[2], hy - end - j[3]
        hi_bend = min(params.bend_radius_m[1], x1 - x_start - 0.02, y_end - y0 - 0.02)
        if hi_bend < lo_bend:
            raise ConfigError("ex_vivo: the block is too small for an L channel of this width and bend radius")
        rb = rng.uniform(lo_bend, hi_bend)
        pieces = [
            ("line", np.array([x_start, y0]), np.array([1.0, 0.0]), x1 - rb - x_start),
            ("arc", np.array([x1 - rb, y0 + rb]), rb, -0.5 * np.pi, 0.5 * np.pi),
            ("line", np.array([x1, y0 + rb]), np.array([0.0, 1.0]), y_end - y0 - rb),
        ]
    else:
        y_lo, y_hi = -hy + inset + j[0], hy - inset - j[1]
        x_start, x_end = -hx + end + j[2], hx - end - j[3]
        hi_bend = min(params.bend_radius_m[1], 0.5 * (y_hi - y_lo - 0.01), 0.5 * (x_end - x_start - 0.04) - 0.01)
        if hi_bend < lo_bend:
            raise ConfigError("ex_vivo: the block is too small for a Z channel of this width and bend radius")
        rb = rng.uniform(lo_bend, hi_bend)
        x_mid = rng.uniform(x_start + rb + 0.02, x_end - rb - 0.02)
        pieces = [
            ("line", np.array([x_start, y_lo]), np.array([1.0, 0.0]), x_mid - rb - x_start),
            ("arc", np.array([x_mid - rb, y_lo + rb]), rb, -0.5 * np.pi, 0.5 * np.pi),
            ("line", np.array([x_mid, y_lo + rb]), np.array([0.0, 1.0]), y_hi - y_lo - 2.0 * rb),
            ("arc", np.array([x_mid + rb, y_hi - rb]), rb, np.pi, -0.5 * np.pi),
            ("line", np.array([x_mid + rb, y_hi]), np.array([1.0, 0.0]), x_end - x_mid - rb),
        ]
    pieces = [p for p in pieces if p[0] == "arc" or p[3] > 1e-9]
    s, pts, tan = _sample_runs(pieces, params.ring_spacing_m)
    flip = np.where(rng.random(2) < 0.5, -1.0, 1.0)
    pts, tan = pts * flip, tan * flip
    square = abs(params.block_m[0] - params.block_m[1]) < 1e-12
    if rng.random() < 0.5 and square:
        pts, tan = pts[:, ::-1], tan[:, ::-1]
    if rng.random() < 0.5:
        pts, tan = pts[::-1].copy(), -tan[::-1]
    return s, pts, tan


def camera_path(s: np.ndarray, points: np.ndarray, tangents: np.ndarray) -> Centerline:
    """A horizontal camera path as a Centerline: rotation-minimising frame turned so that
    the normal is world down (-z) (for a planar horizontal curve the vertical is itself a
    rotation-minimising direction); binormal = tangent x normal."""
    normal = rotation_minimizing_frames(points, tangents)
    binormal = np.cross(tangents, normal)
    down = np.array([0.0, 0.0, -1.0])
    turn = math.atan2(float(binormal[0] @ down), float(normal[0] @ down))
    normal = unit(math.cos(turn) * normal + math.sin(turn) * binormal)
    return Centerline(s, points, tangents, normal, np.cross(tangents, normal))

