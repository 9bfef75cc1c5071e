"""A1Posture-v0 on a local Ray cluster with RLlib: the native vector env on every env runner.

Needs the `rllib` extra (ray[rllib], torch); `make test-rllib` runs this file in a fresh venv
holding only the built wheel and its extras, so it also shows the wheel installs and runs on
a node without a Rust toolchain.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")
torch = pytest.importorskip("torch")

from a1posture import _native  # noqa: E402
from a1posture.policies import load_policy  # noqa: E402
from a1posture.rllib import (  # noqa: E402
    RunnerVectorEnv,
    make_env,
    ppo_config,
    runner_seed,
    sac_config,
    trained_policy,
)
from a1posture.vector import A1PostureVectorEnv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = {"residual": True, "action_head": "posture", "action_filter": 0.5, "randomize": "robust"}
RUNNERS, ENVS, N_STEPS = 2, 32, 16


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    yield
    ray.shutdown()


def small_ppo(seed=0, **kw):
    return ppo_config(ENV, num_env_runners=RUNNERS, num_envs_per_env_runner=ENVS, seed=seed, n_steps=N_STEPS,
                      minibatch_size=256, num_epochs=2, hidden=[32, 32], **kw)


def runner_envs(algo):
    """Per remote env runner: (worker index, its env's type names along the wrapper chain, the
    unwrapped env's class, num_envs, the seeds of its first reset)."""
    def probe(r):
        chain, e = [], r.env
        while True:
            chain.append(type(e).__name__)
            if not hasattr(e, "env") or e.env is e:
                break
            e = e.env
        u = r.env.unwrapped
        return r.worker_index, chain, type(u), u.num_envs, list(u.seeds or [])
    return sorted(algo.env_runner_group.foreach_env_runner(probe, local_env_runner=False), key=lambda t: t[0])


def module_action(algo, policy, obs):
    """The RLlib module's own deterministic action for raw observations `obs`, normalised
    with the statistics `policy` holds (those of the runners' MeanStdFilter)."""
    module = algo.get_module()
    x = np.clip((obs - policy.obs_mean) / np.sqrt(policy.obs_var), -policy.clip_obs, policy.clip_obs)
    with torch.no_grad():
        out = module.forward_inference({"obs": torch.from_numpy(x.astype(np.float32))})["action_dist_inputs"]
    return np.clip(out.numpy()[:, :16], -1.0, 1.0)


@pytest.fixture(scope="module")
def trained(cluster, tmp_path_factory):
    """Three PPO iterations on 2 runners x 32 envs; what the tests look at, recorded before the
    algorithm stops (a 2-CPU cluster holds one algorithm's two runners at a time)."""
    algo = small_ppo(seed=11).build_algo()
    try:
        start = trained_policy(algo)
        results = [algo.train() for _ in range(3)]
        envs = runner_envs(algo)
        policy = trained_policy(algo, {"note": "test"})
        ck = policy.save(tmp_path_factory.mktemp("rllib") / "ck")
        obs = np.random.default_rng(1).normal(size=(64, _native.OBS_DIM)).astype(np.float32) * 0.1
        obs += policy.obs_mean.astype(np.float32)
        expected = module_action(algo, policy, obs)
    finally:
        algo.stop()
    return {"start": start, "results": results, "envs": envs, "ck": ck, "obs": obs, "expected": expected}


def seeds_of(seed):
    algo = small_ppo(seed=seed).build_algo()
    try:
        algo.train()
        return {w: s for w, _, _, _, s in runner_envs(algo)}
    finally:
        algo.stop()


def test_every_env_runner_samples_from_one_native_batch(trained):
    envs = trained["envs"]
    assert [w for w, *_ in envs] == [1, 2]
    for _, chain, cls, n, _ in envs:
        assert issubclass(cls, RunnerVectorEnv) and issubclass(cls, A1PostureVectorEnv)
        assert n == ENVS
        assert not any(c in ("SyncVectorEnv", "AsyncVectorEnv") for c in chain), chain
    # every iteration's batch is n_steps x runners x envs of those native batches
    steps = [int(r["num_env_steps_sampled_lifetime"]) for r in trained["results"]]
    assert steps == [N_STEPS * RUNNERS * ENVS * (k + 1) for k in range(3)]


def test_seeds_differ_across_runners_and_envs_and_follow_the_run_seed(trained):
    seeds = {w: s for w, _, _, _, s in trained["envs"]}
    assert seeds[1] == [runner_seed(11, 1, i) for i in range(ENVS)]
    assert seeds[2] == [runner_seed(11, 2, i) for i in range(ENVS)]
    assert len(set(seeds[1]) | set(seeds[2])) == RUNNERS * ENVS
    assert seeds_of(11) == seeds
    other = seeds_of(12)
    assert not (set(other[1]) | set(other[2])) & (set(seeds[1]) | set(seeds[2]))


def test_same_seed_same_first_episodes():
    """The envs of a runner reset with the same seeds start the same episodes."""
    a, b = make_env({**ENV, "num_envs": 4}), make_env({**ENV, "num_envs": 4})
    a.worker_index = b.worker_index = 2
    obs_a, info_a = a.reset(seed=5)
    obs_b, info_b = b.reset(seed=5)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(info_a["command"], info_b["command"])
    b.worker_index = 1
    obs_c, _ = b.reset(seed=5)
    assert not np.array_equal(obs_a, obs_c)
    for e in (a, b):
        e.close()


def test_the_untrained_policy_is_the_ik_controller(trained):
    obs = np.random.default_rng(0).normal(size=(64, _native.OBS_DIM)).astype(np.float32)
    np.testing.assert_array_equal(trained["start"].predict(obs)[0], np.zeros((64, 16), np.float32))


def test_checkpoint_round_trips_into_load_policy(trained):
    loaded = load_policy(trained["ck"])
    assert loaded.env_kwargs["randomize"] == "robust" and loaded.metadata["algorithm"] == "rllib-ppo"
    np.testing.assert_allclose(loaded.predict(trained["obs"])[0], trained["expected"], atol=2e-5)
    assert np.abs(trained["expected"]).max() > 0, "the trained mean should have moved from zero"
    env = gym.make_vec("A1Posture-v0", num_envs=8, **ENV)
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(loaded.predict(obs)[0])
    assert np.isfinite(obs).all()
    env.close()


def test_sac_config_trains_and_exports(cluster, tmp_path):
    algo = sac_config(ENV, num_env_runners=1, num_envs_per_env_runner=8, seed=0, hidden=[32, 32],
                      learning_starts=64, batch_size=64).build_algo()
    try:
        for _ in range(3):
            algo.train()
        policy = trained_policy(algo)
        assert policy.squash and policy.metadata["algorithm"] == "rllib-sac"
        policy.save(tmp_path / "sac")
        act = load_policy(tmp_path / "sac").predict(np.zeros(_native.OBS_DIM, np.float32))[0]
        assert act.shape == (16,) and np.all(np.abs(act) <= 1)
    finally:
        algo.stop()


@pytest.mark.skipif(not os.environ.get("A1POSTURE_FROM_WHEEL"), reason="only in make test-rllib's wheel venv")
def test_runs_from_the_installed_wheel_without_a_rust_toolchain():
    import a1posture

    assert "site-packages" in Path(a1posture.__file__).parts, a1posture.__file__
    assert shutil.which("cargo") is None and shutil.which("rustc") is None


def test_bad_settings_are_refused_before_any_runner_starts():
    with pytest.raises(ValueError, match="num_env_runners"):
        ppo_config(ENV, num_env_runners=-1)
    with pytest.raises(ValueError, match="num_envs_per_env_runner"):
        ppo_config(ENV, num_envs_per_env_runner=0)
    with pytest.raises(ValueError, match="num_envs"):
        ppo_config({**ENV, "num_envs": 3})
    with pytest.raises(ValueError, match="lr_schedule"):
        ppo_config(ENV, lr_schedule="cosine")
    with pytest.raises(TypeError, match="no_such_setting"):
        ppo_config({"no_such_setting": 1})
    with pytest.raises(ValueError, match="action_scale"):
        ppo_config({"residual": True, "action_scale": -1.0})


def test_train_rllib_writes_a_checkpoint_evaluate_reads(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "training" / "train_rllib.py"), "--config",
           str(ROOT / "training" / "configs" / "residual_ppo.yaml"), "--timesteps", "2048", "--num-cpus", "2",
           "--set", "num_envs=32", "--set", "ppo.n_steps=32", "--set", "ppo.n_epochs=1",
           "--set", "eval.every=1000000", "--set", "eval.random_episodes=1", "--out", str(out), "--no-progress"]
    subprocess.run(cmd, check=True, timeout=600, cwd=tmp_path)
    info = json.loads((out / "train_info.json").read_text())
    assert info["timesteps"] == 2048 and info["algo"] == "rllib-ppo"
    assert (out / "rllib_checkpoint").is_dir() and (out / "learning_curve.csv").is_file()
    policy = load_policy(out)
    assert policy.env_kwargs["action_head"] == "posture"
    res = subprocess.run([sys.executable, str(ROOT / "training" / "evaluate.py"), "--policy", "baseline",
                          "--policy", str(out), "--episodes", "1", "--json", str(tmp_path / "eval.json")],
                         check=True, timeout=600, cwd=tmp_path, capture_output=True, text=True)
    report = json.loads((tmp_path / "eval.json").read_text())
    assert str(out) in json.dumps(report), res.stdout[-2000:]


