"""How strongly the self-supervised objective constrains depth on a rendered sequence.

Evaluates Endo-SfMLearner's losses with the ground-truth poses for depth maps that are
right (ground truth), wrong in known ways (constant, far lumen clamped or stretched, scaled)
and with zero motion, on evenly spaced snippets. If ground-truth depth does not score
clearly best, the objective (not the optimiser) is the problem. The last line is JSON.

    python benchmarks/objective_check.py SEQ [--size 128] [--snippets 40] [--augment]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from learn.data.sequence import find_sequences
from learn.data.snippets import SnippetDataset
from learn.geometry import matrix_to_pose_vec
from learn.losses.photometric import photo_geometric_loss
from learn.losses.smoothness import edge_aware_smoothness


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sequence")
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--snippets", type=int, default=40)
    parser.add_argument("--augment", action="store_true", help="with the training augmentation (checks K)")
    args = parser.parse_args()

    ds = SnippetDataset(find_sequences([args.sequence]), (args.size, args.size), 1, augment=args.augment, seed=5,
                        with_depth=True, with_poses=True)
    idx = np.linspace(0, len(ds) - 1, args.snippets).astype(int)
    items = [ds[i] for i in idx]
    tgt = torch.stack([b["tgt"] for b in items])
    ref = torch.stack([b["refs"][1] for b in items])  # the next frame
    K = torch.stack([torch.as_tensor(b["K"]) for b in items])
    mask, ref_mask = torch.stack([b["mask"] for b in items]), torch.stack([b["ref_masks"][1] for b in items])
    pose = matrix_to_pose_vec(torch.stack([torch.as_tensor(b["rel_poses"][1]) for b in items]))
    depth = torch.stack([b["depth"] for b in items])
    depth = torch.where(depth > 0, depth, depth[depth > 0].median())  # no-surface pixels: any value
    # The reference frame's depth only feeds the geometry term; under augmentation the
    # next item is not the same crop, so the target's own depth stands in for it.
    ref_depth = depth if args.augment else torch.stack(
        [torch.where(d > 0, d, depth.median()) for d in (ds[min(i + 1, len(ds) - 1)]["depth"] for i in idx)])
    far = 0.04
    variants = {
        "ground_truth": (depth, ref_depth),
        "constant": (torch.full_like(depth, float(depth.median())), torch.full_like(ref_depth, float(depth.median()))),
        "far_clamped_4cm": (depth.clamp(max=far), ref_depth.clamp(max=far)),
        "far_stretched_x2": tuple(torch.where(d > far, far + 2 * (d - far), d) for d in (depth, ref_depth)),
        "scaled_x1.3": (depth * 1.3, ref_depth * 1.3),
    }
    result: dict = {"snippets": len(items), "size": args.size, "augment": args.augment,
                    "translation_mm_median": round(float(pose[:, :3].norm(dim=1).median()) * 1000, 3),
                    "depth_m_quantiles_10_50_90": [round(float(torch.quantile(depth[mask > 0], q)), 4)
                                                   for q in (0.1, 0.5, 0.9)],
                    "losses": {}}
    for name, (d_t, d_r) in variants.items():
        photo, geo = photo_geometric_loss(tgt, ref, d_t, d_r, pose, K, "affine", tgt_mask=mask, ref_mask=ref_mask)
        smooth = edge_aware_smoothness(d_t, tgt)
        result["losses"][name] = {"photo": round(photo.item(), 5), "geometry": round(geo.item(), 5),
                                  "smooth": round(smooth.item(), 5),
                                  "total": round((photo + 0.5 * geo + 0.1 * smooth).item(), 5)}
    photo, _ = photo_geometric_loss(tgt, ref, depth, ref_depth, torch.zeros_like(pose), K, "affine",
                                    tgt_mask=mask, ref_mask=ref_mask)
    result["losses"]["zero_motion"] = {"photo": round(photo.item(), 5)}
    for name, v in result["losses"].items():
        print(f"{name:18s} " + "  ".join(f"{k} {x:.5f}" for k, x in v.items()))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
