"""skrl through its own entry point: `wrap_env` on the Gymnasium env and on the native vector
env, and rollouts as skrl's trainers run them."""

from __future__ import annotations

import pytest

pytest.importorskip("skrl")
torch = pytest.importorskip("torch")

import gymnasium as gym  # noqa: E402
from a1posture import _native  # noqa: E402
from skrl.envs.wrappers.torch import wrap_env  # noqa: E402

SHORT = dict(residual=True, max_episode_steps=4)


def test_wrap_env_on_the_gymnasium_env():
    env = wrap_env(gym.make("A1Posture-v0", **SHORT))
    assert env.num_envs == 1 and env.observation_space.shape == (_native.OBS_DIM,)
    obs, _ = env.reset()
    assert obs.shape == (1, _native.OBS_DIM) and obs.dtype == torch.float32
    ends = []
    for _ in range(8):  # skrl's sequential trainer resets a single env when it ends
        obs, reward, terminated, truncated, _ = env.step(torch.zeros((1, *env.action_space.shape)))
        assert obs.shape == (1, _native.OBS_DIM) and reward.shape == (1, 1)
        ends.append(bool(terminated.any() or truncated.any()))
        if ends[-1]:
            obs, _ = env.reset()
    assert ends == [False, False, False, True] * 2
    env.close()


@pytest.mark.parametrize("autoreset", ["next_step", "same_step"])
def test_wrap_env_on_the_native_vector_env(autoreset):
    base = gym.make_vec("A1Posture-v0", num_envs=3, autoreset_mode=autoreset, **SHORT)
    env = wrap_env(base)
    assert env.num_envs == 3 and env.action_space.shape == base.single_action_space.shape
    obs, _ = env.reset()
    assert obs.shape == (3, _native.OBS_DIM)
    truncations = []
    for _ in range(8):  # the vector env resets its envs itself
        obs, reward, terminated, truncated, _ = env.step(torch.zeros((3, *env.action_space.shape)))
        assert obs.shape == (3, _native.OBS_DIM) and reward.shape == (3, 1) and terminated.shape == (3, 1)
        assert torch.isfinite(obs).all()
        truncations.append(bool(truncated.all()))
    # next_step spends the step after an end on the reset
    assert truncations == ([False, False, False, True] * 2 if autoreset == "same_step" else [False] * 3 + [True] + [False] * 4)
    env.close()

