"""The policy network for a camera observation (§4.1.1's subexperiment 2): Table 4.1's convolutions.

Table 4.1: "2 convolutional layers to pre-process the camera input" (kernel 8×8 stride 4, then 4×4 stride 2),
whose output "is concatenated to the other inputs" (the 8 state values) before the dense layers (``net_arch``).
The thesis gives no filter counts; these are the first two layers of SB3's ``NatureCNN`` (32 and 64, after DQN's
network, which the two kernels and strides also follow).
"""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

FILTERS = (32, 64)  # NatureCNN's first two layers (see the module docstring)


class CameraExtractor(BaseFeaturesExtractor):
    """Features of a ``{"image", "state"}`` observation: the image's two convolutions, flattened, then the state."""

    def __init__(self, observation_space: spaces.Dict) -> None:
        image, state = observation_space["image"], observation_space["state"]
        channels = image.shape[0]  # channels first: SB3 transposes image observations (VecTransposeImage)
        cnn = nn.Sequential(
            nn.Conv2d(channels, FILTERS[0], kernel_size=8, stride=4), nn.ReLU(),  # Table 4.1, 1st layer
            nn.Conv2d(FILTERS[0], FILTERS[1], kernel_size=4, stride=2), nn.ReLU(),  # Table 4.1, 2nd layer
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = int(cnn(torch.zeros((1, *image.shape))).shape[1])
        super().__init__(observation_space, features_dim=flat + int(state.shape[0]))
        self.cnn = cnn

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return torch.cat([self.cnn(observations["image"]), observations["state"]], dim=1)


def policy_for(observation_space: spaces.Space[Any], policy_kwargs: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """SB3's policy name and keyword arguments for an env's observations: an MLP over a vector, or over the
    camera's features (``CameraExtractor``) for the image-and-state dict."""
    if isinstance(observation_space, spaces.Dict):
        return "MultiInputPolicy", {**policy_kwargs, "features_extractor_class": CameraExtractor}
    return "MlpPolicy", policy_kwargs
