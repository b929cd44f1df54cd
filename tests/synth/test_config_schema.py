"""The render config's schema (synth.config_schema): one entry for every leaf key, every
numeric bound enforced at load_config, the relations between keys, the memory estimate, the
shipped defaults and presets inside the bounds, and hostile CLI input refused in one line
before anything is written. No rendering: each check stops at the config (or the scene
check's cheap parts)."""

from __future__ import annotations

import copy
import dataclasses
import math
import typing
from pathlib import Path

import pytest
import yaml

import synth.config as config_module
import synth.resources as resources
from synth.cli import main
from synth.config import DOMAINS, ORGANS, ConfigError, RenderConfig, load_config, parse_assignment
from synth.config_checks import (
    DEFAULT_MEMORY_FRACTION,
    check_memory,
    default_memory_budget,
    estimate_memory,
    physical_memory_bytes,
)
from synth.config_schema import SCHEMA, Bounds, interval
from synth.effects.params import REALISTIC
from synth.resources import camera_names, camera_render_defaults, default_scenes_path

REPO = Path(__file__).resolve().parents[2]
NO_MEMORY_CHECK = {"max_memory_bytes": math.inf}


_YAML_CACHE: dict = {}


@pytest.fixture(autouse=True)
def cached_yaml(monkeypatch):
    """The same YAML text parses to the same data: parse scenes.yaml and the camera presets
    once (a deep copy each time), so that the ~1500 load_config calls here take seconds."""
    cache = _YAML_CACHE
    real = resources.load_yaml

    def load_yaml(text: str, where: str):
        if (text, where) not in cache:
            try:
                cache[(text, where)] = ("ok", real(text, where))
            except ConfigError as exc:
                cache[(text, where)] = ("error", exc)
        kind, value = cache[(text, where)]
        if kind == "error":
            raise value
        return copy.deepcopy(value)

    monkeypatch.setattr(resources, "load_yaml", load_yaml)
    monkeypatch.setattr(config_module, "load_yaml", load_yaml)


def leaf_keys(cls: type = RenderConfig, prefix: str = "") -> dict[str, typing.Any]:
    """Every leaf key of the config dataclasses (dotted) and its type hint."""
    out = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            out |= leaf_keys(tp, f"{prefix}{f.name}.")
        else:
            out[prefix + f.name] = tp
    return out


def nest(dotted: str, value) -> dict:
    out: dict = {}
    node = out
    parts = dotted.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return out


def merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def get(cfg, dotted: str):
    for part in dotted.split("."):
        cfg = getattr(cfg, part)
    return cfg


# ---------------------------------------------------------------------------------------------
# Coverage


def test_every_leaf_key_has_exactly_one_schema_entry():
    keys = leaf_keys()
    assert len(keys) >= 230
    missing = sorted(set(keys) - set(SCHEMA))
    stale = sorted(set(SCHEMA) - set(keys))
    assert not missing, f"keys without a schema entry (add them to synth/config_schema.py): {missing}"
    assert not stale, f"schema entries naming no key of RenderConfig: {stale}"
    for name, tp in keys.items():
        assert SCHEMA[name].type == tp, f"{name}: schema type {SCHEMA[name].type} != dataclass type {tp}"


@pytest.mark.parametrize("name", sorted(SCHEMA))
def test_every_entry_is_complete_and_bounded(name):
    key = SCHEMA[name]
    assert key.description and "\n" not in key.description, name
    tp = key.type
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp in (int, float) or (origin is tuple and args[0] in (int, float)):
        bounds = key.bounds if isinstance(key.bounds, tuple) else (key.bounds,)
        assert all(isinstance(b, Bounds) and math.isfinite(b.lo) and math.isfinite(b.hi) for b in bounds), name
        if origin is tuple and args[-1] is not Ellipsis and isinstance(key.bounds, tuple):
            assert len(key.bounds) == len(args), name
    elif tp is bool:
        assert key.bounds is None and key.choices is None, name
    else:  # strings: choices, or a special check (out, name)
        assert key.choices is not None or key.check is not None, name
    if origin is tuple and args[-1] is Ellipsis:
        assert key.length is not None, f"{name}: a variable-length list needs a length bound"
    if key.ordered:
        assert origin is tuple and len(args) == 2, name
    assert key.allowed()


