"""The render configuration's schema: every leaf key of RenderConfig, its type, unit, bounds
and meaning, in one table (`SCHEMA`), with the checks between keys (`check_relations`) and the
memory estimate (`estimate_memory`, `check_memory`). synth.config validates with it and only it.

Each entry (`Key`) gives the dotted key (`colon.length_m`), its type (int, float, bool, str,
str | None or a tuple of them), its unit (m, mm, deg, rad, px, s, Hz, mm/s, fraction, factor,
"" for a pure number), the allowed interval (closed `[a, b]`, open `(a, b)` or half open; for a
tuple, of every element, or one interval per element), `ordered` for a (low, high) range drawn
from (low <= high), the allowed choices of a string, the allowed length of a variable-length
list or a string, and a one-line description. Every number is bounded on both sides.

How the bounds were chosen: physically meaningful ranges (organ sizes from anatomy, colours and
fractions in [0, 1], angles below what the code can use, e.g. a spot light's cone at most 90
degrees), wide enough for every shipped value (scenes.yaml with its organ_defaults and
domain_defaults, every camera preset's render_defaults, the effects preset REALISTIC, the
experiment files and the tests) and tight where the code breaks down: a fraction of a radius
that reaches 1 turns the wall inside out, a jitter of 1 makes fold gaps vanish, a zero width
divides by zero, a colon centerline whose bends cannot be relaxed raises. The dataclasses' own
checks (synth.light_control, synth.effects) stay as a second line; every bound here is at least
as tight, so this table's one-line message is the one a user sees.

Relations (`check_relations`, after every key passed): [low, high] pairs ordered; render.znear_m
< render.zfar_m; the mucosa texture at most MAX_TEXTURE_PIXELS; the 16-bit depth PNG reaches the
scene's deepest view; the colon's bend limit within what its centerline can be relaxed to; the
small intestine's box holds the tube and its loops keep apart; ex_vivo.overlap_m vs foam_cell_m.

Memory (`estimate_memory`): the largest allocations of one render, estimated from the config
before anything is allocated, with per-element costs measured with tracemalloc on the builders
(synth/organs, synth/texture, synth/trajectory.py): the organ mesh build (~900 B per vertex of
a tube organ: vertices ~ length_m / ring_spacing_m * segments_around; the ex-vivo tissue
~2.5 kB per vertex plus the foam grid ~600 B per cell), the mucosa texture (~150 B per texel),
polyps, the trajectory simulation (~200 B per simulation step, frames / fps * sim_rate_hz),
the light control's brightness probes (held for every frame), and per render process the
frame buffers (the pinhole atlas, up to 4 x the output pixels x oversample^2) and a copy of
the scene. `check_memory` refuses a config whose estimate exceeds the budget, by default
DEFAULT_MEMORY_FRACTION of the machine's physical memory (`synth render --max-memory GB`).
"""

from __future__ import annotations

import math
import os
import re
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from synth.errors import ConfigError, short

DOMAINS = ("in-vivo", "ex-vivo")
MAX_FRAMES = 100_000  # bounds the trajectory held in memory (simulated at sim_rate_hz) and the disk use
MAX_TEXTURE_PX = 8192  # per side of the procedural mucosa texture (the GL texture size limit of many drivers)
# and in all: 16.8 Mpx (8x the default 2048x1024) takes ~2.5 GB of memory to generate, per render process
MAX_TEXTURE_PIXELS = 4096 * 4096
MAX_NAME_LENGTH = 200
MAX_PATH_LENGTH = 4096  # PATH_MAX of Linux
MAX_POLYPS = 1000
MAX_SEED = 2**32 - 1
# The sequence folder name is one path component under `out`: no separators, no control characters.
_NAME_FORBIDDEN = re.compile(r"[/\\\x00-\x1f\x7f]")


# ---------------------------------------------------------------------------------------------
# Intervals and entries


@dataclass(frozen=True)
class Bounds:
    """An interval lo..hi, each end closed or open."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False

    def __contains__(self, value: float) -> bool:
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below

    def __str__(self) -> str:
        return f"{'(' if self.lo_open else '['}{fmt(self.lo)}, {fmt(self.hi)}{')' if self.hi_open else ']'}"


_INTERVAL = re.compile(r"^\s*([\[(])\s*([^,\s]+)\s*,\s*([^,\s]+)\s*([\])])\s*$")


def interval(text: str) -> Bounds:
    """Bounds from interval notation: '[0.05, 2.5]', '(0, 1]', '[1, 100000]'."""
    m = _INTERVAL.match(text)
    if not m:
        raise ValueError(f"not an interval: {text!r}")
    lo, hi = float(m.group(2)), float(m.group(3))
    if not lo < hi:
        raise ValueError(f"empty interval: {text!r}")
    return Bounds(lo, hi, m.group(1) == "(", m.group(4) == ")")


def fmt(x: float) -> str:
    """A bound or value for messages: integers without a point, others in %g."""
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return f"{x:g}"


# Units printed after a range in messages (the others, fractions and factors, read better without).
_SHOWN_UNITS = {"m", "mm", "deg", "rad", "rad/m", "px", "s", "Hz", "mm/s", "m/m"}


@dataclass(frozen=True)
class Key:
    """One leaf key of the render config (see the module docstring)."""

    name: str
    type: Any
    unit: str
    bounds: Bounds | tuple[Bounds, ...] | None
    description: str
    ordered: bool = False
    choices: Callable[[], Sequence[str]] | None = None
    length: Bounds | None = None  # items of a variable-length list
    check: Callable[[str, Any], None] | None = None  # a special check of the value (out, name)

    def element_bounds(self, i: int) -> Bounds | None:
        if isinstance(self.bounds, tuple):
            return self.bounds[i]
        return self.bounds

    def allowed(self) -> str:
        """The allowed values in words, for --help-config."""
        tp, nullable = _strip_none(self.type)
        prefix = "null or " if nullable else ""
        if self.name == "out":
            return f"a folder path, 1-{MAX_PATH_LENGTH} characters"
        if self.name == "name":
            return f"null or one folder name, 1-{MAX_NAME_LENGTH} characters, no / or \\"
        if tp is bool:
            return "true | false"
        if tp is str:
            return prefix + " | ".join(self.choices())  # type: ignore[misc]
        if tp in (int, float):
            return prefix + str(self.bounds)
        args = typing.get_args(tp)
        if args[-1] is Ellipsis:
            items = " | ".join(self.choices()) if self.choices else str(self.bounds)  # type: ignore[misc]
            n = self.length
            return f"{fmt(n.lo)}-{fmt(n.hi)} items, each {items}" if n else f"items {items}"
        if isinstance(self.bounds, tuple):
            text = ", ".join(str(b) for b in self.bounds)
        else:
            text = f"{len(args)} x {self.bounds}"
        return text + (", low <= high" if self.ordered else "")

    def message_range(self, bounds: Bounds) -> str:
        return f"{bounds} {self.unit}" if self.unit in _SHOWN_UNITS else str(bounds)

    # -- validation of one value --------------------------------------------------------------

    def validate(self, value: Any) -> Any:
        """The value coerced to the key's type (ints to floats where a float is expected) and
        checked against its bounds, choices and length; ConfigError (one line) otherwise."""
        if self.length is not None and isinstance(value, (list, tuple)):
            self._check_length(value)  # before the items: a hostile list may be huge
        value = _coerce(self.name, value, self.type)
        if value is None:
            return None
        tp, _ = _strip_none(self.type)
        if tp in (int, float):
            self._check_number(self.name, value, self.bounds)  # type: ignore[arg-type]
        elif tp is str:
            self._check_string(value)
        elif typing.get_origin(tp) is tuple:
            self._check_tuple(value)
        if self.check is not None:
            self.check(self.name, value)
        return value

    def _check_number(self, where: str, value: float, bounds: Bounds) -> None:
        if value not in bounds:
            raise ConfigError(f"{where!r} must be in {self.message_range(bounds)}, got {short(value)}")

    def _check_string(self, value: str) -> None:
        if self.choices is not None:
            allowed = tuple(self.choices())
            if value not in allowed:
                raise ConfigError(f"unknown {self.name} {short(value)}; allowed: {', '.join(allowed)}")

    def _check_length(self, value: list | tuple) -> None:
        n = self.length
        if n is not None and len(value) not in n:
            raise ConfigError(f"{self.name!r} must hold {fmt(n.lo)}-{fmt(n.hi)} items, got {len(value)}: "
                              f"{short(list(value))}")

    def _check_tuple(self, value: tuple) -> None:
        for i, item in enumerate(value):
            if self.choices is not None:
                allowed = tuple(self.choices())
                if item not in allowed:
                    raise ConfigError(f"unknown {self.name} {short(item)}; allowed: {', '.join(allowed)}")
            else:
                self._check_number(f"{self.name}[{i}]", item, self.element_bounds(i))  # type: ignore[arg-type]
        if self.ordered and value[0] > value[1]:
            raise ConfigError(f"{self.name!r} must be [low, high] with low <= high, got {short(list(value))}")


def _strip_none(tp: Any) -> tuple[Any, bool]:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0], len(args) < len(typing.get_args(tp))
    return tp, False


def type_name(tp: Any) -> str:
    """'an integer', 'a number', 'a list of 2 numbers', 'a string or null', ..."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(type_name(a) for a in typing.get_args(tp))
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {type_name(args[0]).split(' ', 1)[-1]}s"
        return f"a list of {len(args)} numbers"
    return {int: "an integer", float: "a number", str: "a string", bool: "true/false",
            type(None): "null"}.get(tp, str(tp))


