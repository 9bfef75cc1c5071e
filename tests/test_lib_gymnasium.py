"""Gymnasium through its own entry points: gym.make (TimeLimit, the env checker),
gym.make_vec in every vectorization mode and autoreset mode, and RecordVideo."""

from __future__ import annotations

import a1posture
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers import RecordVideo, TimeLimit

STEPS = 4  # control steps per episode in the vector tests
MODES = ("vector_entry_point", "sync", "async")
AUTORESET = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
             "disabled": AutoresetMode.DISABLED}


def test_make_applies_time_limit_and_passes_the_env_checker(monkeypatch):
    env = gym.make("A1Posture-v0", residual=True, max_episode_steps=7)
    assert isinstance(env, gym.Wrapper) and env.spec.max_episode_steps == 7
    assert gym.make("A1Posture-v0").spec.max_episode_steps == a1posture.ENV_KWARGS["max_episode_steps"]
    wrapper = env
    while not isinstance(wrapper, TimeLimit):
        wrapper = wrapper.env
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    for k in range(7):
        _, _, terminated, truncated, _ = env.step(zero)
        assert not terminated and truncated == (k == 6)
    from gymnasium.utils.env_checker import check_env

    # The checker opens every render mode; "human" draws through SDL's window-less driver.
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    with pytest.warns(UserWarning, match="infinity"):  # the observation bounds
        check_env(gym.make("A1Posture-v0", render_mode="rgb_array", render_width=64, render_height=48).unwrapped)


def make_vec(mode: str, autoreset: str, n: int = 2):
    """`gym.make_vec` in vectorization `mode`: the native batch takes `autoreset_mode` beside
    the env settings, Sync/AsyncVectorEnv in `vector_kwargs`."""
    if mode == "vector_entry_point":
        return gym.make_vec("A1Posture-v0", num_envs=n, residual=True, max_episode_steps=STEPS,
                            autoreset_mode=autoreset)
    return gym.make_vec("A1Posture-v0", num_envs=n, vectorization_mode=mode, residual=True,
                        max_episode_steps=STEPS, vector_kwargs={"autoreset_mode": AUTORESET[autoreset]})


def rollout(envs, autoreset: str) -> tuple[list[np.ndarray], list[dict]]:
    """Observations and infos of 2 episodes of zero actions, resetting by hand when disabled."""
    obs, info = envs.reset(seed=11)
    zero = np.zeros(envs.action_space.shape, np.float32)
    out, infos = [obs], [info]
    for _ in range(2 * STEPS + (1 if autoreset == "next_step" else 0)):
        obs, reward, term, trunc, info = envs.step(zero)
        out.append(obs)
        infos.append(info)
        if autoreset == "disabled" and (term | trunc).any():
            obs, _ = envs.reset(options={"reset_mask": term | trunc})
            out.append(obs)
    return out, infos


@pytest.mark.parametrize("autoreset", list(AUTORESET))
def test_make_vec_in_every_mode_gives_the_same_episodes(autoreset):
    runs = {}
    for mode in MODES:
        envs = make_vec(mode, autoreset)
        assert envs.metadata["autoreset_mode"] == AUTORESET[autoreset], mode
        assert envs.num_envs == 2 and envs.single_action_space == gym.make("A1Posture-v0").action_space
        runs[mode] = rollout(envs, autoreset)
        if autoreset == "disabled" and mode == "vector_entry_point":
            # The native batch refuses to step an env that ended without a reset.
            envs.reset(seed=11)
            zero = np.zeros(envs.action_space.shape, np.float32)
            for _ in range(STEPS):
                envs.step(zero)
            with pytest.raises(RuntimeError, match=r"envs \[0, 1\] ended and autoreset_mode is 'disabled'"):
                envs.step(zero)
        envs.close()
    native, _ = runs["vector_entry_point"]
    for mode in ("sync", "async"):
        obs, infos = runs[mode]
        assert len(obs) == len(native)
        for k, (a, b) in enumerate(zip(native, obs)):
            np.testing.assert_array_equal(a, b, err_msg=f"{mode} step {k}")
    _, infos = runs["vector_entry_point"]
    if autoreset == "same_step":
        assert infos[STEPS]["_final_obs"].all() and "final_info" in infos[STEPS]
    if autoreset == "next_step":  # the step after the end resets: reward 0, no info
        assert not infos[STEPS + 1]["_posture"].any()


