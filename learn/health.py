"""Training health: the NaN guard and collapse detection (a depth network that predicts one
depth everywhere), and the seeds of the restarts that recover from a collapse."""

from __future__ import annotations

import torch

# Below this validation disparity spread the depth network predicts one depth everywhere,
# whatever the image: a degenerate solution that training from random weights can fall into
# and not leave. The smoke config with train / test seeds 13 / 97 collapsed in epoch 1: every
# channel of the decoder's scale-1 ELU layer saturated at -1 (a dead layer), so the output is
# disparity 5.0557 at every pixel, spread exactly 0. For comparison, untrained networks (10
# seeds, eval mode) give 0.003-0.005 and trained smoke models 0.2-0.4.
COLLAPSED_DISP_SPREAD = 1e-4

# Seed offset between two attempts of a run (a prime, so attempts of nearby seeds differ).
RESTART_SEED_STEP = 1_000_003


class NonFiniteLossError(RuntimeError):
    """The loss became NaN or infinite (a training failure, not a user error)."""


def check_finite(losses: dict[str, torch.Tensor], epoch: int, step: int) -> None:
    """Raise NonFiniteLossError, naming every logged term, when losses["total"] is NaN or infinite."""
    if not torch.isfinite(losses["total"]):
        raise NonFiniteLossError(f"non-finite loss at epoch {epoch}, step {step}: "
                                 + ", ".join(f"{k}={v.item():.4g}" for k, v in losses.items()))


def depth_collapsed(disp_spread: float | None) -> bool:
    """Whether a validation disparity spread (None: not measured) marks a collapsed depth network."""
    return disp_spread is not None and disp_spread < COLLAPSED_DISP_SPREAD


def restart_seed(seed: int, restart: int) -> int:
    """Seed of the networks' initialisation and batch order in restart `restart` (0: the run's own seed)."""
    return seed + RESTART_SEED_STEP * restart


def disparity_spread(disp: torch.Tensor) -> float:
    """Mean over images of the coefficient of variation (std / mean) of a (B, 1, H, W)
    disparity batch: 0 for a constant prediction, ~0.2-0.5 for a tube seen from inside."""
    if disp.ndim != 4 or disp.shape[1] != 1:
        raise ValueError(f"disparity must be (B, 1, H, W), got {tuple(disp.shape)}")
    flat = disp.flatten(1).double()
    return float((flat.std(dim=1) / flat.mean(dim=1).clamp_min(1e-12)).mean())


def collapse_warning(metrics: dict[str, float], epoch: int) -> str | None:
    """The warning for a collapsed depth network (metrics["val/disp_spread"] below
    COLLAPSED_DISP_SPREAD), or None."""
    spread = metrics.get("val/disp_spread")
    if not depth_collapsed(spread):
        return None
    return (f"epoch {epoch}: the depth network predicts a constant depth (validation disparity spread "
            f"{spread:.2e} < {COLLAPSED_DISP_SPREAD:g}) and will not recover")
