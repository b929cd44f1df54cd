"""Training configuration and the paper's variants (ablations)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

# variant -> (PoseNet attention, brightness alignment)
VARIANTS: dict[str, tuple[str | None, str]] = {
    "endosfm": ("paper", "affine"),
    "no-attention": (None, "affine"),
    "no-brightness": ("paper", "none"),
    "sc-sfmlearner": (None, "none"),
    # Same networks trained on the synthetic ground truth instead of the photometric loss:
    # scale-invariant log depth loss + relative-pose loss (the sim-to-real upper baseline).
    "supervised": ("paper", "none"),
}
SUPERVISED = ("supervised",)
LR_SCHEDULES = ("constant", "cosine")

# Below this validation disparity spread the depth network predicts one depth everywhere,
# whatever the image: a degenerate solution that training from random weights can fall into
# and not leave. The smoke config with train / test seeds 13 / 97 collapsed in epoch 1: every
# channel of the decoder's scale-1 ELU layer saturated at -1 (a dead layer), so the output is
# disparity 5.0557 at every pixel, spread exactly 0. For comparison, untrained networks (10
# seeds, eval mode) give 0.003-0.005 and trained smoke models 0.2-0.4.
COLLAPSED_DISP_SPREAD = 1e-4


def depth_collapsed(disp_spread: float | None) -> bool:
    """Whether a validation disparity spread (None: not measured) marks a collapsed depth network."""
    return disp_spread is not None and disp_spread < COLLAPSED_DISP_SPREAD


def restart_seed(seed: int, restart: int) -> int:
    """Seed of the networks' initialisation and batch order in restart `restart` (0: the run's own seed)."""
    return seed + 1_000_003 * restart


@dataclass(frozen=True)
class TrainConfig:
    """Defaults as published: Adam 1e-4, batch 4, 3-frame snippets, loss weights 1/0.1/0.5."""

    data: list[str] = field(default_factory=list)
    out: str = "runs/endosfm"
    variant: str = "endosfm"
    attention_impl: str = "paper"  # ESAB form when the variant uses attention: paper | reference
    brightness: str | None = None  # override the variant's brightness mode: affine | reference | none
    epochs: int = 200
    batch_size: int = 4
    lr: float = 1e-4
    lr_schedule: str = "constant"  # constant | cosine (decay to 0 over all epochs' steps)
    warmup_steps: int = 0  # linear learning-rate ramp from lr / warmup_steps over the first steps
    size: tuple[int, int] | None = None  # (H, W); default: the frames' size rounded down to /32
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
    # A collapsed depth network (see COLLAPSED_DISP_SPREAD) never recovers: start again from
    # epoch 0 with a new initialisation (seed `restart_seed(seed, k)`) up to this many times.
    collapse_restarts: int = 2

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; allowed: {', '.join(VARIANTS)}")
        if self.attention_impl not in ("paper", "reference"):
            raise ValueError(f"unknown attention {self.attention_impl!r}; allowed: paper, reference")
        if self.brightness not in (None, "affine", "reference", "none"):
            raise ValueError(f"unknown brightness {self.brightness!r}; allowed: affine, reference, none")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"unknown lr_schedule {self.lr_schedule!r}; allowed: {', '.join(LR_SCHEDULES)}")
        if self.lr <= 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if self.collapse_restarts < 0:
            raise ValueError(f"collapse_restarts must be >= 0, got {self.collapse_restarts}")
        if self.warmup_steps < 0:
            raise ValueError(f"warmup_steps must be >= 0, got {self.warmup_steps}")
        for name in ("epochs", "batch_size", "skip"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.size is not None and any(v <= 0 or v % 32 for v in self.size):
            raise ValueError(f"size must be positive multiples of 32 (H W), got {self.size}")

    @property
    def attention(self) -> str | None:
        return self.attention_impl if VARIANTS[self.variant][0] else None

    @property
    def supervised(self) -> bool:
        """Trained on ground-truth depth and relative poses (needs them in the data)."""
        return self.variant in SUPERVISED

    @property
    def brightness_mode(self) -> str:
        return self.brightness or VARIANTS[self.variant][1]

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["size"] = list(self.size) if self.size else None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        d = dict(d)
        if d.get("size") is not None:
            d["size"] = tuple(d["size"])
        return cls(**d)
