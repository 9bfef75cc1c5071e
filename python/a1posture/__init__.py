"""a1posture: the Unitree A1 adjusting its body posture in rapier3d, for RL.

`import a1posture` registers `A1Posture-v0`:

    import gymnasium as gym
    env = gym.make("A1Posture-v0", residual=True)
    envs = gym.make_vec("A1Posture-v0", num_envs=64, autoreset_mode="same_step")
    envs = gym.make_vec("A1Posture-v0", num_envs=4, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP})

Spawned worker processes (torchrl's `GymEnv(..., num_envs=N)`, multiprocessing's "spawn"
start method) import the main script, not what it imported since; where that script does not
import a1posture itself (a notebook, pytest), the id `"a1posture:A1Posture-v0"` makes each
worker import the package.
"""

from __future__ import annotations

import gymnasium as gym

from . import evaluation, kinematics, spec
from ._model import model_path
from ._native import A1PostureError
from .controller import Controller
from .env import ENV_KWARGS, A1PostureEnv
from .simulator import IMPULSE_JOINTS, Simulator
from .vector import A1PostureVectorEnv

__all__ = [
    "ENV_KWARGS",
    "IMPULSE_JOINTS",
    "A1PostureError",
    "A1PostureEnv",
    "A1PostureVectorEnv",
    "Controller",
    "Simulator",
    "evaluation",
    "kinematics",
    "model_path",
    "spec",
]

__version__ = "0.1.0"


def _make_vec(num_envs: int = 1, vector_kwargs: dict | None = None, **kwargs):
    """The vector entry point of `gym.make_vec("A1Posture-v0", num_envs=N, **kwargs)`: the
    native batch. Its own arguments (`autoreset_mode`, `num_threads`) go beside the env
    settings, as Gymnasium passes arguments to a vector entry point; `vector_kwargs`, when
    given, are applied too (Gymnasium sends them only to its Sync/AsyncVectorEnv)."""
    return A1PostureVectorEnv(num_envs=num_envs, **kwargs, **dict(vector_kwargs or {}))


if "A1Posture-v0" not in gym.registry:
    gym.register(
        id="A1Posture-v0",
        entry_point="a1posture.env:A1PostureEnv",
        vector_entry_point="a1posture:_make_vec",
        max_episode_steps=ENV_KWARGS["max_episode_steps"],
        disable_env_checker=False,
    )
