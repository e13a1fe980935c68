"""Classifiers for stored features: a small CNN for time-frequency maps, an MLP for spectra.

Both end in the same head and are sized to a similar number of parameters
(about 30,000), so that a comparison between features compares the features.
"""

from __future__ import annotations

import torch
from torch import nn

from gear_env.features.base import torch_device

__all__ = ["FeatureClassifier", "device"]


def device() -> torch.device:
    """CUDA when present, else the CPU (``features.base.torch_device``, as the maps' torch backends)."""
    return torch_device()


class FeatureClassifier(nn.Module):
    """Maps (channels, F, T) through a CNN, vectors (channels, n) through an MLP, then a linear head.

    Args:
        input_shape: one sample's shape without the batch axis: (channels, n) or (channels, F, T).
        n_classes: output classes.
    """

    def __init__(self, input_shape: tuple[int, ...], n_classes: int):
        super().__init__()
        if len(input_shape) not in (2, 3) or min(input_shape) < 1:
            raise ValueError(f"input_shape = {input_shape!r} must be (channels, n) or (channels, F, T)")
        if n_classes < 2:
            raise ValueError(f"n_classes = {n_classes!r} must be >= 2")
        self.input_shape = tuple(int(s) for s in input_shape)
        self.n_classes = int(n_classes)
        c = input_shape[0]
        if len(input_shape) == 3:
            # Pooling to a fixed 32 x 32 first: any map size gives the same network.
            self.body = nn.Sequential(
                nn.AdaptiveAvgPool2d((32, 32)),
                nn.Conv2d(c, 16, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
                nn.Conv2d(16, 32, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
                nn.Conv2d(32, 32, 3, padding=1), nn.ReLU(), nn.AdaptiveAvgPool2d((4, 4)),
                nn.Flatten(),
            )
            width = 32 * 16
        else:
            self.body = nn.Sequential(
                nn.AdaptiveAvgPool1d(128),
                nn.Flatten(),
                nn.Linear(c * 128, 160), nn.ReLU(),
                nn.Linear(160, 64), nn.ReLU(),
            )
            width = 64
        self.head = nn.Sequential(nn.Linear(width, 32), nn.ReLU(), nn.Linear(32, n_classes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x))
