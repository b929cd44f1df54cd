import numpy as np
import pytest
import torch

from learn.geometry import InverseWarp, euler_to_matrix, inverse_warp, matrix_to_pose_vec, pose_vec_to_matrix
from learn.losses import (
    SSIM,
    BrightnessAlignment,
    PhotoGeometricLoss,
    align_brightness,
    edge_aware_smoothness,
    photo_geometric_loss,
)
from learn.losses.ssim import ssim

torch.manual_seed(0)
K = torch.tensor([[[60.0, 0.0, 31.5], [0.0, 60.0, 23.5], [0.0, 0.0, 1.0]]])


def test_euler_matrix_is_rotation_and_matches_axis_order():
    ang = torch.tensor([[0.3, -0.2, 0.5]])
    R = euler_to_matrix(ang)[0]
    torch.testing.assert_close(R @ R.T, torch.eye(3), atol=1e-6, rtol=0)
    rx = euler_to_matrix(torch.tensor([[0.3, 0.0, 0.0]]))[0]
    ry = euler_to_matrix(torch.tensor([[0.0, -0.2, 0.0]]))[0]
    rz = euler_to_matrix(torch.tensor([[0.0, 0.0, 0.5]]))[0]
    torch.testing.assert_close(R, rx @ ry @ rz)


def test_identity_warp_returns_input():
    img = torch.rand(2, 3, 48, 64)
    depth = torch.rand(2, 1, 48, 64) + 0.5
    warped, valid, computed, projected = inverse_warp(img, depth, depth, torch.zeros(2, 6), K.repeat(2, 1, 1))
    torch.testing.assert_close(warped, img, atol=1e-4, rtol=0)
    assert valid.all()
    module_out = InverseWarp()(img, depth, depth, torch.zeros(2, 6), K.repeat(2, 1, 1))[0]
    torch.testing.assert_close(module_out, warped, atol=1e-4, rtol=0)
    # float32 K^-1 then K round trip: errors of a few 1e-5 pixels / metres
    torch.testing.assert_close(computed, depth, atol=1e-4, rtol=0)
    torch.testing.assert_close(projected, depth, atol=1e-4, rtol=0)


def test_known_translation_on_a_plane_moves_pixels_as_geometry_says():
    # Plane at z = 2; reference camera 0.1 to the right of the target camera: target points
    # have x_ref = x - 0.1, so a target pixel u samples the reference at u - f * 0.1 / 2 = u - 3.
    h, w = 48, 64
    ref = torch.zeros(1, 1, h, w)
    ref[..., 20] = 1.0  # a bright column at u = 20 in the reference
    depth = torch.full((1, 1, h, w), 2.0)
    pose = torch.tensor([[-0.1, 0.0, 0.0, 0.0, 0.0, 0.0]])
    warped, valid, _, _ = inverse_warp(ref, depth, depth, pose, K)
    col = warped[0, 0, 10].argmax().item()
    assert col == 23
    assert valid[0, 0, :, :3].sum() == 0 and valid[0, 0, :, 3:].all()  # left columns leave the image


def test_ssim_of_image_with_itself_is_one():
    x = torch.rand(1, 3, 32, 32)
    torch.testing.assert_close(ssim(x, x), torch.ones_like(x), atol=1e-5, rtol=0)
    assert SSIM()(x, x).abs().max() < 1e-5
    assert SSIM()(x, torch.rand_like(x)).mean() > 0.2


@pytest.mark.parametrize("a, c", [(0.6, 0.1), (1.4, -0.2)])
def test_affine_brightness_alignment_removes_a_known_change_exactly(a, c):
    target = torch.rand(2, 3, 16, 16)
    warped = (target - c) / a  # target = a * warped + c
    valid = torch.ones(2, 1, 16, 16)
    torch.testing.assert_close(align_brightness(warped, target, valid, "affine"), target, atol=1e-5, rtol=0)
    assert (align_brightness(warped, target, valid, "none") - target).abs().mean() > 0.01
    torch.testing.assert_close(BrightnessAlignment()(warped, target, valid), target, atol=1e-5, rtol=0)
    with pytest.raises(ValueError, match="allowed"):
        align_brightness(warped, target, valid, "magic")