def _coerce(key: str, value: Any, tp: Any) -> Any:
    """`value` as type `tp`, strictly: no strings for numbers ('3' is not 3), no booleans for
    numbers, ints accepted where a float is expected; NaN and infinities refused."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(tp):
            try:
                return _coerce(key, value, arg)
            except ConfigError:
                continue
        raise ConfigError(f"{key!r} must be {type_name(tp)}, got {short(value)}")
    if tp is type(None):
        if value is None:
            return None
    elif tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ConfigError(f"{key!r} must be a finite number, got {short(value)}")
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    elif origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis and isinstance(value, (list, tuple)):
            return tuple(_coerce(f"{key}[{i}]", v, args[0]) for i, v in enumerate(value))
        if isinstance(value, (list, tuple)) and len(value) == len(args):
            return tuple(_coerce(f"{key}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args, strict=True)))
    raise ConfigError(f"{key!r} must be {type_name(tp)}, got {short(value)}")


# ---------------------------------------------------------------------------------------------
# Special checks and choices


def _check_out(key: str, out: str) -> None:
    if not out.strip():
        raise ConfigError("'out' must be a folder path, got an empty string (use --out . for the current folder)")
    if "\0" in out:
        raise ConfigError(f"'out' must be a folder path without NUL characters, got {short(out)}")
    if len(out) > MAX_PATH_LENGTH:
        raise ConfigError(f"'out' must be a folder path of at most {MAX_PATH_LENGTH} characters, got {len(out)}")


def _check_name(key: str, name: str) -> None:
    """The sequence name is one folder inside `out`: no path separators, not '.' or '..'
    ('' is the default name, as null)."""
    if not name:
        return
    if not name.strip() or name in (".", "..") or _NAME_FORBIDDEN.search(name) or len(name) > MAX_NAME_LENGTH:
        raise ConfigError(f"'name' must be one folder name inside --out (no '/', '\\' or control characters, "
                          f"not '.' or '..', at most {MAX_NAME_LENGTH} characters), got {short(name)}")


def _organs() -> Sequence[str]:
    from synth.organs.registry import ORGANS

    return ORGANS


def _cameras() -> Sequence[str]:
    from synth.resources import camera_names

    return camera_names()


def _platforms() -> Sequence[str]:
    from synth.render.gl_platform import PLATFORMS

    return PLATFORMS


def _families() -> Sequence[str]:
    from synth.texture.families import FAMILIES

    return FAMILIES


def _shapes() -> Sequence[str]:
    from synth.organs.scaffold import SHAPES

    return SHAPES


def _light_kinds() -> Sequence[str]:
    from synth.light_control import KINDS

    return KINDS


def _domains() -> Sequence[str]:
    return DOMAINS


# ---------------------------------------------------------------------------------------------
# The table

F, INT, B, S = float, int, bool, str  # the types of the entries, short
F2, F3 = tuple[float, float], tuple[float, float, float]
FN, IN, SN = tuple[float, ...], tuple[int, ...], tuple[str, ...]
OS = str | None


def _k(name: str, tp: Any, unit: str, bounds: str | tuple[str, ...] | None, description: str, **kw: Any) -> Key:
    if isinstance(bounds, tuple):
        parsed: Bounds | tuple[Bounds, ...] | None = tuple(interval(b) for b in bounds)
    else:
        parsed = interval(bounds) if bounds else None
    if isinstance(kw.get("length"), str):
        kw["length"] = interval(kw["length"])
    return Key(name, tp, unit, parsed, description, **kw)


COLOR = "[0, 1]"  # sRGB or linear colour channels, albedos and their factors

_TABLE: tuple[Key, ...] = (
    # -- top level ----------------------------------------------------------------------------
    _k("organ", S, "", None, "organ to render", choices=_organs),
    _k("domain", S, "", None, "in-vivo: the closed lumen; ex-vivo: the EndoSLAM bench (opened organ on foam)",
       choices=_domains),
    _k("camera", S, "", None, "camera preset (assets/cameras/<name>.yaml)", choices=_cameras),
    _k("frames", INT, "", f"[1, {MAX_FRAMES}]", "number of frames (bounds the trajectory in memory and the disk use)"),
    _k("seed", INT, "", f"[0, {MAX_SEED}]", "random seed: the same seed gives identical files"),
    _k("gl", S, "", None, "OpenGL platform for off-screen rendering", choices=_platforms),
    _k("out", S, "", None, "folder holding the sequence folders", check=_check_out),
    _k("name", OS, "", None, "sequence folder name inside out (null: <organ>_<camera>_seed<NNNN>)",
       check=_check_name),
    _k("texture_family", OS, "", None, "mucosa texture family (null: the organ's own)", choices=_families),
    # -- colon (synth/organs/colon.py) --------------------------------------------------------
    _k("colon.length_m", F, "m", "[0.2, 2.5]", "centerline length, cecum to rectum (adult colon ~1.5 m)"),
    _k("colon.diameter_m", F2, "m", "[0.015, 0.12]", "lumen diameter range, drawn at 12 knots along the colon",
       ordered=True),
    _k("colon.cecum_diameter_m", F, "m", "[0.01, 0.15]", "diameter of the cecal pouch at the start"),
    _k("colon.cecum_length_m", F, "m", "[0.01, 0.3]", "length of the cecal widening (half of it: the end dome)"),
    _k("colon.path_jitter_m", F, "m", "[0, 0.025]", "std of the random offset of the path's control points "
       "(larger ones bend the centerline beyond repair)"),
    _k("colon.min_bend_radius_m", F, "m", "[0, 0.1]", "tightest centerline bend (at most 5% of length_m)"),
    _k("colon.haustra_spacing_m", F, "m", "[0.005, 0.2]", "mean distance between haustral folds"),
    _k("colon.haustra_spacing_jitter", F, "fraction", "[0, 0.9]", "relative +- jitter of the fold spacing"),
    _k("colon.fold_height", F, "fraction", "[0, 0.9]", "largest fold height, fraction of the local radius"),
    _k("colon.fold_width_m", F, "m", "[0.0002, 0.02]", "fold thickness (Gaussian sigma along the axis)"),
    _k("colon.fold_span", F, "fraction", "[0, 1]", "part of its sector between two taeniae a fold spans"),
    _k("colon.haustra_bulge", F, "fraction", "[0, 1]", "outward bulge of the haustral sacs, fraction of the radius"),
    _k("colon.taenia_depth", F, "fraction", "[0, 0.9]", "inward groove of the three taeniae, fraction of the radius"),
    _k("colon.taenia_width_rad", F, "rad", "[0.01, 1]", "angular width (Gaussian sigma) of a taenia"),
    _k("colon.taenia_twist_rad_per_m", F, "rad/m", "[-10, 10]", "twist of the taeniae about the axis"),
    _k("colon.rectum_length_m", F, "m", "[0, 0.5]", "fold-free length at the rectal end"),
    _k("colon.ring_spacing_m", F, "m", "[0.0001, 0.02]", "mesh ring spacing along the centerline"),
    _k("colon.segments_around", INT, "", "[8, 2048]", "mesh vertices around each ring"),
    _k("colon.texture_tile_m", F, "m", "[0.01, 5]", "length of wall per texture repeat along the colon"),
    # -- small intestine (synth/organs/small_intestine.py) --------------------------------------
    _k("small_intestine.length_m", F, "m", "[0.1, 3]", "length of the rendered segment (the whole bowel is ~6 m)"),
    _k("small_intestine.diameter_m", F2, "m", "[0.01, 0.06]", "lumen diameter range, drawn every 10 cm",
       ordered=True),
    _k("small_intestine.box_m", F3, "m", "[0.05, 1]", "size x, y, z of the region the loops stay in (must hold "
       "the tube)"),
    _k("small_intestine.bend_radius_m", F, "m", "[0.01, 0.5]", "typical bend radius of the meander"),
    _k("small_intestine.bend_tau_m", F, "m", "[0.005, 1]", "correlation length of the meander's curvature"),
    _k("small_intestine.min_bend_radius_m", F, "m", "[0.005, 0.06]", "tightest bend of the centerline"),
    _k("small_intestine.min_separation_m", F, "m", "[0.02, 0.15]", "closest approach of loops far apart along the "
       "bowel (more than the largest diameter)"),
    _k("small_intestine.fold_spacing_m", F2, "m", "[0.001, 0.05]", "plicae spacing (proximal, distal)"),
    _k("small_intestine.fold_spacing_jitter", F, "fraction", "[0, 0.9]", "relative +- jitter of the plicae spacing"),
    _k("small_intestine.fold_height", F2, "fraction", "[0, 0.9]", "plica height (proximal, distal), fraction of "
       "the radius"),
    _k("small_intestine.fold_width_m", F, "m", "[0.0005, 0.02]", "plica thickness (full width at half height)"),
    _k("small_intestine.fold_span", F2, "fraction", "[0.05, 1]", "part of the circumference a plica spans "
       "(range drawn from)", ordered=True),
    _k("small_intestine.fold_wave_m", F, "m", "[0, 0.01]", "axial waviness of each plica around the circumference"),
    _k("small_intestine.ring_spacing_m", F, "m", "[0.0001, 0.02]", "mesh ring spacing along the centerline"),
    _k("small_intestine.segments_around", INT, "", "[8, 2048]", "mesh vertices around each ring"),
    _k("small_intestine.texture_tile_m", F, "m", "[0.01, 5]", "length of wall per texture repeat along the bowel"),
    # -- stomach (synth/organs/stomach.py) ----------------------------------------------------
    _k("stomach.length_m", F, "m", "[0.1, 0.6]", "centerline length, fundus apex to pylorus"),
    _k("stomach.fundus_diameter_m", F2, "m", "[0.02, 0.2]", "fundus diameter range", ordered=True),
    _k("stomach.body_diameter_m", F2, "m", "[0.02, 0.2]", "body diameter range", ordered=True),
    _k("stomach.antrum_diameter_m", F2, "m", "[0.01, 0.15]", "antrum diameter range", ordered=True),
    _k("stomach.pylorus_diameter_m", F, "m", "[0.001, 0.03]", "diameter of the pyloric opening (the end dome)"),
    _k("stomach.path_jitter_m", F, "m", "[0, 0.03]", "std of the random offset of the path's control points"),
    _k("stomach.min_bend_radius_m", F, "m", "[0, 0.3]", "tightest centerline bend"),
    _k("stomach.max_bend_ratio", F, "fraction", "[0.1, 1]", "largest wall radius x centerline curvature (below 1: "
       "rings never cross)"),
    _k("stomach.rugae_count", INT, "", "[0, 100]", "number of gastric rugae"),
    _k("stomach.rugae_height_m", F, "m", "[0, 0.02]", "largest ruga height (at most a third of the radius)"),
    _k("stomach.rugae_width_m", F2, "m", "[0.0005, 0.03]", "ruga thickness range (full width at half height)",
       ordered=True),
    _k("stomach.rugae_wave_m", F, "m", "[0, 0.02]", "amplitude of the rugae's sideways waviness"),
    _k("stomach.rugae_wavelength_m", F, "m", "[0.005, 0.5]", "wavelength of that waviness"),
    _k("stomach.rugae_oblique", F, "m/m", "[0, 1]", "std of the rugae's sideways drift"),
    _k("stomach.rugae_fundus_gain", F, "fraction", "[0, 1]", "rugae strength in the fundus relative to the antrum"),
    _k("stomach.rugae_lesser_gain", F, "fraction", "[0, 1]", "strength at the lesser curvature relative to the "
       "greater"),
    _k("stomach.ring_spacing_m", F, "m", "[0.0001, 0.02]", "mesh ring spacing along the wall"),
    _k("stomach.segments_around", INT, "", "[8, 2048]", "mesh vertices around each ring"),
    _k("stomach.texture_tile_m", F, "m", "[0.01, 5]", "length of wall per texture repeat"),
    # -- ex-vivo bench (synth/organs/scaffold) ------------------------------------------------
    _k("ex_vivo.shape", S, "", None, "channel shape: auto (L or Z; O for the stomach), L, Z or O bowl",
       choices=_shapes),
    _k("ex_vivo.block_m", F3, "m", "[0.05, 1]", "foam block size x, y, z"),
    _k("ex_vivo.margin_m", F, "m", "[0, 0.1]", "least foam between the tissue and the block's sides"),
    _k("ex_vivo.layout_jitter_m", F, "m", "[0, 0.05]", "extra random inset of each channel end and run"),
    _k("ex_vivo.colon_radius_m", F2, "m", "[0.005, 0.1]", "channel radius range (colon; stomach in L/Z)",
       ordered=True),
    _k("ex_vivo.small_intestine_radius_m", F2, "m", "[0.005, 0.1]", "channel radius range (small intestine)",
       ordered=True),
    _k("ex_vivo.bowl_radius_m", F2, "m", "[0.01, 0.2]", "O bowl radius range", ordered=True),
    _k("ex_vivo.bend_radius_m", F2, "m", "[0.01, 0.3]", "channel axis bend radius range (L, Z)", ordered=True),
    _k("ex_vivo.min_bend_ratio", F, "factor", "[1, 5]", "bend radius at least this x the tissue's half-width"),
    _k("ex_vivo.rim_fillet_m", F, "m", "[0, 0.02]", "radius of the rounded foam edge at the channel's rim"),
    _k("ex_vivo.overlap_m", F2, "m", "[0.001, 0.05]", "tissue lap onto the foam top beyond the rim (range; "
       "at least 3 x foam_cell_m)", ordered=True),
    _k("ex_vivo.tissue_thickness_m", F, "m", "[0, 0.01]", "tissue thickness over the foam"),
    _k("ex_vivo.tissue_edge_thickness_m", F, "m", "[0, 0.01]", "tissue thickness at its cut edge"),
    _k("ex_vivo.path_depth", F2, "fraction", "[0, 0.9]", "camera path below the top plane, fraction of R (L, Z)",
       ordered=True),
    _k("ex_vivo.bowl_path_radius", F2, "fraction", "[0.1, 0.95]", "horizontal radius of the camera circle / R (O)",
       ordered=True),
    _k("ex_vivo.bowl_path_depth", F2, "fraction", "[0, 0.9]", "camera circle below the top plane / R (O)",
       ordered=True),
    _k("ex_vivo.bowl_arc_deg", F2, "deg", "[30, 360]", "arc length of the camera path in the bowl (O)",
       ordered=True),
    _k("ex_vivo.colon_fold_spacing_m", F2, "m", "[0.002, 0.2]", "colon: spacing of the transverse folds",
       ordered=True),
    _k("ex_vivo.colon_fold_height_m", F2, "m", "[0, 0.02]", "colon: fold height range", ordered=True),
    _k("ex_vivo.colon_fold_width_m", F, "m", "[0.0002, 0.02]", "colon: fold width (Gaussian sigma)"),
    _k("ex_vivo.colon_fold_span", F2, "fraction", "[0.05, 1]", "colon: fold span, fraction of the wall's width",
       ordered=True),
    _k("ex_vivo.small_intestine_fold_spacing_m", F2, "m", "[0.001, 0.1]", "small intestine: circular fold spacing",
       ordered=True),
    _k("ex_vivo.small_intestine_fold_height_m", F2, "m", "[0, 0.02]", "small intestine: fold height range",
       ordered=True),
    _k("ex_vivo.small_intestine_fold_width_m", F, "m", "[0.0002, 0.02]", "small intestine: fold width (sigma)"),
    _k("ex_vivo.small_intestine_fold_span", F2, "fraction", "[0.05, 1]", "small intestine: fold span",
       ordered=True),
    _k("ex_vivo.fold_bow_m", F, "m", "[0, 0.05]", "largest along-path bow of a fold across its span"),
    _k("ex_vivo.rugae_spacing_m", F2, "m", "[0.002, 0.1]", "stomach rugae: ridge spacing range", ordered=True),
    _k("ex_vivo.rugae_height_m", F2, "m", "[0, 0.02]", "stomach rugae: height range", ordered=True),
    _k("ex_vivo.rugae_width_m", F, "m", "[0.0002, 0.02]", "stomach rugae: ridge width (sigma)"),
    _k("ex_vivo.rugae_wave_m", F, "m", "[0, 0.05]", "stomach rugae: sideways waviness amplitude"),
    _k("ex_vivo.rugae_wavelength_m", F2, "m", "[0.005, 0.5]", "stomach rugae: waviness wavelength range",
       ordered=True),
    _k("ex_vivo.rugae_segment_m", F, "m", "[0.005, 0.5]", "stomach rugae: typical length of a continuous ruga"),
    _k("ex_vivo.wrinkle_spacing_m", F2, "m", "[0.001, 0.05]", "longitudinal wrinkles: spacing range",
       ordered=True),
    _k("ex_vivo.wrinkle_height_m", F, "m", "[0, 0.005]", "longitudinal wrinkles: height"),
    _k("ex_vivo.bump_height_m", F, "m", "[0, 0.01]", "low-frequency bumps: largest height"),
    _k("ex_vivo.bump_wavelength_m", F2, "m", "[0.002, 0.5]", "low-frequency bumps: wavelength range", ordered=True),
    _k("ex_vivo.ring_spacing_m", F, "m", "[0.0001, 0.02]", "mesh spacing along the path (O: between meridians)"),
    _k("ex_vivo.segments_across", INT, "", "[4, 2048]", "L/Z: tissue segments from one lap edge to the other"),
    _k("ex_vivo.bowl_segments", INT, "", "[4, 2048]", "O: tissue segments along a meridian"),
    _k("ex_vivo.texture_tile_m", F2, "m", "[0.01, 5]", "tissue surface per texture repeat along u, v"),
    _k("ex_vivo.channel_extension_m", F, "m", "[0, 0.1]", "bare foam channel beyond each tissue end (L, Z)"),
    _k("ex_vivo.foam_cell_m", F, "m", "[0.0002, 0.015]", "foam heightfield grid spacing (at most overlap_m[0] / 3)"),
    _k("ex_vivo.foam_drop_m", F, "m", "[0, 0.02]", "foam under the tissue lap sinks this far below the top"),
    _k("ex_vivo.foam_tile_m", F, "m", "[0.005, 1]", "foam surface per foam-texture repeat"),
    _k("ex_vivo.foam_sides", B, "", None, "add the block's four vertical side faces"),
    # -- polyps (synth/organs/polyps.py) ------------------------------------------------------
    _k("polyps.count", INT, "", f"[0, {MAX_POLYPS}]", "number of polyps (writes Masks/)"),
    _k("polyps.pedunculated_fraction", F, "fraction", "[0, 1]", "share of stalked polyps"),
    _k("polyps.diameter_mm", F2, "mm", "[0.5, 50]", "sessile base / pedunculated head diameter range", ordered=True),
    _k("polyps.height_ratio", F2, "fraction", "[0.05, 2]", "sessile protrusion / base diameter range", ordered=True),
    _k("polyps.stalk_length_mm", F2, "mm", "[0.5, 50]", "stalk length range", ordered=True),
    _k("polyps.stalk_diameter_mm", F2, "mm", "[0.5, 20]", "stalk diameter range", ordered=True),
    _k("polyps.max_tilt_deg", F, "deg", "[0, 90]", "largest tilt of a stalk from the wall normal"),
    _k("polyps.lobulation", F, "fraction", "[0, 0.3]", "relative radial bumpiness of the surface"),
    _k("polyps.end_margin_m", F, "m", "[0, 1.5]", "no polyps this close to either end of the organ"),
    _k("polyps.max_protrusion_fraction", F, "fraction", "[0, 0.9]", "largest protrusion, fraction of the lumen "
       "radius"),
    _k("polyps.tint", F3, "factor", COLOR, "albedo factor of the polyp surface (R, G, B)"),
    # -- texture (synth/texture/mucosa.py) ----------------------------------------------------
    _k("texture.height_px", INT, "px", f"[16, {MAX_TEXTURE_PX}]", "mucosa texture rows (around the organ)"),
    _k("texture.width_px", INT, "px", f"[16, {MAX_TEXTURE_PX}]", "mucosa texture columns (along the organ)"),
    _k("texture.base_color", F3, "", COLOR, "mucosa base albedo, sRGB"),
    _k("texture.dark_color", F3, "", COLOR, "darker mucosa albedo, sRGB"),
    _k("texture.pale_color", F3, "", COLOR, "paler mucosa albedo, sRGB"),
    _k("texture.color_variation", F, "factor", "[0, 2]", "strength of the low-frequency colour variation"),
    _k("texture.vessel_color", F3, "", COLOR, "superficial vessel albedo, sRGB"),
    _k("texture.deep_vessel_color", F3, "", COLOR, "deep vessel albedo, sRGB"),
    _k("texture.vessel_density", F, "factor", "[0, 5]", "vessel trees per 60000 texels"),
    _k("texture.vessel_width_px", F, "px", "[0.5, 50]", "width of a vessel tree's root"),
    _k("texture.vessel_opacity", F, "fraction", "[0, 1]", "opacity of the superficial vessels"),
    _k("texture.bump_height_m", F, "m", "[0, 0.001]", "height of the mucosal micro-relief (bump map)"),
    _k("texture.texel_size_m", F, "m", "[1e-05, 0.005]", "wall size of one texel (family relief sizes)"),
    _k("texture.roughness", F, "fraction", "[0, 1]", "surface roughness of the shading model"),
    _k("texture.specular", F, "factor", "[0, 4]", "specular strength (wet mucosa)"),
    _k("texture.translucency", F, "fraction", "[0, 1)", "wrap-lighting share of the diffuse term (0: Lambert)"),
    # -- lighting (synth/render/lighting.py) --------------------------------------------------
    _k("lighting.ring_radius_m", F, "m", "[0, 0.02]", "radius of the LED ring around the lens"),
    _k("lighting.intensity", F, "", "(0, 100]", "total LED intensity (at 1 cm; 0 gives black frames)"),
    _k("lighting.exponent", F, "", "[0, 20]", "LED lobe cos^exponent"),
    _k("lighting.cone_half_angle_deg", F, "deg", "(0, 90]", "LED cone half angle (a spot light's is at most 90)"),
    _k("lighting.cone_softness_deg", F, "deg", "[0, 90]", "angular width of the cone's soft edge"),
    _k("lighting.ambient", F, "", "[0, 1]", "ambient light (linear)"),
    _k("lighting.exposure", F, "factor", "(0, 100]", "sensor exposure scale"),
    _k("lighting.black_level", F, "", "[0, 0.5]", "sensor black level subtracted (linear)"),
    _k("lighting.color", F3, "", COLOR, "LED colour (linear R, G, B)"),
    # -- light control (synth/light_control.py) -----------------------------------------------
    _k("light_control.enabled", B, "", None, "scale the LED drive per frame from earlier frames' brightness"),
    _k("light_control.kind", S, "", None, "alc (capsule LED drive) or auto-exposure (endoscope)",
       choices=_light_kinds),
    _k("light_control.target", F, "fraction", "(0, 1)", "mean linear luminance the loop aims for"),
    _k("light_control.loop_gain", F, "", "(0, 2)", "fraction of the log error corrected per frame"),
    _k("light_control.lag_frames", INT, "", "[1, 100]", "frames between a measurement and the gain it sets"),
    _k("light_control.min_gain", F, "factor", "(0, 1]", "lowest LED drive relative to lighting.intensity"),
    _k("light_control.max_gain", F, "factor", "[1, 10000)", "highest LED drive relative to lighting.intensity"),
    _k("light_control.probe_scale", INT, "", "[1, 32]", "brightness estimate at 1/probe_scale of the render size"),
    # -- trajectory (synth/trajectory.py) -----------------------------------------------------
    _k("trajectory.speed_median_mm_s", F, "mm/s", "[0.01, 200]", "median capsule speed along the centerline"),
    _k("trajectory.speed_log_sigma", F, "", "[0, 3]", "log-normal spread of the speed"),
    _k("trajectory.speed_tau_s", F, "s", "[0.01, 100]", "correlation time of the speed"),
    _k("trajectory.jitter_mm", F, "mm", "[0, 5]", "std of the fast positional tremor"),
    _k("trajectory.jitter_tau_s", F, "s", "[0.001, 10]", "correlation time of the tremor"),
    _k("trajectory.lateral_fraction", F, "", "[0, 5]", "lateral drift scale inside the free lumen"),
    _k("trajectory.lateral_tau_s", F, "s", "[0.01, 100]", "correlation time of the lateral drift"),
    _k("trajectory.yaw_pitch_std_deg", F, "deg", "[0, 90]", "std of the view's yaw and pitch wander"),
    _k("trajectory.yaw_pitch_tau_s", F, "s", "[0.01, 100]", "correlation time of the yaw and pitch wander"),
    _k("trajectory.roll_std_deg", F, "deg", "[0, 180]", "std of the roll wander"),
    _k("trajectory.roll_tau_s", F, "s", "[0.01, 100]", "correlation time of the roll wander"),
    _k("trajectory.view_tilt_deg", F, "deg", "[0, 80]", "mean tilt of the view from the path toward its normal"),
    _k("trajectory.clearance_m", F, "m", "[0, 0.05]", "distance the camera keeps from the wall"),
    _k("trajectory.end_margin_m", F, "m", "[0, 1.5]", "the camera turns back this far from the organ's ends"),
    _k("trajectory.turn_time_s", F, "s", "[0.1, 100]", "time the view takes to turn round at an end"),
    _k("trajectory.sim_rate_hz", F, "Hz", "[1, 1000]", "rate of the motion simulation"),
    # -- render sizing (synth/geometry/render_plan.py) ----------------------------------------
    _k("render.oversample", F, "factor", "[0.25, 4]", "render size relative to the camera's (4: 16x the pixels)"),
    _k("render.density_quantile", F, "fraction", "[0.01, 1]", "quantile of the distortion's pixel density matched"),
    _k("render.znear_m", F, "m", "[1e-05, 0.05]", "near clip plane (below zfar_m)"),
    _k("render.zfar_m", F, "m", "[0.05, 100]", "far clip plane"),
    _k("render.chunk_length_m", F, "m", "[0.01, 1]", "length of the culled organ pieces (speed only)"),
    # -- output -------------------------------------------------------------------------------
    _k("output.depth_png_unit_m", F, "m", "[1e-06, 0.0001]", "depth PNG unit (65535 units must reach the deepest "
       "view)"),
    _k("output.write_exr", B, "", None, "write float32 depth EXR files"),
    _k("output.write_normals", B, "", None, "write 16-bit normal PNGs"),
    _k("output.write_flow", B, "", None, "write KITTI 16-bit optical flow PNGs"),
    # -- lens and sensor effects (synth/effects) ----------------------------------------------
    _k("effects.vignetting.enabled", B, "", None, "radial brightness falloff"),
    _k("effects.vignetting.corner_factor", F, "fraction", "[0.05, 1]", "brightness at the reference radius (cos^4)"),
    _k("effects.vignetting.profile", FN, "", "[-10, 10]", "calibrated even polynomial c1..cn in rho^2 (empty: "
       "cos^4)", length="[0, 8]"),
    _k("effects.vignetting.radius_px", F, "px", "[0, 4096]", "normalising radius of the profile (0: the frame's)"),
    _k("effects.defocus.enabled", B, "", None, "depth-dependent thin-lens blur"),
    _k("effects.defocus.coc_at_limits_px", F, "px", "[0.1, 20]", "circle of confusion at the depth-of-field limits"),
    _k("effects.defocus.max_sigma_px", F, "px", "[0.1, 50]", "largest blur (Gaussian std)"),
    _k("effects.defocus.layers", INT, "", "[2, 32]", "blur levels blended"),
    _k("effects.motion_blur.enabled", B, "", None, "blur along the image motion of the pose change"),
    _k("effects.motion_blur.exposure_fraction", F, "fraction", "[0, 1]", "shutter time / frame interval"),
    _k("effects.motion_blur.samples", INT, "", "[2, 128]", "samples along each streak"),
    _k("effects.motion_blur.max_length_px", F, "px", "[1, 500]", "streaks clipped to this length"),
    _k("effects.chromatic_aberration.enabled", B, "", None, "lateral chromatic aberration"),
    _k("effects.chromatic_aberration.k", F, "", "[-0.03, 0.03]", "R (+k) and B (-k) magnification versus G "
       "(x randomize.effect_strength stays below 0.1)"),
    _k("effects.sensor_blur.enabled", B, "", None, "constant Gaussian PSF"),
    _k("effects.sensor_blur.sigma_px", F, "px", "[0, 20]", "PSF std"),
    _k("effects.noise.enabled", B, "", None, "shot and read noise"),
    _k("effects.noise.gain", F, "", "[0, 0.05]", "linear units per electron (shot noise)"),
    _k("effects.noise.read_std", F, "", "[0, 0.2]", "read noise std (linear)"),
    _k("effects.exposure.enabled", B, "", None, "auto-exposure and LED flicker"),
    _k("effects.exposure.ae_strength", F, "fraction", "[0, 1]", "0: no correction, 1: reaches the target"),
    _k("effects.exposure.target_mean", F, "fraction", "(0, 1)", "linear luminance the AE aims for"),
    _k("effects.exposure.min_gain", F, "factor", "(0, 1]", "lowest AE gain"),
    _k("effects.exposure.max_gain", F, "factor", "[1, 100]", "highest AE gain"),
    _k("effects.exposure.flicker_amplitude", F, "fraction", "[0, 0.3]", "peak relative LED flicker (x "
       "randomize.effect_strength stays below 1)"),
    _k("effects.exposure.flicker_frequencies_hz", F3, "Hz", "[0, 100]", "the flicker's three frequencies"),
    _k("effects.exposure.flicker_jitter", F, "fraction", "[0, 0.3]", "std of the per-frame brightness change"),
    _k("effects.specular.enabled", B, "", None, "saturated highlights bloom to white"),
    _k("effects.specular.threshold", F, "fraction", "(0, 1]", "linear level where saturation starts"),
    _k("effects.specular.softness", F, "fraction", "[0.001, 1]", "range over which a highlight turns white"),
    _k("effects.specular.halo_sigma_px", F, "px", "[0, 50]", "halo Gaussian std"),
    _k("effects.specular.halo_strength", F, "factor", "[0, 5]", "halo gain"),
    _k("effects.color_response.enabled", B, "", None, "the device's white balance, saturation and response curve"),
    _k("effects.color_response.white_balance", F3, "factor", "[0.1, 10]", "linear gains R, G, B"),
    _k("effects.color_response.saturation", F, "factor", "[0, 4]", "chroma scale about the luminance"),
    _k("effects.color_response.gamma", F3, "", "[0.2, 10]", "per-channel encoding exponent R, G, B"),
    _k("effects.color_response.black_point", F, "fraction", "[0, 0.5]", "encoded level mapped to black"),
    _k("effects.color_response.white_clip", F, "fraction", "[0, 1)", "sensor saturation level (0: off)"),
    _k("effects.compression.enabled", B, "", None, "JPEG round trip"),
    _k("effects.compression.quality", INT, "", "[1, 100]", "JPEG quality"),
    # -- domain randomization (synth/randomize.py) --------------------------------------------
    _k("randomize.enabled", B, "", None, "per-sequence variation drawn from the seed"),
    _k("randomize.domains", SN, "", None, "domains to draw each sequence's from (empty: keep domain)",
       choices=_domains, length="[0, 16]"),
    _k("randomize.texture_families", SN, "", None, "texture families to draw from (empty: the organ's)",
       choices=_families, length="[0, 16]"),
    _k("randomize.color_jitter", F, "", "[0, 1]", "log-normal std of the texture colours' factors"),
    _k("randomize.vessel_density_scale", F2, "factor", "[0, 3]", "range of the vessel density multiplier",
       ordered=True),
    _k("randomize.bump_scale", F2, "factor", "[0, 3]", "range of the bump height multiplier", ordered=True),
    _k("randomize.roughness_scale", F2, "factor", "[0, 3]", "range of the roughness multiplier", ordered=True),
    _k("randomize.led_intensity_scale", F2, "factor", "[0.05, 10]", "range of the LED intensity multiplier",
       ordered=True),
    _k("randomize.exposure_scale", F2, "factor", "[0.05, 10]", "range of the exposure multiplier", ordered=True),
    _k("randomize.led_counts", IN, "", "[1, 16]", "LED counts to draw from (empty: the preset's)",
       length="[0, 16]"),
    _k("randomize.intrinsics_jitter", F, "fraction", "[0, 0.2]", "relative std of the focal lengths"),
    _k("randomize.principal_point_jitter_px", F, "px", "[0, 50]", "std of the principal point shift"),
    _k("randomize.effect_strength", F2, "factor", "[0.05, 3]", "range of the effects' strength multiplier",
       ordered=True),
)

SCHEMA: dict[str, Key] = {k.name: k for k in _TABLE}
if len(SCHEMA) != len(_TABLE):
    raise RuntimeError("synth.config_schema: a key is listed twice")


def validate(dotted: str, value: Any) -> Any:
    """`value` of config key `dotted`, coerced and checked (ConfigError, one line)."""
    return SCHEMA[dotted].validate(value)


# ---------------------------------------------------------------------------------------------
# Relations between keys

COLON_BEND_FRACTION = 0.05  # colon.min_bend_radius_m at most this x colon.length_m (measured: 0.07 fails)
SMALL_INTESTINE_PACKING = 4.0  # length x pi (min_separation / 2)^2 at most this x the box volume (measured)
SMALL_INTESTINE_SEPARATION_FRACTION = 0.75  # min_separation_m at most this x the box's smallest side (measured:
# 0.7-0.82 build, 0.85 and 0.94 fail)
# The deepest view of a tube organ in vivo (a straight colon run; the small intestine's loops hide more).
DEEPEST_TUBE_VIEW_M = 0.3
_TOL = 1e-9  # relative: a relation's edge holds whatever the last bit of the floats (0.04 + 2 x 0.025)


def deepest_view_m(cfg: Any) -> tuple[float, str]:
    """The farthest surface a frame can show (metres), and what sets it: render.zfar_m or
    the scene's extent (in vivo: DEEPEST_TUBE_VIEW_M, the stomach its length; ex vivo: the
    diagonal of the foam block's top, along which the open channel can be seen)."""
    if cfg.domain == "ex-vivo":
        scene, what = math.hypot(cfg.ex_vivo.block_m[0], cfg.ex_vivo.block_m[1]), "the ex-vivo block's diagonal"
    elif cfg.organ == "stomach":
        scene, what = max(DEEPEST_TUBE_VIEW_M, cfg.stomach.length_m), "the stomach's length"
    else:
        scene, what = DEEPEST_TUBE_VIEW_M, f"the deepest view in a {cfg.organ}"
    if cfg.render.zfar_m < scene:
        return cfg.render.zfar_m, "render.zfar_m"
    return scene, what