def test_a_killed_env_runner_is_restarted_and_training_goes_on(cluster):
    """SIGKILL one of the two env runners' processes mid-training: the iterations go on
    (sampling from the other while it is down), and the runner comes back as a new process."""
    import signal
    import time

    algo = small_ppo(seed=5).build_algo()
    try:
        pid = lambda: dict(algo.env_runner_group.foreach_env_runner(  # noqa: E731
            lambda r: (r.worker_index, os.getpid()), local_env_runner=False))
        steps = [int(algo.train()["num_env_steps_sampled_lifetime"])]
        before = pid()
        assert sorted(before) == [1, 2]
        os.kill(before[1], signal.SIGKILL)
        deadline = time.monotonic() + 120
        while True:
            steps.append(int(algo.train()["num_env_steps_sampled_lifetime"]))
            if algo.env_runner_group.num_healthy_remote_workers() == RUNNERS and len(steps) >= 4:
                break
            assert time.monotonic() < deadline, f"runner not restarted after {len(steps) - 1} iterations"
        assert all(b > a for a, b in zip(steps, steps[1:])), steps
        after = pid()
        assert after[1] != before[1] and after[2] == before[2]
    finally:
        algo.stop()


def _train_rllib_cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, str(ROOT / "training" / "train_rllib.py"), "--num-cpus", "2", "--no-progress", *extra]


