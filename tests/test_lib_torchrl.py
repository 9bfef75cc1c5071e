"""torchrl through its own entry points: GymEnv (one env, and num_envs workers), GymWrapper
over the native batch, check_env_specs and rollouts."""

from __future__ import annotations

import numpy as np
import pytest

torchrl_envs = pytest.importorskip("torchrl.envs")

import gymnasium as gym  # noqa: E402
from a1posture import _native  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

SHORT = dict(residual=True, max_episode_steps=4)


def test_gym_env_passes_check_env_specs_and_rolls_out_over_resets():
    env = torchrl_envs.GymEnv("A1Posture-v0", **SHORT)
    check_env_specs(env)
    assert env.observation_spec["observation"].shape == (_native.OBS_DIM,)
    assert env.full_action_spec["action"].shape == gym.make("A1Posture-v0").action_space.shape
    td = env.rollout(10, break_when_any_done=False)
    assert td.batch_size == (10,) and td["next", "observation"].shape == (10, _native.OBS_DIM)
    assert td["next", "truncated"].flatten().tolist() == [False, False, False, True] * 2 + [False, False]
    assert np.isfinite(td["next", "reward"].numpy()).all()
    env.close()


def test_gym_env_frame_skip_is_taken_by_torchrl():
    # torchrl passes frameskip to the env first and falls back to skipping frames itself on
    # Python's own "unexpected keyword argument 'frameskip'" TypeError.
    env = torchrl_envs.GymEnv("A1Posture-v0", frame_skip=2, **SHORT)
    td = env.rollout(3, break_when_any_done=False)
    assert td["next", "truncated"].flatten().tolist() == [False, True, False]  # 2 env steps each
    env.close()


def test_gym_env_with_num_envs_workers():
    # The workers are spawned processes: the module-qualified id makes each import a1posture.
    env = torchrl_envs.GymEnv("a1posture:A1Posture-v0", num_envs=2, **SHORT)
    try:
        assert env.batch_size == (2,)
        check_env_specs(env)
        td = env.rollout(6, break_when_any_done=False)
        assert td.batch_size == (2, 6) and td["next", "observation"].shape == (2, 6, _native.OBS_DIM)
        assert td["next", "done"][:, 3].all() and not td["next", "done"][:, :3].any()
    finally:
        env.close()


@pytest.mark.parametrize("autoreset", ["disabled", "same_step"])
def test_gym_wrapper_over_the_native_batch(autoreset):
    base = gym.make_vec("A1Posture-v0", num_envs=3, autoreset_mode=autoreset, **SHORT)
    env = torchrl_envs.GymWrapper(base)
    assert env.batch_size == (3,)
    check_env_specs(env)
    td = env.rollout(10, break_when_any_done=False)
    assert td.batch_size == (3, 10) and np.isfinite(td["next", "observation"].numpy()).all()
    assert td["next", "done"][:, 3].all() and td["next", "done"][:, 7].all()
    env.close()