def test_smoothness_zero_for_constant_depth_and_has_gradient():
    img = torch.rand(1, 3, 16, 16)
    assert edge_aware_smoothness(torch.ones(1, 1, 16, 16), img) == 0
    d = torch.rand(1, 1, 16, 16, requires_grad=True)
    edge_aware_smoothness(d, img).backward()
    assert d.grad is not None and d.grad.abs().sum() > 0
    with pytest.raises(ValueError):
        edge_aware_smoothness(torch.ones(1, 2, 16, 16), img)


def test_photometric_loss_shapes_gradient_and_module():
    tgt, ref = torch.rand(2, 3, 32, 32), torch.rand(2, 3, 32, 32)
    depth = (torch.rand(2, 1, 32, 32) + 1.0).requires_grad_()
    pose = torch.zeros(2, 6, requires_grad=True)
    k = K.repeat(2, 1, 1)
    photo, geo = photo_geometric_loss(tgt, ref, depth, depth.detach(), pose, k)
    assert photo.ndim == 0 and geo.ndim == 0
    (photo + geo).backward()
    assert depth.grad is not None and pose.grad is not None
    p2, g2 = PhotoGeometricLoss("none")(tgt, ref, depth.detach(), depth.detach(), pose.detach(), k)
    assert torch.isfinite(p2) and torch.isfinite(g2)


def test_pose_matrix_round_trip():
    vec = torch.tensor([[0.01, -0.02, 0.03, 0.1, -0.05, 0.2]])
    T = pose_vec_to_matrix(vec)
    assert T.shape == (1, 4, 4)
    torch.testing.assert_close(T[0, :3, 3], vec[0, :3])
    torch.testing.assert_close(torch.linalg.det(T[0, :3, :3]), torch.tensor(1.0))
    with pytest.raises(ValueError):
        pose_vec_to_matrix(torch.zeros(1, 5))
    assert np.isfinite(T.numpy()).all()


def test_scale_invariant_log_loss_ignores_scale_and_invalid_pixels():
    from learn.losses.supervised import ScaleInvariantLogLoss, scale_invariant_log_loss

    gt = torch.rand(2, 1, 8, 8) * 0.1 + 0.01
    gt[0, 0, :2] = 0.0  # no ground truth there
    assert scale_invariant_log_loss(3.0 * gt.clamp_min(1e-3), gt, lam=1.0).abs() < 1e-6
    pred = (gt.clamp_min(1e-3) * torch.exp(0.3 * torch.randn_like(gt))).requires_grad_(True)
    loss = ScaleInvariantLogLoss()(pred, gt)
    assert loss > 0 and loss.shape == ()
    loss.backward()
    assert torch.isfinite(pred.grad).all() and (pred.grad[0, 0, :2] == 0).all()
    with pytest.raises(ValueError, match="same shape"):
        scale_invariant_log_loss(pred, gt[:, :, :4])


def test_relative_pose_loss_is_zero_at_the_truth_and_has_gradients():
    from learn.geometry import pose_vec_to_matrix
    from learn.losses.supervised import RelativePoseLoss

    vec = torch.tensor([[0.01, -0.02, 0.005, 0.1, -0.05, 0.2]])
    gt = pose_vec_to_matrix(vec)
    loss = RelativePoseLoss()
    assert loss(vec, gt) < 1e-5
    pred = (vec + 0.01).requires_grad_(True)
    value = loss(pred, gt)
    value.backward()
    assert value > 0.1 and torch.isfinite(pred.grad).all() and pred.grad.abs().sum() > 0


def test_matrix_to_pose_vec_inverts_pose_vec_to_matrix():
    gen = torch.Generator().manual_seed(3)
    vec = torch.cat([torch.randn(64, 3, generator=gen), (torch.rand(64, 3, generator=gen) - 0.5) * 2.8], 1)
    vec = vec.double()
    torch.testing.assert_close(matrix_to_pose_vec(pose_vec_to_matrix(vec)), vec)
    with pytest.raises(ValueError, match="4, 4"):
        matrix_to_pose_vec(torch.eye(3)[None])


