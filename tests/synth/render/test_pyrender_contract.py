"""synth/render/gl_passes.py overrides private pyrender methods: this fails loudly when an
upgrade of pyrender2 renames them, changes their signatures or the attributes they use.

pyrender's sources are read with `ast`, not imported: importing pyrender loads OpenGL, which
fixes PyOpenGL's platform for the whole test process before the renders choose theirs.
"""

from __future__ import annotations

import ast
import importlib.metadata
import importlib.util
from pathlib import Path

import pytest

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


def _class(module: str, name: str) -> tuple[ast.ClassDef, str]:
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        pytest.skip(f"{module} is not installed")
    source = Path(spec.origin).read_text()
    tree = ast.parse(source)
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name)
    return cls, ast.get_source_segment(source, cls) or ""


def _methods(cls: ast.ClassDef) -> dict[str, list[str]]:
    return {f.name: [a.arg for a in f.args.args] for f in cls.body if isinstance(f, ast.FunctionDef)}


def test_pyrender_version_is_in_the_pinned_range():
    version = tuple(int(x) for x in importlib.metadata.version("pyrender2").split(".")[:2])
    assert (0, 2) <= version < (0, 3)


@pytest.mark.parametrize(("name", "params"), sorted(OVERRIDDEN.items()))
def test_overridden_methods_keep_their_signatures(name, params):
    cls, _ = _class("pyrender.renderer", "Renderer")
    assert _methods(cls).get(name) == params


def test_called_methods_and_attributes_still_exist():
    cls, source = _class("pyrender.renderer", "Renderer")
    methods = _methods(cls)
    for name in CALLED:
        assert name in methods, name
    for attr in ATTRIBUTES:
        assert f"self.{attr}" in source, attr
    off, off_source = _class("pyrender.offscreen", "OffscreenRenderer")
    assert _methods(off).get("_create") == ["self"]
    assert "self._renderer" in off_source and "self._platform" in off_source

