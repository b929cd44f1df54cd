"""The pieces of the render config's schema (synth.config_schema): the limits that protect the
machine, intervals (`Bounds`, `interval`), the entry of one key (`Key`: type, unit, bounds,
choices, description; `validate`), type coercion and the path checks of `out` and `name`.

Each entry (`Key`) gives the dotted key (`colon.length_m`), its type (int, float, bool, str,
str | None or a tuple of them), its unit (m, mm, deg, rad, px, s, Hz, mm/s, fraction, factor,
"" for a pure number), the allowed interval (closed `[a, b]`, open `(a, b)` or half open; for a
tuple, of every element, or one interval per element), `ordered` for a (low, high) range drawn
from (low <= high), the allowed choices of a string, the allowed length of a variable-length
list or a string, and a one-line description. Every number is bounded on both sides.
"""

from __future__ import annotations

import math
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


# where the lens and sensor effects run (synth.render.frames.device_chain)
EFFECTS_BACKENDS = ("auto", "gl", "numpy")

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


def _motion_models() -> Sequence[str]:
    from synth.motion.registry import MODEL_NAMES

    return MODEL_NAMES


def _frame_rate_modes() -> Sequence[str]:
    from synth.motion.frame_rate import MODES

    return MODES


def _frame_rate_rules() -> Sequence[str]:
    from synth.motion.frame_rate import RULES

    return RULES


def _cameras() -> Sequence[str]:
    from synth.resources import camera_names

    return camera_names()


def _effects_backends() -> Sequence[str]:
    return EFFECTS_BACKENDS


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


def _artefacts() -> Sequence[str]:
    """The artefact blocks of the config (synth.artefacts.apply.ArtefactsParams' fields)."""
    import dataclasses

    from synth.artefacts.apply import ArtefactsParams

    return tuple(f.name for f in dataclasses.fields(ArtefactsParams))


def _k(name: str, tp: Any, unit: str, bounds: str | tuple[str, ...] | None, description: str, **kw: Any) -> Key:
    if isinstance(bounds, tuple):
        parsed: Bounds | tuple[Bounds, ...] | None = tuple(interval(b) for b in bounds)
    else:
        parsed = interval(bounds) if bounds else None
    if isinstance(kw.get("length"), str):
        kw["length"] = interval(kw["length"])
    return Key(name, tp, unit, parsed, description, **kw)


