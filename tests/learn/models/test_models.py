"""Shape, weight-loading and gradient checks for learn.models (CPU, small inputs)."""

from __future__ import annotations

import pytest
import torch

from learn.models import DispNet, PoseNet, ResNet18Encoder, SpatialAttention, load_imagenet_weights

BN_KEYS = ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")


def torchvision_resnet18_keys() -> set[str]:
    """State-dict keys of torchvision's resnet18 without fc.weight / fc.bias, generated from its structure."""
    keys = {"conv1.weight", *(f"bn1.{k}" for k in BN_KEYS)}
    for layer in range(1, 5):
        for block in range(2):
            p = f"layer{layer}.{block}"
            keys |= {f"{p}.conv1.weight", f"{p}.conv2.weight"}
            keys |= {f"{p}.bn{i}.{k}" for i in (1, 2) for k in BN_KEYS}
            if layer > 1 and block == 0:
                keys.add(f"{p}.downsample.0.weight")
                keys |= {f"{p}.downsample.1.{k}" for k in BN_KEYS}
    return keys


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


def test_encoder_feature_shapes() -> None:
    enc = ResNet18Encoder(3)
    feats = enc(torch.randn(2, 3, 128, 160))
    assert enc.num_ch_enc == [64, 64, 128, 256, 512]
    assert len(feats) == 5
    for f, c, s in zip(feats, enc.num_ch_enc, (2, 4, 8, 16, 32), strict=True):
        assert f.shape == (2, c, 128 // s, 160 // s)


def test_encoder_keys_match_torchvision() -> None:
    # torchvision resnet18 has 122 keys: conv1 (1) + bn1 (5) + layer1 (2 x 12) + layers 2-4 (3 x (18 + 12)) + fc (2).
    expected = torchvision_resnet18_keys()
    assert len(expected) == 120
    keys = set(ResNet18Encoder(3).state_dict())
    assert keys == expected
    for k in ("layer1.0.conv1.weight", "layer2.0.downsample.0.weight", "layer2.0.downsample.1.running_mean",
              "bn1.num_batches_tracked", "layer4.1.bn2.running_var"):
        assert k in keys
    assert not any(k.startswith("fc.") for k in keys)
    assert ResNet18Encoder(3).layer1[0].downsample is None


def test_encoder_keys_with_stem_attention() -> None:
    enc = ResNet18Encoder(6, stem_attention=SpatialAttention(variant="paper"))
    keys = set(enc.state_dict())
    extra = keys - torchvision_resnet18_keys()
    assert extra and all(k.startswith("stem_attention.") for k in extra)


def _fake_torchvision_file(tmp_path, wrap: str | None = None):
    src = ResNet18Encoder(3)
    with torch.no_grad():
        for p in src.parameters():
            p.normal_()
    state = dict(src.state_dict())
    state["fc.weight"] = torch.randn(1000, 512)
    state["fc.bias"] = torch.randn(1000)
    path = tmp_path / "resnet18.pth"
    torch.save({wrap: state} if wrap else state, path)
    return src, state, path


@pytest.mark.parametrize("wrap", [None, "state_dict", "model"])
def test_load_imagenet_weights_round_trip(tmp_path, wrap) -> None:
    src, state, path = _fake_torchvision_file(tmp_path, wrap)
    enc = ResNet18Encoder(6, stem_attention=SpatialAttention(variant="paper"))
    load_imagenet_weights(enc, path)
    w = state["conv1.weight"]
    torch.testing.assert_close(enc.conv1.weight, torch.cat([w, w], dim=1) / 2)
    got = enc.state_dict()
    for k, v in src.state_dict().items():
        if k != "conv1.weight":
            torch.testing.assert_close(got[k], v, msg=k)
    # the attention block keeps its identity initialisation
    assert torch.count_nonzero(enc.stem_attention.out.weight) == 0


def test_load_imagenet_weights_three_channels(tmp_path) -> None:
    src, _, path = _fake_torchvision_file(tmp_path)
    enc = ResNet18Encoder(3)
    load_imagenet_weights(enc, path)
    torch.testing.assert_close(enc.conv1.weight, src.conv1.weight)


def test_load_imagenet_weights_accepts_old_files_without_bn_counters(tmp_path) -> None:
    # files saved before PyTorch 0.4 have no num_batches_tracked; BatchNorm fills them, as under strict=True
    src, state, path = _fake_torchvision_file(tmp_path)
    torch.save({k: v for k, v in state.items() if not k.endswith("num_batches_tracked")}, path)
    enc = ResNet18Encoder(3)
    load_imagenet_weights(enc, path)
    torch.testing.assert_close(enc.layer2[0].bn1.running_var, src.layer2[0].bn1.running_var)


def test_load_imagenet_weights_rejects_unexpected_key(tmp_path) -> None:
    _, state, path = _fake_torchvision_file(tmp_path)
    state["layer5.0.conv1.weight"] = torch.zeros(1)
    torch.save(state, path)
    with pytest.raises(ValueError, match="layer5.0.conv1.weight"):
        load_imagenet_weights(ResNet18Encoder(3), path)


def test_load_imagenet_weights_rejects_missing_key(tmp_path) -> None:
    _, state, path = _fake_torchvision_file(tmp_path)
    del state["layer3.1.conv2.weight"]
    torch.save(state, path)
    with pytest.raises(ValueError, match="layer3.1.conv2.weight"):
        load_imagenet_weights(ResNet18Encoder(3), path)


def test_load_imagenet_weights_rejects_bad_channel_count(tmp_path) -> None:
    _, _, path = _fake_torchvision_file(tmp_path)
    with pytest.raises(ValueError, match="input channels"):
        load_imagenet_weights(ResNet18Encoder(4), path)


def test_dispnet_scales_and_range() -> None:
    net = DispNet(num_scales=4, alpha=10.0, beta=0.01)
    img = torch.rand(2, 3, 64, 96)
    net.train()
    disps = net(img)
    assert len(disps) == 4
    for s, d in enumerate(disps):
        assert d.shape == (2, 1, 64 // 2**s, 96 // 2**s)
        assert d.min() >= 0.01 and d.max() <= 10.01
    net.eval()
    with torch.no_grad():
        disps = net(img)
        depth = net.depth(img)
    assert len(disps) == 1 and disps[0].shape == (2, 1, 64, 96)
    assert disps[0].min() >= 0.01 and disps[0].max() <= 10.01
    torch.testing.assert_close(depth, 1.0 / disps[0])


def test_dispnet_rejects_bad_size() -> None:
    with pytest.raises(ValueError, match="100x100"):
        DispNet()(torch.rand(1, 3, 100, 100))


def test_paper_attention_is_the_identity_at_init() -> None:
    att = SpatialAttention(64, 4, "paper")
    x = torch.randn(2, 64, 33, 47)
    torch.testing.assert_close(att(x), x, rtol=0, atol=0)


@pytest.mark.parametrize("variant", ["paper", "reference"])
def test_attention_shape_and_gradients(variant) -> None:
    att = SpatialAttention(64, 4, variant)
    if variant == "paper":
        with torch.no_grad():
            att.out.weight.normal_()
            att.out.bias.normal_()
    x = torch.randn(2, 64, 32, 48, requires_grad=True)
    y = att(x)
    assert y.shape == x.shape
    assert not torch.allclose(y, x)
    y.square().sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all()
    first = att.theta if variant == "paper" else att.conv1
    assert first.weight.grad is not None and first.weight.grad.abs().sum() > 0
    for name, p in att.named_parameters():
        assert p.grad is not None, name


def _public_esab(x, w1, w2, w3):
    """The public Endo-SfMLearner block's arithmetic written out (x: (B, 64, H, W))."""
    b, c, height, width = x.shape
    q = torch.nn.functional.max_pool2d(torch.nn.functional.conv2d(x, w1), 4)
    _, k, h, w = q.shape
    r = q.view(b, k, w, h)
    y = torch.relu(torch.bmm(r.reshape(b * k, w, h), q.reshape(b * k, h, w))).view(b, k, w, w)
    t = torch.softmax(torch.nn.functional.conv2d(y, w2), dim=1)
    o = torch.bmm(t.reshape(b * k, w, w), r.reshape(b * k, w, h)).view(b, k, w, h)
    u = torch.nn.functional.interpolate(torch.nn.functional.conv2d(o, w3), scale_factor=4, mode="nearest")
    return x + u.view(b, c, height, width)


@pytest.mark.parametrize("size", [(32, 32), (32, 48)])
def test_reference_attention_is_the_public_block(size) -> None:
    att = SpatialAttention(64, 4, "reference")
    assert sum(p.numel() for p in att.parameters()) == 528 and all(m.bias is None for m in (att.conv1, att.conv2,
                                                                                            att.conv3))
    x = torch.randn(2, 64, *size)
    want = _public_esab(x, att.conv1.weight, att.conv2.weight, att.conv3.weight)
    torch.testing.assert_close(att(x), want, rtol=0, atol=0)
    with pytest.raises(ValueError, match="divisible by 4"):
        att(torch.randn(1, 64, 30, 32))


def test_parameter_totals_match_the_reference_networks() -> None:
    # the public code's totals minus torchvision ResNet-18's unused 513,000-parameter classifier
    assert sum(p.numel() for p in PoseNet(attention="reference").parameters()) == 13_012_478 - 513_000
    assert sum(p.numel() for p in DispNet().parameters()) == 14_842_236 - 513_000


def test_attention_projection_as_matmul_equals_the_convolutions() -> None:
    """The fast path (1x1 projections as one matrix product) against nn.Conv2d: same output and
    gradients (input and every parameter) to float32 rounding."""
    from learn.models.attention import pointwise

    torch.manual_seed(0)
    att = SpatialAttention(64, variant="paper")
    torch.nn.init.normal_(att.out.weight, std=0.1)  # non-zero, else the gradients are trivially equal
    x = torch.randn(3, 64, 32, 32, requires_grad=True)
    grads = {}
    for mode in ("conv", "matmul"):
        att.projection = mode
        att.zero_grad()
        x.grad = None
        y = att(x)
        (y * torch.linspace(-1, 1, y.numel()).view_as(y)).sum().backward()
        grads[mode] = (y.detach(), x.grad.clone(), {k: v.grad.clone() for k, v in att.named_parameters()})
    (y0, gx0, gp0), (y1, gx1, gp1) = grads["conv"], grads["matmul"]
    torch.testing.assert_close(y1, y0, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(gx1, gx0, rtol=1e-4, atol=1e-5)
    for k in gp0:
        torch.testing.assert_close(gp1[k], gp0[k], rtol=1e-4, atol=1e-5, msg=k)
    w, b = torch.randn(5, 7, 1, 1), torch.randn(5)
    z = torch.randn(2, 7, 3, 4)
    torch.testing.assert_close(pointwise(z, w, b), torch.nn.functional.conv2d(z, w, b), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="projection must be matmul or conv"):
        SpatialAttention(64, projection="fft")


def test_attention_rejects_unknown_variant() -> None:
    with pytest.raises(ValueError, match="variant"):
        SpatialAttention(variant="nonlocal")


@pytest.mark.parametrize("attention", [None, "paper", "reference"])
def test_posenet_output(attention) -> None:
    net = PoseNet(attention=attention)
    assert (net.encoder.stem_attention is None) == (attention is None)
    img1, img2 = torch.rand(2, 3, 64, 96), torch.rand(2, 3, 64, 96)
    pose = net(img1, img2)
    assert pose.shape == (2, 6)
    assert torch.isfinite(pose).all() and pose.abs().max() < 0.1


@pytest.mark.parametrize("attention", ["paper", "reference"])
def test_posenet_gradient_reaches_attention(attention) -> None:
    net = PoseNet(attention=attention)
    att = net.encoder.stem_attention
    pose = net(torch.rand(2, 3, 64, 96), torch.rand(2, 3, 64, 96))
    pose.sum().backward()
    if attention == "paper":
        # at init only the zero-initialised output conv receives gradient; the block is otherwise a no-op
        assert att.out.weight.grad is not None and att.out.weight.grad.abs().sum() > 0
        with torch.no_grad():
            att.out.weight.normal_(std=0.1)
        net.zero_grad()
        net(torch.rand(2, 3, 64, 96), torch.rand(2, 3, 64, 96)).sum().backward()
    first = att.theta if attention == "paper" else att.conv1
    assert first.weight.grad is not None and first.weight.grad.abs().sum() > 0


def test_posenet_rejects_mismatched_inputs() -> None:
    with pytest.raises(ValueError, match="same shape"):
        PoseNet(attention=None)(torch.rand(1, 3, 64, 96), torch.rand(1, 3, 64, 64))