def check_relations(cfg: Any) -> None:
    """The checks between keys of a RenderConfig whose every key passed (ConfigError, one line)."""
    r = cfg.render
    if not r.znear_m < r.zfar_m:
        raise ConfigError(f"'render.znear_m' must be smaller than 'render.zfar_m', got znear_m {r.znear_m!r} "
                          f"and zfar_m {r.zfar_m!r}")
    t = cfg.texture
    if t.width_px * t.height_px > MAX_TEXTURE_PIXELS:
        raise ConfigError(f"'texture.width_px' x 'texture.height_px' must be at most {MAX_TEXTURE_PIXELS} pixels "
                          f"(e.g. 4096 x 4096 or 8192 x 2048: a bound that protects the machine, see scenes.yaml), "
                          f"got {t.width_px} x {t.height_px}")
    unit = cfg.output.depth_png_unit_m
    deepest, what = deepest_view_m(cfg)
    if 65535 * unit < deepest * (1 - _TOL):
        raise ConfigError(f"'output.depth_png_unit_m' {fmt(unit)} m lets the 16-bit depth PNG reach only "
                          f"{65535 * unit:.3g} m, less than the deepest view {deepest:.3g} m ({what}); use at least "
                          f"{math.ceil(deepest / 65535 * 1e8) / 1e8:g} or lower render.zfar_m")
    c = cfg.colon
    if c.min_bend_radius_m > COLON_BEND_FRACTION * c.length_m * (1 + _TOL):
        raise ConfigError(f"'colon.min_bend_radius_m' {fmt(c.min_bend_radius_m)} m cannot be reached by a "
                          f"{fmt(c.length_m)} m colon (its path is the shipped one scaled to colon.length_m); use at "
                          f"most {fmt(COLON_BEND_FRACTION * c.length_m)} ({COLON_BEND_FRACTION:g} x colon.length_m)")
    _check_small_intestine(cfg.small_intestine)
    e = cfg.ex_vivo
    if e.overlap_m[0] < 3.0 * e.foam_cell_m:  # exactly the builder's own check (synth.organs.scaffold)
        raise ConfigError(f"'ex_vivo.overlap_m' [low, high] must have low at least 3 x 'ex_vivo.foam_cell_m' (the "
                          f"foam cut-out must lie under the tissue's lap), got low {fmt(e.overlap_m[0])} m and "
                          f"foam_cell_m {fmt(e.foam_cell_m)} m")