# --- the objective: a list of weighted, named terms ------------------------------------------


def _snippet_batch(b: int = 2, n_ref: int = 2, size: int = 64) -> dict:
    g = torch.Generator().manual_seed(5)
    K = torch.tensor([[32.0, 0, 31.5], [0, 32.0, 31.5], [0, 0, 1]]).repeat(b, 1, 1)
    return {"tgt": torch.rand(b, 3, size, size, generator=g), "refs": torch.rand(b, n_ref, 3, size, size, generator=g),
            "mask": torch.ones(b, 1, size, size), "ref_masks": torch.ones(b, n_ref, 1, size, size), "K": K}


@torch.no_grad()
def test_objective_total_is_the_weighted_sum_of_its_named_terms():
    from learn.config import TrainConfig
    from learn.objective import LossTerm, objective_terms, snippet_losses
    from learn.train import build_models

    cfg = TrainConfig(size=(64, 64), smooth_weight=0.3)
    disp_net, pose_net = build_models(cfg)
    disp_net.eval()
    pose_net.eval()
    terms = objective_terms(cfg)
    assert [(t.name, t.weight) for t in terms] == [("photo", 1.0), ("smooth", 0.3), ("geometry", 0.5)]
    batch = _snippet_batch()
    losses = snippet_losses(disp_net, pose_net, batch, cfg)
    assert list(losses) == ["total", "photo", "smooth", "geometry"]  # each term logged by name
    assert losses["total"] == 1.0 * losses["photo"] + 0.3 * losses["smooth"] + 0.5 * losses["geometry"]
    # One more entry: the total grows by weight * value and the new term is logged.
    extra = LossTerm("mean_depth", 0.25, lambda out: out.depths[0].mean())
    more = snippet_losses(disp_net, pose_net, batch, cfg, terms=[*terms, extra])
    assert set(more) == {"total", "photo", "smooth", "geometry", "mean_depth"}
    torch.testing.assert_close(more["total"], losses["total"] + 0.25 * more["mean_depth"])
    assert more["mean_depth"] > 0


@torch.no_grad()
def test_supervised_objective_terms():
    from learn.config import TrainConfig
    from learn.objective import objective_terms, snippet_losses
    from learn.train import build_models

    cfg = TrainConfig(size=(64, 64), variant="supervised", pose_weight=2.0)
    assert [(t.name, t.weight) for t in objective_terms(cfg)] == [("depth", 1.0), ("pose", 2.0)]
    disp_net, pose_net = build_models(cfg)
    disp_net.eval()
    pose_net.eval()
    batch = _snippet_batch()
    batch["depth"] = torch.rand(2, 1, 64, 64, generator=torch.Generator().manual_seed(1)) + 0.01
    batch["rel_poses"] = torch.eye(4).repeat(2, 2, 1, 1)
    losses = snippet_losses(disp_net, pose_net, batch, cfg)
    assert list(losses) == ["total", "depth", "pose"]
    assert losses["total"] == losses["depth"] + 2.0 * losses["pose"]


# The public Endo-SfMLearner / SC-SfMLearner loss arithmetic, written out (its SSIM module, its
# get_smooth_loss, the pairwise loss without brightness alignment), on the networks' normalised
# inputs (x - 0.45) / 0.225. Its mean_on_mask is 0 below 10,000 valid pixels: the pair has more.
def _public_ssim(x, y):
    pool = torch.nn.AvgPool2d(3, 1)
    x, y = torch.nn.ReflectionPad2d(1)(x), torch.nn.ReflectionPad2d(1)(y)
    mu_x, mu_y = pool(x), pool(y)
    sigma_x, sigma_y, sigma_xy = pool(x ** 2) - mu_x ** 2, pool(y ** 2) - mu_y ** 2, pool(x * y) - mu_x * mu_y
    n = (2 * mu_x * mu_y + 0.01 ** 2) * (2 * sigma_xy + 0.03 ** 2)
    d = (mu_x ** 2 + mu_y ** 2 + 0.01 ** 2) * (sigma_x + sigma_y + 0.03 ** 2)
    return torch.clamp((1 - n / d) / 2, 0, 1)