def test_interval_notation():
    assert interval("[0, 1)") == Bounds(0.0, 1.0, False, True)
    assert str(interval("(0, 90]")) == "(0, 90]" and str(interval("[1e-06, 0.0001]")) == "[1e-06, 0.0001]"
    assert 0.0 in interval("[0, 1)") and 1.0 not in interval("[0, 1)") and 0.0 not in interval("(0, 1]")
    with pytest.raises(ValueError):
        interval("[1, 0]")


# ---------------------------------------------------------------------------------------------
# Every numeric bound at load_config


# What a bound needs from the other keys (the relations): overrides applied with it.
CONTEXT: dict[str, dict] = {
    "colon.length_m": {"colon": {"min_bend_radius_m": 0.01}},  # min_bend <= 0.05 x length
    "colon.min_bend_radius_m": {"colon": {"length_m": 2.5}},
    "small_intestine.box_m": {"small_intestine": {"diameter_m": [0.01, 0.015], "min_bend_radius_m": 0.005,
                                                  "min_separation_m": 0.03}},
    "small_intestine.min_bend_radius_m": {"small_intestine": {"box_m": [0.3, 0.3, 0.3]}},
    "small_intestine.min_separation_m": {"small_intestine": {"diameter_m": [0.01, 0.015],
                                                               "box_m": [0.3, 0.3, 0.3]}},
    "small_intestine.diameter_m": {"small_intestine": {"min_separation_m": 0.1, "box_m": [0.3, 0.3, 0.3]}},
    "small_intestine.length_m": {"small_intestine": {"box_m": [0.3, 0.3, 0.3]}},
    "ex_vivo.overlap_m": {"ex_vivo": {"foam_cell_m": 0.0002}},  # overlap_m[0] >= 3 x foam_cell_m
    "ex_vivo.foam_cell_m": {"ex_vivo": {"overlap_m": [0.05, 0.05]}},
    "output.depth_png_unit_m": {"render": {"zfar_m": 0.05}},  # 65535 units reach zfar
    "render.znear_m": {"render": {"zfar_m": 0.06}},
    "render.zfar_m": {"render": {"znear_m": 0.00001}},
    "texture.height_px": {"texture": {"width_px": 16}},  # width x height <= 4096 x 4096
    "texture.width_px": {"texture": {"height_px": 16}},
    # droplets of radius_mm pack at most 44 per cm^2 x (0.4 / radius_mm)^2 (synth.texture.sparkle)
    "sparkle.density_per_cm2": {"sparkle": {"radius_mm": 0.02}},
    "sparkle.radius_mm": {"sparkle": {"density_per_cm2": 0.001}},
}
DEFAULTS = load_config(None, [], **NO_MEMORY_CHECK)


def _step(b: Bounds, tp: type) -> float:
    return 1 if tp is int else max(abs(b.hi - b.lo), 1e-300) * 1e-6


def bound_cases(name: str) -> list[tuple[object, bool]]:
    """(value, accepted) at each bound of key `name`: at the bound (accepted when closed), just
    inside (accepted) and just outside (refused); a tuple key varies one element at a time
    (an ordered pair keeps low <= high), a variable-length list holds the one value."""
    key = SCHEMA[name]
    tp, origin, args = key.type, typing.get_origin(key.type), typing.get_args(key.type)
    cases = []
    n = 1 if origin is not tuple else (1 if args[-1] is Ellipsis else len(args))
    for i in range(n):
        b = key.element_bounds(i)
        scalar = args[0] if origin is tuple else tp
        step = _step(b, scalar)
        values = [(b.lo, not b.lo_open), (b.lo + step, True), (b.lo - step, False),
                  (b.hi, not b.hi_open), (b.hi - step, True), (b.hi + step, False)]
        for v, ok in values:
            v = int(v) if scalar is int else float(v)
            if origin is not tuple:
                cases.append((v, ok))
            elif args[-1] is Ellipsis:
                cases.append(([v], ok))
            else:
                item = list(get(DEFAULTS, name))
                item[i] = v
                if key.ordered:  # keep the pair ordered, so that only the bound is tested
                    item = [min(item[0], v), v] if i == 1 else [v, max(item[1], v)]
                cases.append((item, ok))
    return cases


NUMERIC = sorted(k for k, key in SCHEMA.items() if key.bounds is not None)


