"""Train a posture-tracking policy on A1Posture-v0 with rsl_rl's OnPolicyRunner (PPO).

    python training/train_rsl_rl.py --config training/configs/residual_ppo.yaml
    python training/train_rsl_rl.py --config training/configs/residual_ppo.yaml --seed 1 \
        --set budget_seconds=180 --out runs/rsl_rl_s1

The same configs as `training/train.py` (`env`, `policy`, `ppo`, `normalize`, `eval`, `seed`,
`total_timesteps`, `budget_seconds`, `num_envs`, `num_threads`), trained by rsl-rl-lib 5.x on
`a1posture.rsl_rl.A1PostureRslRlVecEnv` (the native batch; the actor reads the "policy"
observation group; the critic the same group by default, or the privileged "critic"
group with `rsl_rl.critic: privileged`):

- the network: `policy.net_arch` hidden layers of `policy.activation` for actor and critic,
  orthogonal initialisation as SB3's (`policy.ortho_init`), the actor's output layer scaled by
  `policy.last_layer_scale` (0: the first policy is exactly the zero action, the IK
  controller), a state-independent Gaussian std starting at exp(`policy.log_std_init`);
- observations normalised by rsl_rl's empirical normaliser in each model (`normalize.obs`);
  rewards scaled by a running estimate of the discounted return's spread, as SB3's
  VecNormalize does (`normalize.reward`, clipped at `normalize.clip_reward`);
- PPO: `ppo.n_steps` steps per env per iteration, mini-batches of `ppo.batch_size`,
  `ppo.n_epochs` epochs, value clipping off (as SB3), `ppo.lr_schedule` linear (the learning
  rate set before every few iterations, falling to zero over `total_timesteps`) or constant;
  `rsl_rl.schedule: adaptive` uses rsl_rl's KL-adaptive rate instead (`rsl_rl.desired_kl`).

Learning runs as `runner.learn()` calls of at most `rsl_rl.chunk_iterations` iterations, with
the quick evaluation of `train.py` every `eval.every` timesteps in between (the same
learning_curve.csv columns, so `train.py --plot-curves` draws both) and the wall-clock budget
checked between them. The output directory holds what `a1posture.policies.load_policy`,
`training/evaluate.py` and `training/export_onnx.py` read (policy.json + policy.npz), rsl_rl's
own checkpoint `model.pt` (`OnPolicyRunner.load`), config.yaml, learning_curve.csv/.png,
train_info.json and rsl_rl's TensorBoard log in `logs/` (with the env's `extras["log"]`).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import io
import json
import math
import os
import platform
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import common  # training/common.py, beside this script: the config, evaluation and plotting train.py uses
import numpy as np

#: rsl_rl-only config keys (beside train.py's), with their defaults.
RSL_RL_DEFAULTS: dict[str, Any] = {
    "schedule": None,  # None: ppo.lr_schedule; "adaptive": rsl_rl's KL-adaptive learning rate
    "desired_kl": 0.01,
    "chunk_iterations": 10,  # iterations per runner.learn() call (the schedule and budget step)
    # The critic's observation group: "policy" (the actor's, as SB3's critic) or "privileged" (the
    # clean observation + the privileged one). At the 5-minute budget the privileged critic cost
    # 0.2 deg of tracked orientation over 3 seeds (docs/rsl_rl.md), so the default is "policy".
    "critic": "policy",
}


def runner_config(cfg: dict[str, Any]) -> dict[str, Any]:
    """rsl_rl's OnPolicyRunner configuration for a train.py config."""
    from a1posture.rsl_rl import OBS_GROUPS

    if cfg["algo"] != "ppo":
        raise ValueError(f"algo: train_rsl_rl.py trains PPO, got {cfg['algo']!r}")
    p, a, r = cfg["policy"], cfg["ppo"], cfg["rsl_rl"]
    if a.get("target_kl") is not None:
        raise ValueError("ppo.target_kl: not supported with rsl_rl (use rsl_rl.schedule=adaptive and rsl_rl.desired_kl)")
    batch = int(a["n_steps"]) * int(cfg["num_envs"])
    if batch % int(a["batch_size"]):
        raise ValueError(f"ppo.batch_size ({a['batch_size']}) must divide n_steps x num_envs ({batch})")
    schedule = r["schedule"] or ("fixed" if a["lr_schedule"] in ("constant", "linear") else a["lr_schedule"])
    if schedule not in ("fixed", "adaptive"):
        raise ValueError(f"rsl_rl.schedule: expected None, 'fixed' or 'adaptive', got {r['schedule']!r}")
    groups = copy.deepcopy(OBS_GROUPS)
    if r["critic"] == "policy":
        groups["critic"] = ["policy"]
    elif r["critic"] != "privileged":
        raise ValueError(f"rsl_rl.critic: expected 'privileged' or 'policy', got {r['critic']!r}")

    def model(std: bool) -> dict[str, Any]:
        m = {"class_name": "MLPModel", "hidden_dims": list(p["net_arch"]), "activation": str(p["activation"]).lower(),
             "obs_normalization": bool(cfg["normalize"]["obs"])}
        if std:
            m["distribution_cfg"] = {"class_name": "GaussianDistribution", "init_std": math.exp(float(p["log_std_init"])),
                                     "std_type": "log"}
        return m

    return {
        "seed": int(cfg["seed"]),
        "num_steps_per_env": int(a["n_steps"]),
        "save_interval": 10**9,  # rsl_rl saves at the end of each learn() call; this script keeps its own
        "obs_groups": groups,
        "run_name": cfg["name"],
        "logger": "tensorboard",
        "algorithm": {
            "class_name": "PPO",
            "learning_rate": float(a["learning_rate"]),
            "num_learning_epochs": int(a["n_epochs"]),
            "num_mini_batches": batch // int(a["batch_size"]),
            "schedule": schedule,
            "desired_kl": float(r["desired_kl"]),
            "clip_param": float(a["clip_range"]),
            "gamma": float(a["gamma"]),
            "lam": float(a["gae_lambda"]),
            "entropy_coef": float(a["ent_coef"]),
            "value_loss_coef": float(a["vf_coef"]),
            "max_grad_norm": float(a["max_grad_norm"]),
            "use_clipped_value_loss": False,
            "rnd_cfg": None,
            "symmetry_cfg": None,
        },
        "actor": model(std=True),
        "critic": model(std=False),
    }


