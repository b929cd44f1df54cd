"""Do a trained pose network's translations point the right way, at test time and in training?

For each checkpoint (a run's last.pt) and a sequence with ground-truth poses (e.g. the
sim-to-real experiment's target test set, which no run trains on), the angle between each
consecutive frame pair's predicted translation and the true one, in the first frame's
coordinates (learn.metrics.translation_direction_errors: scale-free, blind to the lengths; also
after the one rotation that best maps the predicted directions onto the true ones, which takes
out a camera-frame bias that a trajectory alignment absorbs), and the median predicted
translation length (network units), and the trajectory's net rotation
(learn.metrics.net_rotation_errors: the angle between its first and last camera orientation,
degrees, beside the ground truth's: a model whose steps rotate too little loses the
sequence's turns), twice:

- eval mode: the pose network as `learn eval` runs it (stored batch-norm statistics), the
  trajectory chained from consecutive predictions as in learn.infer.predict_sequence;
- train mode: batch-norm layers normalising with each batch's statistics, batches built as in
  training (`--pairs` consecutive pairs, each in both orders), on a copy (the stored statistics
  stay as they are).

A network that points well in train mode but not in eval mode learned with batch statistics
that testing does not use (see `learn train --freeze-bn-stats`). The last line is JSON.

    python benchmarks/translation_direction.py SEQ RUN/last.pt [RUN2/last.pt ...] [--pairs 8]
"""

from __future__ import annotations

import argparse
import copy
import json

import numpy as np
import torch

from learn.data.snippets import Undistorter
from learn.evaluate import load_eval_sequences
from learn.geometry import pose_vec_to_matrix
from learn.infer import load_models, model_size, network_image, predict_sequence
from learn.metrics import net_rotation_errors, translation_direction_errors


def network_frames(seq, size: tuple[int, int]) -> torch.Tensor:
    """The sequence's frames as the networks see them (learn.infer.network_image): (N, 3, H, W)
    in [0, 1]."""
    und = Undistorter.needed_for(seq.camera)
    return torch.stack([torch.from_numpy(network_image(path, und, size)).permute(2, 0, 1).float() / 255.0
                        for path in seq.frames])


@torch.no_grad()
def train_mode_trajectory(pose_net: torch.nn.Module, frames: torch.Tensor, pairs: int) -> np.ndarray:
    """Camera-to-world poses (N, 4, 4) chained from a train-mode copy of `pose_net`: batches of
    `pairs` consecutive pairs (i, i + 1), each also in the order (i + 1, i) as training feeds them."""
    net = copy.deepcopy(pose_net).train()
    steps = []
    for k in range(0, len(frames) - 1, pairs):
        i = torch.arange(k, min(k + pairs, len(frames) - 1))
        a, b = frames[i], frames[i + 1]
        vec = net(torch.cat([a, b]), torch.cat([b, a]))[: len(i)]  # PoseNet(i, i+1): T_{i+1 <- i}
        steps += list(pose_vec_to_matrix(vec).double().numpy())
    pose, poses = np.eye(4), [np.eye(4)]
    for t in steps:
        pose = pose @ np.linalg.inv(t)
        poses.append(pose.copy())
    return np.stack(poses)


def step_lengths(poses: np.ndarray) -> np.ndarray:
    """Length of each consecutive relative translation (N - 1,)."""
    rel = np.linalg.inv(poses[:-1]) @ poses[1:]
    return np.linalg.norm(rel[:, :3, 3], axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sequence", help="a sequence folder with ground-truth poses (synth layout)")
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--pairs", type=int, default=8, help="consecutive pairs per train-mode batch")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    seq = load_eval_sequences([args.sequence])[0]
    if seq.poses is None:
        raise SystemExit(f"{args.sequence}: no ground-truth poses")
    gt = np.asarray(seq.poses)
    results = {"ground_truth": {"net_rot_deg": net_rotation_errors(gt, gt)["net_rot_gt_deg"]}}
    print(f"ground truth: net rotation {results['ground_truth']['net_rot_deg']:.1f} deg")
    for ck in args.checkpoints:
        m = load_models(ck)
        size = model_size(m.cfg, seq.camera)
        eval_poses = np.stack([p for _, _, _, p in predict_sequence(m.disp_net, m.pose_net, seq, size, progress=False)])
        train_poses = train_mode_trajectory(m.pose_net, network_frames(seq, size), args.pairs)
        row = {}
        for mode, poses in (("eval", eval_poses), ("train", train_poses)):
            d = translation_direction_errors(gt, poses)
            row[mode] = {**d, **net_rotation_errors(gt, poses), "median_length": float(np.median(step_lengths(poses)))}
            print(f"{ck}: {mode:5s} median angle {d['dir_median_deg']:6.1f} deg, mean {d['dir_mean_deg']:6.1f}, "
                  f"{100 * d['dir_share_below_45']:5.1f}% below 45; after one rotation: median "
                  f"{d['dir_aligned_median_deg']:5.1f}; median length {row[mode]['median_length']:.3g}; "
                  f"net rotation {row[mode]['net_rot_deg']:.1f} deg")
        results[ck] = row
    print(json.dumps(results))


if __name__ == "__main__":
    main()
