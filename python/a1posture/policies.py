"""Policies with stable-baselines3's `predict` interface, starting with the IK baseline."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _native
from .kinematics import posture_ik

__all__ = ["IKBaseline"]

_STAND = np.array(_native.STANDING_POSE)


class IKBaseline:
    """The analytic posture IK as a policy for the `residual=False` env.

    It reads the command (observation indices 0-3) and returns the action whose joint targets
    are the IK solution: `(ik(command) - standing_pose) / action_scale`, clipped to [-1, 1].
    In a `residual=True` env the same controller is the zero action.

    Args:
        action_scale: the env's `action_scale` (default 1.0, the env's default for
            `residual=False`).
    """

    def __init__(self, action_scale: float = 1.0):
        if not np.isfinite(action_scale) or action_scale <= 0:
            raise ValueError(f"action_scale: expected a finite number > 0, got {action_scale!r}")
        self.action_scale = float(action_scale)
        self.env_kwargs: dict[str, Any] = {"residual": False, "action_scale": self.action_scale}

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Actions for one observation (48,) or a batch (N, 48); returns (actions, None)."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape[-1:] != (_native.OBS_DIM,):
            raise ValueError(f"observation: expected shape (..., {_native.OBS_DIM}), got {obs.shape}")
        cmd = obs[..., :4]
        q, _ = posture_ik(cmd[..., 0], cmd[..., 1], cmd[..., 2], cmd[..., 3])
        action = np.clip((q - _STAND) / self.action_scale, -1.0, 1.0)
        return action.astype(np.float32), None