def initialise(runner: Any, cfg: dict[str, Any]) -> None:
    """SB3's start: orthogonal weights (gain sqrt 2, output 0.01 for the actor and 1 for the
    critic) and zero biases when `policy.ortho_init`, then the actor's output layer scaled by
    `policy.last_layer_scale`."""
    import torch

    p = cfg["policy"]
    actor, critic = runner.alg.actor, runner.alg.critic
    with torch.no_grad():
        for net, out_gain in ((actor.mlp, 0.01), (critic.mlp, 1.0)):
            linears = [m for m in net if isinstance(m, torch.nn.Linear)]
            if p["ortho_init"]:
                for k, m in enumerate(linears):
                    torch.nn.init.orthogonal_(m.weight, gain=out_gain if k == len(linears) - 1 else math.sqrt(2.0))
                    m.bias.zero_()
        last = [m for m in actor.mlp if isinstance(m, torch.nn.Linear)][-1]
        last.weight.mul_(float(p["last_layer_scale"]))
        last.bias.zero_()


def reward_scaled(env: Any, gamma: float, clip: float, epsilon: float = 1e-8):
    """`env` with its rewards divided by the running standard deviation of the discounted
    return (SB3 VecNormalize's reward normalisation) and clipped to +-`clip`."""
    import torch
    from rsl_rl.env import VecEnv

    class _RewardScaled(VecEnv):
        def __init__(self):
            self.env = env
            self.num_envs, self.num_actions, self.device, self.cfg = env.num_envs, env.num_actions, env.device, env.cfg
            self.max_episode_length = env.max_episode_length
            self.returns = np.zeros(env.num_envs)
            self.mean, self.var, self.count = 0.0, 1.0, 1e-4

        @property
        def episode_length_buf(self):
            return self.env.episode_length_buf

        @episode_length_buf.setter
        def episode_length_buf(self, value):
            self.env.episode_length_buf = value

        def get_observations(self):
            return self.env.get_observations()

        def step(self, actions):
            obs, rew, dones, extras = self.env.step(actions)
            r = rew.cpu().numpy().astype(np.float64)
            self.returns = self.returns * gamma + r
            self._update(self.returns)
            self.returns[dones.cpu().numpy() > 0] = 0.0
            scaled = np.clip(r / math.sqrt(self.var + epsilon), -clip, clip).astype(np.float32)
            return obs, torch.as_tensor(scaled, device=rew.device), dones, extras

        def _update(self, x: np.ndarray) -> None:  # parallel mean/variance update (Chan et al.)
            n, m, v = x.size, float(np.mean(x)), float(np.var(x))
            delta, total = m - self.mean, self.count + n
            self.mean += delta * n / total
            self.var = (self.var * self.count + v * n + delta**2 * self.count * n / total) / total
            self.count = total

    return _RewardScaled()