def _check_small_intestine(p: Any) -> None:
    """The meander (synth.organs.small_intestine) steers inside `box_m` and never brings two
    distant parts closer than `min_separation_m`; in a box too small for a U-turn of the tube,
    for loops that far apart, or to hold its length, it cannot: it retried for seconds to
    minutes and raised a RuntimeError (the limits below were measured on it)."""
    wide = p.diameter_m[1]
    if p.min_separation_m <= wide:
        raise ConfigError(f"'small_intestine.min_separation_m' {fmt(p.min_separation_m)} m must exceed the largest "
                          f"diameter 'small_intestine.diameter_m[1]' {fmt(wide)} m (closer loops pass through "
                          f"each other)")
    if p.min_separation_m > SMALL_INTESTINE_SEPARATION_FRACTION * min(p.box_m) * (1 + _TOL):
        raise ConfigError(f"'small_intestine.min_separation_m' {fmt(p.min_separation_m)} m does not fit "
                          f"'small_intestine.box_m' {short(list(p.box_m))} m: loops that far apart need every side "
                          f"at least min_separation_m / {SMALL_INTESTINE_SEPARATION_FRACTION:g} = "
                          f"{p.min_separation_m / SMALL_INTESTINE_SEPARATION_FRACTION:.3g} m")
    turn = wide + 2.0 * p.min_bend_radius_m
    if min(p.box_m) < turn * (1 - _TOL):
        raise ConfigError(f"'small_intestine.box_m' {short(list(p.box_m))} m is too small for the tube: every side "
                          f"must hold a U-turn, the largest diameter plus twice min_bend_radius_m = {turn:.3g} m")
    need = p.length_m * math.pi * (0.5 * p.min_separation_m) ** 2
    volume = math.prod(p.box_m)
    if need > SMALL_INTESTINE_PACKING * volume * (1 + _TOL):
        most = SMALL_INTESTINE_PACKING * volume / (math.pi * (0.5 * p.min_separation_m) ** 2)
        raise ConfigError(f"'small_intestine.box_m' {short(list(p.box_m))} m cannot hold a {fmt(p.length_m)} m "
                          f"segment whose loops keep {fmt(p.min_separation_m)} m apart; use a larger box, or "
                          f"small_intestine.length_m at most {most:.3g}")


