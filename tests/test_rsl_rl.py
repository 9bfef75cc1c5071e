"""A1Posture-v0 through rsl_rl 5.x: the VecEnv contract and a few iterations of its own
OnPolicyRunner.

Needs the `rsl_rl` extra (rsl-rl-lib, torch, tensordict); `make test-rsl-rl` runs this file in
the wheel's own venv (the built wheel and its extras, no Rust toolchain on PATH).
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("tensordict")
pytest.importorskip("rsl_rl")

from _scripts import import_script  # noqa: E402
from a1posture import _native, spec  # noqa: E402
from a1posture.policies import load_policy  # noqa: E402
from a1posture.rsl_rl import (  # noqa: E402
    OBS_GROUPS,
    A1PostureRslRlVecEnv,
    privileged_observation,
    trained_policy,
)
from rsl_rl.env import VecEnv  # noqa: E402
from rsl_rl.runners import OnPolicyRunner  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = {"residual": True, "action_head": "posture", "action_filter": 0.5, "randomize": "robust"}


def runner_cfg(n_steps=16, hidden=(32, 32)):
    model = {"class_name": "MLPModel", "hidden_dims": list(hidden), "activation": "tanh", "obs_normalization": True}
    return {
        "num_steps_per_env": n_steps, "save_interval": 1000, "obs_groups": copy.deepcopy(OBS_GROUPS),
        "logger": "tensorboard",
        "algorithm": {"class_name": "PPO", "learning_rate": 3e-4, "num_learning_epochs": 2, "num_mini_batches": 2,
                      "schedule": "fixed", "rnd_cfg": None, "symmetry_cfg": None},
        "actor": {**model, "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.3,
                                                "std_type": "log"}},
        "critic": dict(model),
    }


def test_it_is_an_rsl_rl_vecenv_with_tensordict_groups():
    env = A1PostureRslRlVecEnv(6, num_threads=1, seed=3, **ENV)
    assert isinstance(env, VecEnv)
    assert env.num_envs == 6 and env.num_actions == 16 and env.device == torch.device("cpu")
    obs = env.get_observations()
    assert sorted(obs.keys()) == ["critic", "policy"] and tuple(obs.batch_size) == (6,)
    from a1posture import spec

    critic_dim = sum(seg.size for seg in (*spec.OBSERVATION, *spec.PRIVILEGED))
    assert obs["policy"].shape == (6, _native.OBS_DIM) and obs["critic"].shape == (6, critic_dim)
    assert obs["policy"].dtype == obs["critic"].dtype == torch.float32
    # the actor's group has the noise of the robust preset, the critic's is the clean observation
    # followed by the privileged one (the true height first)
    assert not torch.equal(obs["policy"], obs["critic"][:, : _native.OBS_DIM])
    height = next(seg for seg in spec.PRIVILEGED if "height" in seg.name)
    assert torch.all(obs["critic"][:, _native.OBS_DIM + height.start] > 0.15)
    np.testing.assert_array_equal(obs["critic"].numpy(), privileged_observation(env._native))
    out, rew, dones, extras = env.step(torch.zeros(6, 16))
    assert rew.shape == (6,) and rew.dtype == torch.float32 and dones.shape == (6,)
    assert extras["time_outs"].shape == (6,) and extras["time_outs"].dtype == torch.bool
    assert {"Metrics/foot_slip_mm", "Metrics/command_clamped"} <= set(extras["log"])


def test_truncation_is_a_time_out_and_episode_terms_add_up_to_the_return():
    env = A1PostureRslRlVecEnv(4, num_threads=1, seed=0, max_episode_steps=7, **ENV)
    gen = torch.Generator().manual_seed(0)
    total = np.zeros(4)
    for k in range(7):
        _, rew, dones, extras = env.step(0.3 * torch.randn(4, 16, generator=gen))
        total += rew.numpy()
        assert env.episode_length_buf.tolist() == ([k + 1] * 4 if k < 6 else [0] * 4)
    assert dones.tolist() == [1, 1, 1, 1] and extras["time_outs"].all()
    log = extras["log"]
    assert log["Episode/length"] == 7 and log["Episode_Termination/time_out"] == 1.0
    assert log["Episode_Termination/fall"] == 0.0
    terms = sum(log[f"Episode_Reward/{t.name}"] for t in spec.REWARD)
    np.testing.assert_allclose(terms, log["Episode/return"], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(log["Episode/return"], total.mean(), rtol=1e-5, atol=1e-5)
    # the next step is the first of new episodes, which log nothing until they end
    _, _, dones, extras = env.step(torch.zeros(4, 16))
    assert not dones.any() and "Episode/return" not in extras["log"]


def test_same_seed_same_rollout_and_bad_input_is_refused():
    a, b = (A1PostureRslRlVecEnv(3, num_threads=1, seed=9, **ENV) for _ in range(2))
    act = torch.full((3, 16), 0.2)
    for _ in range(3):
        oa, ra, _, _ = a.step(act)
        ob, rb, _, _ = b.step(act)
    assert torch.equal(oa["policy"], ob["policy"]) and torch.equal(ra, rb)
    with pytest.raises(ValueError, match=r"expected shape \(3, 16\)"):
        a.step(torch.zeros(3, 12))
    with pytest.raises(TypeError, match="float"):
        a.step(torch.zeros(3, 16, dtype=torch.long))
    with pytest.raises(ValueError, match="finite"):
        a.step(torch.full((3, 16), float("nan")))
    with pytest.raises(ValueError, match="num_envs"):
        A1PostureRslRlVecEnv(0)
    with pytest.raises(TypeError, match="no_such_setting"):
        A1PostureRslRlVecEnv(2, no_such_setting=1)


def test_on_policy_runner_trains_logs_the_extras_and_exports(tmp_path):
    torch.manual_seed(0)
    env = A1PostureRslRlVecEnv(16, num_threads=2, seed=1, max_episode_steps=20, **ENV)
    runner = OnPolicyRunner(env, runner_cfg(), log_dir=str(tmp_path / "logs"), device="cpu")
    actor = runner.alg.get_policy()
    before = copy.deepcopy(actor.state_dict())
    runner.learn(num_learning_iterations=3)
    assert runner.current_learning_iteration == 2
    after = actor.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before), "PPO should have moved the actor"
    # rsl_rl's logger wrote the env's extras["log"] to TensorBoard under their own names
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tmp_path / "logs"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"Episode/return", "Episode/length", "Episode_Termination/time_out", "Metrics/foot_slip_mm",
            "Train/mean_reward"} <= tags, sorted(tags)
    assert {f"Episode_Reward/{t.name}" for t in spec.REWARD} <= tags
    # the checkpoint: numpy inference equals the rsl_rl actor's deterministic output
    policy = trained_policy(actor, {**ENV, "action_scale": 0.1}, {"note": "test"})
    ck = policy.save(tmp_path / "ck")
    loaded = load_policy(ck)
    assert loaded.metadata["algorithm"] == "rsl_rl-ppo" and loaded.env_kwargs["action_head"] == "posture"
    obs = env.get_observations()
    actor.eval()
    with torch.no_grad():
        expected = actor(obs).clamp(-1, 1).numpy()
    np.testing.assert_allclose(loaded.predict(obs["policy"].numpy())[0], expected, atol=2e-5)


def test_train_rsl_rl_writes_a_checkpoint_evaluate_and_export_read(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "training" / "train_rsl_rl.py"), "--config",
           str(ROOT / "training" / "configs" / "residual_ppo.yaml"), "--timesteps", "2048",
           "--set", "num_envs=32", "--set", "ppo.n_steps=32", "--set", "ppo.batch_size=512",
           "--set", "ppo.n_epochs=1", "--set", "eval.every=1024", "--set", "eval.random_episodes=1",
           "--out", str(out), "--no-progress"]
    subprocess.run(cmd, check=True, timeout=600, cwd=tmp_path)
    info = json.loads((out / "train_info.json").read_text())
    assert info["timesteps"] == 2048 and info["algo"] == "rsl_rl-ppo" and info["iterations"] == 2
    assert (out / "model.pt").is_file() and (out / "learning_curve.csv").is_file()
    rows = (out / "learning_curve.csv").read_text().splitlines()
    assert len(rows) == 1 + 3, rows  # header, step 0, 1024, 2048
    policy = load_policy(out)
    assert policy.env_kwargs["action_head"] == "posture" and policy.obs_mean is not None
    res = subprocess.run([sys.executable, str(ROOT / "training" / "evaluate.py"), "--policy", "baseline",
                          "--policy", str(out), "--episodes", "1", "--json", str(tmp_path / "eval.json")],
                         check=True, timeout=600, cwd=tmp_path, capture_output=True, text=True)
    assert str(out) in (tmp_path / "eval.json").read_text(), res.stdout[-2000:]
    pytest.importorskip("onnxruntime")
    subprocess.run([sys.executable, str(ROOT / "training" / "export_onnx.py"), str(out), "--steps", "50",
                    "--random", "200"], check=True, timeout=600, cwd=tmp_path)
    assert (out / "policy.onnx").is_file()


def test_the_untrained_policy_of_the_script_is_the_ik_controller():
    train_rsl_rl = import_script("training", "train_rsl_rl")
    common = train_rsl_rl.common
    cfg = common.load_config(ROOT / "training" / "configs" / "residual_ppo.yaml", ["num_envs=8"],
                             {**common.DEFAULTS, "rsl_rl": dict(train_rsl_rl.RSL_RL_DEFAULTS)})
    with pytest.raises(ValueError, match="must divide n_steps x num_envs"):
        train_rsl_rl.runner_config(cfg)  # 64 steps x 8 envs in mini-batches of 1024
    cfg["ppo"]["batch_size"] = 128
    rcfg = train_rsl_rl.runner_config(cfg)
    assert rcfg["algorithm"]["num_mini_batches"] == 4 and rcfg["num_steps_per_env"] == 64
    env = A1PostureRslRlVecEnv(8, num_threads=1, seed=0, **common.env_kwargs_of(cfg))
    runner = OnPolicyRunner(env, rcfg, log_dir=None, device="cpu")
    train_rsl_rl.initialise(runner, cfg)
    policy = trained_policy(runner.alg.get_policy(), common.env_kwargs_of(cfg))
    obs = np.random.default_rng(0).normal(size=(32, _native.OBS_DIM)).astype(np.float32)
    np.testing.assert_array_equal(policy.predict(obs)[0], np.zeros((32, 16), np.float32))
    log_std = runner.alg.get_policy().distribution.log_std_param
    assert torch.allclose(log_std, torch.full_like(log_std, -2.5))


def test_the_critic_reads_the_policy_group_unless_told_to_read_the_privileged_one():
    train_rsl_rl = import_script("training", "train_rsl_rl")
    common = train_rsl_rl.common
    cfg = common.load_config(ROOT / "training" / "configs" / "residual_ppo.yaml", [],
                             {**common.DEFAULTS, "rsl_rl": dict(train_rsl_rl.RSL_RL_DEFAULTS)})
    assert train_rsl_rl.runner_config(cfg)["obs_groups"] == {"actor": ["policy"], "critic": ["policy"]}
    cfg["rsl_rl"]["critic"] = "privileged"
    assert train_rsl_rl.runner_config(cfg)["obs_groups"] == {"actor": ["policy"], "critic": ["critic"]}
    cfg["rsl_rl"]["critic"] = "truth"
    with pytest.raises(ValueError, match="rsl_rl.critic: expected 'privileged' or 'policy', got 'truth'"):
        train_rsl_rl.runner_config(cfg)


@pytest.mark.skipif(not os.environ.get("A1POSTURE_FROM_WHEEL"), reason="only in make test-rsl-rl's wheel venv")
def test_runs_from_the_installed_wheel_without_a_rust_toolchain():
    import a1posture

    assert "site-packages" in Path(a1posture.__file__).parts, a1posture.__file__
    assert shutil.which("cargo") is None and shutil.which("rustc") is None
