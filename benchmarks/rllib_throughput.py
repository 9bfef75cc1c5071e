"""Training throughput: RLlib PPO on a local Ray cluster (1 and 2 env runners) beside
stable-baselines3 PPO, the same env, network, batch and updates, in one run.

Each setup trains residual PPO on `training/configs/residual_ppo.yaml`'s env (64 envs in all;
4096 samples per update, 10 epochs of 1024-sample minibatches, 128 x 128 tanh network):

* `sb3`: SB3 PPO on the native SB3 VecEnv (one batch of 64 envs on `--sb3-threads` threads),
  VecMonitor and VecNormalize, as `training/train.py`;
* `rllib Nx M`: RLlib PPO (`a1posture.rllib.ppo_config`) with N env runners of M envs each, one
  native batch per runner on one thread, the learner in the driver.

After `--warmup` updates, `--updates` more are timed. "sampled" is env steps per second of
sampling alone (SB3: its rollout collection; RLlib: a synchronous sample of one train batch
from all runners, timed on its own), "trained" is env steps per second of whole updates
(sampling + learning). Prints a table and writes JSON.

Run (with the rllib and training extras; `make bench-rllib`):
    python benchmarks/rllib_throughput.py [--updates 5] [--json benchmarks/results/rllib_throughput.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# training/ first on the path: its train, train_rllib and common (not benchmarks/common)
sys.path.insert(0, str(ROOT / "training"))


def load_cfg() -> dict:
    import train

    return train.common.load_config(ROOT / "training" / "configs" / "residual_ppo.yaml")


def bench_sb3(cfg: dict, warmup: int, updates: int, threads: int) -> dict:
    import torch
    import train
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    cfg = dict(cfg, num_threads=threads)
    venv = train.make_env(cfg, seed=0)
    model = train.make_model(cfg, venv, seed=0, tb_dir=None)

    class Clock(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rollouts: list[float] = []
            self.t0 = 0.0

        def _on_rollout_start(self):
            self.t0 = time.perf_counter()

        def _on_rollout_end(self):
            self.rollouts.append(time.perf_counter() - self.t0)

        def _on_step(self):
            return True

    batch = cfg["ppo"]["n_steps"] * cfg["num_envs"]
    model.learn(total_timesteps=warmup * batch, progress_bar=False)
    clock = Clock()
    t0 = time.perf_counter()
    model.learn(total_timesteps=updates * batch, callback=clock, reset_num_timesteps=False, progress_bar=False)
    wall = time.perf_counter() - t0
    venv.close()
    steps = updates * batch
    return {"setup": f"sb3 1 process, {cfg['num_envs']} envs x {threads} threads", "env_runners": 0,
            "envs": cfg["num_envs"], "steps": steps, "sampled_per_s": steps / sum(clock.rollouts[:updates]),
            "trained_per_s": steps / wall}


def bench_rllib(cfg: dict, runners: int, warmup: int, updates: int) -> dict:
    import train_rllib

    config = train_rllib.ppo_config_of(cfg, runners)
    algo = config.build_algo()
    batch = cfg["ppo"]["n_steps"] * cfg["num_envs"]
    try:
        for _ in range(warmup):
            algo.train()
        t0 = time.perf_counter()
        for _ in range(updates):
            result = algo.train()
        wall = time.perf_counter() - t0
        er = result["env_runners"]
        # RLlib's own per-step timers of a runner (means over the recent steps), ms
        step_ms = {"env_step": 1e3 * float(er["env_step_timer"]),
                   "env_to_module": 1e3 * float(er["env_to_module_connector"]["connector_pipeline_timer"]),
                   "inference": 1e3 * float(er["rlmodule_inference_timer"]),
                   "module_to_env": 1e3 * float(er["module_to_env_connector"]["connector_pipeline_timer"])}
        t0 = time.perf_counter()
        sampled = 0
        per_runner = batch // max(runners, 1)
        for _ in range(updates):  # every runner samples its share at once, as in training
            counts = algo.env_runner_group.foreach_env_runner(
                lambda r: sum(len(e) for e in r.sample(num_timesteps=per_runner)), local_env_runner=runners == 0)
            sampled += sum(counts)
        t_sample = time.perf_counter() - t0
        # the runners step side by side: wall time of one step of every runner's batch
        step_ms["whole_step"] = 1e3 * t_sample / (sampled / cfg["num_envs"])
    finally:
        algo.stop()
    per = cfg["num_envs"] // max(runners, 1)
    where = f"{runners} env runner{'s' if runners != 1 else ''} x {per} envs" if runners else f"driver, {per} envs"
    return {"setup": f"rllib {where}", "env_runners": runners, "envs": cfg["num_envs"], "steps": updates * batch,
            "sampled_per_s": sampled / t_sample, "trained_per_s": updates * batch / wall,
            "runner_step_ms": step_ms}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--updates", type=int, default=5, help="timed updates per setup (default 5)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed updates first (default 2)")
    ap.add_argument("--runners", type=int, nargs="+", default=[1, 2], help="RLlib env runner counts (default 1 2)")
    ap.add_argument("--sb3-threads", type=int, default=2, help="threads of SB3's native batch (default 2)")
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results" / "rllib_throughput.json")
    args = ap.parse_args(argv)
    if args.updates < 1 or args.warmup < 0:
        ap.error("--updates must be >= 1 and --warmup >= 0")
    import ray

    cfg = load_cfg()
    load0 = os.getloadavg()[0]
    rows = [bench_sb3(cfg, args.warmup, args.updates, args.sb3_threads)]
    print(f"{rows[-1]['setup']}: {rows[-1]['trained_per_s']:.0f} steps/s trained", file=sys.stderr)
    ray.init(address="local", num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    try:
        for n in args.runners:
            rows.append(bench_rllib(cfg, n, args.warmup, args.updates))
            print(f"{rows[-1]['setup']}: {rows[-1]['trained_per_s']:.0f} steps/s trained", file=sys.stderr)
    finally:
        ray.shutdown()
    load1 = os.getloadavg()[0]
    print(f"\nresidual PPO on A1Posture-v0, {cfg['num_envs']} envs, {cfg['ppo']['n_steps'] * cfg['num_envs']} samples "
          f"per update, {args.updates} timed updates; {os.cpu_count()} CPUs, load {load0:.1f} -> {load1:.1f}")
    print("| setup | env steps/s sampled | env steps/s trained |\n|---|---|---|")
    for r in rows:
        print(f"| {r['setup']} | {r['sampled_per_s']:.0f} | {r['trained_per_s']:.0f} |")
    for r in rows[1:]:
        ms = r["runner_step_ms"]
        print(f"{r['setup']}: a runner step {ms['whole_step']:.1f} ms, of which the native env step "
              f"{ms['env_step']:.1f}, connectors {ms['env_to_module'] + ms['module_to_env']:.1f}, "
              f"inference {ms['inference']:.1f}")
    import ray as _ray
    import stable_baselines3
    import torch

    report = {"rows": rows, "updates": args.updates, "warmup": args.warmup, "cpus": os.cpu_count(),
              "load": [load0, load1], "ray": _ray.__version__, "stable_baselines3": stable_baselines3.__version__,
              "torch": torch.__version__, "date": time.strftime("%Y-%m-%d %H:%M")}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
