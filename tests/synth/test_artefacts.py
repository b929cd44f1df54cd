"""Clinical artefacts: lens fouling's coverage and optics, the class map, and a render that writes
the Artefacts stream and changes only the fouled pixels."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from synth.artefacts.apply import ArtefactsParams, content_circle, render_artefacts
from synth.artefacts.classes import ARTEFACT_CLASSES
from synth.artefacts.lens_fouling import LensFoulingParams, apply_lens_fouling, fouling_coverage
from synth.config import load_config
from synth.errors import ConfigError
from synth.io.images import read_class_png, read_rgb_png
from synth.pipeline import render_sequence
from tests.fakes import fake_renderer
from tests.synth.refusal import assert_render_refused

SHAPE = (160, 200)
CIRCLE = (100.0, 80.0, 70.0)


def _disk(shape=SHAPE, circle=CIRCLE) -> np.ndarray:
    yy, xx = np.indices(shape)
    return np.hypot(xx - circle[0], yy - circle[1]) < circle[2]


def test_coverage_is_bounded_deterministic_and_about_the_drawn_size():
    p = LensFoulingParams(enabled=True, count=1, radius_frac=(0.2, 0.2), edge_frac=0.1)
    a = fouling_coverage(SHAPE, CIRCLE, p, seed=4)
    assert a.dtype == np.float32 and a.min() >= 0.0 and a.max() == pytest.approx(1.0)
    np.testing.assert_array_equal(a, fouling_coverage(SHAPE, CIRCLE, p, seed=4))
    assert not np.array_equal(a, fouling_coverage(SHAPE, CIRCLE, p, seed=5))
    # one deposit of radius 0.2 x 70 px: its area is a disc's within the outline's +-25% wobble
    # (the deposit may be cut by the frame's edge: compare with the frame's share only when inside)
    area = float(np.sum(a >= 0.5))
    disc = math.pi * (0.2 * 70) ** 2
    assert 0.5 * disc < area < 1.6 * disc
    more = fouling_coverage(SHAPE, CIRCLE, dataclasses.replace(p, count=6), seed=4)
    assert np.sum(more >= 0.5) > area and np.all(more >= a - 1e-6)  # the first deposit is the same


def test_the_optics_leave_clear_pixels_alone_and_blur_veil_and_dim_the_fouled_ones():
    rng = np.random.default_rng(0)
    lin = rng.uniform(0.1, 0.6, (*SHAPE, 3)).astype(np.float32)
    cover = np.zeros(SHAPE, np.float32)
    cover[40:90, 60:120] = 1.0
    p = LensFoulingParams(enabled=True, blur_px=3.0, transmission=0.8, haze=0.1)
    out = apply_lens_fouling(lin, cover, p)
    np.testing.assert_array_equal(out[cover == 0], lin[cover == 0])
    inner = out[50:80, 70:110]
    assert inner.std() < 0.5 * lin[50:80, 70:110].std()  # blurred
    assert inner.mean() == pytest.approx(0.8 * lin[50:80, 70:110].mean() + 0.1 * np.mean(p.tint), rel=0.05)
    clear = LensFoulingParams(enabled=True, blur_px=0.0, transmission=1.0, haze=0.0)
    np.testing.assert_allclose(apply_lens_fouling(lin, cover, clear), lin, atol=1e-7)
    with pytest.raises(ValueError):
        apply_lens_fouling(lin, cover[:10], p)


def test_the_class_map_marks_the_fouled_pixels_and_the_frame_changes_only_there():
    rgb = np.random.default_rng(1).integers(20, 230, (*SHAPE, 3), dtype=np.uint8)
    valid = _disk()
    rgb[~valid] = 0
    params = ArtefactsParams(lens_fouling=LensFoulingParams(enabled=True, count=3))
    got = render_artefacts(rgb, valid, params, seed=7)
    cover = fouling_coverage(SHAPE, content_circle(valid), params.lens_fouling, 7) * valid
    assert set(np.unique(got["artefacts"])) <= {0, ARTEFACT_CLASSES["lens_fouling"]}
    np.testing.assert_array_equal(got["artefacts"] == ARTEFACT_CLASSES["lens_fouling"], (cover >= 0.5) & valid)
    np.testing.assert_array_equal(got["rgb"][cover == 0], rgb[cover == 0])
    assert np.any(got["rgb"][cover >= 0.5] != rgb[cover >= 0.5])
    assert np.all(got["rgb"][~valid] == 0) and np.all(got["artefacts"][~valid] == 0)
    off = render_artefacts(rgb, valid, ArtefactsParams(), seed=7)
    np.testing.assert_array_equal(off["rgb"], rgb)
    assert not off["artefacts"].any()


def test_content_circle_of_a_disc():
    cx, cy, r = content_circle(_disk())
    assert (cx, cy) == pytest.approx((100.0, 80.0), abs=0.5) and r == pytest.approx(70.0, rel=0.02)


def test_a_render_with_lens_fouling_writes_the_class_stream_and_keeps_depth(tmp_path):
    base = {"texture": {"height_px": 64, "width_px": 128, "texel_size_m": 0.00256}, "frames": 3, "seed": 4,
            "effects": {"noise": {"enabled": False}}}
    clean = render_sequence(load_config(None, [base, {"out": str(tmp_path / "a")}]), progress=False, workers=1,
                            renderer_factory=fake_renderer)
    fouled = render_sequence(load_config(None, [base, {"out": str(tmp_path / "b"),
                                                       "artefacts": {"lens_fouling": {"enabled": True, "count": 3}}}]),
                             progress=False, workers=1, renderer_factory=fake_renderer)
    assert not (clean / "Artefacts").exists()
    for i in range(3):
        classes = read_class_png(fouled / "Artefacts" / f"artefact_{i:06d}.png")
        assert set(np.unique(classes)) == {0, 5}
        a, b = (read_rgb_png(s / "Frames" / f"image_{i:06d}.png") for s in (clean, fouled))
        changed = np.any(a != b, axis=-1)
        assert changed[classes == 5].mean() > 0.9  # fouled pixels change ...
        depth = [(s / "Pixelwise Depths" / f"aov_image_{i:06d}.png").read_bytes() for s in (clean, fouled)]
        assert depth[0] == depth[1]  # ... and the depth does not
    # the deposits stay put on the dome: the same class map in every frame
    maps = [read_class_png(fouled / "Artefacts" / f"artefact_{i:06d}.png") for i in range(3)]
    assert all(np.array_equal(maps[0], m) for m in maps[1:])


def test_bad_lens_fouling_params():
    with pytest.raises(ConfigError, match="radius_frac"):
        LensFoulingParams(radius_frac=(0.3, 0.1))


@pytest.mark.parametrize("sets, words", [
    (["artefacts.lens_fouling.transmission=0"], "artefacts.lens_fouling.transmission"),
    (["artefacts.lens_fouling.count=50"], "artefacts.lens_fouling.count"),
    (["artefacts.lens_fouling.radius_frac=[0.3, 0.1]"], "artefacts.lens_fouling.radius_frac"),
])
def test_bad_artefacts_end_in_one_line_exit_2_nothing_written(tmp_path, capsys, sets, words):
    assert_render_refused(tmp_path, capsys, sets, words)


@pytest.mark.gl
def test_clean_twin_has_the_same_trajectory_gains_and_pixels_outside_the_artefacts(tmp_path):
    from tests.conftest import render_small

    extra = ["--set", "artefacts.lens_fouling.enabled=true", "--set", "artefacts.lens_fouling.count=3",
             "--clean-twin", "--workers", "1"]
    assert render_small(tmp_path, frames=3, seed=6, extra=extra) == 0
    seq, twin = tmp_path / "colon_mirocam_seed0006", tmp_path / "colon_mirocam_seed0006_clean"
    assert (seq / "Artefacts").is_dir() and not (twin / "Artefacts").exists()
    for f in ("frames.csv", "Poses/trajectory_tum.txt"):
        assert (seq / f).read_bytes() == (twin / f).read_bytes(), f
    for i in range(3):
        depth = [(s / "Pixelwise Depths" / f"aov_image_{i:06d}.png").read_bytes() for s in (seq, twin)]
        assert depth[0] == depth[1]
        classes = read_class_png(seq / "Artefacts" / f"artefact_{i:06d}.png")
        a, b = (read_rgb_png(s / "Frames" / f"image_{i:06d}.png") for s in (seq, twin))
        same = np.all(a == b, axis=-1)
        assert classes.any() and not same[classes == 5].mean() > 0.1  # the twin has no fouling ...
        assert same[classes == 0].mean() > 0.9  # ... and is the same frame elsewhere (soft edges aside)


def test_clean_twin_without_an_artefact_is_one_line(tmp_path, capsys):
    from synth.cli import main as synth_main

    assert synth_main(["render", "--frames", "2", "--out", str(tmp_path), "--clean-twin", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--clean-twin needs an artefact on" in err
    assert not any(tmp_path.iterdir())


def test_randomize_switches_artefacts_on_with_their_probability_from_the_seed():
    from synth.randomize import sample_artefacts

    on = [bool(sample_artefacts(("lens_fouling",), 0.3, s)) for s in range(400)]
    assert 0.24 < np.mean(on) < 0.36  # binomial(400, 0.3): +-2.6 sigma
    assert on == [bool(sample_artefacts(("lens_fouling",), 0.3, s)) for s in range(400)]  # from the seed
    seed = on.index(True)
    cfg = load_config(None, [{"seed": seed, "randomize": {"enabled": True}}])
    assert cfg.artefacts.lens_fouling.enabled
    assert not load_config(None, [{"seed": seed}]).artefacts.enabled  # randomization off: as configured
    never = load_config(None, [{"seed": seed, "randomize": {"enabled": True, "artefacts": []}}])
    assert not never.artefacts.enabled
    from synth.randomize import RandomizeParams

    default = RandomizeParams().artefacts  # every artefact --randomize may draw
    off = next(s for s in range(400) if not sample_artefacts(default, 0.3, s))
    assert not load_config(None, [{"seed": off, "randomize": {"enabled": True}}]).artefacts.enabled


def test_randomize_refuses_an_unknown_artefact(tmp_path, capsys):
    assert_render_refused(tmp_path, capsys, ["randomize.enabled=true", "randomize.artefacts=[confetti]"],
                          "randomize.artefacts")


@pytest.mark.gl
def test_clean_twins_of_randomized_sequences_only_where_an_artefact_was_drawn(tmp_path):
    from synth.cli import main as synth_main
    from synth.randomize import sample_artefacts

    seeds = [s for s in range(40) if sample_artefacts(("lens_fouling",), 0.3, s)]
    start = next(s for s in seeds if s + 1 not in seeds)  # one sequence with an artefact, the next without
    args = ["render", "--frames", "2", "--seed", str(start), "--sequences", "2", "--randomize", "--clean-twin",
            "--out", str(tmp_path), "--name", "r", "--effects", "none", "--no-progress", "--workers", "1",
            "--set", "texture.height_px=64", "--set", "texture.width_px=128"]
    assert synth_main(args) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r_000", "r_000_clean", "r_001"]
    assert (tmp_path / "r_000" / "Artefacts").is_dir() and not (tmp_path / "r_001" / "Artefacts").exists()