def test_vector_kwargs_reach_the_native_batch_or_gymnasium_says_where_they_go():
    envs = a1posture._make_vec(2, vector_kwargs={"autoreset_mode": "same_step", "num_threads": 1}, residual=True)
    assert envs.autoreset_mode == AutoresetMode.SAME_STEP
    with pytest.raises(TypeError, match="unexpected keyword argument 'no_such'"):
        a1posture._make_vec(2, vector_kwargs={"no_such": 1})
    # Gymnasium sends vector_kwargs only to its own vector envs; a vector entry point takes
    # its arguments as keyword arguments, and Gymnasium says so.
    with pytest.raises(gym.error.Error, match="only through kwargs"):
        gym.make_vec("A1Posture-v0", num_envs=2, vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP})


def test_make_vec_spec_rebuilds_the_same_batch():
    envs = gym.make_vec("A1Posture-v0", num_envs=3, residual=True, autoreset_mode="disabled", kp=50.0)
    again = gym.make_vec(envs.spec)
    assert again.num_envs == 3 and again.autoreset_mode == AutoresetMode.DISABLED
    assert again.config["kp"] == 50.0


def test_record_video_writes_each_episode_in_real_time(tmp_path):
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy (the render extra)")
    imageio = pytest.importorskip("imageio")
    env = gym.make("A1Posture-v0", residual=True, render_mode="rgb_array", render_width=96, render_height=64,
                   max_episode_steps=10)
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True)
    zero = np.zeros(env.action_space.shape, np.float32)
    for episode in range(2):
        env.reset(seed=episode)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(zero)
            done = term or trunc
    env.close()
    videos = sorted((tmp_path / "videos").glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4", "rl-video-episode-1.mp4"]
    reader = imageio.v2.get_reader(videos[0])
    meta = reader.get_meta_data()
    frames = [f for f in reader]
    reader.close()
    # The reset frame and 10 steps; moviepy's float time grid may drop the last one.
    assert len(frames) in (10, 11) and frames[0].shape == (64, 96, 3)
    assert meta["fps"] == env.metadata["render_fps"] == 50


def test_reset_and_step_infos_share_their_keys():
    # Vectorising wrappers (Gymnasium's, torchrl's) merge reset and step infos key by key.
    env = gym.make("A1Posture-v0", friction_scale=(0.5, 1.5))
    _, reset_info = env.reset(seed=0)
    _, _, _, _, step_info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert set(reset_info) <= set(step_info) and step_info["friction"] == reset_info["friction"]
    envs = gym.make_vec("A1Posture-v0", num_envs=2, friction_scale=(0.5, 1.5))
    _, reset_info = envs.reset(seed=0)
    _, _, _, _, step_info = envs.step(np.zeros(envs.action_space.shape, np.float32))
    assert set(reset_info) <= set(step_info)
    np.testing.assert_array_equal(step_info["friction"], reset_info["friction"])


@pytest.mark.parametrize("mode", ["vector_entry_point", "sync"])
def test_same_step_final_info_holds_the_ended_episodes_values(mode):
    kwargs = dict(num_envs=2, friction_scale=(0.5, 1.5), max_episode_steps=STEPS)
    if mode == "sync":
        envs = gym.make_vec("A1Posture-v0", vectorization_mode="sync",
                            vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP}, **kwargs)
    else:
        envs = gym.make_vec("A1Posture-v0", autoreset_mode="same_step", **kwargs)
    _, first = envs.reset(seed=3)
    for _ in range(STEPS):
        _, _, _, trunc, info = envs.step(np.zeros(envs.action_space.shape, np.float32))
    assert trunc.all()
    np.testing.assert_array_equal(info["final_info"]["friction"], first["friction"])
    assert not np.array_equal(info["friction"], first["friction"])  # the new episodes' draws
