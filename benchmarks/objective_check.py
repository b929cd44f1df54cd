"""How strongly the self-supervised objective constrains depth on a rendered sequence.

Evaluates Endo-SfMLearner's losses with the ground-truth poses for depth maps that are
right (ground truth), wrong in known ways (constant, far lumen clamped or stretched, scaled)
and with zero motion, on evenly spaced snippets; and, at the ground-truth depth, for motions
that are wrong in known ways (translations scaled by `--translation-scales`, rotation left
out). If ground truth does not score clearly best, the objective (not the optimiser) is the
problem. The last line is JSON.

    python benchmarks/objective_check.py SEQ [--size 128] [--snippets 40] [--augment]
        [--loss-images normalised|unit] [--smooth-weight 0.1] [--geometry-weight 0.5]
        [--translation-scales 0.25 0.5 2]

The losses compare the images training compares (`--loss-images`, default as `learn train`).
Pixels without a surface (ground truth 0: e.g. where an ex-vivo camera looks out of the open
channel) get `--no-surface-depth` (default 0.2 m, far: what a network sees as black void);
`geometry_on_surface` is the geometry term over pixels with a surface in both frames only.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from learn.config import LOSS_IMAGES
from learn.data.sequence import find_sequences
from learn.data.snippets import SnippetDataset
from learn.geometry import matrix_to_pose_vec
from learn.losses.photometric import photo_geometric_loss
from learn.losses.smoothness import edge_aware_smoothness
from learn.objective import loss_images


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sequence")
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--snippets", type=int, default=40)
    parser.add_argument("--augment", action="store_true", help="with the training augmentation (checks K)")
    parser.add_argument("--loss-images", choices=LOSS_IMAGES, default="normalised")
    parser.add_argument("--smooth-weight", type=float, default=0.1)
    parser.add_argument("--geometry-weight", type=float, default=0.5)
    parser.add_argument("--no-surface-depth", type=float, default=0.2, help="metres (default: 0.2)")
    parser.add_argument("--translation-scales", type=float, nargs="*", default=[0.25, 0.5, 2.0],
                        help="factors on the ground-truth translations, scored at the ground-truth depth")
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
    raw_depth = torch.stack([b["depth"] for b in items])
    # The reference frame's depth only feeds the geometry term; under augmentation the
    # next item is not the same crop, so the target's own depth stands in for it.
    raw_ref = raw_depth if args.augment else torch.stack([ds[min(i + 1, len(ds) - 1)]["depth"] for i in idx])
    depth, ref_depth = (torch.where(d > 0, d, args.no_surface_depth) for d in (raw_depth, raw_ref))
    surface, ref_surface = mask * (raw_depth > 0), ref_mask * (raw_ref > 0)
    tgt, ref = loss_images([tgt, ref], [mask, ref_mask], args.loss_images)
    median = float(raw_depth[raw_depth > 0].median())
    far = 0.04
    variants = {
        "ground_truth": (depth, ref_depth),
        "constant": (torch.full_like(depth, median), torch.full_like(ref_depth, median)),
        "far_clamped_4cm": (depth.clamp(max=far), ref_depth.clamp(max=far)),
        "far_stretched_x2": tuple(torch.where(d > far, far + 2 * (d - far), d) for d in (depth, ref_depth)),
        "scaled_x1.3": (depth * 1.3, ref_depth * 1.3),
    }
    result: dict = {"snippets": len(items), "size": args.size, "augment": args.augment,
                    "loss_images": args.loss_images, "smooth_weight": args.smooth_weight,
                    "geometry_weight": args.geometry_weight,
                    "no_surface_fraction": round(float(((raw_depth <= 0) & (mask > 0)).sum() / mask.sum()), 4),
                    "translation_mm_median": round(float(pose[:, :3].norm(dim=1).median()) * 1000, 3),
                    "depth_m_quantiles_10_50_90": [round(float(torch.quantile(raw_depth[surface > 0], q)), 4)
                                                   for q in (0.1, 0.5, 0.9)],
                    "losses": {}}
    for name, (d_t, d_r) in variants.items():
        photo, geo = photo_geometric_loss(tgt, ref, d_t, d_r, pose, K, "affine", tgt_mask=mask, ref_mask=ref_mask)
        _, geo_surface = photo_geometric_loss(tgt, ref, d_t, d_r, pose, K, "affine", tgt_mask=surface,
                                              ref_mask=ref_surface)
        smooth = edge_aware_smoothness(d_t, tgt)
        total = photo + args.geometry_weight * geo + args.smooth_weight * smooth
        result["losses"][name] = {"photo": round(photo.item(), 5), "geometry": round(geo.item(), 5),
                                  "geometry_on_surface": round(geo_surface.item(), 5),
                                  "smooth": round(smooth.item(), 5), "total": round(total.item(), 5)}
    motions = {"zero_motion": torch.zeros_like(pose),
               **{f"translation_x{f:g}": torch.cat([pose[:, :3] * f, pose[:, 3:]], 1) for f in args.translation_scales},
               "no_rotation": torch.cat([pose[:, :3], torch.zeros_like(pose[:, 3:])], 1)}
    for name, motion in motions.items():  # at the ground-truth depth
        photo, _ = photo_geometric_loss(tgt, ref, depth, ref_depth, motion, K, "affine", tgt_mask=mask,
                                        ref_mask=ref_mask)
        result["losses"][name] = {"photo": round(photo.item(), 5)}
    for name, v in result["losses"].items():
        print(f"{name:18s} " + "  ".join(f"{k} {x:.5f}" for k, x in v.items()))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
