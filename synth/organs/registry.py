"""The organ registry: every organ synth can render, by its config name (`organ: ...`).

One `OrganSpec` per organ holds what used to be chosen by organ name in several places:
its config section and parameter dataclass, its in-vivo mesh builder, its texture family,
its suggested trajectory overrides, and how the ex-vivo bench scaffold lays it out
(`BenchSpec`). Adding an organ: its module (params dataclass + builder) and one entry in
`ORGAN_SPECS` (plus its section field in `synth.config.RenderConfig`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from synth.errors import ConfigError
from synth.organs.colon import ColonParams, build_colon
from synth.organs.geometry import OrganGeometry
from synth.organs.small_intestine import TRAJECTORY_OVERRIDES as SMALL_INTESTINE_TRAJECTORY
from synth.organs.small_intestine import SmallIntestineParams, build_small_intestine
from synth.organs.stomach import TRAJECTORY_OVERRIDES as STOMACH_TRAJECTORY
from synth.organs.stomach import StomachParams, build_stomach


@dataclass(frozen=True)
class BenchSpec:
    """How the ex-vivo scaffold (synth.organs.scaffold) presents the organ.

    auto_shapes: the shapes `ex_vivo.shape: auto` picks from (one: no random draw; two: one
    draw, each with probability 1/2). channel_radius: the ScaffoldParams field holding the
    (low, high) channel radius R in metres for the L and Z shapes. relief: "folds"
    (transverse folds, wrinkles, bumps) or "rugae" (gastric rugae, fainter wrinkles, bumps).
    folds: the ScaffoldParams prefix of the fold fields (<folds>_fold_spacing_m, ...).
    """

    auto_shapes: tuple[str, ...]
    channel_radius: str
    relief: str
    folds: str = ""


@dataclass(frozen=True)
class OrganSpec:
    """One organ: config name, section and parameters, builder, texture family, bench layout.

    build(params, rng) -> OrganGeometry builds the closed in-vivo lumen (metres) from an
    instance of `params_type`; trajectory_overrides: suggested TrajectoryParams values.
    """

    name: str
    section: str
    params_type: type
    build: Callable[[Any, np.random.Generator], OrganGeometry]
    texture_family: str
    bench: BenchSpec
    trajectory_overrides: Mapping[str, float] = field(default_factory=dict)


ORGAN_SPECS: Mapping[str, OrganSpec] = MappingProxyType({
    "colon": OrganSpec(
        "colon", "colon", ColonParams, build_colon, "colon",
        BenchSpec(("L", "Z"), "colon_radius_m", "folds", "colon")),
    "small-intestine": OrganSpec(
        "small-intestine", "small_intestine", SmallIntestineParams, build_small_intestine, "small-intestine",
        BenchSpec(("L", "Z"), "small_intestine_radius_m", "folds", "small_intestine"),
        SMALL_INTESTINE_TRAJECTORY),
    "stomach": OrganSpec(
        "stomach", "stomach", StomachParams, build_stomach, "stomach",
        BenchSpec(("O",), "colon_radius_m", "rugae"), STOMACH_TRAJECTORY),
})
ORGANS: tuple[str, ...] = tuple(ORGAN_SPECS)


def organ_spec(name: str) -> OrganSpec:
    """The registry entry of organ `name`; ConfigError naming the allowed organs otherwise."""
    try:
        return ORGAN_SPECS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"unknown organ {name!r}; allowed: {', '.join(ORGANS)}") from None


def organ_params(name: str, source: Any) -> Any:
    """The parameters of organ `name` from `source`: an instance of its params type as it
    is, or anything with the organ's section as an attribute (a RenderConfig)."""
    spec = organ_spec(name)
    if isinstance(source, spec.params_type):
        return source
    params = getattr(source, spec.section, None)
    if not isinstance(params, spec.params_type):
        raise ConfigError(f"organ {name!r} needs {spec.params_type.__name__} (config section {spec.section!r}), "
                          f"got {type(source).__name__}")
    return params


def build_organ(name: str, source: Any, rng: np.random.Generator) -> OrganGeometry:
    """Build the in-vivo organ `name` from its params or a RenderConfig (`organ_params`) with
    the generator `rng` (deterministic for a given seed)."""
    return organ_spec(name).build(organ_params(name, source), rng)