def set_learning_rate(runner: Any, lr: float) -> None:
    runner.alg.learning_rate = lr
    for group in runner.alg.optimizer.param_groups:
        group["lr"] = lr


def train(cfg: dict[str, Any], out: Path, progress: bool = True) -> dict[str, Any]:
    from importlib.metadata import version

    import torch
    import yaml
    from a1posture.rsl_rl import A1PostureRslRlVecEnv, trained_policy
    from rsl_rl.runners import OnPolicyRunner

    seed = int(cfg["seed"])
    torch.manual_seed(seed)
    np.random.seed(seed)
    torch.set_num_threads(int(cfg["torch_threads"]))
    out.mkdir(parents=True, exist_ok=True)
    logdir = out / "logs"
    (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    env_kwargs = common.env_kwargs_of(cfg)
    rcfg = runner_config(cfg)
    env: Any = A1PostureRslRlVecEnv(int(cfg["num_envs"]), num_threads=int(cfg["num_threads"]), seed=seed, **env_kwargs)
    n = cfg["normalize"]
    if n["reward"]:
        env = reward_scaled(env, float(n["gamma"] or cfg["ppo"]["gamma"]), float(n["clip_reward"]))
    with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints the models
        runner = OnPolicyRunner(env, copy.deepcopy(rcfg), log_dir=str(logdir), device="cpu")
    initialise(runner, cfg)
    per_iteration = int(cfg["ppo"]["n_steps"]) * int(cfg["num_envs"])
    total, budget, every = int(cfg["total_timesteps"]), cfg["budget_seconds"], int(cfg["eval"]["every"])
    linear = rcfg["algorithm"]["schedule"] == "fixed" and cfg["ppo"]["lr_schedule"] == "linear"
    lr0 = float(cfg["ppo"]["learning_rate"])
    chunk = max(int(cfg["rsl_rl"]["chunk_iterations"]), 1)
    select_best = cfg["eval"]["select"] == "best"
    curve_path = out / "learning_curve.csv"
    with curve_path.open("w", newline="") as f:
        csv.DictWriter(f, common.CURVE_FIELDS).writeheader()
    rows: list[dict[str, Any]] = []
    best: tuple[float, dict[str, Any]] | None = None
    best_dir = logdir / "best"
    clock = {"learn": 0.0, "eval": 0.0}
    t_start = time.perf_counter()

    def policy_now(steps: int):
        return trained_policy(runner.alg.get_policy(), env_kwargs, {"name": cfg["name"], "seed": seed, "timesteps": steps})

    def evaluate_now(steps: int) -> dict[str, Any]:
        nonlocal best
        t0 = time.perf_counter()
        policy = policy_now(steps)
        s = common.quick_eval(policy, env_kwargs, cfg["eval"])
        dt = time.perf_counter() - t0
        clock["eval"] += dt
        rewbuf = runner.logger.rewbuffer
        lenbuf = runner.logger.lenbuffer
        row = {"timesteps": steps, "wall_seconds": round(time.perf_counter() - t_start, 2),
               "train_ep_return": float(np.mean(rewbuf)) if rewbuf else float("nan"),
               "train_ep_length": float(np.mean(lenbuf)) if lenbuf else float("nan"),
               **{k: s[k] for k in common.CURVE_FIELDS if k in s}, "eval_seconds": round(dt, 2)}
        rows.append(row)
        with curve_path.open("a", newline="") as f:
            csv.DictWriter(f, common.CURVE_FIELDS).writerow(row)
        if select_best:
            score = common.validation_score(row, rows[0])
            if best is None or score < best[0]:
                best = (score, row)
                policy.save(best_dir)
                runner.save(str(best_dir / "model.pt"))
        return row

    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=total, unit="step", unit_scale=True, desc=f"{cfg['name']} (rsl_rl PPO)", file=sys.stderr)
        except ImportError:
            print("progress bar needs tqdm; training without it", file=sys.stderr)
    print(f"training {cfg['name']} with rsl_rl {version('rsl-rl-lib')}: PPO seed {seed}, {total} timesteps, "
          f"{cfg['num_envs']} envs x {cfg['num_threads']} threads, {per_iteration} steps per iteration, "
          f"env {env_kwargs}", file=sys.stderr)
    evaluate_now(0)
    steps, next_eval, stopped_by_budget, iterations_done = 0, every, False, 0
    console = open(logdir / "rsl_rl_console.txt", "w")  # rsl_rl's per-iteration report
    try:
        while steps < total:
            k = min(chunk, math.ceil((total - steps) / per_iteration), max(math.ceil((next_eval - steps) / per_iteration), 1))
            if budget is not None:  # end near the budget, not a chunk past it: one iteration to time it
                per_it = clock["learn"] / iterations_done if iterations_done else math.inf
                k = max(min(k, int((float(budget) - (time.perf_counter() - t_start)) / per_it)), 1)
            if linear:
                set_learning_rate(runner, lr0 * max(1.0 - steps / total, 0.0))
            t0 = time.perf_counter()
            if runner.logger.writer is not None:  # learn() opens a new writer on the same directory
                runner.logger.writer.close()
            with contextlib.redirect_stdout(console):
                runner.learn(num_learning_iterations=k)
            runner.current_learning_iteration += 1  # learn() leaves it at its last iteration
            clock["learn"] += time.perf_counter() - t0
            steps += k * per_iteration
            iterations_done += k
            if bar is not None:
                bar.update(k * per_iteration)
            if steps >= next_eval:
                evaluate_now(steps)
                while next_eval <= steps:
                    next_eval += every
            if budget is not None and time.perf_counter() - t_start > float(budget):
                stopped_by_budget = True
                break
    finally:
        console.close()
        if bar is not None:
            bar.close()
    wall_train = time.perf_counter() - t_start
    if rows[-1]["timesteps"] != steps:
        evaluate_now(steps)
    wall = time.perf_counter() - t_start

    meta = {"name": cfg["name"], "algo": "rsl_rl-ppo", "seed": seed, "timesteps": steps, "wall_seconds": round(wall, 1)}
    learning = wall_train - clock["eval"]
    info: dict[str, Any] = {
        **meta,
        "train_seconds_excluding_eval": round(learning, 1),
        "eval_seconds": round(clock["eval"], 1),
        "timesteps_per_second": round(steps / max(learning, 1e-9), 1),
        "stopped_by_budget": stopped_by_budget,
        "iterations": runner.current_learning_iteration,
        "final_quick_eval": rows[-1],
        "runner_config": rcfg,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "torch": torch.__version__,
                    "rsl_rl": version("rsl-rl-lib")},
        "command": " ".join(sys.argv),
    }
    if select_best and best is not None:
        score, row = best
        info["selected"] = {"by": "validation_score", "score": round(score, 4), "timesteps": row["timesteps"],
                            "quick_eval": row}
        meta.update(selected_at_timesteps=row["timesteps"])
        for name in ("policy.npz", "model.pt"):
            shutil.copy2(best_dir / name, out / name)
        pj = json.loads((best_dir / "policy.json").read_text())
        pj["metadata"] = meta
        (out / "policy.json").write_text(json.dumps(pj, indent=2) + "\n")
    else:
        info["selected"] = {"by": "last", "timesteps": steps}
        trained_policy(runner.alg.get_policy(), env_kwargs, meta).save(out)
        runner.save(str(out / "model.pt"))
    info["time_to_policy"] = common.time_to_policy(rows)
    (out / "train_info.json").write_text(json.dumps(info, indent=2) + "\n")
    try:
        common.plot_curves([curve_path], out / "learning_curve.png", [f"{cfg['name']} (rsl_rl)"], rows[0])
    except ImportError:
        pass
    print(common.final_message(steps, wall, info["timesteps_per_second"], clock["eval"], rows), file=sys.stderr)
    if info["selected"]["by"] != "last":
        print(f"kept the best quick evaluation, at {info['selected']['timesteps']} timesteps "
              f"(validation score {info['selected']['score']:.3f})", file=sys.stderr)
    print(f"wrote {out} (load with a1posture.policies.load_policy; rsl_rl checkpoint {out / 'model.pt'})",
          file=sys.stderr)
    return info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_run_arguments(ap, out_help="output directory (default: runs/<name>_rsl_rl)",
                             set_example="--set ppo.n_epochs=5 --set rsl_rl.schedule=adaptive")
    args = ap.parse_args(argv)
    cfg = common.config_from_args(ap, args, defaults={**common.DEFAULTS, "rsl_rl": dict(RSL_RL_DEFAULTS)})
    try:
        import rsl_rl  # noqa: F401
    except ImportError:
        ap.error("rsl_rl is not installed: pip install 'a1posture[rsl_rl]'")
    out = common.outside_shipped(ap, args.out or Path("runs") / f"{cfg['name']}_rsl_rl")
    try:
        runner_config(cfg)
    except ValueError as e:
        ap.error(str(e))
    train(cfg, out, progress=not args.no_progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