# ---------------------------------------------------------------------------------------------
# Memory estimate

DEFAULT_MEMORY_FRACTION = 0.5  # of the machine's physical memory: the default budget (--max-memory)
FALLBACK_MEMORY_BYTES = 8 * 10**9  # where the physical memory cannot be read
# Bytes per element, measured with tracemalloc (peak of each builder), rounded up.
TUBE_BUILD_BYTES_PER_VERTEX = 1000  # colon / small intestine / stomach mesh build (measured 870-895)
# ex-vivo tissue incl. its exact free distances, per vertex of the estimate below (which counts the
# longest channel the block allows: measured 1850-2230)
TISSUE_BUILD_BYTES_PER_VERTEX = 2500
FOAM_BYTES_PER_CELL = 600  # ex-vivo foam heightfield (measured ~510)
TEXTURE_BUILD_BYTES_PER_TEXEL = 150  # make_mucosa with any family (measured 128-137)
POLYP_BYTES = 200_000  # one polyp's meshes, placement and the merged surfaces
SIM_BYTES_PER_STEP = 200  # trajectory processes per simulation step (measured 130-170)
BYTES_PER_FRAME = 4000  # poses, times, gains and the motion statistics per frame
PROBE_BYTES_PER_VALUE = 10  # light-control probes: uint8 and float64 per probe pixel channel, every frame
ATLAS_PIXELS_PER_OUTPUT_PIXEL = 4.0  # pinhole atlas / output pixels at oversample 1 (presets: 0.8-3.9)
ATLAS_BYTES_PER_PIXEL = 32  # GL colour + depth, readback, labels
OUTPUT_BYTES_PER_PIXEL = 200  # effects (float32 RGB copies), distortion maps, depth, normals, flow
RESIDENT_BYTES_PER_VERTEX = 150  # the built mesh (float32 attributes, int32 faces) and its GL copy
RESIDENT_BYTES_PER_TEXEL = 16  # the RGBA texture, its relief and its GL copy with mipmaps
GB = 1e9


