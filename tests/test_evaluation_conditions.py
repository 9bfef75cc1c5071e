"""Evaluation conditions, the unfiltered IK baseline, goal-command errors and bootstrap intervals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _scripts import import_script
from a1posture import evaluation
from a1posture.evaluation import CONDITIONS
from a1posture.vector import A1PostureVectorEnv

SHORT = 40  # control steps per test episode


@pytest.fixture(scope="module")
def evaluate_script():
    return import_script("training", "evaluate")


def _short(name: str = "steps", n: int = SHORT) -> np.ndarray:
    return evaluation.named_scenarios()[name][:n]


def test_conditions_are_the_named_overrides():
    assert list(CONDITIONS) == ["nominal", "payload_3kg", "friction_0.4", "latency_10ms", "pushes", "robust"]
    assert CONDITIONS["nominal"] == {}
    assert CONDITIONS["payload_3kg"] == {"payload_mass": 3.0}
    assert CONDITIONS["robust"] == {"randomize": "robust"}


@pytest.mark.parametrize("condition", list(CONDITIONS))
def test_each_condition_builds_and_runs(condition):
    kwargs = {"residual": True, "max_episode_steps": SHORT, **CONDITIONS[condition]}
    metrics, trace = evaluation.evaluate(None, kwargs, {"random_1": None, "steps": _short()}, seed=1, num_threads=1,
                                         record="steps")
    assert [m.name for m in metrics] == ["random_1", "steps"]
    for m in metrics:
        assert 1 <= m.steps <= SHORT
        assert math.isfinite(m.rms_orientation_deg) and math.isfinite(m.rms_height_mm)
        assert math.isfinite(m.goal_rms_orientation_deg) and math.isfinite(m.goal_rms_height_mm)
        assert m.parameters  # the drawn episode values are recorded
    assert set(trace) == {"posture", "command", "command_goal"}
    s = evaluation.summarize(metrics)
    assert s["episodes"] == 2 and math.isfinite(s["goal_rms_orientation_deg"])


def test_payload_condition_draws_3kg():
    kwargs = {"residual": True, "max_episode_steps": SHORT, **CONDITIONS["payload_3kg"]}
    metrics, _ = evaluation.evaluate(None, kwargs, {"random_1": None, "steps": _short()}, seed=1, num_threads=1)
    assert [m.parameters["payload_mass"] for m in metrics] == [pytest.approx(3.0)] * 2
    nominal, _ = evaluation.evaluate(None, {"residual": True, "max_episode_steps": SHORT}, {"random_1": None},
                                     seed=1, num_threads=1)
    assert nominal[0].parameters["payload_mass"] == pytest.approx(0.0)

    env = A1PostureVectorEnv(num_envs=2, num_threads=1, residual=True, **CONDITIONS["payload_3kg"])
    _, info = env.reset(seed=3)
    np.testing.assert_allclose(info["payload_mass"], [3.0, 3.0])
    env.close()


def test_friction_condition_sets_the_floor_friction():
    metrics, _ = evaluation.evaluate(None, {"residual": True, **CONDITIONS["friction_0.4"]}, {"steps": _short()},
                                     seed=1, num_threads=1)
    assert metrics[0].parameters["friction"] == pytest.approx(0.4)


def test_baseline_nofilter_sets_command_filter_none(evaluate_script):
    label, policy, kwargs = evaluate_script.load("baseline-nofilter")
    assert policy is None and kwargs == {"residual": True, "command_filter": "none"}
    assert "no filter" in label and label != evaluate_script.load("baseline")[0]
    env = A1PostureVectorEnv(num_envs=1, num_threads=1, **kwargs)
    assert env.config["command_filter"] == "none"
    env.close()

    # 1 s of the nominal posture, then a roll step: unfiltered, the tracked command is the goal.
    schedule = _short("steps", 80)
    raw, traw = evaluation.evaluate(None, kwargs, {"steps": schedule}, seed=1, num_threads=1, record="steps")
    np.testing.assert_array_equal(traw["command"], traw["command_goal"])
    assert raw[0].goal_rms_orientation_deg == pytest.approx(raw[0].rms_orientation_deg)
    assert raw[0].goal_rms_height_mm == pytest.approx(raw[0].rms_height_mm)
    # With the default filter the tracked command lags the step, so the two references differ.
    filt, tfilt = evaluation.evaluate(None, {"residual": True}, {"steps": schedule}, seed=1, num_threads=1,
                                      record="steps")
    np.testing.assert_allclose(tfilt["command_goal"], traw["command_goal"])
    assert np.max(np.abs(tfilt["command"] - tfilt["command_goal"])) > 1e-3
    assert filt[0].goal_rms_orientation_deg > filt[0].rms_orientation_deg


def _synthetic(rng, n: int = 12) -> list[evaluation.EpisodeMetrics]:
    out = []
    for i in range(n):
        t = int(rng.integers(20, 60))
        posture = rng.normal(0, 0.05, (t, 4))
        command = np.zeros((t, 4))
        out.append(evaluation.episode_metrics(f"e{i}", posture, command, rng.uniform(0, 1e-3, (t, 4)),
                                              np.zeros((t, 12)), fell=bool(i % 4 == 0), goal=command))
    return out


def test_bootstrap_interval_contains_the_estimate_and_is_deterministic(rng):
    metrics = _synthetic(rng)
    s = evaluation.summarize(metrics)
    ci = evaluation.bootstrap_intervals(metrics)
    assert set(ci) == set(evaluation.INTERVAL_KEYS)
    for key, (lo, hi) in ci.items():
        assert lo <= s[key] <= hi, key
        assert lo < hi, key
    assert evaluation.bootstrap_intervals(metrics) == ci  # fixed seed: the same intervals
    assert evaluation.bootstrap_intervals(metrics, seed=1) != ci
    wide = evaluation.bootstrap_intervals(metrics, level=0.99)
    assert wide["rms_height_mm"][0] <= ci["rms_height_mm"][0] and wide["rms_height_mm"][1] >= ci["rms_height_mm"][1]
    # A single episode: every resample is that episode.
    one = evaluation.bootstrap_intervals(metrics[:1])
    assert one["rms_height_mm"] == pytest.approx((metrics[0].rms_height_mm,) * 2)
    # Without a goal record the goal intervals are NaN, not an error.
    t = 10
    nogoal = evaluation.episode_metrics("x", np.zeros((t, 4)), np.zeros((t, 4)), np.zeros((t, 4)),
                                        np.zeros((t, 12)), fell=False)
    assert all(math.isnan(v) for v in evaluation.bootstrap_intervals([nogoal])["goal_rms_height_mm"])


def test_evaluate_script_runs_two_conditions_end_to_end(evaluate_script, tmp_path, capsys):
    j, png = tmp_path / "e.json", tmp_path / "e.png"
    rc = evaluate_script.main(["--conditions", "nominal", "payload_3kg", "--episodes", "1", "--threads", "1",
                               "--json", str(j), "--plot", str(png)])
    assert rc == 0 and png.stat().st_size > 0
    out, err = capsys.readouterr()
    assert "== condition nominal" in out and "== condition payload_3kg" in out
    assert "goal RMS°" in out and "95% CI" in out
    assert "evaluated IK baseline [nominal]" in err and "evaluated IK baseline [payload_3kg]" in err
    report = json.loads(j.read_text())
    assert list(report) == ["nominal", "payload_3kg"]
    n = len(evaluation.named_scenarios()) + 1
    for condition, by_policy in report.items():
        entry = by_policy["IK baseline"]
        assert entry["condition"] == CONDITIONS[condition]
        assert entry["env_kwargs"] == {"residual": True, **CONDITIONS[condition]}
        assert len(entry["episodes"]) == n
        lo, hi = entry["intervals_95"]["rms_orientation_deg"]
        assert lo <= entry["summary"]["rms_orientation_deg"] <= hi
    assert {e["parameters"]["payload_mass"] for e in report["payload_3kg"]["IK baseline"]["episodes"]} == {3.0}
    assert {e["parameters"]["payload_mass"] for e in report["nominal"]["IK baseline"]["episodes"]} == {0.0}


def test_evaluate_script_rejects_an_unknown_condition(evaluate_script, tmp_path):
    with pytest.raises(SystemExit):
        evaluate_script.main(["--conditions", "moon", "--json", str(tmp_path / "e.json")])


def test_pushes_condition_pushes():
    metrics, _ = evaluation.evaluate(None, {"residual": True, **CONDITIONS["pushes"]}, {"hold": _short("hold", 400)},
                                     seed=1, num_threads=1)
    assert metrics[0].pushes >= 1  # 8 s with a push every 3-6 s
    nominal, _ = evaluation.evaluate(None, {"residual": True}, {"hold": _short("hold", 400)}, seed=1, num_threads=1)
    assert nominal[0].pushes == 0
