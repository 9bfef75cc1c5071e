"""State snapshots: get_state/set_state, copy.deepcopy and pickle replay a branch bit for bit."""

import copy
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import a1posture
import gymnasium as gym
import numpy as np
import pytest
from a1posture import _native

#: The settings each replay runs under: the random generator with the default command filter,
#: and randomize="robust" (latency delay line, pushes, noise, encoder bias) with residual actions.
CONFIGS = {
    "random_commands_filtered": {},
    "robust_residual": {"randomize": "robust", "residual": True, "push_interval": (0.1, 0.3)},
}


def branch(env, seed, steps=60):
    """`steps` steps of actions drawn from `seed`; everything they return, as one byte string.
    An episode that ends is reset from the env's own generator."""
    rng = np.random.default_rng(seed)
    parts = []
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(rng.uniform(-0.6, 0.6, 12).astype(np.float32))
        parts += [obs, np.float64(reward), np.array([term, trunc])]
        parts += [np.asarray(info[k]) for k in sorted(info)]
        parts.append(env.unwrapped.link_poses())
        if term or trunc:
            obs, info = env.reset()
            parts += [obs] + [np.asarray(info[k]) for k in sorted(info)]
    return b"".join(np.ascontiguousarray(p).tobytes() for p in parts)


def started(kwargs, before=40, wrapped=False):
    """An env `before` steps into its first episode; `wrapped`: as gym.make gives it."""
    if wrapped:
        env = gym.make("A1Posture-v0", max_episode_steps=70, **kwargs)
    else:
        env = a1posture.A1PostureEnv(max_episode_steps=70, **kwargs)
    env.reset(seed=3)
    branch(env, 1, before)
    return env


@pytest.mark.parametrize("name", CONFIGS)
def test_a_branch_replays_bit_for_bit_after_set_state(name):
    env = started(CONFIGS[name])
    state = env.unwrapped.get_state()
    obs = env.unwrapped.observation()
    first = branch(env, 2)
    assert branch(env, 3) != first
    env.unwrapped.set_state(state)
    assert env.unwrapped.observation().tobytes() == obs.tobytes()
    assert branch(env, 2) == first
    # The state is a copy: stepping on did not change it, so it replays again.
    env.unwrapped.set_state(state)
    assert branch(env, 2) == first


@pytest.mark.parametrize("name", CONFIGS)
def test_a_deep_copy_replays_the_branch_and_is_independent(name):
    env = started(CONFIGS[name], wrapped=True)
    twin = copy.deepcopy(env)
    first = branch(env, 2)
    assert branch(twin, 2) == first
    assert branch(env, 4) != branch(twin, 5)


@pytest.mark.parametrize("name", CONFIGS)
def test_a_pickled_env_and_a_pickled_state_replay_the_branch(name):
    # gym.make's wrappers (TimeLimit's step count among them) pickle with the env.
    env = started(CONFIGS[name], wrapped=True)
    data = pickle.dumps(env)
    first = branch(env, 2)
    assert branch(pickle.loads(data), 2) == first
    # The state alone covers the env, not its wrappers.
    env = started(CONFIGS[name])
    state = pickle.loads(pickle.dumps(env.get_state()))
    first = branch(env, 2)
    env.set_state(state)
    assert branch(env, 2) == first


def test_a_pickled_env_replays_the_branch_in_a_fresh_interpreter(tmp_path):
    env = started(CONFIGS["robust_residual"])
    (tmp_path / "env.pkl").write_bytes(pickle.dumps(env))
    expected = branch(env, 2)
    script = textwrap.dedent(
        f"""
        import pickle, sys
        from test_snapshots import branch  # the child runs in tests/
        env = pickle.loads(open({str(tmp_path / "env.pkl")!r}, "rb").read())
        sys.stdout.buffer.write(branch(env, 2))
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, check=True, timeout=300,
                         cwd=Path(__file__).parent)
    assert out.stdout == expected


def test_a_state_taken_mid_episode_restores_into_another_env():
    kwargs = CONFIGS["robust_residual"]
    env = started(kwargs, before=25)
    env.unwrapped.set_command(0.1, -0.1, 0.2, 0.26)
    branch(env, 6, 5)
    state = env.unwrapped.get_state()
    assert state.elapsed_steps == env.unwrapped.elapsed_steps > 0
    expected = branch(env, 2)
    other = a1posture.A1PostureEnv(max_episode_steps=70, **kwargs)
    other.reset(seed=99)
    branch(other, 7, 13)
    other.set_state(state)
    assert other.elapsed_steps == state.elapsed_steps
    assert branch(other, 2) == expected


def test_a_state_of_an_env_with_other_settings_is_refused():
    env = gym.make("A1Posture-v0")
    env.reset(seed=0)
    obs = env.unwrapped.observation()
    other = gym.make("A1Posture-v0", kp=40, residual=True)
    with pytest.raises(ValueError, match=r"kp = 40 \(this env: 60\).*residual = true \(this env: false\)"):
        env.unwrapped.set_state(other.unwrapped.get_state())
    assert env.unwrapped.observation().tobytes() == obs.tobytes(), "a refused state changes nothing"
    with pytest.raises(ValueError, match="header"):
        _native.EnvState(b"not a state")
    with pytest.raises(ValueError, match="decode"):
        _native.EnvState(env.unwrapped.get_state().to_bytes()[:-7])
    with pytest.raises(TypeError):
        env.unwrapped.set_state({"not": "a state"})


def test_a_state_records_the_settings_it_was_taken_under():
    env = gym.make("A1Posture-v0", residual=True, friction=0.6)
    config = env.unwrapped.get_state().config()
    assert config == env.unwrapped.config
    assert config["friction"] == 0.6 and config["residual"] is True


def test_the_vector_env_snapshots_one_env_or_all_of_them():
    kwargs = dict(CONFIGS["robust_residual"], max_episode_steps=30)
    envs = a1posture.A1PostureVectorEnv(num_envs=3, num_threads=1, **kwargs)
    envs.reset(seed=5)
    rng = np.random.default_rng(0)

    def run(steps=40):
        out = []
        for _ in range(steps):
            obs, rew, term, trunc, info = envs.step(rng.uniform(-0.5, 0.5, (3, 12)))
            out += [obs.tobytes(), rew.tobytes(), term.tobytes(), trunc.tobytes(), info["posture"].tobytes()]
        return out

    run(17)
    state = pickle.loads(pickle.dumps(envs.get_state()))
    rng_state = rng.bit_generator.state
    first = run()
    envs.set_state(state)
    rng.bit_generator.state = rng_state
    assert run() == first

    # One env's state moves between a vector env and a single env of the same settings.
    single = a1posture.A1PostureEnv(**kwargs)
    single.reset(seed=1)
    single.set_state(envs.get_state(2))
    envs.set_state(single.get_state(), 0)
    assert envs.get_state(0).to_bytes() == envs.get_state(2).to_bytes()
    with pytest.raises(ValueError, match="max_episode_steps"):
        envs.set_state(a1posture.A1PostureEnv(**CONFIGS["robust_residual"]).get_state(), 1)