@pytest.mark.parametrize("name", NUMERIC)
def test_numeric_bounds_at_load_config(name):
    key = SCHEMA[name]
    context = CONTEXT.get(name, {})
    for value, ok in bound_cases(name):
        override = merge(context, nest(name, value))
        if ok:
            cfg = load_config(None, [override], **NO_MEMORY_CHECK)
            got = get(cfg, name)
            assert (list(got) if isinstance(got, tuple) else got) == value, (name, value)
        else:
            with pytest.raises(ConfigError) as info:
                load_config(None, [override], **NO_MEMORY_CHECK)
            message = str(info.value)
            assert "\n" not in message and name in message, (name, value, message)
            assert "must be in " in message, message  # names the range with its unit, and the value
            shown = [str(key.element_bounds(i)) for i in range(len(value) if isinstance(value, list) else 1)]
            assert any(s in message for s in shown), message
            if key.unit in ("m", "mm", "deg", "px", "s", "Hz"):
                assert f"] {key.unit}," in message or f") {key.unit}," in message, message


@pytest.mark.parametrize("name", NUMERIC)
def test_wrong_type_is_refused_not_coerced(name):
    key = SCHEMA[name]
    wrong = ["3", True, {"a": 1}] if typing.get_origin(key.type) is not tuple else ["3", 3, [True]]
    for value in wrong:
        with pytest.raises(ConfigError) as info:
            load_config(None, [nest(name, value)], **NO_MEMORY_CHECK)
        message = str(info.value)
        assert "\n" not in message and name in message and "must be" in message, message


def test_frames_as_a_string_is_a_wrong_type():
    with pytest.raises(ConfigError, match=r"^'frames' must be an integer, got '3'$"):
        load_config(None, [{"frames": "3"}], **NO_MEMORY_CHECK)
    with pytest.raises(ConfigError, match=r"^'colon.length_m' must be in \[0.2, 2.5\] m, got 1000000.0$"):
        load_config(None, [parse_assignment("colon.length_m=1e6")], **NO_MEMORY_CHECK)


@pytest.mark.parametrize("name", sorted(k for k, key in SCHEMA.items() if key.ordered))
def test_reversed_pairs_are_refused(name):
    low, high = get(DEFAULTS, name)
    if low == high:
        low, high = low, low + SCHEMA[name].element_bounds(1).hi * 1e-3
    with pytest.raises(ConfigError, match=r"must be \[low, high\] with low <= high") as info:
        load_config(None, [merge(CONTEXT.get(name, {}), nest(name, [high, low]))], **NO_MEMORY_CHECK)
    assert name in str(info.value)


@pytest.mark.parametrize("name", sorted(k for k, key in SCHEMA.items() if key.choices is not None))
def test_choices(name):
    key = SCHEMA[name]
    allowed = list(key.choices())
    is_list = typing.get_origin(key.type) is tuple
    for choice in allowed:
        cfg = load_config(None, [nest(name, [choice] if is_list else choice)], **NO_MEMORY_CHECK)
        assert get(cfg, name) == ((choice,) if is_list else choice)
    with pytest.raises(ConfigError, match=f"unknown {name} 'nosuch'; allowed: {', '.join(allowed)}"):
        load_config(None, [nest(name, ["nosuch"] if is_list else "nosuch")], **NO_MEMORY_CHECK)


def test_list_lengths():
    with pytest.raises(ConfigError, match=r"'effects.vignetting.profile' must hold 0-8 items, got 9"):
        load_config(None, [parse_assignment("effects.vignetting.profile=[0, 0, 0, 0, 0, 0, 0, 0, 0]")])
    with pytest.raises(ConfigError, match=r"'randomize.led_counts' must hold 0-16 items, got 17"):
        load_config(None, [parse_assignment(f"randomize.led_counts={[4] * 17}")])


# ---------------------------------------------------------------------------------------------
# Relations