def physical_memory_bytes() -> int | None:
    """The machine's physical memory (os.sysconf), or None where it cannot be read."""
    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    return pages * size if pages > 0 and size > 0 else None


def default_memory_budget() -> int:
    """DEFAULT_MEMORY_FRACTION of the physical memory (FALLBACK_MEMORY_BYTES if unknown)."""
    phys = physical_memory_bytes()
    return int(phys * DEFAULT_MEMORY_FRACTION) if phys else FALLBACK_MEMORY_BYTES


def organ_vertices(cfg: Any) -> dict[str, float]:
    """Estimated vertex counts of the scene's surfaces: {'tissue' or 'tube': n, 'foam': n}."""
    if cfg.domain == "ex-vivo":
        from synth.organs.registry import organ_spec

        e = cfg.ex_vivo
        bx, by = e.block_m[0], e.block_m[1]
        shapes = organ_spec(cfg.organ).bench.auto_shapes if e.shape == "auto" else (e.shape,)
        counts = []
        for shape in shapes:
            if shape == "O":
                half_width = e.bowl_radius_m[1] + e.rim_fillet_m + e.overlap_m[1]
                counts.append(2 * math.pi * half_width / e.ring_spacing_m * (e.bowl_segments + 1))
            else:  # the L and Z channels run along the block's top: at most bx + by long
                counts.append((bx + by) / e.ring_spacing_m * (e.segments_across + 1))
        return {"tissue": max(counts), "foam": (bx / e.foam_cell_m + 1) * (by / e.foam_cell_m + 1)}
    if cfg.organ == "stomach":
        s = cfg.stomach
        # rings are spaced along the wall's meridian, which the end domes lengthen
        rings = (s.length_m + s.fundus_diameter_m[1]) / s.ring_spacing_m
        return {"tube": rings * (s.segments_around + 1)}
    from synth.organs.registry import organ_spec

    p = getattr(cfg, organ_spec(cfg.organ).section)
    return {"tube": p.length_m / p.ring_spacing_m * (p.segments_around + 1)}


