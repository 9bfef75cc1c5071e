"""A policy evaluated in an env other than its own: warned about, refused by evaluate.py when
it changes what actions or observations mean, and shown in the comparison table."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import pytest
from _scripts import import_script
from a1posture import evaluation
from a1posture.evaluation import CONDITIONS, env_mismatch, non_default_settings
from a1posture.policies import IKBaseline

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "training" / "checkpoints" / "residual_ppo"
HOLD = {"hold": evaluation.named_scenarios()["hold"][:20]}


def test_env_mismatch_compares_settings_with_their_defaults():
    assert env_mismatch({}, {"kp": 60.0, "residual": False}) == {}
    assert env_mismatch({"residual": True}, {"residual": True, "action_scale": 0.1}) == {}  # its default
    assert env_mismatch({"payload_mass": [0.0, 3.0]}, {"payload_mass": (0.0, 3.0)}) == {}  # JSON lists
    assert env_mismatch({"residual": True, "action_scale": 0.3}, {"residual": False}) == {
        "action_scale": (0.3, 1.0), "residual": (True, False)}
    assert env_mismatch({}, {"w_yaw": 5.0, "render_width": 64}) == {}  # the evaluation depends on neither


def test_non_default_settings_are_what_a_row_ran_under():
    assert non_default_settings({}) == {}
    assert non_default_settings({"residual": True}) == {"residual": True}
    assert non_default_settings({"residual": True, "action_scale": 0.3, "friction": 0.4, "w_yaw": 1.0}) == {
        "residual": True, "friction": 0.4, "action_scale": 0.3}


def test_evaluate_warns_naming_each_differing_setting_with_both_values():
    policy = IKBaseline()  # env_kwargs: residual=False, action_scale=1.0
    with pytest.warns(UserWarning, match=r"the policy runs in an env other than the one of its env_kwargs: "
                                         r"friction: expected 1.0 \(the policy's\), got 0.4; "
                                         r"kp: expected 60.0 \(the policy's\), got 50.0"):
        evaluation.evaluate(policy, {**policy.env_kwargs, "friction": 0.4, "kp": 50.0}, HOLD, num_threads=1)


def test_evaluate_does_not_warn_for_intended_overrides_or_its_own_env():
    policy = IKBaseline()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        condition = CONDITIONS["friction_0.4"]
        evaluation.evaluate(policy, {**policy.env_kwargs, **condition}, HOLD, num_threads=1, overrides=condition)
        evaluation.evaluate(policy, policy.env_kwargs, HOLD, num_threads=1)
        evaluation.evaluate(None, {"residual": True, "friction": 0.4}, HOLD, num_threads=1)  # no env_kwargs


@pytest.fixture
def evaluate_script():
    return import_script("training", "evaluate").main


def run(main, tmp_path, *args) -> int:
    return main(["--episodes", "0", "--json", str(tmp_path / "e.json"), "--plot", str(tmp_path / "e.png"), *args])


def test_evaluate_script_refuses_an_env_that_changes_what_actions_mean(evaluate_script, tmp_path, capsys):
    with pytest.raises(SystemExit):
        run(evaluate_script, tmp_path, "--policy", str(CHECKPOINT), "--env", "residual=false")
    err = capsys.readouterr().err
    assert ("--env changes what residual_ppo's actions or observations mean (residual: expected True "
            "(the policy's), got False); pass --allow-env-mismatch") in err
    with pytest.raises(SystemExit):
        run(evaluate_script, tmp_path, "--policy", "baseline", "--env", "no_such=1")
    assert "--env: expected settings of a1posture.ENV_KWARGS, got ['no_such']" in capsys.readouterr().err


def test_evaluate_script_warns_and_runs_when_allowed(evaluate_script, tmp_path, capsys):
    with pytest.warns(UserWarning, match=r"IK baseline runs in an env other than .* residual: expected True"):
        assert run(evaluate_script, tmp_path, "--policy", "baseline", "--env", "residual=False",
                   "--env", "command_filter=none", "--allow-env-mismatch") == 0
    out = capsys.readouterr().out
    assert "--env residual=False, command_filter='none'" in out  # the table header
    assert "IK baseline  command_filter='none'" in out  # residual=False is the default: not listed
    report = json.loads((tmp_path / "e.json").read_text())
    assert report["nominal"]["IK baseline"]["settings"] == {"command_filter": "none"}


def test_table_says_under_which_settings_each_row_ran(evaluate_script, tmp_path, capsys):
    # A checkpoint whose env kwargs were edited to friction 0.4, against the IK controller at 1.0.
    edited = tmp_path / "edited"
    shutil.copytree(CHECKPOINT, edited, ignore=shutil.ignore_patterns("*.zip", "*.pkl", "*.png", "*.csv"))
    meta = json.loads((edited / "policy.json").read_text())
    meta["env_kwargs"]["friction"] = 0.4
    (edited / "policy.json").write_text(json.dumps(meta))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # each runs in its own env: nothing to warn about
        assert run(evaluate_script, tmp_path, "--policy", "baseline", "--policy", str(edited),
                   "--conditions", "nominal", "payload_3kg") == 0
    out = capsys.readouterr().out
    assert "== condition payload_3kg: payload_mass=3.0" in out  # the condition's overrides in the header
    assert "  IK baseline  residual=True\n" in out
    assert "  edited       residual=True, friction=0.4, action_head='posture', " in out
    assert "  IK baseline  residual=True, payload_mass=3.0\n" in out
    assert "edited vs IK baseline: goal RMS orientation error" in out
    assert out.count("(in another env: friction 1.0 vs 0.4)") == 2  # one comparison per condition


def test_evaluate_script_runs_a_plain_sb3_zip_in_the_env_of_env(evaluate_script, tmp_path, capsys):
    sb3 = pytest.importorskip("stable_baselines3")
    from a1posture.sb3 import make_vec_env

    model = sb3.PPO("MlpPolicy", make_vec_env(1, residual=True), n_steps=16, batch_size=16, device="cpu",
                    policy_kwargs=dict(net_arch=[8]))
    model.save(tmp_path / "ppo.zip")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # --env is the zip's own env: no mismatch
        assert run(evaluate_script, tmp_path, "--policy", str(tmp_path / "ppo.zip"), "--env", "residual=True") == 0
    assert "  ppo  residual=True\n" in capsys.readouterr().out


def test_interface_settings_are_declared_and_only_the_action_and_observation_ones():
    from a1posture import spec
    from a1posture.evaluation import interface_settings

    groups = {s.name: s.group for s in spec.SETTINGS}
    names = interface_settings()
    assert set(names) <= set(groups)
    assert {"residual", "action_scale", "action_head", "posture_integral"} <= set(names)
    # a substring match once took nominal_fraction ("fraction" holds "action") for one
    assert not any(groups[n] in ("randomization", "reward", "render") for n in names)