@pytest.mark.parametrize("sets, needle", [
    (["render.znear_m=0.05", "render.zfar_m=0.05"], "'render.znear_m' must be smaller than 'render.zfar_m'"),
    (["texture.width_px=8192", "texture.height_px=4096"], "at most 16777216 pixels"),
    (["output.depth_png_unit_m=4e-6"], "'output.depth_png_unit_m' 4e-06 m lets the 16-bit depth PNG reach only"),
    (["domain=ex-vivo", "ex_vivo.block_m=[1, 1, 0.17]"], "the ex-vivo block's diagonal); use at least 2.158e-05"),
    (["colon.length_m=1.0", "colon.min_bend_radius_m=0.051"], "'colon.min_bend_radius_m' 0.051 m cannot be reached"),
    (["small_intestine.min_separation_m=0.04"], "'small_intestine.min_separation_m' 0.04 m must exceed"),
    (["small_intestine.min_separation_m=0.05", "small_intestine.box_m=[0.08, 0.16, 0.22]"],
     "'small_intestine.box_m' [0.08, 0.16, 0.22] m is too small for the tube"),
    (["small_intestine.box_m=[0.1, 0.1, 0.1]", "small_intestine.length_m=3"], "cannot hold a 3 m segment"),
    (["ex_vivo.foam_cell_m=0.002"], "'ex_vivo.overlap_m' [low, high] must have low at least 3 x"),
    (["small_intestine.diameter_m=[0.01, 0.015]", "small_intestine.min_separation_m=0.15"],
     "'small_intestine.min_separation_m' 0.15 m does not fit 'small_intestine.box_m'"),
])
def test_relations_are_one_line(sets, needle):
    with pytest.raises(ConfigError) as info:
        load_config(None, [parse_assignment(s) for s in sets], **NO_MEMORY_CHECK)
    assert needle in str(info.value) and "\n" not in str(info.value), str(info.value)


@pytest.mark.parametrize("sets", [
    ["output.depth_png_unit_m=4.58e-6"],  # 0.3 m, the deepest view in a colon
    ["output.depth_png_unit_m=1e-6", "render.zfar_m=0.065"],  # the PNG only needs to reach zfar
    ["organ=stomach", "stomach.length_m=0.6"],  # 0.6 m < 0.655 m
    ["colon.length_m=1.0", "colon.min_bend_radius_m=0.05"],
    ["small_intestine.min_separation_m=0.06", "small_intestine.box_m=[0.09, 0.16, 0.22]"],  # 0.04 + 2 x 0.025
    ["small_intestine.box_m=[0.0933334, 0.16, 0.22]"],  # 0.07 / 0.75
    ["small_intestine.box_m=[0.12, 0.12, 0.12]", "small_intestine.length_m=1.75"],  # measured to build
    ["ex_vivo.foam_cell_m=0.0016666"],
])
def test_relations_accept_their_edges(sets):
    load_config(None, [parse_assignment(s) for s in sets], **NO_MEMORY_CHECK)


# ---------------------------------------------------------------------------------------------
# Shipped defaults and presets


def test_shipped_defaults_are_inside_the_bounds():
    data = yaml.safe_load(default_scenes_path().read_text())
    blocks = {"": {k: v for k, v in data.items() if k not in ("organ_defaults", "domain_defaults")}}
    blocks |= {f"organ_defaults.{k}": v for k, v in data["organ_defaults"].items()}
    blocks |= {f"domain_defaults.{k}": v for k, v in data["domain_defaults"].items()}
    blocks |= {f"camera {c}": camera_render_defaults(c) for c in camera_names()}
    blocks |= {"effects REALISTIC": {"effects": REALISTIC}}

    def walk(node, prefix=""):
        for k, v in node.items():
            yield from walk(v, f"{prefix}{k}.") if isinstance(v, dict) else [(prefix + k, v)]

    for where, block in blocks.items():
        for name, value in walk(block):
            try:
                SCHEMA[name].validate(value)
            except ConfigError as exc:
                pytest.fail(f"{where}: {exc}")
    assert len(blocks) > 5


@pytest.mark.parametrize("organ", ORGANS)
@pytest.mark.parametrize("domain", DOMAINS)
def test_every_organ_domain_and_camera_preset_loads(organ, domain):
    for camera in camera_names():  # each preset's render_defaults merged in
        cfg = load_config(None, [{"organ": organ, "domain": domain, "camera": camera}])
        assert cfg.camera == camera
    for effects in (REALISTIC, {k: {"enabled": False} for k in REALISTIC}):  # --effects realistic / none
        load_config(None, [{"organ": organ, "domain": domain, "effects": effects}])


def test_experiment_files_load():
    """Every sequence of the shipped experiment files (their organ, domain, camera, seed,
    frames and `set` overrides) is inside the bounds."""
    specs = []

    def walk(node):
        if isinstance(node, dict):
            if "set" in node or {"organ", "camera", "frames"} & set(node):
                specs.append(node)
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    for path in sorted((REPO / "experiments").glob("*.yaml")):
        walk(resources.load_yaml(path.read_text(), str(path)))  # YAML 1.2 numbers, as learn reads them
    seqs = [s for s in specs if isinstance(s.get("set", {}), dict) and set(s) <= {"organ", "domain", "camera", "seed",
                                                                                   "frames", "set"}]
    assert len(seqs) > 20
    for seq in seqs:
        overrides = [nest(k, v) for k, v in (seq.get("set") or {}).items()]
        overrides.append({k: v for k, v in seq.items() if k != "set"})
        load_config(None, overrides)


