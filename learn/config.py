"""Training configuration (`TrainConfig`, the one home of every training default) and the
paper's variants (ablations)."""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass, field
from typing import NamedTuple

from learn.schedule import LR_SCHEDULES
from synth.errors import ConfigError

OBJECTIVES = ("self-supervised", "supervised", "monodepth2", "sfmlearner")


class Variant(NamedTuple):
    """What a variant changes: PoseNet attention (None: none), brightness alignment, objective."""

    attention: str | None
    brightness: str
    objective: str = "self-supervised"


VARIANTS: dict[str, Variant] = {
    "endosfm": Variant("paper", "affine"),
    "no-attention": Variant(None, "affine"),
    "no-brightness": Variant("paper", "none"),
    "sc-sfmlearner": Variant(None, "none"),
    # Godard et al. 2019: per-pixel minimum reprojection over the source frames, auto-masking,
    # four scales upsampled to full resolution, disparity smoothness 1e-3 / 2^s (learn/losses/monodepth2.py).
    "monodepth2": Variant(None, "none", "monodepth2"),
    # Zhou et al. 2017: L1 view synthesis weighted by a learned explainability mask (with its
    # regulariser), second-order disparity smoothness, four scales (learn/losses/sfmlearner.py).
    "sfmlearner": Variant(None, "none", "sfmlearner"),
    # Same networks trained on the synthetic ground truth instead of the photometric loss:
    # scale-invariant log depth loss + relative-pose loss (the sim-to-real upper baseline).
    "supervised": Variant("paper", "none", "supervised"),
}
SUPERVISED = tuple(name for name, v in VARIANTS.items() if v.objective == "supervised")
ATTENTION_IMPLS = ("paper", "reference")
BRIGHTNESS_OVERRIDES = ("affine", "reference", "none")
# Images the photometric and smoothness losses compare: "normalised" as the public code, the
# networks' inputs (x - 0.45) / 0.225, with pixels outside the image content (undistortion
# borders) at 0, the grey that out-of-view warped pixels also get; "unit": [0, 1] images, as
# this project's runs before that (about 3x less photometric weight against the other terms).
LOSS_IMAGES = ("normalised", "unit")
LOSS_IMAGE_MEAN, LOSS_IMAGE_STD = 0.45, 0.225
# The scalar settings' kinds (by annotation), checked before their values: a YAML `true` is no
# weight and "false" no switch. numpy scalars count as numbers; bools are not numbers here.
# The checkpoints a run keeps when it ends (`learn train --keep`; not a training setting: the
# weights are the same, so it is not recorded in config.json).
KEEP = ("both", "last", "best")
# Pixels, each of H and W, multiples of 32: the encoders downsample by 32 and the decoder's
# reflection padding needs at least 2 pixels there (32 fails with a RuntimeError in F.pad).
MIN_SIZE, MAX_SIZE = 64, 2048
# The whole-number settings' allowed ranges (inclusive): beyond them a run would allocate
# without end or never finish, so they are refused in one line before anything runs.
INT_RANGES: dict[str, tuple[int, int]] = {
    "epochs": (1, 100_000), "batch_size": (1, 4096), "warmup_steps": (0, 1_000_000_000),
    "skip": (1, 1000), "seed": (0, 2**31 - 1), "max_steps_per_epoch": (1, 1_000_000_000),
    "num_workers": (0, 64), "collapse_restarts": (0, 100),
}
SETTING_KINDS = {"bool": ("true or false", lambda v: isinstance(v, bool)),
                 "int": ("a whole number", lambda v: isinstance(v, numbers.Integral) and not isinstance(v, bool)),
                 "float": ("a number", lambda v: isinstance(v, numbers.Real) and not isinstance(v, bool))}


class SettingError(ConfigError):
    """A TrainConfig setting's value is out of range; `setting` names the field, `problem` the
    rest of the message ("must be ..., got ...", after the field's name), so that the command
    line can name its flag instead (learn.train_flags)."""

    def __init__(self, setting: str, problem: str) -> None:
        super().__init__(f"{setting} {problem}")
        self.setting, self.problem = setting, problem


