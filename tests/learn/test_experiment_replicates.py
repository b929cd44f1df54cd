"""The replicate form of experiment files, the statistics of a report, and docs/results.md."""

import copy
import json

import numpy as np
import pytest
import yaml

from learn.cli import main as learn_main
from learn.experiment import ExperimentError, load_spec
from learn.experiment.analysis import analyse
from learn.experiment.report import report_markdown, results_document
from learn.experiment.run import select_replicates
from tests.paths import REPO

# the spline model: its camera moves in 4 frames (the capsule model may rest), which the baselines need
SMALL = {"texture.height_px": 256, "texture.width_px": 512, "texture.texel_size_m": 0.00064,
         "trajectory.model": "spline"}
BASE = {
    "name": "rep",
    "render": {"train": {"src": [{"frames": 12, "set": SMALL}]}, "test": {"tst": [{"frames": 4, "set": SMALL}]}},
    "replicates": {"seeds": {"a": {"src": 5, "tst": 50}, "b": {"src": 6, "tst": [60, 62]}}, "test_count": 2},
    "train": {"epochs": 1, "max_steps_per_epoch": 1, "size": [64, 64], "batch_size": 2},
    "runs": {"sup": {"variant": "supervised", "train_set": "src"},
             "ft": {"variant": "endosfm", "train_set": "src", "init": "sup", "train_seeds": [0, 1]}},
    "controls": ["sup"],
    "max_depth_m": 0.2,
}


def write(tmp_path, cfg):
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_transfer_yaml_expands_to_every_recipe_on_every_seed_triple():
    spec = load_spec(REPO / "experiments" / "transfer.yaml")
    names = [r.name for r in spec.runs]
    assert len(names) == 3 * 5 * 2 and len(set(names)) == len(names)  # seed triples x recipes x training seeds
    runs = {r.name: r for r in spec.runs}
    assert runs["pose_prior@b.s1"].init == "stats_only@b.s1" and runs["pose_prior@b.s1"].train["seed"] == 1
    assert runs["stats_only@a.s1"].init == "source@a.s1"  # each training seed starts from the source's own
    assert runs["pose_prior@c.s0"].tests == ("target_test@c",) and runs["source@a.s0"].init is None
    assert [s.seed for s in spec.test_sets["target_test@b"]] == list(range(3210, 3220))
    assert spec.train_sets["source@c"][0].seed == 3301 and spec.fixed_depth_from["target_test@a"] == ("target@a",)
    assert spec.run_labels["pose_prior@a.s1"] == {"recipe": "pose_prior", "replicate": "a", "train_seed": 1}
    assert spec.controls == ("stats_only",)
    assert select_replicates(spec, ["b"]) == [n for n in names if "@b." in n]
    with pytest.raises(ExperimentError, match="declared: a, b, c"):
        select_replicates(spec, ["z"])


def test_test_seeds_come_from_a_base_or_a_list(tmp_path):
    spec = load_spec(write(tmp_path, BASE))
    assert [s.seed for s in spec.test_sets["tst@a"]] == [50, 51]
    assert [s.seed for s in spec.test_sets["tst@b"]] == [60, 62]
    assert spec.test_labels["tst@b"] == {"test_set": "tst", "replicate": "b"}


def _with(path: str, value):
    cfg = copy.deepcopy(BASE)
    *head, last = path.split(".")
    node = cfg
    for k in head:
        node = node[k]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return cfg


@pytest.mark.parametrize("path, value, needle", [
    ("render.train.src", [{"frames": 12, "seed": 3}], "leave the seed out"),
    ("replicates.seeds.a", {"src": 5}, "must give a seed for each of src, tst"),
    ("replicates.seeds.b.src", 5, "seed 5 is used by"),
    ("replicates.seeds.b.tst", [60, 60], "lists a seed twice"),
    ("replicates.seeds.b.tst", -1, "must be a seed"),
    ("replicates.test_count", 0, "test_count must be an integer 1-1000"),
    ("replicates.test_count", 10**9, "test_count must be an integer 1-1000"),
    ("replicates.colour", 1, "allowed keys"),
    ("replicates.seeds", {"a.b": {"src": 5, "tst": 50}}, "cannot be used"),
    ("runs.ft.train_seeds", [], "non-empty list of seeds"),
    ("runs.ft.train_seeds", [True], "non-empty list of seeds"),
    ("controls", ["nope"], "controls names 'nope'"),
    ("render.test", [{"frames": 4}], "named render.train and render.test"),
])
def test_replicate_form_errors_are_one_line(tmp_path, path, value, needle):
    with pytest.raises(ExperimentError, match=needle) as exc:
        load_spec(write(tmp_path, _with(path, value)))
    assert "\n" not in str(exc.value)