# ---------------------------------------------------------------------------------------------
# Memory estimate


def test_default_budget_is_half_the_physical_memory(monkeypatch):
    phys = physical_memory_bytes()
    if phys is not None:
        assert default_memory_budget() == int(phys * DEFAULT_MEMORY_FRACTION)
    monkeypatch.setattr("os.sysconf", lambda name: -1)
    assert physical_memory_bytes() is None and default_memory_budget() > 0


def test_estimate_follows_the_mesh_texture_and_frames():
    base = estimate_memory(DEFAULTS)
    finer = estimate_memory(load_config(None, [parse_assignment("colon.segments_around=192")], **NO_MEMORY_CHECK))
    assert finer["organ mesh"] == pytest.approx(base["organ mesh"] * 193 / 97)
    assert base["organ mesh"] == pytest.approx(1.5 / 0.0012 * 97 * 1000)  # vertices x ~1 kB
    big = estimate_memory(load_config(None, [parse_assignment("texture.width_px=4096")], **NO_MEMORY_CHECK))
    assert big["texture"] == 2 * base["texture"]
    long = estimate_memory(load_config(None, [{"frames": 3000}], **NO_MEMORY_CHECK))
    assert long["light control"] == pytest.approx(base["light control"] * 10)
    assert estimate_memory(DEFAULTS, workers=4)["scene copies"] > 0 == base["scene copies"]
    for organ in ORGANS:
        for domain in DOMAINS:
            parts = estimate_memory(load_config(None, [{"organ": organ, "domain": domain}], **NO_MEMORY_CHECK))
            assert 0.05e9 < sum(parts.values()) < 2e9, (organ, domain, parts)


def test_estimate_bounds_the_measured_peak():
    """The per-vertex and per-texel costs, measured: the estimate is at least the builders' peak
    (tracemalloc) and not far above it, for a small colon and texture."""
    import tracemalloc

    import numpy as np

    from synth.organs.colon import build_colon
    from synth.texture.mucosa import make_mucosa

    cfg = load_config(None, [parse_assignment(s) for s in ("colon.ring_spacing_m=0.004", "colon.segments_around=48",
                                                            "texture.height_px=128", "texture.width_px=256")],
                      **NO_MEMORY_CHECK)
    parts = estimate_memory(cfg)
    for what, build in (("organ mesh", lambda: build_colon(cfg.colon, np.random.default_rng(0))),
                        ("texture", lambda: make_mucosa(cfg.texture, np.random.default_rng(0)))):
        tracemalloc.start()
        build()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak <= parts[what] <= 2.5 * peak, (what, peak, parts[what])


def test_memory_budget_refuses_in_one_line():
    cfg = load_config(None, [parse_assignment("colon.segments_around=2048")], **NO_MEMORY_CHECK)
    with pytest.raises(ConfigError) as info:
        check_memory(cfg, 1e9)
    message = str(info.value)
    assert "\n" not in message and "more than the budget 1 GB" in message and "organ mesh 2.56 GB" in message
    assert "colon.ring_spacing_m" in message, message
    assert check_memory(cfg, 5e9)["organ mesh"] > 2e9
    with pytest.raises(ConfigError, match="organ mesh"):
        load_config(None, [parse_assignment("colon.segments_around=2048")], max_memory_bytes=1e9)
    with pytest.raises(ConfigError, match="ex_vivo.ring_spacing_m"):
        load_config(None, [{"domain": "ex-vivo"}, parse_assignment("ex_vivo.segments_across=2048")],
                    max_memory_bytes=1e9)
    with pytest.raises(ConfigError, match=r"light control .* GB; use fewer frames or a larger light_control"):
        load_config(None, [{"frames": 100000}, parse_assignment("light_control.probe_scale=1")],
                    max_memory_bytes=50e9)


# ---------------------------------------------------------------------------------------------
# The CLI: hostile input refused in one line, nothing written


def refused(tmp_path: Path, capsys, args: list[str], *needles: str) -> str:
    out = tmp_path / "out"
    code = main(["render", "--out", str(out), "--no-progress", *args])
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2, err
    assert len(captured.err.splitlines()) == 1 and err.startswith("synth: error: "), captured.err
    for needle in needles:
        assert needle in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written: not even the sequence folder
    return err


