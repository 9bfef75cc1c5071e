"""stable-baselines3 through its own entry points: make_vec_env, VecVideoRecorder, a plain
PPO zip saved and loaded back with `PPO.load`, evaluate_policy, and `load_policy` reading
plain zips of PPO, A2C, SAC and TD3 (with VecNormalize statistics)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

import a1posture  # noqa: E402,F401
from a1posture import _native  # noqa: E402
from a1posture.policies import load_policy  # noqa: E402
from a1posture.sb3 import make_vec_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize, VecVideoRecorder  # noqa: E402

SHORT = dict(residual=True, max_episode_steps=20)
NET = dict(net_arch=[16, 16])  # copied per model: SB3 adds its own keys to the dict it gets


def zero_actions(venv) -> np.ndarray:
    return np.zeros((venv.num_envs, *venv.action_space.shape), np.float32)


def test_vec_video_recorder_writes_a_video(tmp_path):
    pytest.importorskip("moviepy")
    venv = make_vec_env(2, num_threads=1, seed=0, render_mode="rgb_array", render_width=96, render_height=64)
    rec = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda step: step == 0, video_length=5)
    rec.reset()
    for _ in range(6):
        rec.step(zero_actions(venv))
    rec.close()
    assert list(tmp_path.glob("*.mp4"))


def test_ppo_zip_saved_loads_with_ppo_load_and_runs_evaluate_policy(tmp_path):
    venv = make_vec_env(2, num_threads=1, seed=0, **SHORT)
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu", policy_kwargs=dict(NET))
    model.learn(256)
    model.save(tmp_path / "ppo.zip")
    loaded = sb3.PPO.load(tmp_path / "ppo.zip", device="cpu")
    eval_env = VecMonitor(make_vec_env(2, num_threads=1, seed=1, **SHORT))
    rewards, lengths = evaluate_policy(loaded, eval_env, n_eval_episodes=4, deterministic=True,
                                       return_episode_rewards=True)
    assert len(rewards) == 4 and all(n == 20 for n in lengths) and np.all(np.isfinite(rewards))
    obs = eval_env.reset()
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def observations(venv, steps=30) -> np.ndarray:
    """Raw observations of a short rollout with random actions, (steps * N, OBS_DIM)."""
    rng = np.random.default_rng(0)
    out = [venv.reset()]
    for _ in range(steps):
        out.append(venv.step(rng.uniform(-1, 1, (venv.num_envs, *venv.action_space.shape)).astype(np.float32))[0])
    return np.concatenate(out)


@pytest.mark.parametrize("algo", ["PPO", "A2C", "SAC", "TD3"])
def test_load_policy_reads_a_plain_sb3_zip_and_acts_as_its_predict(tmp_path, algo):
    venv = make_vec_env(2, num_threads=1, seed=0, **SHORT)
    cls = getattr(sb3, algo)
    extra = {"SAC": dict(learning_starts=0, buffer_size=1000), "TD3": dict(learning_starts=0, buffer_size=1000),
             "PPO": dict(n_steps=16, batch_size=32), "A2C": dict(n_steps=16)}[algo]
    model = cls("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs=dict(NET), **extra)
    model.learn(32)
    model.save(tmp_path / f"{algo}.zip")
    policy = load_policy(tmp_path / f"{algo}.zip", env_kwargs=SHORT)
    assert policy.env_kwargs == SHORT and policy.metadata["algorithm"] == algo and policy.obs_mean is None
    obs = observations(venv)
    ours, _ = policy.predict(obs)
    theirs, _ = model.predict(obs, deterministic=True)
    assert ours.shape == (len(obs), _native.ACT_DIM)
    np.testing.assert_allclose(ours, theirs, atol=1e-5)
    np.testing.assert_allclose(policy.predict(obs[0])[0], theirs[0], atol=1e-5)


def test_load_policy_applies_the_vecnormalize_statistics_beside_the_zip(tmp_path):
    venv = VecNormalize(make_vec_env(2, num_threads=1, seed=0, **SHORT))
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu", policy_kwargs=dict(NET))
    model.learn(128)
    model.save(tmp_path / "model.zip")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    policy = load_policy(tmp_path / "model.zip", env_kwargs=SHORT)
    np.testing.assert_array_equal(policy.obs_mean, venv.obs_rms.mean)
    raw = observations(make_vec_env(2, num_threads=1, seed=3, **SHORT))
    theirs, _ = model.predict(venv.normalize_obs(raw), deterministic=True)
    np.testing.assert_allclose(policy.predict(raw)[0], theirs, atol=1e-5)
    # evaluate.py and evaluation.evaluate run it in its env
    metrics, _ = a1posture.evaluation.evaluate(policy, policy.env_kwargs, {"random_1": None}, seed=1)
    assert metrics[0].steps == 20


def test_load_policy_errors_for_plain_zips(tmp_path):
    with pytest.raises(ValueError, match="env_kwargs: expected None for a checkpoint"):
        load_policy(Path(__file__).parents[1] / "training/checkpoints/residual_ppo",
                    env_kwargs={"residual": True})
    from gymnasium import spaces
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    other = sb3_make_vec_env("Pendulum-v1", n_envs=1)
    sb3.PPO("MlpPolicy", other, n_steps=16, batch_size=16, device="cpu", policy_kwargs=dict(NET)).save(
        tmp_path / "pendulum.zip")
    assert isinstance(other.observation_space, spaces.Box)
    with pytest.raises(ValueError, match=r"expected a model of A1Posture-v0's spaces, observation \(\d+,\) .* got "
                                         r"observation \(3,\) and action \(1,\)"):
        load_policy(tmp_path / "pendulum.zip")


def test_shipped_zip_loads_with_ppo_load_and_runs_evaluate_policy():
    """The shipped checkpoint's model.zip is a plain SB3 PPO: the posture head is part of the
    env, so PPO.load, the env its env_kwargs describe, its VecNormalize statistics and SB3's
    own evaluate_policy run it, and they act as the numpy policy does."""
    from a1posture import evaluation
    from stable_baselines3 import PPO

    shipped = Path(__file__).parents[1] / "training" / "checkpoints" / "residual_ppo"
    numpy_policy = load_policy(shipped)
    model = PPO.load(shipped / "model.zip", device="cpu")
    kwargs = evaluation.deployment_kwargs(numpy_policy.env_kwargs)
    venv = VecNormalize.load(str(shipped / "vecnormalize.pkl"), VecMonitor(make_vec_env(4, seed=5, **kwargs)))
    venv.training, venv.norm_reward = False, False
    assert model.action_space.shape == venv.action_space.shape == (16,)
    obs = venv.reset()
    sb3_action, _ = model.predict(obs, deterministic=True)
    ours, _ = numpy_policy.predict(venv.get_original_obs())
    np.testing.assert_allclose(np.clip(sb3_action, -1, 1), ours, atol=1e-5)
    mean, std = evaluate_policy(model, venv, n_eval_episodes=4, deterministic=True)
    assert np.isfinite(mean) and np.isfinite(std)
