"""Training: SB3 PPO with the thesis's hyperparameters, subprocess envs, checkpoints and resume."""

from toolkit.training.config import PPOConfig
from toolkit.training.trainer import TrainingResult, train

__all__ = ["PPOConfig", "TrainingResult", "train"]