@pytest.mark.parametrize("args, needle", [
    (["--set", "colon.length_m=1e6"], "'colon.length_m' must be in [0.2, 2.5] m, got 1000000.0"),
    (["--set", "colon.ring_spacing_m=1e-9"], "'colon.ring_spacing_m' must be in [0.0001, 0.02] m, got 1e-09"),
    (["--polyps", "100000"], "'polyps.count' must be in [0, 1000], got 100000"),
    (["--set", "colon.segments_around=1000000"], "'colon.segments_around' must be in [8, 2048], got 1000000"),
    (["--set", "colon.diameter_m=[0.06, 0.04]"], "'colon.diameter_m' must be [low, high] with low <= high"),
    (["--set", "randomize.vessel_density_scale=[2, 1]"], "'randomize.vessel_density_scale' must be [low, high]"),
    (["--set", "randomize.led_counts=[0]"], "'randomize.led_counts[0]' must be in [1, 16], got 0"),
    (["--set", "stomach.rugae_count=-1"], "'stomach.rugae_count' must be in [0, 100], got -1"),
    (["--set", "lighting.cone_half_angle_deg=720"], "'lighting.cone_half_angle_deg' must be in (0, 90] deg"),
    (["--set", "randomize.texture_families=[nosuch]"], "unknown randomize.texture_families 'nosuch'; allowed:"),
    (["--organ", "small-intestine", "--set", "small_intestine.box_m=[0.01, 0.01, 0.01]"],
     "'small_intestine.box_m[0]' must be in [0.05, 1] m, got 0.01"),
    (["--organ", "small-intestine", "--set", "small_intestine.box_m=[0.06, 0.06, 0.06]"],
     "'small_intestine.min_separation_m' 0.07 m does not fit 'small_intestine.box_m' [0.06, 0.06, 0.06] m"),
    (["--set", "effects.vignetting.profile=[1e308, 1e308]"], "'effects.vignetting.profile[0]' must be in [-10, 10]"),
    (["--set", "lighting.intensity=0"], "'lighting.intensity' must be in (0, 100], got 0.0"),
    (["--set", "lighting.intensity=-2"], "'lighting.intensity' must be in (0, 100], got -2.0"),
    (["--set", "output.depth_png_unit_m=1"], "'output.depth_png_unit_m' must be in [1e-06, 0.0001] m, got 1.0"),
    (["--set", "texture.base_color=[1.2, 0.5, 0.4]"], "'texture.base_color[0]' must be in [0, 1], got 1.2"),
    (["--set", "lighting.color=[1, 1, -0.1]"], "'lighting.color[2]' must be in [0, 1], got -0.1"),
    (["--set", "randomize.intrinsics_jitter=5"], "'randomize.intrinsics_jitter' must be in [0, 0.2], got 5.0"),
    (["--set", "frames='3'"], "'frames' must be an integer, got '3'"),
    (["--set", "colon.length_m=0.5"], "'colon.min_bend_radius_m' 0.05 m cannot be reached by a 0.5 m colon"),
    (["--max-memory", "0.05"], "more than the budget 0.05 GB (--max-memory"),
    (["--max-memory", "8", "--workers", "1", "--set", "colon.segments_around=2048",
      "--set", "colon.ring_spacing_m=0.0003"], "organ mesh 10.2 GB; use a coarser colon.ring_spacing_m"),
    (["--max-memory", "0"], "--max-memory must be a positive number of gigabytes, got 0"),
    (["--max-memory", "inf"], "--max-memory must be a positive number of gigabytes, got inf"),
])
def test_hostile_render_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, needle):
    refused(tmp_path, capsys, args, needle)


def test_help_config_lists_every_key(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--help-config"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line for line in out.splitlines() if line.strip()}
    for name, key in SCHEMA.items():
        assert name in rows, name
        assert key.allowed() in rows[name] and key.description in rows[name], rows[name]
    assert "1.5  " in rows["colon.length_m"] and "[0.2, 2.5]" in rows["colon.length_m"]
    assert " m " in rows["colon.length_m"]
    assert "0.3  " in rows["texture.translucency"]  # the shipped scenes.yaml's value, not the dataclass's 0.0


def test_render_help_points_to_help_config(capsys):
    with pytest.raises(SystemExit):
        main(["render", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "synth render --help-config" in text and "--max-memory GB" in text
