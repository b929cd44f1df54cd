"""Reuse of an experiment's earlier work: rendered sequences (by their render settings) and
trained runs (by their TrainConfig), so that a repeated `learn experiment` only does what is
missing."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from learn.config import TrainConfig
from learn.experiment.spec import SequenceSpec
from synth.errors import ExperimentError


def sequence_name(spec: SequenceSpec) -> str:
    """The cached sequence's folder name: synth's default name of its organ / camera / seed /
    domain, plus a digest of its `set` overrides when it has any."""
    from synth.config import default_sequence_name

    name = default_sequence_name(spec.organ or "colon", spec.camera or "mirocam", spec.seed or 0,
                                 spec.domain or "in-vivo")
    if spec.overrides:  # different overrides: a different cached sequence
        digest = hashlib.sha1(json.dumps(spec.overrides, sort_keys=True).encode()).hexdigest()[:8]
        name += f"_{digest}"
    return name


def render_cached(spec: SequenceSpec, out: Path, progress: bool) -> Path:
    """The sequence folder of `spec` under `out`: kept when complete with these settings,
    resumed when partial, rendered again when stale (other settings or format)."""
    from synth.config import load_config, parse_assignment
    from synth.pipeline import render_sequence, sequence_state

    name = sequence_name(spec)
    overrides = [parse_assignment(f"{k}={v}") for k, v in spec.overrides.items()]
    overrides.append(spec.settings() | {"out": str(out), "name": name})
    cfg = load_config(None, overrides)
    state = sequence_state(cfg)
    if state == "complete":
        return out / name
    return render_sequence(cfg, resume=state == "partial", overwrite=state == "stale", progress=progress)


def stored_train_config(run_dir: Path, current: TrainConfig) -> TrainConfig | None:
    """The TrainConfig the run in `run_dir` was trained with, its paths (data, out) taken from
    `current` (the same folders may be spelled differently); None if unreadable."""
    try:
        stored = json.loads((run_dir / "config.json").read_text())
        stored.pop("resolved_size", None)
        stored.pop("world_size", None)  # how many processes trained it: not a setting of the result
        stored.update(data=current.data, out=current.out)
        if bool(stored.get("anchor_data")) == bool(current.anchor_data):  # spelled differently, or both none
            stored["anchor_data"] = current.anchor_data
        if stored.get("init") and current.init and _same_file(stored["init"], current.init):
            stored["init"] = current.init
        return TrainConfig.from_dict(stored)
    except (OSError, ValueError, TypeError):
        return None


def _same_file(a: str, b: str) -> bool:
    try:
        return Path(a).samefile(b)
    except OSError:
        return False


def last_epoch_metrics(run_dir: Path) -> dict:
    """The last line of a run's metrics.jsonl (its latest finished epoch)."""
    return json.loads((run_dir / "metrics.jsonl").read_text().splitlines()[-1])


def train_cached(cfg: TrainConfig, source: str | Path, progress: bool) -> dict:
    """Train `cfg` in cfg.out unless a finished run of the same settings is there (a shorter
    one is resumed); returns the last epoch's metrics. A run of other settings is an
    ExperimentError naming the experiment file `source`."""
    from learn.train import train

    run_dir = Path(cfg.out)
    if not (run_dir / "last.pt").exists():
        train(cfg, progress=progress)
    elif stored_train_config(run_dir, cfg) != cfg:
        raise ExperimentError(f"{run_dir} holds a run trained with other settings than {source} asks for; "
                              "use another --out or delete that run")
    elif last_epoch_metrics(run_dir)["epoch"] + 1 < cfg.epochs:
        train(cfg, resume=True, progress=progress)
    return last_epoch_metrics(run_dir)
