"""Datasets over synth output, and the losses on a rendered ground-truth pair."""

import shutil

import numpy as np
import pytest
import torch

from learn.data.sequence import DataError, find_sequences, load_sequence
from learn.data.snippets import SnippetDataset, Undistorter, flip_intrinsics, scale_intrinsics, split_train_val
from learn.losses import photo_geometric_loss
from synth.geometry.transforms import invert_pose
from synth.io.images import read_depth_exr
from synth.io.poses import read_vrcaps_csv


def test_scale_and_flip_intrinsics_follow_pixel_centres():
    K = np.array([[100.0, 2.0, 49.5], [0.0, 90.0, 39.5], [0.0, 0.0, 1.0]])
    half = scale_intrinsics(K, 0.5, 0.5)
    # The image centre stays the centre: (99 / 2, 79 / 2) -> (49 / 2, 39 / 2).
    assert half[0, 2] == pytest.approx(24.5) and half[1, 2] == pytest.approx(19.5)
    assert half[0, 0] == 50 and half[0, 1] == 1
    flipped = flip_intrinsics(K, 100)
    x = np.array([0.2, -0.1, 1.0])
    u = K @ x
    uf = flipped @ (x * [-1, 1, 1])
    assert uf[0] == pytest.approx(99 - u[0]) and uf[1] == pytest.approx(u[1])


def test_snippets_shapes_and_augmentation_is_deterministic(small_sequence):
    seqs = find_sequences([small_sequence.parent])
    ds = SnippetDataset(seqs, (64, 96), augment=True, seed=1, with_depth=True)
    assert len(ds) == 2  # 4 frames, skip 1 -> targets 1 and 2
    item = ds[0]
    assert item["tgt"].shape == (3, 64, 96) and item["refs"].shape == (2, 3, 64, 96)
    assert item["K"].shape == (3, 3) and item["depth"].shape == (1, 64, 96)
    assert 0 <= item["tgt"].min() and item["tgt"].max() <= 1
    again = ds[0]
    torch.testing.assert_close(item["tgt"], again["tgt"])
    ds.set_epoch(1)
    assert not torch.equal(ds[0]["K"], item["K"])  # new epoch, new scale-crop


def test_undistortion_mask_covers_the_frame(small_sequence):
    seq = load_sequence(small_sequence)
    und = Undistorter.for_camera(seq.camera)
    assert und.mask.shape == (320, 320) and und.mask.mean() > 0.95


def test_split_by_sequence_or_by_block(small_sequence):
    seq = load_sequence(small_sequence)
    train, tr, val, vr = split_train_val([seq, seq, seq, seq, seq])
    assert len(train) == 4 and len(val) == 1
    train, tr, val, vr = split_train_val([seq])
    assert tr[0][1] == vr[0][0]


def test_bad_data_errors_name_the_file(small_sequence, tmp_path):
    bad = tmp_path / "seq"
    shutil.copytree(small_sequence, bad)
    (bad / "Frames" / "image_000001.png").unlink()
    with pytest.raises(DataError, match="image_000001.png"):
        load_sequence(bad)
    shutil.rmtree(bad)
    shutil.copytree(small_sequence, bad)
    (bad / "cam.txt").unlink()
    with pytest.raises(DataError, match="cam.txt"):
        load_sequence(bad)
    shutil.rmtree(bad)
    shutil.copytree(small_sequence, bad)
    csv = next((bad / "Poses").glob("*.csv"))
    csv.write_text("\n".join(csv.read_text().splitlines()[:-1]) + "\n")
    with pytest.raises(DataError, match="pose rows"):
        load_sequence(bad)
    shutil.rmtree(bad)
    shutil.copytree(small_sequence, bad)
    import cv2
    cv2.imwrite(str(bad / "Frames" / "image_000002.png"), np.zeros((10, 12, 3), np.uint8))
    with pytest.raises(DataError, match="image_000002.png"):
        load_sequence(bad)
    with pytest.raises(DataError, match="holds no sequence"):
        find_sequences([tmp_path / "seq" / "Frames"])


def test_losses_minimal_on_ground_truth_warp_of_a_rendered_pair(small_sequence):
    seq = load_sequence(small_sequence)
    ds = SnippetDataset([seq], (160, 160), with_depth=True)
    item = ds[0]  # target frame 1, references 0 and 2
    _, poses = read_vrcaps_csv(seq.poses_csv)
    und = Undistorter.for_camera(seq.camera)
    import cv2

    ref_depth = cv2.resize(und.depth(read_depth_exr(seq.depths[2])), (160, 160), interpolation=cv2.INTER_NEAREST)
    tgt, ref = item["tgt"][None], item["refs"][1][None]
    tgt_depth, ref_depth = item["depth"][None], torch.from_numpy(ref_depth)[None, None]
    # Nearest-resized GT depth has holes only where there is no surface; fill for the warp.
    T = torch.from_numpy(invert_pose(poses[2]) @ poses[1]).float()[None]  # target -> reference camera
    K = item["K"][None]
    kw = {"tgt_mask": item["mask"][None], "ref_mask": item["ref_masks"][1][None]}
    photo_true, geo_true = photo_geometric_loss(tgt, ref, tgt_depth, ref_depth, T, K, **kw)
    wrong = T.clone()
    wrong[:, :3, 3] += torch.tensor([0.004, -0.003, 0.0])
    photo_wrong, geo_wrong = photo_geometric_loss(tgt, ref, tgt_depth, ref_depth, wrong, K, **kw)
    photo_none, _ = photo_geometric_loss(tgt, ref, tgt_depth, ref_depth, torch.eye(4)[None], K, **kw)
    assert geo_true < 0.02
    assert photo_true < 0.6 * photo_wrong and photo_true < 0.6 * photo_none
    assert geo_true < geo_wrong


@pytest.mark.parametrize("preset", ["pillcam", "mirocam", "pillcam-fisheye", "highcam"])
def test_undistortion_mask_reads_only_frame_pixels_with_content(preset):
    """Every masked pinhole pixel samples (bilinearly) only frame pixels the renderer fills.
    The PillCam fit folds (r = 1.34) inside its image circle: there the circle test alone let
    about 9% of the mask read black pixels, a dotted arc in every training image."""
    import cv2

    from synth.resources import load_camera

    camera = load_camera(preset)
    und = Undistorter.for_camera(camera)
    footprint = cv2.remap(camera.valid_pixels().astype(np.float32), und.map_x, und.map_y, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT)
    inside = und.mask > 0
    assert inside.mean() > 0.3 and footprint[inside].min() >= 0.999