def _camera_sizes(name: str) -> list[tuple[int, int, float]]:
    """(width, height, fps) of camera preset `name` and of its rig's back camera, if any (the
    preset files' required keys, read once; synth.resources.load_camera validates them)."""
    from synth.resources import camera_dir, load_yaml

    sizes = []
    while name:
        path = camera_dir() / f"{name}.yaml"
        data = load_yaml(path.read_text(), str(path))
        sizes.append((int(data["width"]), int(data["height"]), float(data["fps"])))
        name = (data.get("rig") or {}).get("back_camera") if len(sizes) == 1 else None
    return sizes


def estimate_memory(cfg: Any, workers: int = 1) -> dict[str, float]:
    """Estimated peak bytes of rendering `cfg` with `workers` processes, by part (see the
    module docstring): 'organ mesh', 'texture', 'polyps', 'trajectory', 'light control',
    'frame buffers' and 'scene copies'."""
    verts = organ_vertices(cfg)
    mesh = (verts.get("tube", 0.0) * TUBE_BUILD_BYTES_PER_VERTEX + verts.get("tissue", 0.0)
            * TISSUE_BUILD_BYTES_PER_VERTEX + verts.get("foam", 0.0) * FOAM_BYTES_PER_CELL)
    texels = cfg.texture.width_px * cfg.texture.height_px
    cameras = _camera_sizes(cfg.camera)  # (width, height, fps) of each stream
    steps = (cfg.frames - 1) / cameras[0][2] * cfg.trajectory.sim_rate_hz + 2
    trajectory = steps * SIM_BYTES_PER_STEP + cfg.frames * BYTES_PER_FRAME * len(cameras)
    output_px = sum(w * h for w, h, _ in cameras)
    probes = 0.0
    if cfg.light_control.enabled:
        ps = cfg.light_control.probe_scale
        probe_px = sum(math.ceil(w / ps) * math.ceil(h / ps) for w, h, _ in cameras)
        probes = cfg.frames * probe_px * 3 * PROBE_BYTES_PER_VALUE
    atlas_px = ATLAS_PIXELS_PER_OUTPUT_PIXEL * output_px * cfg.render.oversample ** 2
    buffers = atlas_px * ATLAS_BYTES_PER_PIXEL + output_px * OUTPUT_BYTES_PER_PIXEL
    n_verts = sum(verts.values())
    resident = n_verts * RESIDENT_BYTES_PER_VERTEX + texels * RESIDENT_BYTES_PER_TEXEL
    return {
        "organ mesh": mesh,
        "texture": texels * TEXTURE_BUILD_BYTES_PER_TEXEL,
        "polyps": cfg.polyps.count * POLYP_BYTES,
        "trajectory": trajectory,
        "light control": probes,
        "frame buffers": workers * buffers,
        "scene copies": max(workers - 1, 0) * resident,
    }


