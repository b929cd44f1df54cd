"""Networks for self-supervised depth and pose: ResNet-18 encoder, ESAB attention, DispNet and PoseNet."""

from learn.models.attention import SpatialAttention
from learn.models.dispnet import DispNet
from learn.models.posenet import PoseNet
from learn.models.resnet import ResNet18Encoder, load_imagenet_weights

__all__ = ["DispNet", "PoseNet", "ResNet18Encoder", "SpatialAttention", "load_imagenet_weights"]
