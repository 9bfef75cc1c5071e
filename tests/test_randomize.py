"""Randomisation from Python: range settings, the presets, episode values in the reset info,
noise-free observations, pushes in the step info."""

import gymnasium as gym
import numpy as np
import pytest
from a1posture import _native, spec
from a1posture.vector import A1PostureVectorEnv


def test_range_settings_take_a_number_or_a_pair_and_reject_the_rest():
    env = gym.make("A1Posture-v0", residual=True, payload_mass=(1.0, 2.0), latency=0.005)
    cfg = env.unwrapped.config
    assert cfg["payload_mass"] == (1.0, 2.0) and cfg["latency"] == (0.005, 0.005)
    _, info = env.reset(seed=3)
    assert 1.0 <= info["payload_mass"] <= 2.0
    assert info["latency"] == pytest.approx(0.005)
    for bad, err, match in [
        ((2.0, 1.0), ValueError, r"payload_mass: expected a number or a range \(lo, hi\)"),
        ((0.0, 99.0), ValueError, "payload_mass"),
        ((0.0, float("nan")), ValueError, "payload_mass"),
        ("heavy", TypeError, "payload_mass"),
        ((1.0, 2.0, 3.0), TypeError, "payload_mass"),
        (True, TypeError, "payload_mass"),
    ]:
        with pytest.raises(err, match=match):
            gym.make("A1Posture-v0", payload_mass=bad)
    with pytest.raises(ValueError, match="randomize"):
        gym.make("A1Posture-v0", randomize="extreme")


def test_the_robust_preset_is_a_set_of_declared_settings():
    robust = _native.PRESETS["robust"]
    assert _native.PRESETS["nominal"] == {}
    for name in robust:
        assert spec.setting(name).group == "randomization"
    env = gym.make("A1Posture-v0", randomize="robust", payload_mass=(0.5, 0.5))
    cfg = env.unwrapped.config
    assert cfg["payload_mass"] == (0.5, 0.5), "a given setting overrides the preset"
    assert cfg["friction_scale"] == robust["friction_scale"]
    assert "| `payload_mass` |" in spec.preset_table()


def test_episode_values_are_in_the_reset_info_and_follow_the_seed():
    env = gym.make("A1Posture-v0", residual=True, randomize="robust")
    _, a = env.reset(seed=7)
    _, b = env.reset(seed=8)
    _, c = env.reset(seed=7)
    keys = {k.name for k in spec.EPISODE_INFO}
    assert keys <= set(a)
    assert a["payload_mass"] == c["payload_mass"] and a["payload_mass"] != b["payload_mass"]
    np.testing.assert_array_equal(a["gain_scale"], c["gain_scale"])
    assert a["link_mass_scale"].shape == (13,) and a["encoder_bias"].shape == (12,)
    params = env.unwrapped.episode_parameters()
    np.testing.assert_array_equal(params["encoder_bias"], c["encoder_bias"])

    venv = A1PostureVectorEnv(4, residual=True, randomize="robust")
    _, info = venv.reset(seed=[7, 8, 7, 9])
    assert info["gain_scale"].shape == (4, 12)
    assert info["payload_mass"][0] == info["payload_mass"][2] == a["payload_mass"]


def test_noise_free_observation_and_pushes_are_reported():
    env = gym.make("A1Posture-v0", residual=True, noise_joint_vel=1.5, push_velocity=0.4, push_interval=0.2)
    obs, _ = env.reset(seed=0)
    clean = env.unwrapped.observation_clean()
    assert np.abs(obs - clean).max() <= 1.5 + 1e-6 and np.abs(obs - clean)[24:36].max() > 0
    np.testing.assert_array_equal(obs[:24], clean[:24])
    pushes = 0
    for _ in range(30):
        obs, _, term, _, info = env.step(np.zeros(12, np.float32))
        np.testing.assert_allclose(info["observation_clean"], env.unwrapped.observation_clean(), atol=0)
        pushes += info["pushed"]
        if info["pushed"]:
            assert np.hypot(*info["push_velocity"][:2]) == pytest.approx(0.4)
        assert not term
    assert pushes == 2  # at steps 10 and 20
