"""Every output byte of the golden renders (each organ, ex-vivo, a randomized fisheye rig, every
optional stream) equals the digests recorded in tests/data/golden_hashes.json.

The pixels depend on the GL implementation, so the digests hold for the renderer they were
recorded with (Mesa llvmpipe here); on another the test is skipped and says why. Record again
with `python scripts/golden_hashes.py --write tests/data/golden_hashes.json` only for a change
that is meant to change the output, and say so in the commit.
"""

from __future__ import annotations

import importlib.util
import json

import pytest

from tests.paths import REPO

pytestmark = [pytest.mark.gl, pytest.mark.slow]

ROOT = REPO
spec = importlib.util.spec_from_file_location("golden_hashes", ROOT / "scripts" / "golden_hashes.py")
golden = importlib.util.module_from_spec(spec)
spec.loader.exec_module(golden)
RECORDED = json.loads((ROOT / "tests" / "data" / "golden_hashes.json").read_text())


@pytest.fixture(scope="module")
def gl_renderer(tmp_path_factory) -> dict:
    digests = golden.render_case("stomach", tmp_path_factory.mktemp("golden_gl"))
    assert digests
    meta = next(tmp_path_factory.getbasetemp().glob("golden_gl*/stomach/*/meta.json"))
    return json.loads(meta.read_text())["render"]["gl"]


@pytest.mark.parametrize("case", sorted(golden.CASES))
def test_golden_render_is_byte_identical(case, gl_renderer, tmp_path):
    if gl_renderer != RECORDED["gl"]:
        pytest.skip(f"digests recorded with GL {RECORDED['gl']}, this machine has {gl_renderer}")
    got = golden.render_case(case, tmp_path)
    want = RECORDED["cases"][case]
    assert sorted(got) == sorted(want)
    changed = [k for k in want if got[k] != want[k]]
    assert not changed, f"{len(changed)} of {len(want)} files changed: {changed[:5]}"
