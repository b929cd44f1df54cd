"""The organ registry: exactly the organs the config allows, each complete and buildable."""

import dataclasses
import typing

import numpy as np
import pytest

from synth import config
from synth.config import ORGANS, RenderConfig
from synth.errors import ConfigError
from synth.organs.geometry import OrganGeometry
from synth.organs.registry import ORGAN_SPECS, build_organ, organ_params, organ_spec
from synth.organs.scaffold import SHAPES, ScaffoldParams, resolve_shape
from synth.organs.scaffold.relief import RELIEF_KINDS
from synth.texture.families import FAMILIES


def test_registry_lists_exactly_the_configurable_organs():
    assert tuple(ORGAN_SPECS) == ORGANS == tuple(config._CHOICES["organ"]())
    assert config.ORGAN_SECTIONS == {name: spec.section for name, spec in ORGAN_SPECS.items()}
    assert all(spec.name == name for name, spec in ORGAN_SPECS.items())


@pytest.mark.parametrize("name", ORGANS)
def test_entry_is_complete(name):
    spec = organ_spec(name)
    hints = typing.get_type_hints(RenderConfig)
    assert hints[spec.section] is spec.params_type  # the organ's config section
    assert isinstance(getattr(RenderConfig(), spec.section), spec.params_type)
    assert spec.texture_family in FAMILIES
    scaffold_fields = {f.name for f in dataclasses.fields(ScaffoldParams)}
    bench = spec.bench
    assert bench.relief in RELIEF_KINDS and bench.channel_radius in scaffold_fields
    assert bench.auto_shapes and set(bench.auto_shapes) <= set(SHAPES) - {"auto"} and len(bench.auto_shapes) <= 2
    if bench.relief == "folds":
        assert {f"{bench.folds}_fold_{k}" for k in ("spacing_m", "height_m", "width_m", "span")} <= scaffold_fields
    assert resolve_shape(name, "auto", np.random.default_rng(0)) in bench.auto_shapes
    assert set(spec.trajectory_overrides) <= {f.name for f in dataclasses.fields(RenderConfig().trajectory)}


@pytest.mark.parametrize("name", ORGANS)
def test_each_organ_builds_through_the_registry(name):
    spec = organ_spec(name)
    cfg = RenderConfig(organ=name)
    organ = build_organ(name, cfg, np.random.default_rng(5))
    assert isinstance(organ, OrganGeometry)
    n_rings = len(organ.mesh.centerline.s)
    assert organ.radius.shape[0] == n_rings and organ.clear_radius.shape == (n_rings,)
    assert np.all(organ.clear_radius >= 0) and organ.clear_radius.max() > 0.003  # 0 at the closed ends
    assert np.all(organ.radius > 0) and organ.radius.shape[1] >= 8
    # the same as the builder itself, from the params as well as from the config
    direct = spec.build(getattr(cfg, spec.section), np.random.default_rng(5))
    np.testing.assert_array_equal(direct.mesh.vertices, organ.mesh.vertices)
    again = build_organ(name, organ_params(name, cfg), np.random.default_rng(5))
    np.testing.assert_array_equal(again.radius, organ.radius)


def test_errors_name_the_allowed_organs():
    with pytest.raises(ConfigError, match=r"unknown organ 'liver'; allowed: colon, small-intestine, stomach"):
        organ_spec("liver")
    with pytest.raises(ConfigError, match=r"unknown organ 'liver'; allowed: colon, small-intestine, stomach"):
        build_organ("liver", RenderConfig(), np.random.default_rng(0))
    with pytest.raises(ConfigError, match="needs ColonParams"):
        organ_params("colon", object())