# What to change to bring each part down, for the message.
_REMEDY = {
    "organ mesh": "a coarser <section>.ring_spacing_m or fewer <section>.segments_around",
    "ex-vivo mesh": "a coarser ex_vivo.ring_spacing_m or ex_vivo.foam_cell_m, or fewer ex_vivo.segments_across "
                    "or ex_vivo.bowl_segments",
    "texture": "a smaller texture.width_px x texture.height_px",
    "polyps": "fewer polyps",
    "trajectory": "fewer frames or a lower trajectory.sim_rate_hz",
    "light control": "fewer frames or a larger light_control.probe_scale",
    "frame buffers": "a lower render.oversample or fewer --workers",
    "scene copies": "fewer --workers",
}


def check_memory(cfg: Any, budget_bytes: float | None = None, workers: int = 1) -> dict[str, float]:
    """Refuse (ConfigError, one line) a config whose `estimate_memory` exceeds `budget_bytes`
    (None: `default_memory_budget()`); returns the estimate."""
    budget = default_memory_budget() if budget_bytes is None else budget_bytes
    parts = estimate_memory(cfg, workers)
    total = sum(parts.values())
    if total > budget:
        big = max(parts, key=parts.__getitem__)
        if big == "organ mesh" and cfg.domain == "ex-vivo":
            remedy = _REMEDY["ex-vivo mesh"]
        else:
            remedy = _REMEDY[big].replace("<section>", cfg.organ.replace("-", "_"))
        raise ConfigError(f"this render needs an estimated {total / GB:.3g} GB of memory, more than the budget "
                          f"{budget / GB:.3g} GB (--max-memory; default {DEFAULT_MEMORY_FRACTION:.0%} of the "
                          f"physical memory): {big} {parts[big] / GB:.3g} GB; use {remedy}")
    return parts