def _public_smooth(disp, img):
    norm = disp / (disp.mean(2, True).mean(3, True) + 1e-7)
    gx, gy = (norm[:, :, :, :-1] - norm[:, :, :, 1:]).abs(), (norm[:, :, :-1, :] - norm[:, :, 1:, :]).abs()
    ix = (img[:, :, :, :-1] - img[:, :, :, 1:]).abs().mean(1, keepdim=True)
    iy = (img[:, :, :-1, :] - img[:, :, 1:, :]).abs().mean(1, keepdim=True)
    return (gx * torch.exp(-ix)).mean() + (gy * torch.exp(-iy)).mean()


def _public_pair(tgt_n, ref_n, tgt_depth, ref_depth, pose, k):
    warped, valid, computed, projected = inverse_warp(ref_n, tgt_depth, ref_depth, pose, k)
    diff_depth = ((computed - projected).abs() / (computed + projected)).clamp(0, 1)
    diff = 0.15 * (tgt_n - warped).abs().clamp(0, 1) + 0.85 * _public_ssim(tgt_n, warped)
    diff = diff * (1 - diff_depth)
    mask = valid.expand_as(diff)
    assert mask.sum() > 10000
    return (diff * mask).sum() / mask.sum(), (diff_depth * valid).sum() / valid.sum()


