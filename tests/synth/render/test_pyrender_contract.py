"""synth/render/gl_passes.py overrides private pyrender methods: this fails loudly when an
upgrade of pyrender2 renames them, changes their signatures or the attributes they use."""

from __future__ import annotations

import importlib.metadata
import inspect

import pytest

pyrender = pytest.importorskip("pyrender")
from pyrender.renderer import Renderer  # noqa: E402

OVERRIDDEN = {
    "_compute_max_n_lights": ["self", "flags"],
    "_update_context": ["self", "scene", "flags"],
    "_bind_lighting": ["self", "scene", "program", "node", "flags"],
    "_configure_main_framebuffer": ["self"],
    "_sorted_mesh_nodes": ["self", "scene"],
    "_bind_and_draw_primitive": ["self", "primitive", "pose", "program", "flags"],
    "_read_main_framebuffer": ["self", "scene", "flags"],
}
CALLED = ("_get_camera_matrices", "_delete_main_framebuffer")
ATTRIBUTES = ("_main_fb", "_main_cb", "_main_db", "_main_fb_ms", "_main_cb_ms", "_main_db_ms", "_main_fb_dims",
              "_mesh_textures", "_program_cache")


def test_pyrender_version_is_in_the_pinned_range():
    version = tuple(int(x) for x in importlib.metadata.version("pyrender2").split(".")[:2])
    assert (0, 2) <= version < (0, 3)


@pytest.mark.parametrize(("name", "params"), sorted(OVERRIDDEN.items()))
def test_overridden_methods_keep_their_signatures(name, params):
    assert list(inspect.signature(getattr(Renderer, name)).parameters) == params


def test_called_methods_and_attributes_still_exist():
    source = inspect.getsource(Renderer)
    for name in CALLED:
        assert callable(getattr(Renderer, name, None)), name
    for attr in ATTRIBUTES:
        assert f"self.{attr}" in source, attr
    assert list(inspect.signature(pyrender.OffscreenRenderer._create).parameters) == ["self"]
    off = inspect.getsource(pyrender.OffscreenRenderer)
    assert "self._renderer" in off and "self._platform" in off
