"""ResNet-18 feature encoder with torchvision-compatible parameter names.

The module tree mirrors ``torchvision.models.resnet18`` (minus ``fc``) so that its ImageNet state dict loads
key for key, without depending on torchvision.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from torch import Tensor, nn

from learn.checkpoint import read_torch_file
from synth.errors import DataError

__all__ = ["BasicBlock", "ResNet18Encoder", "load_imagenet_weights"]

STEM_ATTENTION_PREFIX = "stem_attention."


def conv3x3(in_planes: int, out_planes: int, stride: int = 1) -> nn.Conv2d:
    """3x3 convolution with padding 1 and no bias."""
    return nn.Conv2d(in_planes, out_planes, kernel_size=3, stride=stride, padding=1, bias=False)


def conv1x1(in_planes: int, out_planes: int, stride: int = 1) -> nn.Conv2d:
    """1x1 convolution without bias."""
    return nn.Conv2d(in_planes, out_planes, kernel_size=1, stride=stride, bias=False)


class BasicBlock(nn.Module):
    """Two 3x3 conv-BN layers with an identity (or 1x1 projection) shortcut, as in torchvision."""

    expansion = 1

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample: nn.Module | None = None) -> None:
        super().__init__()
        self.conv1 = conv3x3(inplanes, planes, stride)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = conv3x3(planes, planes)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample
        self.stride = stride

    def forward(self, x: Tensor) -> Tensor:
        """(B, C_in, H, W) -> (B, C_out, H / stride, W / stride)."""
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18Encoder(nn.Module):
    """ResNet-18 backbone returning five feature maps.

    Args:
        in_channels: input channels (3 for one RGB frame, 6 for two stacked frames).
        stem_attention: optional module applied to ``relu(bn1(conv1(x)))`` (64 channels, stride 2) before the
            max-pool; the first returned feature is its output. Its parameters live under ``stem_attention.``.

    The input is expected already normalised (the callers use ``(x - 0.45) / 0.225``).
    """

    def __init__(self, in_channels: int = 3, stem_attention: nn.Module | None = None) -> None:
        super().__init__()
        if in_channels < 1:
            raise ValueError(f"in_channels must be positive, got {in_channels}")
        self.num_ch_enc: list[int] = [64, 64, 128, 256, 512]
        self.inplanes = 64
        self.conv1 = nn.Conv2d(in_channels, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.stem_attention = stem_attention
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        self.layer1 = self._make_layer(64, 2)
        self.layer2 = self._make_layer(128, 2, stride=2)
        self.layer3 = self._make_layer(256, 2, stride=2)
        self.layer4 = self._make_layer(512, 2, stride=2)
        self._init_weights()

    def _make_layer(self, planes: int, blocks: int, stride: int = 1) -> nn.Sequential:
        downsample = None
        if stride != 1 or self.inplanes != planes:
            downsample = nn.Sequential(conv1x1(self.inplanes, planes, stride), nn.BatchNorm2d(planes))
        layers: list[nn.Module] = [BasicBlock(self.inplanes, planes, stride, downsample)]
        self.inplanes = planes
        layers.extend(BasicBlock(planes, planes) for _ in range(1, blocks))
        return nn.Sequential(*layers)

    def _init_weights(self) -> None:
        """torchvision's initialisation (Kaiming-normal convs, unit BN); leaves ``stem_attention`` alone."""
        for name, module in self.named_modules():
            if name.startswith(STEM_ATTENTION_PREFIX.rstrip(".")):
                continue
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(module, nn.BatchNorm2d):
                nn.init.ones_(module.weight)
                nn.init.zeros_(module.bias)

    def forward(self, x: Tensor) -> list[Tensor]:
        """(B, in_channels, H, W) -> five maps (B, C_i, H / s_i, W / s_i), C = [64, 64, 128, 256, 512], s = [2..32]."""
        if x.dim() != 4 or x.shape[1] != self.conv1.in_channels:
            raise ValueError(f"expected input of shape (B, {self.conv1.in_channels}, H, W), got {tuple(x.shape)}")
        f0 = self.relu(self.bn1(self.conv1(x)))
        if self.stem_attention is not None:
            f0 = self.stem_attention(f0)
        f1 = self.layer1(self.maxpool(f0))
        f2 = self.layer2(f1)
        f3 = self.layer3(f2)
        f4 = self.layer4(f3)
        return [f0, f1, f2, f3, f4]