def test_default_loss_images_give_the_public_loss_scale():
    from learn.objective import loss_images

    g = torch.Generator().manual_seed(3)
    base = torch.nn.functional.interpolate(torch.rand(1, 3, 16, 16, generator=g), size=(128, 128), mode="bilinear")
    tgt, ref = base, (base * 0.9 + 0.05).roll(2, dims=3)
    depth = 0.05 + 0.01 * torch.rand(1, 1, 128, 128, generator=g)
    pose = torch.tensor([[0.001, -0.0005, 0.002, 0.003, -0.002, 0.001]])
    k = torch.tensor([[[100.0, 0.0, 63.5], [0.0, 100.0, 63.5], [0.0, 0.0, 1.0]]])
    ones = torch.ones(1, 1, 128, 128)
    tgt_n, ref_n = loss_images([tgt, ref], [ones, ones], "normalised")
    torch.testing.assert_close(tgt_n, (tgt - 0.45) / 0.225)
    ours = photo_geometric_loss(tgt_n, ref_n, depth, depth, pose, k, "none")
    public = _public_pair((tgt - 0.45) / 0.225, (ref - 0.45) / 0.225, depth, depth, pose, k)
    for a, b in zip(ours, public, strict=True):
        torch.testing.assert_close(a, b, atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(edge_aware_smoothness(depth, tgt_n), _public_smooth(depth, (tgt - 0.45) / 0.225))
    unit = photo_geometric_loss(tgt, ref, depth, depth, pose, k, "none")[0]
    assert float(ours[0]) > 1.5 * float(unit)  # the [0, 1] form weighs the photometric term less
    assert loss_images([tgt], [ones], "unit")[0] is tgt


def test_normalised_loss_images_put_out_of_frame_pixels_at_the_out_of_view_grey():
    from learn.objective import loss_images

    frame, mask = torch.rand(2, 3, 8, 8), torch.ones(2, 1, 8, 8)
    mask[:, :, :2] = 0
    (n,) = loss_images([frame], [mask], "normalised")
    assert torch.all(n[:, :, :2] == 0)
    torch.testing.assert_close(n[:, :, 2:], (frame[:, :, 2:] - 0.45) / 0.225)
    # grid_sample's zero padding of a normalised image is the same grey
    warped, *_ = inverse_warp(n, torch.ones(2, 1, 8, 8), torch.ones(2, 1, 8, 8),
                              torch.tensor([[0.5, 0, 0, 0, 0, 0]] * 2), K.repeat(2, 1, 1))
    assert float(warped[..., -1].abs().max()) == 0.0


def test_monodepth2_min_reprojection_auto_masking_and_validity():
    from learn.losses.monodepth2 import min_reprojection_loss, reprojection_error

    g = torch.Generator().manual_seed(1)
    tgt = torch.rand(2, 3, 16, 16, generator=g)
    other = torch.rand(2, 3, 16, 16, generator=g)
    ones = torch.ones(2, 1, 16, 16)
    # Each pixel takes the better source: A right on the left half, B on the right half.
    a, b = other.clone(), other.clone()
    a[..., :8], b[..., 8:] = tgt[..., :8], tgt[..., 8:]
    assert float(min_reprojection_loss(tgt, [other, other], [a, b], [ones, ones], automask=False)) < 0.2 * float(
        reprojection_error(other, tgt).mean())
    exact = tgt.clone()
    assert float(min_reprojection_loss(tgt, [other], [exact], [ones], automask=False)) == pytest.approx(0, abs=1e-6)
    # A static scene: the unwarped source already equals the target, so auto-masking makes
    # every pixel cost only the identity error (~0), whatever the warp.
    assert float(min_reprojection_loss(tgt, [tgt], [other], [ones])) < 1e-4
    assert float(min_reprojection_loss(tgt, [tgt], [other], [ones], automask=False)) > 0.05
    # A warp that leaves the image does not count; no valid pixel anywhere: 0.
    half = ones.clone()
    half[..., 8:] = 0
    wrong = torch.rand(2, 3, 16, 16, generator=g)
    wrong[..., :9] = tgt[..., :9]  # SSIM windows of the valid columns 0-7 reach column 8
    assert float(min_reprojection_loss(tgt, [other], [wrong], [half], automask=False)) == pytest.approx(0, abs=1e-6)
    assert float(min_reprojection_loss(tgt, [other], [wrong], [ones * 0], automask=False)) == 0.0
    warped = other.clone().requires_grad_()
    min_reprojection_loss(tgt, [other], [warped], [ones]).backward()
    assert warped.grad is not None and torch.isfinite(warped.grad).all()


def test_monodepth2_tie_breaking_noise_is_a_fixed_pattern_that_draws_nothing():
    """The auto-mask noise is one fixed per-pixel pattern: the same every call and for every
    sample (so a batch split over ranks gets what one process gets), and torch's random state
    is left as it was."""
    from learn.losses.monodepth2 import min_reprojection_loss, tie_breaking_noise

    x = torch.zeros(4, 3, 8, 10)
    state = torch.random.get_rng_state()
    noise = tie_breaking_noise(x)
    assert torch.equal(torch.random.get_rng_state(), state)
    assert noise.shape == (1, 1, 8, 10) and torch.equal(noise, tie_breaking_noise(x[:1]))
    assert 0.5 < float(noise.std()) < 1.5 and len(noise.unique()) == 80  # distinct values: ties broken
    g = torch.Generator().manual_seed(2)
    tgt, src, warped = (torch.rand(4, 3, 16, 16, generator=g) for _ in range(3))
    ones = torch.ones(4, 1, 16, 16)
    whole = min_reprojection_loss(tgt, [src], [warped], [ones])
    halves = [min_reprojection_loss(tgt[i:i + 2], [src[i:i + 2]], [warped[i:i + 2]], [ones[:2]]) for i in (0, 2)]
    assert float(whole) == pytest.approx(float(sum(halves)) / 2, rel=1e-6)


def test_monodepth2_objective_terms():
    from learn.config import TrainConfig
    from learn.objective import MONODEPTH2_SMOOTH_WEIGHT, objective_terms, snippet_losses
    from learn.train import build_models

    cfg = TrainConfig(variant="monodepth2", size=(64, 64))
    assert [t.name for t in objective_terms(cfg)] == ["photo", "smooth"] and cfg.attention is None
    disp, pose = build_models(cfg)
    b = 2
    k = torch.tensor([[32.0, 0, 31.5], [0, 32.0, 31.5], [0, 0, 1]]).repeat(b, 1, 1)
    batch = {"tgt": torch.rand(b, 3, 64, 64), "refs": torch.rand(b, 2, 3, 64, 64), "mask": torch.ones(b, 1, 64, 64),
             "ref_masks": torch.ones(b, 2, 1, 64, 64), "K": k}
    losses = snippet_losses(disp, pose, batch, cfg)
    torch.testing.assert_close(losses["total"], losses["photo"] + MONODEPTH2_SMOOTH_WEIGHT * losses["smooth"])
    losses["total"].backward()
    heads = [m.weight.grad for m in disp.dispconvs.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(heads) == 4 and all(g is not None for g in heads)  # every scale is trained


def test_sfmlearner_losses():
    from learn.losses.sfmlearner import explainability_regulariser, explained_l1, second_order_smoothness

    g = torch.Generator().manual_seed(2)
    tgt, warped = torch.rand(2, 3, 8, 8, generator=g), torch.rand(2, 3, 8, 8, generator=g)
    ones = torch.ones(2, 1, 8, 8)
    torch.testing.assert_close(explained_l1(tgt, warped, ones, ones), (tgt - warped).abs().mean())
    assert float(explained_l1(tgt, warped, ones * 0, ones)) == 0.0  # explaining everything away...
    assert float(explainability_regulariser(ones)) == pytest.approx(0, abs=1e-6)
    assert float(explainability_regulariser(ones * 0.5)) == pytest.approx(np.log(2), rel=1e-6)  # ...costs this
    v, u = torch.meshgrid(torch.arange(8.0), torch.arange(8.0), indexing="ij")
    plane = (0.3 * u + 0.2 * v + 1)[None, None]  # second differences of a plane are 0
    assert float(second_order_smoothness(plane)) == pytest.approx(0, abs=1e-6)
    assert float(second_order_smoothness(plane + (u**2)[None, None])) > 1.0


def test_sfmlearner_objective_terms_and_explainability_masks():
    from learn.config import TrainConfig
    from learn.objective import objective_terms, snippet_losses
    from learn.train import build_models

    cfg = TrainConfig(variant="sfmlearner", size=(64, 64))
    assert [(t.name, t.weight) for t in objective_terms(cfg)] == [("photo", 1.0), ("smooth", 0.5), ("explain", 0.2)]
    disp, pose = build_models(cfg)
    assert hasattr(pose, "explainability") and not hasattr(build_models(TrainConfig())[1], "explainability")
    b = 2
    k = torch.tensor([[32.0, 0, 31.5], [0, 32.0, 31.5], [0, 0, 1]]).repeat(b, 1, 1)
    batch = {"tgt": torch.rand(b, 3, 64, 64), "refs": torch.rand(b, 2, 3, 64, 64), "mask": torch.ones(b, 1, 64, 64),
             "ref_masks": torch.ones(b, 2, 1, 64, 64), "K": k}
    losses = snippet_losses(disp, pose, batch, cfg)
    torch.testing.assert_close(losses["total"], losses["photo"] + 0.5 * losses["smooth"] + 0.2 * losses["explain"])
    losses["total"].backward()
    assert all(p.grad is not None for p in pose.explainability.parameters())


def test_supervised_networks_represent_capsule_depths_inside_the_disparity_range():
    """The supervised objective reads the networks' lengths in SUPERVISED_UNIT_M: DispNet's
    disparity range must cover 1 mm to 1 m there (in metres its floor, 0.1 m, lay above most
    capsule depths and the depth network saturated at the floor on ex-vivo data)."""
    from learn.models.dispnet import DispNet
    from learn.objective import SUPERVISED_UNIT_M, network_translation_in_metres

    net = DispNet()
    nearest, farthest = SUPERVISED_UNIT_M / (net.alpha + net.beta), SUPERVISED_UNIT_M / net.beta
    assert nearest <= 0.001 and farthest >= 1.0
    vec = torch.tensor([[0.3, -0.2, 0.5, 0.1, -0.05, 0.2]])  # translation in the network's unit
    metres = network_translation_in_metres(vec)
    torch.testing.assert_close(metres[:, :3], vec[:, :3] * SUPERVISED_UNIT_M)
    torch.testing.assert_close(metres[:, 3:], vec[:, 3:])