def test_the_replicate_form_needs_runs(tmp_path):
    cfg = _with("runs", KeyError) | {"variants": ["endosfm"]}
    with pytest.raises(ExperimentError, match="needs runs"):
        load_spec(write(tmp_path, cfg))


def _results(shift: float, n_seq: int = 12, seed: int = 0) -> dict:
    """A results.json with per-sequence numbers: row `good` has `shift` lower ATE and depth RMSE
    than constant velocity / the fixed map on every sequence (with noise), `same` equals the
    control `ctrl` exactly; two replicates, two training seeds for `good`."""
    rng = np.random.default_rng(seed)
    runs, sequences, test_sets = {}, {}, {}
    for rep in ("a", "b"):
        flat = f"t@{rep}"
        test_sets[flat] = {"test_set": "t", "replicate": rep}
        cv = rng.uniform(0.01, 0.05, n_seq)
        fixed = rng.uniform(0.01, 0.03, n_seq)
        sequences[flat] = {f"s{j}": {"constant_velocity_ate": cv[j], "zero_motion_ate": 2 * cv[j],
                                     "prior_depth_rmse": fixed[j], "constant_depth_rmse": 1.5 * fixed[j]}
                           for j in range(n_seq)}
        ctrl = {f"s{j}": {"ate_rmse": cv[j] * 1.3, "rmse": fixed[j]} for j in range(n_seq)}
        runs[f"ctrl@{rep}.s0"] = {"recipe": "ctrl", "replicate": rep, "train_seed": 0, "tests": {flat: ctrl}}
        runs[f"same@{rep}.s0"] = {"recipe": "same", "replicate": rep, "train_seed": 0, "tests": {flat: ctrl}}
        for s in (0, 1):
            good = {f"s{j}": {"ate_rmse": cv[j] * (1 - shift) * (1 + rng.normal(0, 0.02)),
                              "rmse": fixed[j] * (1 - shift) * (1 + rng.normal(0, 0.02))} for j in range(n_seq)}
            runs[f"good@{rep}.s{s}"] = {"recipe": "good", "replicate": rep, "train_seed": s, "tests": {flat: good}}
    return {"name": "synthetic", "config": {}, "runs": runs, "sequences": sequences, "test_sets": test_sets,
            "controls": ["ctrl"], "variants": {}, "baselines": {}, "training": {}}


def test_analysis_finds_the_shift_and_no_difference_for_an_identical_row():
    analysis = analyse(_results(0.2))
    by = {(c["comparison"].row, c["comparison"].reference, c["comparison"].metric): c["comparison"]
          for c in analysis["comparisons"]}
    good = by[("good", "constant velocity", "ate_rmse")]
    assert good.verdict == "better" and good.n == 24 and good.wins == 24 and good.low < 0.2 < good.high
    assert by[("good", "fixed depth map", "rmse")].verdict == "better"
    assert by[("ctrl", "constant velocity", "ate_rmse")].verdict == "worse"  # 30% above it everywhere
    assert by[("same", "ctrl", "ate_rmse")].verdict == "no difference shown" and by[("same", "ctrl", "rmse")].p == 1
    assert by[("good", "ctrl", "ate_rmse")].verdict == "better"
    assert analysis["rows"]["good"]["t"]["ate_rmse"]["n_runs"] == 4
    assert analysis["rows"]["good"]["t"]["ate_rmse"]["n_values"] == 48
    report = report_markdown(_results(0.2))
    assert "| good | " in report and "**better** (24/24, 4 models)" in report
    assert "no difference shown (0/24, 2 models)" in report
    assert "Holm" in report and "bootstrap" in report


def test_a_small_shift_among_noise_gives_no_difference_shown():
    results = _results(0.0, n_seq=5)
    for run in results["runs"].values():
        if run["recipe"] == "good":
            rng = np.random.default_rng(run["train_seed"])
            for m in next(iter(run["tests"].values())).values():
                m["ate_rmse"] *= 1 + rng.normal(0, 0.3)
    by = {(c["comparison"].row, c["comparison"].reference): c["comparison"]
          for c in analyse(results)["comparisons"] if c["comparison"].metric == "ate_rmse"}
    assert by[("good", "constant velocity")].verdict == "no difference shown"