def _unwrap_state_dict(obj: object, path: str | Path) -> Mapping[str, Tensor]:
    if isinstance(obj, Mapping):
        for wrapper in ("state_dict", "model"):
            inner = obj.get(wrapper)
            if isinstance(inner, Mapping):
                obj = inner
                break
        if all(isinstance(k, str) and isinstance(v, Tensor) for k, v in obj.items()):
            return obj
    raise DataError(f"{path}: not a pretrained weights file (a torchvision ResNet-18 state dict maps names to tensors)")


def _few(keys: list[str], n: int = 4) -> str:
    """At most n keys of a list, and how many more (keeps a message one short line)."""
    shown = ", ".join(keys[:n])
    return f"{shown}, ... ({len(keys)} in all)" if len(keys) > n else shown or "none"


def load_imagenet_weights(encoder: ResNet18Encoder, path: str | Path) -> None:
    """Load a torchvision resnet18 state dict file into ``encoder`` in place.

    ``fc.*`` keys are dropped. For an encoder with ``3 * k`` input channels (k > 1) the RGB ``conv1`` kernel is
    repeated k times along the input dimension and divided by k (the SfMLearner / monodepth2 convention for stacked
    frames). Loading is strict except that ``stem_attention.*`` keys (absent from torchvision files) may be missing,
    and so may BatchNorm ``num_batches_tracked`` buffers (files saved before PyTorch 0.4 lack them; BatchNorm fills
    them with 0, exactly as ``load_state_dict(strict=True)`` would). A checkpoint that wraps the state dict under
    ``"state_dict"`` or ``"model"`` is accepted.

    Raises:
        DataError (a ValueError): on a missing or unreadable file, missing, unexpected or wrongly shaped keys, or
            an input channel count that is not 3 * k.
    """
    raw = read_torch_file(path, "pretrained weights file",
                          foreign="not a pretrained weights file (torchvision ResNet-18 state dict)")
    state = {k: v for k, v in _unwrap_state_dict(raw, path).items() if not k.startswith("fc.")}

    in_ch = encoder.conv1.in_channels
    if "conv1.weight" in state and in_ch != state["conv1.weight"].shape[1]:
        src = state["conv1.weight"]
        src_ch = src.shape[1]
        if src_ch != 3 or in_ch % 3 != 0:
            raise DataError(f"cannot adapt conv1 from {src_ch} to {in_ch} input channels (need 3 -> 3 * k)")
        k = in_ch // 3
        state["conv1.weight"] = src.repeat(1, k, 1, 1) / k

    expected = encoder.state_dict()
    bn_counters = {
        f"{name}.num_batches_tracked" for name, m in encoder.named_modules() if isinstance(m, nn.BatchNorm2d)
    }
    allowed_missing = {k for k in expected if k.startswith(STEM_ATTENTION_PREFIX)} | bn_counters
    missing = sorted(set(expected) - set(state) - allowed_missing)
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise DataError(f"{path}: not a pretrained weights file (torchvision ResNet-18): missing keys {_few(missing)}; "
                        f"unexpected keys {_few(unexpected)}")
    mismatched = [
        f"{k}: {tuple(v.shape)} vs {tuple(expected[k].shape)}" for k, v in state.items() if v.shape != expected[k].shape
    ]
    if mismatched:
        raise DataError(f"{path}: shape mismatch with ResNet-18: {_few(mismatched, 2)}")

    result = encoder.load_state_dict(state, strict=False)
    leftover = [k for k in result.missing_keys if not k.startswith(STEM_ATTENTION_PREFIX)]
    if leftover or result.unexpected_keys:
        raise ValueError(f"state dict mismatch: missing keys {leftover}, unexpected keys {result.unexpected_keys}")
