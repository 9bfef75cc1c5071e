"""A1Posture-v0: registration, check_env, determinism, reward sum, schedules, bad input."""

import a1posture
import gymnasium as gym
import numpy as np
import pytest
from a1posture import kinematics as K
from a1posture.policies import IKBaseline
from gymnasium.utils.env_checker import check_env


def test_import_registers_the_env_and_check_env_passes():
    env = gym.make("A1Posture-v0")
    assert env.spec.id == "A1Posture-v0"
    # The render check opens every render mode, "human" included, which needs a display;
    # rgb_array frames are checked in test_render.py.
    with pytest.warns(UserWarning, match="infinity"):
        check_env(env.unwrapped, skip_render_check=True)
    check_env(gym.make("A1Posture-v0", residual=True).unwrapped, skip_render_check=True)


def rollout(env, seed, steps=150, action=None):
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for k in range(steps):
        a = np.full(12, 0.2 * np.sin(0.1 * k), np.float32) if action is None else action
        obs, r, term, trunc, info = env.step(a)
        trace += [obs, np.array([r]), info["posture"]]
        if term or trunc:
            obs, _ = env.reset()
    return np.concatenate([np.ravel(t) for t in trace])


def test_same_seed_gives_bit_identical_episodes():
    a = rollout(gym.make("A1Posture-v0", residual=True), 5)
    b = rollout(gym.make("A1Posture-v0", residual=True), 5)
    assert a.tobytes() == b.tobytes()
    c = rollout(gym.make("A1Posture-v0", residual=True), 6)
    assert a.tobytes() != c.tobytes()


def test_reset_after_use_matches_a_fresh_env():
    env = gym.make("A1Posture-v0", residual=True)
    rollout(env, 1, steps=30)
    assert rollout(env, 9, steps=50).tobytes() == rollout(gym.make("A1Posture-v0", residual=True), 9, steps=50).tobytes()


def test_reward_is_the_weighted_sum_of_named_terms():
    weights = dict(w_orientation=0.7, w_height=1.3, w_action_rate=0.05, w_torque=2e-4, w_joint_limit=0.3)
    env = gym.make("A1Posture-v0", **weights)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        _, r, _, _, info = env.step(rng.uniform(-0.3, 0.3, 12).astype(np.float32))
        expected = sum(w * info["reward_" + k[2:]] for k, w in weights.items())
        assert r == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert info["reward_torque"] < 0 and info["reward_action_rate"] < 0


def test_command_schedule_is_followed_exactly_and_truncates():
    nom = K.nominal_posture()
    s = np.repeat(nom[None], 40, axis=0)
    s[20:, 1] = 0.2
    env = gym.make("A1Posture-v0", residual=True, command_filter="none")
    obs, info = env.reset(seed=0, options={"command_schedule": s})
    np.testing.assert_array_equal(info["command"], s[0])
    for k in range(40):
        obs, _, term, trunc, info = env.step(np.zeros(12, np.float32))
        np.testing.assert_allclose(info["command"], s[k], atol=1e-12)
        # The observation carries the command the next action must track.
        np.testing.assert_allclose(obs[:4], s[min(k + 1, 39)], atol=1e-6)
        assert not term
        assert trunc == (k == 39)
    assert abs(info["posture"][1] - 0.2) < 0.05


def test_the_command_filter_follows_a_schedule_jump_within_its_limits():
    nom = K.nominal_posture()
    s = np.repeat(nom[None], 120, axis=0)
    s[20:, 1] = 0.2
    env = gym.make("A1Posture-v0", residual=True)
    env.reset(seed=0, options={"command_schedule": s})
    cfg = env.unwrapped.config
    tracked = []
    for k in range(120):
        _, _, term, _, info = env.step(np.zeros(12, np.float32))
        np.testing.assert_allclose(info["command_goal"], s[k], atol=1e-12)
        tracked.append(info["command"][1])
        assert not term
    rate = np.abs(np.diff(tracked)) / cfg["control_dt"]
    assert rate.max() <= cfg["command_rate_pitch"] * (1 + 1e-9)
    assert 0.1 < rate.max() and tracked[-1] == pytest.approx(0.2, abs=1e-12)


def test_unreachable_commands_are_clamped_and_reported_never_nan():
    s = np.array([[0.0, 0.0, 0.0, 0.28]] * 5 + [[0.9, 0.7, 1.2, 0.40]] * 30)
    env = gym.make("A1Posture-v0", residual=True)
    env.reset(seed=0, options={"command_schedule": s})
    clamped = []
    for _ in range(35):
        obs, _, term, _, info = env.step(np.zeros(12, np.float32))
        clamped.append(info["command_clamped"])
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(info["joint_targets"]))
        assert not term
    assert clamped[:5] == [False] * 5 and all(clamped[5:])
    assert bool(K.posture_ik(*info["command"])[1])


def test_ik_controller_tracks_a_pitch_step_in_both_action_modes():
    nom = K.nominal_posture()
    s = np.repeat(nom[None], 100, axis=0)
    s[:, 1] = 0.25
    residual = gym.make("A1Posture-v0", residual=True)
    residual.reset(seed=0, options={"command_schedule": s})
    absolute = gym.make("A1Posture-v0")
    obs, _ = absolute.reset(seed=0, options={"command_schedule": s})
    policy = IKBaseline()
    for _ in range(100):
        _, _, _, _, ir = residual.step(np.zeros(12, np.float32))
        obs, _, _, _, ia = absolute.step(policy.predict(obs)[0])
    assert abs(ir["posture"][1] - 0.25) < 0.03
    assert abs(ia["posture"][1] - 0.25) < 0.03