def test_results_md_matches_the_committed_reports():
    """docs/results.md is what `learn report` makes of the committed reports' results.json."""
    doc = REPO / "docs" / "results.md"
    first = doc.read_text().splitlines()[2]
    command = first.split("`")[1]
    args = command.split()[2:]
    reports = [a for a in args[:args.index("--out")]]
    loaded = [(REPO / r, json.loads((REPO / r / "results.json").read_text())) for r in reports]
    assert results_document(loaded, REPO / args[args.index("--out") + 1], command) == doc.read_text()


@pytest.mark.gl
def test_a_replicated_experiment_runs_one_replicate_then_reports_all(tmp_path, experiment_renders,
                                                                    quick_eval_figures):
    out = tmp_path / "report"
    # replicate a's sequences are those of tests/learn/test_experiment.py (seed 5 for training, 6
    # and 7 for testing: rendered once per session and seeded); replicate b's are rendered by
    # the second call, which must find and render what the first call left out
    rep = copy.deepcopy(BASE)
    rep["replicates"]["seeds"] = {"a": {"src": 5, "tst": 6}, "b": {"src": 8, "tst": [9, 11]}}
    cfg = write(tmp_path, rep)
    assert sorted(experiment_renders.seed(cfg, out, {"src@a", "tst@a"})) == ["src@a", "tst@a", "tst@a"]
    assert learn_main(["experiment", str(cfg), "--out", str(out), "--replicate", "a", "--no-progress"]) == 0
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["ft@a.s0", "ft@a.s1", "sup@a.s0"]
    assert learn_main(["experiment", str(cfg), "--out", str(out), "--no-progress"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert set(results["runs"]) == {"sup@a.s0", "sup@b.s0", "ft@a.s0", "ft@a.s1", "ft@b.s0", "ft@b.s1"}
    assert set(results["runs"]["ft@b.s1"]["tests"]["tst@b"]) == {"colon_mirocam_seed0009_0e6602ca",
                                                                "colon_mirocam_seed0011_0e6602ca"}
    assert set(results["sequences"]["tst@a"]) == {"colon_mirocam_seed0006_0e6602ca", "colon_mirocam_seed0007_0e6602ca"}
    assert results["environment"]["torch_threads"] >= 1 and results["environment"]["devices"] == ["cpu"]
    report = (out / "report.md").read_text()
    assert "## Verdicts on `tst`" in report and "| ft | " in report and "vs sup" in report
    assert (out / "figures" / "ft_tst_paired.png").is_file() and (out / "figures" / "ft_tst_median_depth.png").is_file()
    doc = tmp_path / "results.md"
    assert learn_main(["report", str(out), "--out", str(doc)]) == 0
    assert "### Verdicts on `tst`" in doc.read_text() and "figures/ft_tst_paired.png" in doc.read_text()


def test_learn_report_errors_are_one_line(tmp_path, capsys):
    assert learn_main(["report", str(tmp_path / "nope"), "--out", str(tmp_path / "r.md")]) == 2
    err = capsys.readouterr().err
    assert "no readable results.json" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "results.json").write_text(json.dumps(_results(0.2)))
    assert learn_main(["report", str(tmp_path / "rep"), "--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert learn_main(["report", str(tmp_path / "rep"), "--out", str(tmp_path / "r.md")]) == 0
    assert "### Verdicts on `t`" in (tmp_path / "r.md").read_text() and not list(tmp_path.glob(".r.md.partial*"))


def test_a_second_experiment_into_the_same_report_folder_is_refused(tmp_path):
    from learn.experiment.run import EXPERIMENT_LOCK_FILE, run_experiment
    from synth.errors import ExperimentError
    from synth.sequence.lock import SequenceLock

    out = tmp_path / "report"
    with SequenceLock(out, EXPERIMENT_LOCK_FILE):  # another learn experiment holds the folder
        with pytest.raises(ExperimentError, match=r"in use by another learn experiment \(pid \d+\)") as err:
            run_experiment(REPO / "experiments" / "transfer.yaml", out, progress=False)
    assert "\n" not in str(err.value)
    assert sorted(p.name for p in out.iterdir()) == []  # nothing written


def test_the_environment_line_says_what_a_rerun_reproduces():
    from learn.experiment.report import environment_lines

    env = {"torch": "2.13.0+cpu", "devices": ["cpu"], "processors": 2, "python": "3.11.7", "commit": "abc"}
    one = environment_lines({"environment": {**env, "torch_threads": 1}})[0]
    two = environment_lines({"environment": {**env, "torch_threads": 2}})[0]
    assert "on any core count" in one and "--deterministic" in one
    assert "only with the same thread count" in two and "on any core count" not in two
    assert environment_lines({}) == []
