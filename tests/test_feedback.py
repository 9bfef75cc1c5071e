"""The feedback controller: IK plus PID posture feedback through the integrating posture head."""

from __future__ import annotations

import numpy as np
import pytest
from _scripts import import_script
from a1posture import A1PostureEnv, _native, evaluation, spec
from a1posture.policies import FeedbackController, measured_posture_error

SEGMENTS = {seg.name: slice(seg.start, seg.start + seg.size) for seg in spec.OBSERVATION}


def hold_error(policy, env_kwargs: dict, seconds: float = 6.0) -> np.ndarray:
    """|posture - command| (4,) averaged over the last second of a nominal hold."""
    env = A1PostureEnv(**env_kwargs)
    nominal = np.array([0.0, 0.0, 0.0, 0.28])
    schedule = np.repeat(nominal[None], int(seconds / 0.02), axis=0)
    obs, _ = env.reset(seed=3, options={"command_schedule": schedule})
    if policy is not None:
        policy.reset()
    errors = []
    for _ in range(len(schedule)):
        action = np.zeros(env.action_space.shape, np.float32) if policy is None else policy.predict(obs)[0]
        obs, _, term, trunc, info = env.step(action)
        assert not term
        errors.append(np.abs(info["posture"] - info["command"]))
        if trunc:
            break
    env.close()
    return np.mean(errors[-50:], axis=0)


def test_the_posture_error_from_the_observation_is_the_measured_minus_the_commanded_posture():
    """Angles exactly; height within the estimate's error (the truth is privileged)."""
    env = A1PostureEnv(residual=True, action_head="posture", posture_integral=0.1, payload_mass=3.0)
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(60):
        obs, _, _, _, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape).astype(np.float32))
        expected = info["posture"] - info["command"]
        expected[2] = (expected[2] + np.pi) % (2 * np.pi) - np.pi
        got = measured_posture_error(obs)
        np.testing.assert_allclose(got[:3], expected[:3], atol=2e-6)
        assert abs(got[3] - expected[3]) < 1e-3  # the observed height is the kinematic estimate
    env.close()


def test_zero_gains_are_the_ik_controller():
    controller = FeedbackController(kp=0.0, ki=0.0, kd=0.0)
    env = A1PostureEnv(**controller.env_kwargs)
    obs, _ = env.reset(seed=1)
    for _ in range(20):
        action, _ = controller.predict(obs)
        assert action.shape == (16,) and not np.any(action)
        obs, *_ = env.step(action)
    env.close()


def test_the_integral_removes_the_hold_error_under_a_payload():
    """The IK controller sags under 3 kg (PD with no integral); the feedback takes it out."""
    controller = FeedbackController()
    ik = hold_error(None, {"residual": True, "payload_mass": 3.0})
    fb = hold_error(controller, {**controller.env_kwargs, "payload_mass": 3.0})
    assert ik[3] > 5e-3, f"the IK controller's height sag should exceed 5 mm, got {ik[3] * 1e3:.2f} mm"
    assert fb[3] < 0.3 * ik[3], f"height error {fb[3] * 1e3:.2f} mm against the IK's {ik[3] * 1e3:.2f} mm"
    assert np.degrees(fb[:3]).max() < max(0.3, np.degrees(ik[:3]).max()), (fb, ik)


def synthetic(error: np.ndarray, held: np.ndarray) -> np.ndarray:
    """Observations (N, OBS_DIM) whose posture error is `error` (N, 4), correction `held`."""
    n = len(error)
    obs = np.zeros((n, _native.OBS_DIM), np.float32)
    obs[:, SEGMENTS["command"]] = [0.0, 0.0, 0.0, 0.28]
    roll, pitch = error[:, 0], error[:, 1]
    obs[:, SEGMENTS["gravity_body"]] = np.stack(
        [np.sin(pitch), -np.sin(roll) * np.cos(pitch), -np.cos(roll) * np.cos(pitch)], axis=1)
    obs[:, SEGMENTS["yaw_error"]] = error[:, 2:3]
    obs[:, SEGMENTS["height"]] = 0.28 + error[:, 3:4]
    obs[:, SEGMENTS["prev_posture_action"]] = held
    return obs