def test_zero_residual_action_is_exactly_the_ik_baseline():
    s = a1posture.evaluation.named_scenarios()["combined"][:120]
    residual = gym.make("A1Posture-v0", residual=True)
    residual.reset(seed=3, options={"command_schedule": s})
    absolute = gym.make("A1Posture-v0", action_scale=1.0)
    obs, _ = absolute.reset(seed=3, options={"command_schedule": s})
    policy = IKBaseline(action_scale=1.0)
    for _ in range(120):
        target_r = residual.unwrapped.ik_targets()
        _, _, _, _, ir = residual.step(np.zeros(12, np.float32))
        a, _ = policy.predict(obs)
        obs, _, _, _, ia = absolute.step(a)
        np.testing.assert_allclose(ir["joint_targets"], target_r, atol=1e-12)
        np.testing.assert_allclose(ia["joint_targets"], ir["joint_targets"], atol=1e-6)


def test_falling_robot_terminates():
    env = gym.make("A1Posture-v0", max_tilt=0.3)
    env.reset(seed=0)
    a = np.zeros(12, np.float32)
    a[[0, 6]] = -1.0  # right hips fully out, left in: the robot tips over
    a[[3, 9]] = -1.0
    a[[2, 5, 8, 11]] = 1.0
    for _ in range(300):
        _, _, term, trunc, info = env.step(a)
        if term:
            break
    assert term


@pytest.mark.parametrize(
    "action, exc, msg",
    [
        (np.full(12, np.nan, np.float32), ValueError, "finite"),
        (np.array([np.inf] + [0.0] * 11), ValueError, "finite"),
        (np.zeros(11, np.float32), ValueError, r"expected shape \(12,\)"),
        (np.zeros((1, 12), np.float32), ValueError, r"expected shape \(12,\)"),
        (np.zeros(12, np.int64), TypeError, "float32 or float64"),
        (["a"] * 12, TypeError, "float32 or float64"),
    ],
)
def test_bad_actions_raise_clear_errors(action, exc, msg):
    env = gym.make("A1Posture-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(exc, match=msg):
        env.step(action)


def test_bad_kwargs_and_schedules_raise_clear_errors():
    with pytest.raises(TypeError, match="unexpected keyword argument 'frobnicate'"):
        gym.make("A1Posture-v0", frobnicate=1)
    with pytest.raises(ValueError, match="physics_dt"):
        gym.make("A1Posture-v0", physics_dt=-1.0)
    with pytest.raises(ValueError, match="control_dt"):
        gym.make("A1Posture-v0", physics_dt=0.003)
    with pytest.raises(TypeError, match="residual"):
        gym.make("A1Posture-v0", residual="yes")
    env = gym.make("A1Posture-v0").unwrapped
    with pytest.raises(ValueError, match=r"expected shape \(T, 4\)"):
        env.reset(options={"command_schedule": np.zeros((10, 3))})
    with pytest.raises(ValueError, match="finite"):
        env.reset(options={"command_schedule": np.array([[0, np.nan, 0, 0.28]])})
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"schedule": np.zeros((3, 4))})


def test_info_has_posture_command_and_every_reward_term():
    env = gym.make("A1Posture-v0")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(12, np.float32))
    for key in ["posture", "command", "command_raw", "command_clamped", "joint_targets", "joint_torque",
                "foot_contact", "foot_slip"]:
        assert key in info
    for term in a1posture.spec.REWARD:
        assert "reward_" + term.name in info
    assert info["posture"].shape == (4,) and info["foot_contact"].dtype == bool


def test_absolute_ik_baseline_equals_the_zero_residual_on_every_evaluation_episode():
    """The absolute action map reaches every IK solution: on each episode of the evaluation
    set the IK controller as absolute actions sends the joint targets of the residual env's
    zero action, to within the float32 rounding of the action."""
    schedules = a1posture.evaluation.evaluation_set()
    names = list(schedules)
    envs = {}
    for mode, kwargs in (("residual", {"residual": True}), ("absolute", {})):
        env = a1posture.A1PostureVectorEnv(num_envs=len(names), **kwargs)
        obs, _ = env.reset(seed=12345)
        for i, name in enumerate(names):
            if schedules[name] is None:
                obs[i] = env.reset_one(i, seed=a1posture.evaluation._episode_seed(name, 0))
            else:
                obs[i] = env.set_command_schedule(i, schedules[name], 12345 + i)
        envs[mode] = (env, obs)
    policy = IKBaseline()
    worst = 0.0
    for _ in range(500):
        _, _, _, _, ir = envs["residual"][0].step(np.zeros((len(names), 12), np.float32))
        a, _ = policy.predict(envs["absolute"][1])
        obs, _, _, _, ia = envs["absolute"][0].step(a)
        envs["absolute"] = (envs["absolute"][0], obs)
        worst = max(worst, float(np.max(np.abs(ia["joint_targets"] - ir["joint_targets"]))))
    # float32 actions: a relative rounding of 6e-8 on a range of at most 3.2 rad
    assert worst < 5e-7, worst