def test_train_rllib_resumes_after_a_kill_and_refuses_a_corrupt_checkpoint(tmp_path):
    """A run killed (SIGKILL) after its first periodic checkpoint goes on from it with
    `--resume` to its full timestep count; a checkpoint with a truncated file is refused with
    an error naming that file."""
    import signal
    import time

    out = tmp_path / "run"
    cmd = _train_rllib_cmd(out, "--config", str(ROOT / "training" / "configs" / "residual_ppo.yaml"),
                           "--timesteps", "4096", "--set", "num_envs=32", "--set", "ppo.n_steps=32",
                           "--set", "ppo.n_epochs=1", "--set", "eval.every=1000000",
                           "--set", "eval.random_episodes=1", "--set", "checkpoint_every=1024",
                           "--set", "budget_seconds=null", "--out", str(out))
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    checkpoints = out / "logs" / "checkpoints"
    deadline = time.monotonic() + 400
    try:
        while not any((p / "manifest.json").is_file() for p in checkpoints.glob("step_*")):
            assert proc.poll() is None, proc.stderr.read()[-3000:]
            assert time.monotonic() < deadline, "no periodic checkpoint within 400 s"
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and the Ray processes it started
        proc.wait()
    assert not (out / "train_info.json").exists()
    killed_at = max(int(p.name[len("step_"):]) for p in checkpoints.glob("step_*"))

    corrupt = tmp_path / "corrupt"
    shutil.copytree(out, corrupt)
    (corrupt / "config.yaml").write_text((out / "config.yaml").read_text().replace(str(out), str(corrupt)))
    ck = max(corrupt.glob("logs/checkpoints/step_*"))
    victim = max((p for p in (ck / "algo").rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    bad = subprocess.run(_train_rllib_cmd(corrupt, "--resume", str(corrupt)), cwd=tmp_path, capture_output=True,
                         text=True, timeout=300)
    assert bad.returncode != 0 and str(victim) in bad.stderr, bad.stderr[-2000:]

    res = subprocess.run(_train_rllib_cmd(out, "--resume", str(out)), cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    assert f"resuming from {checkpoints / f'step_{killed_at:09d}'}" in res.stderr
    info = json.loads((out / "train_info.json").read_text())
    assert info["timesteps"] == 4096 and info["resumed_from"].endswith(f"step_{killed_at:09d}")
    assert load_policy(out).env_kwargs["action_head"] == "posture"