def test_anti_windup_leaves_saturation_as_soon_as_the_error_turns():
    c = FeedbackController(kp=0.0, ki=50.0, kd=0.0)
    held = np.zeros((1, 4))
    e = np.full((1, 4), 0.05)
    e[0, 3] = 0.01
    for _ in range(200):  # a persistent error: the correction saturates at -1
        a, _ = c.predict(synthetic(e, held))
        held = np.clip(held + c.rate * a[:, :4], -1, 1)
    assert np.allclose(held, -1.0)
    wound = c._z.copy()
    for _ in range(50):  # the integral froze at saturation instead of growing for 200 steps
        c.predict(synthetic(e, held))
    np.testing.assert_allclose(c._z, wound)
    a, _ = c.predict(synthetic(-e, held))  # the error turns: the correction moves back at once
    assert np.all(a[0, :4] > 0), a


def test_episode_start_restarts_the_state_of_that_env_only():
    c = FeedbackController()
    e = np.array([[0.02, 0.01, -0.03, 0.004], [0.02, 0.01, -0.03, 0.004]])
    for _ in range(10):
        c.predict(synthetic(e, np.zeros((2, 4))))
    c.predict(synthetic(e, np.zeros((2, 4))), episode_start=np.array([True, False]))
    assert np.all(np.abs(c._z[0]) < np.abs(c._z[1]))


@pytest.mark.parametrize(
    "kwargs, match",
    [({"kp": -1.0}, "kp"), ({"ki": (1.0, 2.0)}, "ki"), ({"kd": np.nan}, "kd"),
     ({"posture_integral": 0.0}, "posture_integral"), ({"command_filter": {"friction": 1.0}}, "command_filter")],
)
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FeedbackController(**kwargs)


def test_bad_observations_are_refused():
    c = FeedbackController()
    with pytest.raises(ValueError, match=r"expected shape"):
        c.predict(np.zeros(7, np.float32))
    with pytest.raises(TypeError, match="numeric"):
        c.predict(np.array(["x"] * _native.OBS_DIM))


def test_the_filter_scale_multiplies_every_limit():
    c = FeedbackController.with_filter_scale(2.5)
    for axis in ("roll", "pitch", "yaw", "height"):
        for kind in ("rate", "accel"):
            name = f"command_{kind}_{axis}"
            assert c.env_kwargs[name] == pytest.approx(2.5 * spec.ENV_KWARGS[name])
    with pytest.raises(ValueError, match="factor"):
        FeedbackController.with_filter_scale(0.0)


def test_the_filter_scale_of_some_axes_leaves_the_others_at_their_base():
    c = FeedbackController.with_filter_scale(4.0, axes=["yaw"], own=True)
    for axis in ("roll", "pitch", "yaw", "height"):
        for kind in ("rate", "accel"):
            name = f"command_{kind}_{axis}"
            base = FeedbackController.DEFAULT_FILTER[name]
            assert c.env_kwargs[name] == pytest.approx(4.0 * base if axis == "yaw" else base)
    with pytest.raises(ValueError, match="axes"):
        FeedbackController.with_filter_scale(2.0, axes=["spin"])
    with pytest.raises(ValueError, match="axes"):
        FeedbackController.with_filter_scale(2.0, axes=[])


def test_evaluate_script_runs_the_feedback_controller(tmp_path, capsys):
    ev = import_script("training", "evaluate")
    rc = ev.main(["--policy", "baseline", "--policy", "feedback", "--episodes", "2",
                  "--json", str(tmp_path / "e.json"), "--plot", str(tmp_path / "e.png")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "feedback vs IK baseline: goal RMS orientation error" in out
    label, policy, kwargs = ev.load("feedback-x2")
    assert isinstance(policy, FeedbackController) and kwargs["command_rate_yaw"] == pytest.approx(
        2 * spec.ENV_KWARGS["command_rate_yaw"])
    with pytest.raises(ValueError, match="feedback-xF"):
        ev.load("feedback-xfast")


def test_evaluate_starts_a_stateful_policy_fresh():
    c = FeedbackController()
    schedules = {"hold": evaluation.named_scenarios()["hold"][:50]}
    first, _ = evaluation.evaluate(c, c.env_kwargs, schedules, num_threads=1)
    second, _ = evaluation.evaluate(c, c.env_kwargs, schedules, num_threads=1)
    assert first[0].rms_height_mm == second[0].rms_height_mm
