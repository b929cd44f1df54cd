"""Can the pose network fit the motion of its own training snippets? A diagnostic for the
supervised pose loss (learn.objective.supervision).

Trains a fresh PoseNet alone, with the supervised relative-pose loss of `learn train --variant
supervised` (both directions of every (target, reference) pair, translations in the network's
length unit), on the first `--snippets` snippets of SEQ (no augmentation), and prints every
`--every` steps the mean rotation error (degrees) and translation error (mm) on those same
snippets; the last line (JSON) adds zero motion's (the snippets' own mean motion). A network that cannot beat zero
motion on the data it is trained on has not learned the motion. `--unit-m` sets the network's
length unit (default learn.objective.SUPERVISED_UNIT_M, 0.01 m): the PoseNet's outputs are
0.01 x a 1x1 convolution, so a unit of 0.01 m asks for raw outputs of about 100 per cm of motion.
`--output-scale` replaces that 0.01 (learn.models.posenet.PoseDecoder.output_scale): rotations
of a few degrees per frame, as a capsule's, ask for raw outputs of about 4 per 2.5 degrees at
0.01. `--held-out SEQ2` also scores the same number of snippets of another sequence (is the
motion learned, or the training snippets remembered?). The last line is JSON.

    python benchmarks/pose_fit.py SEQ [--size 64] [--snippets 32] [--steps 400] [--every 50]
        [--output-scale 0.01] [--held-out SEQ2]
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from learn.data.sequence import find_sequences
from learn.data.snippets import SnippetDataset
from learn.geometry import pose_vec_to_matrix
from learn.losses.supervised import relative_pose_loss
from learn.models import PoseNet
from learn.objective import SUPERVISED_UNIT_M, network_translation_in_metres


def pair_inputs(batch: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Both directions of every (target, reference) pair of a batch: img1, img2 (2 n_ref B, 3,
    H, W) and the ground-truth transforms img1 -> img2 (2 n_ref B, 4, 4)."""
    tgt, refs, rel = batch["tgt"], batch["refs"], batch["rel_poses"]
    a, b, t = [], [], []
    for j in range(refs.shape[1]):
        a += [tgt, refs[:, j]]
        b += [refs[:, j], tgt]
        t += [rel[:, j], torch.linalg.inv(rel[:, j])]
    return torch.cat(a), torch.cat(b), torch.cat(t)


def errors(pred: torch.Tensor, gt: torch.Tensor) -> tuple[float, float]:
    """Mean rotation error (degrees) and translation error (mm) of (N, 4, 4) transforms."""
    rel = pred[:, :3, :3].transpose(1, 2) @ gt[:, :3, :3]
    cos = ((rel.diagonal(dim1=1, dim2=2).sum(-1) - 1) / 2).clamp(-1, 1)
    rot = torch.rad2deg(torch.arccos(cos)).mean().item()
    trans = (pred[:, :3, 3] - gt[:, :3, 3]).norm(dim=1).mean().item() * 1000
    return rot, trans


def snippet_pairs(seq: str, size: int, snippets: int, batch: int) -> tuple[int, list[tuple[torch.Tensor, ...]]]:
    """How many snippets, and `pair_inputs` of the first `snippets` snippets of one sequence, `batch` snippets each."""
    data = SnippetDataset(find_sequences([seq]), (size, size), 1, augment=False, with_poses=True)
    items = [data[i] for i in range(min(snippets, len(data)))]
    keys = ("tgt", "refs", "rel_poses")
    return len(items), [pair_inputs({k: torch.stack([it[k] for it in items[i:i + batch]]) for k in keys})
                        for i in range(0, len(items), batch)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("seq")
    parser.add_argument("--size", type=int, default=64)
    parser.add_argument("--snippets", type=int, default=32)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--every", type=int, default=50)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--unit-m", type=float, default=SUPERVISED_UNIT_M)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--output-scale", type=float, default=0.01, help="the pose decoder's output multiplier")
    parser.add_argument("--held-out", help="another sequence, scored on as many snippets (not trained on)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    n, pairs = snippet_pairs(args.seq, args.size, args.snippets, args.batch)
    held = snippet_pairs(args.held_out, args.size, args.snippets, args.batch)[1] if args.held_out else None
    all_gt = torch.cat([t for _, _, t in pairs])
    zero_rot, zero_trans = errors(torch.eye(4).expand_as(all_gt), all_gt)
    pose_net = PoseNet(attention="paper")
    pose_net.decoder.output_scale = args.output_scale
    optimizer = torch.optim.Adam(pose_net.parameters(), lr=args.lr)
    curve, start = [], time.perf_counter()
    for step in range(1, args.steps + 1):
        img1, img2, gt = pairs[(step - 1) % len(pairs)]
        pose_net.train()
        loss = relative_pose_loss(network_translation_in_metres(pose_net(img1, img2), args.unit_m), gt)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if step % args.every == 0 or step == args.steps:
            pose_net.eval()
            with torch.no_grad():
                pred = torch.cat([pose_vec_to_matrix(network_translation_in_metres(pose_net(a, b), args.unit_m))
                                  for a, b, _ in pairs])
            rot, trans = errors(pred, all_gt)
            curve.append({"step": step, "loss": round(loss.item(), 4), "rot_err_deg": round(rot, 3),
                          "trans_err_mm": round(trans, 3), "seconds": round(time.perf_counter() - start, 1)})
            if held is not None:
                with torch.no_grad():
                    pred = torch.cat([pose_vec_to_matrix(network_translation_in_metres(pose_net(a, b), args.unit_m))
                                      for a, b, _ in held])
                rot, trans = errors(pred, torch.cat([t for _, _, t in held]))
                curve[-1] |= {"held_out_rot_err_deg": round(rot, 3), "held_out_trans_err_mm": round(trans, 3)}
            print(curve[-1], flush=True)
    out = {"seq": args.seq, "size": args.size, "snippets": n, "lr": args.lr, "unit_m": args.unit_m,
           "output_scale": args.output_scale, "zero_motion_rot_err_deg": round(zero_rot, 3),
           "zero_motion_trans_err_mm": round(zero_trans, 3)}
    if held is not None:
        held_gt = torch.cat([t for _, _, t in held])
        rot, trans = errors(torch.eye(4).expand_as(held_gt), held_gt)
        out |= {"held_out": args.held_out, "held_out_zero_motion_rot_err_deg": round(rot, 3),
                "held_out_zero_motion_trans_err_mm": round(trans, 3)}
    print(json.dumps(out | {"curve": curve}))


if __name__ == "__main__":
    main()