def _check_finite(name: str, value: float, low: float, low_open: bool) -> None:
    """SettingError unless `value` is finite and > low (low_open) or >= low."""
    ok = low < value < float("inf") if low_open else low <= value < float("inf")
    if not ok:
        raise SettingError(name, f"must be a finite number {'>' if low_open else '>='} {low:g}, got {value}")


@dataclass(frozen=True)
class TrainConfig:
    """Defaults as published: Adam 1e-4, batch 4, 3-frame snippets, loss weights 1/0.1/0.5."""

    data: list[str] = field(default_factory=list)
    out: str = "runs/endosfm"
    variant: str = "endosfm"
    attention_impl: str = "paper"  # ESAB form when the variant uses attention: paper | reference
    brightness: str | None = None  # override the variant's brightness mode: affine | reference | none
    loss_images: str = "normalised"  # photometric / smoothness losses on: normalised | unit (LOSS_IMAGES)
    epochs: int = 200
    batch_size: int = 4
    lr: float = 1e-4
    # The depth network's learning rate as a fraction of lr (the pose network's): below 1 a
    # fine-tuned run (--init) keeps more of the depth it starts from; 0 leaves the depth
    # network's weights as they start (its batch-norm statistics still follow the data).
    depth_lr_scale: float = 1.0
    # AdaBN (Li et al. 2016): no weight is trained; both networks' batch-norm statistics are
    # reset and re-estimated as the plain average over the run's training batches (forward passes
    # in train mode, momentum None), e.g. a source model's statistics on a target domain.
    bn_stats_only: bool = False
    # TENT (Wang et al. 2021): train only the batch-norm layers' affine weights and biases
    # (every other weight stays as it starts, e.g. from init); the statistics follow the data.
    bn_affine_only: bool = False
    lr_schedule: str = "constant"  # constant | cosine (decay to 0 over all epochs' steps)
    warmup_steps: int = 0  # linear learning-rate ramp from lr / warmup_steps over the first steps
    size: tuple[int, int] | None = None  # (H, W) pixels; default: the frames' size rounded down to /32
    skip: int = 1
    seed: int = 0
    device: str = "cpu"
    photo_weight: float = 1.0
    smooth_weight: float = 0.1
    geometry_weight: float = 0.5
    pose_weight: float = 1.0  # supervised variant: relative-pose loss weight (depth loss weight 1)
    val_fraction: float = 0.2
    max_steps_per_epoch: int | None = None
    num_workers: int = 0
    pretrained: str | None = None
    init: str | None = None  # a learn checkpoint (any variant) whose weights start the run (strict)
    # Supervised anchor (learn.anchor): sequences with ground truth, e.g. a sim-to-real run's
    # synthetic source, whose supervised loss (weight anchor_weight) each self-supervised step adds.
    anchor_data: list[str] = field(default_factory=list)
    anchor_weight: float = 1.0
    # Rotation prior (learn.losses.pose_prior): weight of the L1 distance (radians) of the pose
    # network's Euler angles from those of a frozen copy of the network it starts from (init,
    # in eval mode: its batch-norm statistics as stored); 0: none. Translations stay free.
    rotation_prior_weight: float = 0.0
    # Translation-length prior (same module): weight of the squared log ratio of the pose
    # network's translation lengths to that frozen copy's; 0: none. Directions stay free.
    translation_length_prior_weight: float = 0.0
    # Translation-direction prior (same module): weight of 1 - the cosine of the angle between the
    # pose network's translations and that frozen copy's; 0: none. Lengths stay free.
    translation_direction_prior_weight: float = 0.0
    # Both networks' batch-norm layers normalise with, and keep, their stored statistics while
    # training (eval-mode normalisation; their affine weights still train), e.g. from init.
    freeze_bn_stats: bool = False
    # Both networks' weights and the batch's images in channels_last memory format (on a
    # 2-core CPU no consistent gain, benchmarks/train_step.py --paired: faster in 6 of 10 rounds;
    # meant for GPUs, where the device check times it; the losses equal the default layout's to
    # float32 rounding, tests/learn/test_channels_last.py).
    channels_last: bool = False
    # A collapsed depth network (see learn.health) never recovers: start again from epoch 0
    # with a new initialisation (seed `restart_seed(seed, k)`) up to this many times.
    collapse_restarts: int = 2

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # annotations are strings here (postponed evaluation)
            optional, kind = f.type.endswith(" | None"), f.type.removesuffix(" | None")
            value = getattr(self, f.name)
            if kind in SETTING_KINDS and not (optional and value is None) and not SETTING_KINDS[kind][1](value):
                raise ConfigError(f"{f.name} must be {SETTING_KINDS[kind][0]}, got {value!r}")
        for name, value, allowed in (("variant", self.variant, tuple(VARIANTS)),
                                     ("attention", self.attention_impl, ATTENTION_IMPLS),
                                     ("brightness", self.brightness, (None, *BRIGHTNESS_OVERRIDES)),
                                     ("loss_images", self.loss_images, LOSS_IMAGES),
                                     ("lr_schedule", self.lr_schedule, LR_SCHEDULES)):
            if value not in allowed:
                raise ConfigError(f"unknown {name} {value!r}; allowed: {', '.join(a for a in allowed if a)}")
        _check_finite("lr", self.lr, 0, True)
        for name in ("photo_weight", "smooth_weight", "geometry_weight", "pose_weight"):
            _check_finite(name, getattr(self, name), 0, False)
        if self.anchor_data and self.objective == "supervised":
            raise ConfigError("anchor_data adds a supervised term to a self-supervised variant; "
                              f"the {self.variant!r} variant is supervised already")
        _check_finite("anchor_weight", self.anchor_weight, 0, True)
        if self.bn_stats_only and self.bn_affine_only:
            raise ConfigError("bn_stats_only trains no weight; bn_affine_only (train the batch-norm affine weights) "
                              "contradicts it: give one")
        if self.bn_affine_only and not (self.init or self.pretrained):
            raise ConfigError("bn_affine_only trains only the batch-norm affine weights of trained networks: give "
                              "init (--init CHECKPOINT) or pretrained")
        if self.freeze_bn_stats and self.bn_stats_only:
            raise ConfigError("bn_stats_only re-estimates the batch-norm statistics; freeze_bn_stats (keep them) "
                              "contradicts it: give one")
        if self.freeze_bn_stats and not (self.init or self.pretrained):
            raise ConfigError("freeze_bn_stats keeps the batch-norm statistics of trained networks: give init "
                              "(--init CHECKPOINT) or pretrained")
        if self.bn_stats_only and self.anchor_data:
            raise ConfigError("bn_stats_only trains no weight; a supervised anchor (anchor_data) has nothing to do")
        self._check_pose_priors()
        if not 0 <= self.depth_lr_scale <= 1:
            raise SettingError("depth_lr_scale", f"must be in [0, 1], got {self.depth_lr_scale}")
        if not 0 < self.val_fraction < 1:
            raise SettingError("val_fraction", f"must be in (0, 1), got {self.val_fraction}")
        for name, (low, high) in INT_RANGES.items():
            value = getattr(self, name)
            if value is not None and not low <= value <= high:
                bound = f">= {low}" if value < low else f"<= {high}"
                raise SettingError(name, f"must be {bound}, got {value} (a whole number in {low}..{high})")
        if self.size is not None and (len(self.size) != 2 or any(not isinstance(v, numbers.Integral) or isinstance(
                v, bool) or not MIN_SIZE <= v <= MAX_SIZE or v % 32 for v in self.size)):
            raise SettingError("size", f"must be H W, multiples of 32 in {MIN_SIZE}..{MAX_SIZE}, got "
                                       f"{' '.join(map(str, self.size))}")

    def _check_pose_priors(self) -> None:
        for name, what in (("rotation_prior_weight", "a rotation prior"),
                           ("translation_length_prior_weight", "a translation-length prior"),
                           ("translation_direction_prior_weight", "a translation-direction prior")):
            w = getattr(self, name)
            _check_finite(name, w, 0, False)
            if not w:
                continue
            if not self.init:
                raise ConfigError(f"{name} pulls the pose network toward the network it starts from: "
                                  "give init (--init CHECKPOINT)")
            if self.objective != "self-supervised":
                family = ", ".join(n for n, v in VARIANTS.items() if v.objective == "self-supervised")
                raise ConfigError(f"{name} applies to the Endo-SfMLearner objective (variants {family}), "
                                  f"not {self.variant!r}")
            if self.bn_stats_only:
                raise ConfigError(f"bn_stats_only trains no weight; {what} ({name}) has nothing to do")

    @property
    def pose_prior(self) -> bool:
        """The run pulls its pose network toward a frozen copy of the one it starts from."""
        return bool(self.rotation_prior_weight or self.translation_length_prior_weight
                    or self.translation_direction_prior_weight)

    @property
    def attention(self) -> str | None:
        """The PoseNet's ESAB form, None for a variant without attention."""
        return self.attention_impl if VARIANTS[self.variant].attention else None

    @property
    def objective(self) -> str:
        """The variant's training objective (OBJECTIVES)."""
        return VARIANTS[self.variant].objective

    @property
    def supervised(self) -> bool:
        """Trained on ground-truth depth and relative poses (needs them in the data)."""
        return VARIANTS[self.variant].objective == "supervised"

    @property
    def brightness_mode(self) -> str:
        """The photometric loss's brightness alignment: the override or the variant's."""
        return self.brightness or VARIANTS[self.variant].brightness

    def to_dict(self) -> dict:
        """JSON-ready fields (size as a list)."""
        d = dataclasses.asdict(self)
        d["size"] = list(self.size) if self.size else None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Inverse of `to_dict`; unknown keys are a ConfigError. A run recorded before
        `loss_images` existed computed its losses on [0, 1] images ("unit")."""
        d = dict(d)
        d.setdefault("loss_images", "unit")
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ConfigError(f"unknown training settings {sorted(unknown)}")
        if d.get("size") is not None:
            d["size"] = tuple(d["size"])
        return cls(**d)


def one_process_option(cfg: TrainConfig) -> str | None:
    """The first of cfg's options that multi-process (DDP) training does not support yet, as
    the user spells it, or None."""
    if cfg.anchor_data:
        return "--anchor-data (a supervised anchor)"
    if cfg.bn_stats_only:
        return "--bn-stats-only (AdaBN statistics)"
    if cfg.rotation_prior_weight:
        return "--rotation-prior-weight (a rotation prior)"
    if cfg.translation_length_prior_weight:
        return "--translation-length-prior-weight (a translation-length prior)"
    if cfg.translation_direction_prior_weight:
        return "--translation-direction-prior-weight (a translation-direction prior)"
    if cfg.freeze_bn_stats:
        return "--freeze-bn-stats (stored batch-norm statistics)"
    return None


def check_device(device: str) -> None:
    """ConfigError for a device torch does not know or this machine does not have."""
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError) as exc:
        raise ConfigError(f"--device {device!r}: not a torch device (e.g. cpu, cuda, cuda:1, mps)") from exc
    available = {"cpu": True, "cuda": torch.cuda.is_available(),
                 "mps": getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available()}
    if not available.get(dev.type, True):
        raise ConfigError(f"--device {device!r}: no {dev.type} device on this machine")
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        raise ConfigError(f"--device {device!r}: this machine has {torch.cuda.device_count()} CUDA device(s)")
