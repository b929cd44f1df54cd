"""Which translation length does the photometric loss prefer at a trained model's own depth?

For each checkpoint (a run's last.pt), scores the self-supervised training loss's photometric
term (learn.objective.snippet_losses, the run's own settings, both networks in eval mode) on
`--snippets` evenly spaced snippets of the run's training sequences (no augmentation, no
ground truth used) with the model's own poses, their translations multiplied by each of
`--scales`. If a factor below 1 scores lower than 1, training at this depth will shorten the
translations (in the sim-to-real experiment: a frozen source depth network on the target).
`--turn-deg A [B ...]` also scores each translation first turned by A degrees about a random
axis perpendicular to it (seeded): where the direction is wrong, which length scores best?
The last line is JSON.

    python benchmarks/translation_scale.py RUN/last.pt [RUN2/last.pt ...] [--snippets 40]
        [--scales 0.25 0.5 1 2 4] [--turn-deg 0 30 60 90] [--data DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
import torch
from torch import nn
from torch.utils.data import default_collate

from learn.data.sequence import find_sequences
from learn.data.snippets import SnippetDataset
from learn.infer import load_models, model_size
from learn.objective import snippet_losses


class ScaledTranslations(nn.Module):
    """A pose network whose (B, 6) outputs have their translations turned by `turn_deg` about a
    random axis perpendicular to each (from `seed`), then multiplied by `factor`."""

    def __init__(self, pose_net: nn.Module, factor: float, turn_deg: float = 0.0, seed: int = 7) -> None:
        super().__init__()
        self.pose_net, self.factor, self.turn = pose_net, factor, math.radians(turn_deg)
        self.generator = torch.Generator().manual_seed(seed)

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> torch.Tensor:
        pose = self.pose_net(img1, img2)
        t = pose[:, :3]
        if self.turn:
            axis = torch.randn(t.shape, generator=self.generator, dtype=t.dtype).to(t.device)
            axis = axis - (axis * t).sum(1, keepdim=True) * t / (t * t).sum(1, keepdim=True).clamp_min(1e-20)
            axis = axis / axis.norm(dim=1, keepdim=True).clamp_min(1e-20)
            t = t * math.cos(self.turn) + axis * t.norm(dim=1, keepdim=True) * math.sin(self.turn)
        return torch.cat([t * self.factor, pose[:, 3:]], dim=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--snippets", type=int, default=40)
    parser.add_argument("--batch-size", type=int, default=4)
    parser.add_argument("--scales", type=float, nargs="+", default=[0.25, 0.5, 1.0, 2.0, 4.0])
    parser.add_argument("--turn-deg", type=float, nargs="+", default=[0.0],
                        help="also score the translations turned by these angles (degrees)")
    parser.add_argument("--data", action="append", help="sequences to score (default: the run's training data)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    result = {}
    for path in args.checkpoints:
        models = load_models(path)  # eval mode
        if models.cfg.objective != "self-supervised":
            raise SystemExit(f"{path}: a {models.cfg.variant} run; this scores the Endo-SfMLearner photometric term "
                             "(variants endosfm, no-attention, no-brightness, sc-sfmlearner)")
        # The photometric term does not depend on a rotation prior: none is needed to score it.
        cfg = dataclasses.replace(models.cfg, rotation_prior_weight=0.0)
        disp_net, pose_net = models.disp_net, models.pose_net
        sequences = find_sequences(args.data or cfg.data)
        ds = SnippetDataset(sequences, model_size(cfg, sequences[0].camera), cfg.skip, augment=False)
        idx = np.linspace(0, len(ds) - 1, min(args.snippets, len(ds))).astype(int)
        batches = [default_collate([ds[i] for i in idx[k:k + args.batch_size]])
                   for k in range(0, len(idx), args.batch_size)]
        scored = {}
        with torch.no_grad():
            for turn in args.turn_deg:
                row = {}
                for factor in args.scales:
                    net = ScaledTranslations(pose_net, factor, turn)
                    row[f"x{factor:g}"] = round(float(np.mean([snippet_losses(disp_net, net, b, cfg)["photo"].item()
                                                               for b in batches])), 5)
                scored[f"turned_{turn:g}_deg"] = row
                print(path, f"turned {turn:g} deg:", "  ".join(f"{k} {v:.4f}" for k, v in row.items()))
        result[str(path)] = scored
    print(json.dumps(result))


if __name__ == "__main__":
    main()
