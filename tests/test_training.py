"""Training pipeline: train.py smoke run + evaluate.py on it, load_policy round trip, metrics by hand."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import a1posture  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from _scripts import import_script
from a1posture import evaluation

ROOT = Path(__file__).resolve().parents[1]
TRAIN = ROOT / "training" / "train.py"
EVALUATE = ROOT / "training" / "evaluate.py"


# ------------------------------------------------------------------ metrics by hand (no torch)
def test_episode_metrics_match_a_hand_computed_case():
    posture = np.array([[0.1, 0.0, 3.1, 0.27], [0.0, 0.2, -3.1, 0.29]])
    command = np.array([[0.0, 0.0, -3.1, 0.28], [0.0, 0.0, 3.1, 0.28]])
    foot_slip = np.array([[0.001, 0.0, 0.0, 0.002], [0.0, 0.0, 0.003, 0.0]])  # m
    torque = np.array([[1.0] * 12, [-3.0] * 12])
    m = evaluation.episode_metrics("hand", posture, command, foot_slip, torque, fell=True,
                                   clamped=np.array([False, True]))
    d = 180.0 / np.pi
    yaw = (2 * np.pi - 6.2) * d  # 3.1 - (-3.1) = 6.2 rad wraps to -(2 pi - 6.2); the reverse to +
    assert m.steps == 2
    assert m.rms_roll_deg == pytest.approx(0.1 * d / np.sqrt(2))
    assert m.rms_pitch_deg == pytest.approx(0.2 * d / np.sqrt(2))
    assert m.rms_yaw_deg == pytest.approx(yaw)
    assert (m.max_roll_deg, m.max_pitch_deg, m.max_yaw_deg) == pytest.approx((0.1 * d, 0.2 * d, yaw))
    assert m.rms_height_mm == pytest.approx(10.0)  # errors -10 mm and +10 mm
    assert m.foot_slip_mm == pytest.approx(6.0)
    assert m.mean_torque_nm == pytest.approx(2.0)
    assert m.fell is True and m.clamped_steps == 1
    assert m.rms_orientation_deg == pytest.approx(np.sqrt((0.005 * d**2 + 0.02 * d**2 + yaw**2) / 3))

    # pooling over episodes weights by steps; fall rate and slip are per episode
    zeros = np.zeros((6, 4))
    other = evaluation.episode_metrics("b", zeros + [0, 0, 0, 0.03], zeros, zeros, np.zeros((6, 12)), fell=False)
    s = evaluation.summarize([m, other])
    assert s["rms_height_mm"] == pytest.approx(np.sqrt((2 * 10.0**2 + 6 * 30.0**2) / 8))
    assert s["rms_roll_deg"] == pytest.approx(np.sqrt(2 * m.rms_roll_deg**2 / 8))
    assert s["fall_rate"] == pytest.approx(0.5)
    assert s["foot_slip_mm"] == pytest.approx(3.0)
    assert s["max_pitch_deg"] == pytest.approx(0.2 * d)


# ------------------------------------------------------------------ with stable-baselines3
def _tiny_model(seed=0):
    from a1posture.sb3 import make_vec_env
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_vec_env(4, num_threads=1, seed=seed, residual=True), norm_reward=False)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=seed, device="cpu",
                policy_kwargs=dict(net_arch=[16, 16], log_std_init=-1.5))
    model.learn(256)
    return model, venv


def test_load_policy_round_trips_a_checkpoint(tmp_path):
    pytest.importorskip("stable_baselines3")
    from a1posture.policies import TrainedPolicy, load_policy

    model, venv = _tiny_model()
    assert np.any(venv.obs_rms.var != 1.0)  # normalisation statistics are not trivial
    kwargs = {"residual": True, "action_scale": 0.1}
    policy = TrainedPolicy.from_sb3(model, kwargs, venv, metadata={"seed": 0})
    obs = venv.get_original_obs()
    obs = np.concatenate([obs, obs + np.random.default_rng(0).normal(0, 0.3, obs.shape).astype(np.float32)])
    expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    before, state = policy.predict(obs)
    assert state is None and before.shape == (8, 12) and before.dtype == np.float32
    np.testing.assert_allclose(before, expected, atol=1e-5)

    policy.save(tmp_path / "ck", model)
    for path in (tmp_path / "ck", tmp_path / "ck" / "policy.json", tmp_path / "ck" / "model.zip"):
        loaded = load_policy(path)
        after, _ = loaded.predict(obs)
        np.testing.assert_array_equal(after, before)
        single, _ = loaded.predict(obs[3])
        np.testing.assert_allclose(single, before[3], atol=1e-6)  # one row: other BLAS rounding
        assert loaded.env_kwargs == kwargs and loaded.metadata == {"seed": 0}

    # the SB3 model in the checkpoint also round-trips
    from stable_baselines3 import PPO

    again = PPO.load(tmp_path / "ck" / "model.zip", device="cpu")
    np.testing.assert_allclose(again.predict(venv.normalize_obs(obs), deterministic=True)[0], expected, atol=1e-6)

    # env_kwargs recreate its env, and the policy acts in it
    env = gym.make("A1Posture-v0", **loaded.env_kwargs)
    o, _ = env.reset(seed=0)
    a, _ = loaded.predict(o)
    env.step(a)
    assert env.unwrapped.config["action_scale"] == pytest.approx(0.1)

    with pytest.raises(FileNotFoundError, match="policy.json"):
        load_policy(tmp_path / "nowhere")
    with pytest.raises(ValueError, match="shape"):
        loaded.predict(np.zeros(47))


def _smoke_train(tmp_path: Path, seed: int, timesteps: int, *overrides: str) -> subprocess.CompletedProcess:
    """A few thousand steps of the residual PPO config, small, into tmp_path/ck and tmp_path/logs."""
    sets = ["num_envs=8", "ppo.n_steps=64", "ppo.batch_size=256", "ppo.n_epochs=2", "eval.random_episodes=1",
            *overrides]
    cmd = [sys.executable, str(TRAIN), "--config", str(ROOT / "training/configs/residual_ppo.yaml"),
           "--seed", str(seed), "--timesteps", str(timesteps), "--out", str(tmp_path / "ck"),
           "--logdir", str(tmp_path / "logs"), "--no-progress"]
    for kv in sets:
        cmd += ["--set", kv]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def test_train_smoke_then_evaluate(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    out, logs = tmp_path / "ck", tmp_path / "logs"
    r = _smoke_train(tmp_path, 3, 2048, "policy.net_arch=[32,32]", "eval.every=1024", "checkpoint_every=1024")
    for name in ("policy.json", "policy.npz", "model.zip", "vecnormalize.pkl", "config.yaml",
                 "learning_curve.csv", "train_info.json"):
        assert (out / name).is_file(), name
    assert any((logs / "checkpoints").iterdir())
    info = json.loads((out / "train_info.json").read_text())
    assert info["seed"] == 3 and info["timesteps"] >= 2048 and info["timesteps_per_second"] > 0
    rows = (out / "learning_curve.csv").read_text().strip().splitlines()
    assert rows[0].startswith("timesteps,") and len(rows) >= 4  # header, step 0, 1024, 2048, final

    # step 0 of the residual policy is exactly the IK controller (zero-initialised mean): the
    # zero action in the training env
    from a1posture.policies import load_policy

    common = _common()
    cfg = common.load_config(ROOT / "training/configs/residual_ppo.yaml")
    first = dict(zip(rows[0].split(","), rows[1].split(",")))
    base = evaluation.summarize(evaluation.evaluate(None, evaluation.deployment_kwargs(common.env_kwargs_of(cfg)),
                                                    evaluation.evaluation_set(1, 777), seed=777)[0])
    assert float(first["rms_height_mm"]) == pytest.approx(base["rms_height_mm"], rel=1e-9)
    policy = load_policy(out)
    assert policy.env_kwargs == common.env_kwargs_of(cfg)
    assert policy.env_kwargs["residual"] is True
    env = gym.make("A1Posture-v0", **policy.env_kwargs)
    o, _ = env.reset(seed=0)
    assert policy.predict(o)[0].shape == env.action_space.shape
    info = json.loads((out / "train_info.json").read_text())
    assert set(info["breakdown_seconds"]) >= {"env_step_core", "env_step_python", "rollout_other", "updates"}

    j, png = tmp_path / "eval.json", tmp_path / "eval.png"
    r = subprocess.run([sys.executable, str(EVALUATE), "--policy", "baseline", "--policy", str(out),
                        "--episodes", "0", "--json", str(j), "--plot", str(png)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "IK baseline" in r.stdout and "ck" in r.stdout and ("lower" in r.stdout or "higher" in r.stdout)
    report = json.loads(j.read_text())["nominal"]
    assert set(report) == {"IK baseline", "ck"}
    assert report["ck"]["env_kwargs"] == evaluation.deployment_kwargs(policy.env_kwargs)
    assert len(report["ck"]["episodes"]) == len(evaluation.named_scenarios())
    assert png.stat().st_size > 0


def _common():
    return import_script("training", "common")


def test_config_overrides_are_checked():
    pytest.importorskip("yaml")
    common = _common()
    cfg = common.load_config(ROOT / "training/configs/residual_ppo.yaml", ["ppo.n_steps=64", "env.w_height=2.5"])
    assert cfg["ppo"]["n_steps"] == 64 and cfg["env"]["w_height"] == 2.5 and cfg["env"]["residual"] is True
    with pytest.raises(KeyError, match="n_stepz"):
        common.load_config(ROOT / "training/configs/residual_ppo.yaml", ["ppo.n_stepz=64"])
    with pytest.raises(ValueError, match="eval.select: expected 'last' or 'best', got 'bset'"):
        common.load_config(ROOT / "training/configs/residual_ppo.yaml", ["eval.select=bset"])
    for name in ("residual_ppo", "scratch_ppo"):
        c = common.load_config(ROOT / f"training/configs/{name}.yaml")
        assert c["env"]["residual"] is (name == "residual_ppo")
        assert set(c["env"]) <= set(a1posture.ENV_KWARGS)


def test_a_wall_clock_budget_stops_learning(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    _smoke_train(tmp_path, 5, 10_000_000, "policy.net_arch=[16,16]", "eval.every=100000000",
                 "checkpoint_every=0", "budget_seconds=5")
    info = json.loads((tmp_path / "ck" / "train_info.json").read_text())
    assert info["stopped_by_budget"] is True and info["timesteps"] < 10_000_000
    assert (tmp_path / "ck" / "policy.npz").is_file()


def test_select_best_ships_the_best_quick_evaluation(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    import csv

    out, logs = tmp_path / "ck", tmp_path / "logs"
    r = _smoke_train(tmp_path, 4, 1536, "policy.net_arch=[16,16]", "policy.log_std_init=0.0", "eval.every=512",
                     "checkpoint_every=0", "eval.select=best")
    assert "shipped the best quick evaluation" in r.stderr
    info = json.loads((out / "train_info.json").read_text())
    with (out / "learning_curve.csv").open() as f:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
    common = _common()
    scores = [common.validation_score(row, rows[0]) for row in rows]  # step 0 included
    best = rows[int(np.argmin(scores))]
    assert info["selected"]["by"] == "validation_score"
    assert info["selected"]["timesteps"] == best["timesteps"]
    assert info["selected"]["score"] == pytest.approx(min(scores), abs=1e-4)
    # the shipped weights are the ones saved at that evaluation, and they load
    from a1posture.policies import load_policy

    shipped, saved = np.load(out / "policy.npz"), np.load(logs / "best" / "policy.npz")
    assert all(np.array_equal(shipped[k], saved[k]) for k in saved.files)
    policy = load_policy(out)
    assert policy.metadata["selected_at_timesteps"] == best["timesteps"]
    # and re-evaluating it on the validation set reproduces the row it was selected by
    cfg = common.load_config(ROOT / "training/configs/residual_ppo.yaml", ["eval.random_episodes=1"])
    again = common.quick_eval(policy, policy.env_kwargs, cfg["eval"])
    assert again["rms_orientation_deg"] == pytest.approx(best["rms_orientation_deg"], rel=1e-6)


def test_shipped_policy_beats_the_ik_controller_on_the_named_scenarios():
    """The committed checkpoint (numpy only, no torch) against the IK controller on the named
    scenarios, both in the default env (command filter on, nominal robot); `make run` gives the
    full evaluation set (docs/results.md)."""
    from a1posture.policies import load_policy

    policy = load_policy(ROOT / "training" / "checkpoints" / "residual_ppo")
    schedules = evaluation.evaluation_set(0, 12345)
    base = evaluation.summarize(evaluation.evaluate(None, {"residual": True}, schedules, seed=12345)[0])
    ours = evaluation.summarize(evaluation.evaluate(policy, evaluation.deployment_kwargs(policy.env_kwargs),
                                                    schedules, seed=12345)[0])
    assert ours["rms_orientation_deg"] < 0.85 * base["rms_orientation_deg"]
    assert ours["rms_height_mm"] < 0.6 * base["rms_height_mm"]
    assert ours["fall_rate"] <= base["fall_rate"]


def test_step_0_is_a_candidate_for_best(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    # Only step 0 is evaluated: "best" keeps it (the IK controller) rather than the last policy.
    r = _smoke_train(tmp_path, 0, 512, "eval.every=1000000", "checkpoint_every=0", "eval.select=best")
    assert "shipped the best quick evaluation, at 0 timesteps" in r.stderr
    info = json.loads((tmp_path / "ck" / "train_info.json").read_text())
    assert info["selected"]["timesteps"] == 0 and info["selected"]["score"] == pytest.approx(2.0)
    from a1posture.policies import load_policy

    policy = load_policy(tmp_path / "ck")
    obs, _ = gym.make("A1Posture-v0", **policy.env_kwargs).reset(seed=0)
    np.testing.assert_allclose(policy.predict(obs)[0], 0.0, atol=1e-6)  # zero residual: the IK controller


def test_output_goes_to_runs_unless_shipping(tmp_path, capsys):
    common = _common()
    shipped_cfg = common.load_config(ROOT / "training/configs/residual_ppo.yaml", [])
    assert shipped_cfg["out"] == "training/checkpoints/residual_ppo"
    assert common.output_dir(shipped_cfg, None, ship=False) == Path("runs/residual_ppo")
    assert "pass --ship to update it" in capsys.readouterr().err
    assert common.output_dir(shipped_cfg, None, ship=True) == ROOT / "training/checkpoints/residual_ppo"
    inside = ROOT / "training/checkpoints/x"
    assert common.output_dir(shipped_cfg, inside, ship=False) == Path("runs/residual_ppo")
    assert common.output_dir(shipped_cfg, tmp_path / "ck", ship=False) == tmp_path / "ck"
    assert common.output_dir(dict(shipped_cfg, out=None), None, ship=False) == Path("runs/residual_ppo")
    sac = common.load_config(ROOT / "training/configs/residual_sac.yaml", [])
    assert common.output_dir(sac, None, ship=False) == Path(sac["out"])


def test_time_to_a_policy_is_the_first_quick_evaluation_at_the_shipped_quality():
    common = import_script("training", "common")
    row = {"fall_rate": 0.0, "rms_orientation_deg": 0.4, "rms_height_mm": 2.0, "wall_seconds": 50.0, "timesteps": 1000}
    rows = [{**row, "rms_orientation_deg": 0.9, "wall_seconds": 10.0},           # too coarse
            {**row, "fall_rate": 0.25, "wall_seconds": 20.0},                    # fell
            {**row, "rms_height_mm": 2.404, "wall_seconds": 30.0, "timesteps": 3000},  # 2.40 at its decimals
            {**row, "wall_seconds": 40.0}]
    assert common.time_to_policy(rows) == {"wall_seconds": 30.0, "timesteps": 3000, "quality": common.POLICY_QUALITY}
    assert common.time_to_policy(rows[:2]) is None
    assert "time to a policy" in common.final_message(3000, 40.0, 75.0, 1.0, rows) and "30 s, at 3000" in \
        common.final_message(3000, 40.0, 75.0, 1.0, rows)
    shipped = common.read_curve(ROOT / "training" / "checkpoints" / "residual_ppo" / "learning_curve.csv")
    reached = common.time_to_policy(shipped)
    assert reached["timesteps"] == 1950016 and reached["wall_seconds"] == pytest.approx(335.35)


def test_the_training_loop_benchmark_splits_an_update_into_its_parts(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "train_loop.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "train_loop.py"), "--updates", "1", "--modes", "1",
                    "--json", str(out)], check=True, timeout=300, cwd=tmp_path, capture_output=True)
    report = json.loads(out.read_text())
    row = report["modes"]["1"]
    assert report["samples_per_update"] == 4096
    parts = row["native_step"] + row["env_step_python"] + row["rollout_rest"] + row["update"]
    assert all(row[k] > 0 for k in ("native_step", "update")) and abs(parts - row["total"]) < 1e-6
