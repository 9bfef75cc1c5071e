"""Train a posture-tracking policy on A1Posture-v0 with stable-baselines3.

    python training/train.py --config training/configs/residual_ppo.yaml
    python training/train.py --config training/configs/scratch_ppo.yaml --seed 1 --timesteps 500000
    python training/train.py --config training/configs/residual_ppo.yaml --set ppo.learning_rate=1e-4 \
        --set env.w_height=2.0 --out runs/try1
    python training/train.py --config training/configs/residual_ppo.yaml --ship   # update the shipped one
    python training/train.py --resume runs/residual_ppo   # go on from its last periodic checkpoint
    python training/train.py --plot-curves docs/learning_curve_residual_ppo.csv \
        docs/learning_curve_scratch_ppo.csv --plot-out docs/learning_curves.png

PPO by default (`algo: sac` for SAC) on the native SB3 VecEnv (`a1posture.sb3`, no
subprocesses) wrapped in VecMonitor and VecNormalize. Residual practice: the policy mean
starts at zero (its last layer zero-initialised, so step 0 is exactly the IK controller),
the residual is bounded (`env.action_scale`, 0.1 rad), the initial action std is small
(`policy.log_std_init`).

Every `eval.every` timesteps the current deterministic policy runs on the named scenarios
plus a few seeded random episodes (a quick `a1posture.evaluation.evaluate`, with a seed
other than the final evaluation set's) and one row is appended to `learning_curve.csv`:
pooled RMS errors, fall rate, the training episode return, wall time. With `eval.select: best`
the kept policy is the one with the best quick evaluation (`validation_score`: a validation
set, never the final evaluation set), step 0 (the untrained policy: the IK controller for a
residual run) included, so training never keeps a policy worse than where it started; with
`last` (the default) it is the final one.

It goes to `--out`, else the config's `out:`, else `runs/<name>/` (policy.json + policy.npz for
`a1posture.policies.load_policy`, model.zip and vecnormalize.pkl for SB3, config.yaml,
learning_curve.csv/.png, train_info.json). The shipped checkpoints in `training/checkpoints/`
are only written with `--ship`; without it a run aimed there goes to `runs/<name>/` and says
so. TensorBoard logs (when tensorboard is installed) and periodic checkpoints go to
`--logdir` (default: `<out>/logs`). A periodic checkpoint (`checkpoint_every` timesteps) holds
the SB3 model with its optimiser, the normalisation statistics, the evaluation schedule and
curve so far and the RNG states; it is written under a temporary name and renamed, so a killed
run leaves complete checkpoints only, and `--resume <out>` continues from the last one
(training/checkpointing.py).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import checkpointing
import common
import numpy as np
from common import env_kwargs_of, quick_eval


# ----------------------------------------------------------------------------- building
def make_env(cfg: dict[str, Any], seed: int):
    from a1posture.sb3 import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecMonitor(StepTimer(make_vec_env(cfg["num_envs"], num_threads=cfg["num_threads"], seed=seed,
                                             **env_kwargs_of(cfg))))
    n = cfg["normalize"]
    if n["obs"] or n["reward"]:
        gamma = n["gamma"] or cfg[cfg["algo"]]["gamma"]
        venv = VecNormalize(venv, norm_obs=bool(n["obs"]), norm_reward=bool(n["reward"]),
                            clip_obs=float(n["clip_obs"]), clip_reward=float(n["clip_reward"]), gamma=gamma)
    return venv


def StepTimer(venv):
    """The SB3 VecEnv `venv`, timing its `step_wait`: `seconds` in the call in all, of which
    `core_seconds` inside the native batch step (the rest builds the info dicts)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _StepTimer(VecEnvWrapper):
        def __init__(self):
            super().__init__(venv)
            self.seconds = 0.0
            self.core_seconds = 0.0

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            t0 = time.perf_counter()
            out = self.venv.step_wait()
            self.seconds += time.perf_counter() - t0
            self.core_seconds += self.venv._live().last_step_seconds
            return out

    return _StepTimer()


def _activation(name: str):
    import torch.nn as nn

    table = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "silu": nn.SiLU, "leaky_relu": nn.LeakyReLU}
    if name.lower() not in table:
        raise ValueError(f"policy.activation: expected one of {sorted(table)}, got {name!r}")
    return table[name.lower()]


def make_model(cfg: dict[str, Any], venv, seed: int, tb_dir: str | None):
    import torch

    p = cfg["policy"]
    if cfg["algo"] == "ppo":
        from stable_baselines3 import PPO

        a = dict(cfg["ppo"])
        lr = float(a.pop("learning_rate"))
        sched = a.pop("lr_schedule")
        learning_rate = (lambda f: f * lr) if sched == "linear" else lr
        model = PPO(
            "MlpPolicy", venv, learning_rate=learning_rate, seed=seed, verbose=0, tensorboard_log=tb_dir,
            device="cpu",
            policy_kwargs=dict(net_arch=dict(pi=list(p["net_arch"]), vf=list(p["net_arch"])),
                               activation_fn=_activation(p["activation"]), log_std_init=float(p["log_std_init"]),
                               ortho_init=bool(p["ortho_init"])),
            **a,
        )
        head = model.policy.action_net
    else:
        from stable_baselines3 import SAC

        a = dict(cfg["sac"])
        model = SAC(
            "MlpPolicy", venv, seed=seed, verbose=0, tensorboard_log=tb_dir, device="cpu",
            policy_kwargs=dict(net_arch=list(p["net_arch"]), activation_fn=_activation(p["activation"])),
            **a,
        )
        head = model.policy.actor.mu
        # small initial std: the log-std layer starts at log_std_init for every state
        with torch.no_grad():
            model.policy.actor.log_std.weight.mul_(0.01)
            model.policy.actor.log_std.bias.fill_(float(p["log_std_init"]))
    with torch.no_grad():  # the residual starts at (or near) zero
        head.weight.mul_(float(p["last_layer_scale"]))
        head.bias.zero_()
    return model


def make_callback(cfg: dict[str, Any], venv, curve_path: Path, logdir: Path, t_start: float):
    from a1posture.policies import TrainedPolicy
    from stable_baselines3.common.callbacks import BaseCallback

    env_kwargs = env_kwargs_of(cfg)
    budget = cfg["budget_seconds"]
    every = int(cfg["eval"]["every"])
    ck_every = int(cfg["checkpoint_every"] or 0)
    select_best = cfg["eval"]["select"] == "best"  # only then is the best policy kept on disk

    class EvalAndCheckpoint(BaseCallback):
        """Quick evaluation every `eval.every` steps (CSV + logger), periodic checkpoints."""

        def __init__(self):
            super().__init__()
            self.next_eval = 0
            self.next_ck = ck_every if ck_every > 0 else math.inf
            self.eval_seconds = 0.0
            self.rollout_seconds = 0.0
            self._rollout_t0 = 0.0
            self.stopped_by_budget = False
            self.rows: list[dict[str, Any]] = []
            self.best: tuple[float, dict[str, Any]] | None = None
            self.best_dir = logdir / "best"
            common.start_curve(curve_path)

        def policy(self) -> TrainedPolicy:
            vn = _find_vecnormalize(venv)
            return TrainedPolicy.from_sb3(self.model, env_kwargs, vn)

        def evaluate_now(self) -> dict[str, Any]:
            t0 = time.perf_counter()
            s = quick_eval(self.policy(), env_kwargs, cfg["eval"])
            dt = time.perf_counter() - t0
            self.eval_seconds += dt
            buf = self.model.ep_info_buffer
            row = common.curve_row(
                self.num_timesteps, time.perf_counter() - t_start, s, dt,
                train_ep_return=float(np.mean([e["r"] for e in buf])) if buf else float("nan"),
                train_ep_length=float(np.mean([e["l"] for e in buf])) if buf else float("nan"),
            )
            self.rows.append(row)
            if select_best:  # step 0 is a candidate: its score is the reference, 2.0
                score = common.validation_score(row, self.rows[0])
                if self.best is None or score < self.best[0]:
                    self.best = (score, row)
                    self.policy().save(self.best_dir, self.model)
                    vn = _find_vecnormalize(venv)
                    if vn is not None:
                        vn.save(str(self.best_dir / "vecnormalize.pkl"))
            common.append_curve(curve_path, row)
            for k in ("rms_orientation_deg", "rms_roll_deg", "rms_pitch_deg", "rms_yaw_deg",
                      "rms_height_mm", "fall_rate", "foot_slip_mm"):
                self.logger.record(f"eval/{k}", s[k])
            return row

        def _on_training_start(self) -> None:
            if self.rows:  # resumed from a checkpoint: its schedule and curve go on
                return
            self.evaluate_now()  # step 0: the untrained policy (zero residual = IK baseline)
            self.next_eval = every

        def _on_rollout_start(self) -> None:
            self._rollout_t0 = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.rollout_seconds += time.perf_counter() - self._rollout_t0

        def _on_step(self) -> bool:
            if budget is not None and time.perf_counter() - t_start > float(budget):
                self.stopped_by_budget = True
                return False
            if self.num_timesteps >= self.next_eval:
                self.evaluate_now()
                while self.next_eval <= self.num_timesteps:
                    self.next_eval += every
            if self.num_timesteps >= self.next_ck:
                d = logdir / "checkpoints" / f"step_{self.num_timesteps:09d}"
                while self.next_ck <= self.num_timesteps:
                    self.next_ck += ck_every
                checkpointing.save(d, self.model, _find_vecnormalize(venv), self.policy(), self,
                                   time.perf_counter() - t_start)
            return True

    return EvalAndCheckpoint()


def _find_vecnormalize(venv):
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

    v = venv
    while isinstance(v, VecEnvWrapper):
        if isinstance(v, VecNormalize):
            return v
        v = v.venv
    return None


# -------------------------------------------------------------------------------- main
def train(cfg: dict[str, Any], out: Path, logdir: Path, progress: bool = True, resume: bool = False) -> dict[str, Any]:
    import torch
    import yaml
    from a1posture.policies import TrainedPolicy
    from stable_baselines3.common.utils import set_random_seed

    seed = int(cfg["seed"])
    torch.set_num_threads(int(cfg["torch_threads"]))
    set_random_seed(seed)
    out.mkdir(parents=True, exist_ok=True)
    logdir.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    try:
        import tensorboard  # noqa: F401

        tb_dir = str(logdir / "tb")
    except ImportError:
        tb_dir = None
    if progress:
        try:
            import rich  # noqa: F401
            import tqdm  # noqa: F401
        except ImportError:
            print("progress bar needs tqdm and rich; training without it", file=sys.stderr)
            progress = False

    total = int(cfg["total_timesteps"])
    if resume:
        model, venv, cb, t_start = checkpointing.resume(cfg, logdir, out / "learning_curve.csv", make_env,
                                                        make_callback)
    else:
        venv = make_env(cfg, seed)
        model = make_model(cfg, venv, seed, tb_dir)
        t_start = time.perf_counter()
        cb = make_callback(cfg, venv, out / "learning_curve.csv", logdir, t_start)
    print(f"training {cfg['name']}: {cfg['algo'].upper()} seed {seed}, {total} timesteps, "
          f"{cfg['num_envs']} envs x {cfg['num_threads']} threads, env {env_kwargs_of(cfg)}", file=sys.stderr)
    model.learn(total_timesteps=total - model.num_timesteps, callback=cb, progress_bar=progress,
                tb_log_name=cfg["name"], reset_num_timesteps=not resume)
    wall_train = time.perf_counter() - t_start
    cb.evaluate_now()
    wall = time.perf_counter() - t_start

    vn = _find_vecnormalize(venv)
    steps = int(model.num_timesteps)
    info = {
        "name": cfg["name"], "algo": cfg["algo"], "seed": seed, "timesteps": steps,
        "wall_seconds": round(wall, 1),
        "train_seconds_excluding_eval": round(wall_train - cb.eval_seconds, 1),
        "eval_seconds": round(cb.eval_seconds, 1),
        "timesteps_per_second": round(steps / max(wall_train - cb.eval_seconds, 1e-9), 1),
        "timesteps_per_second_overall": round(steps / max(wall, 1e-9), 1),
        "stopped_by_budget": cb.stopped_by_budget,
        "breakdown_seconds": breakdown(venv, cb, wall_train),
        "final_quick_eval": cb.rows[-1],
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "torch": torch.__version__},
        "command": " ".join(sys.argv),
    }
    select = cfg["eval"]["select"]
    meta = {k: info[k] for k in ("name", "algo", "seed", "timesteps", "wall_seconds")}
    if select == "best" and cb.best is not None:
        # the policy saved at the best quick evaluation; its VecNormalize statistics are in it
        score, row = cb.best
        info["selected"] = {"by": "validation_score", "score": round(score, 4), "timesteps": row["timesteps"],
                            "quick_eval": row}
        meta.update(selected_at_timesteps=row["timesteps"])
        for name in ("policy.npz", "model.zip", "vecnormalize.pkl"):
            if (cb.best_dir / name).is_file():
                shutil.copy2(cb.best_dir / name, out / name)
        pj = json.loads((cb.best_dir / "policy.json").read_text())
        pj["metadata"] = meta
        (out / "policy.json").write_text(json.dumps(pj, indent=2) + "\n")
    else:
        info["selected"] = {"by": "last", "timesteps": steps}
        policy = TrainedPolicy.from_sb3(model, env_kwargs_of(cfg), vn, metadata=meta)
        policy.save(out, model)
        if vn is not None:
            vn.save(str(out / "vecnormalize.pkl"))
    info["time_to_policy"] = common.time_to_policy(cb.rows)
    (out / "train_info.json").write_text(json.dumps(info, indent=2) + "\n")
    try:
        common.plot_curves([out / "learning_curve.csv"], out / "learning_curve.png", [cfg["name"]], cb.rows[0])
    except ImportError:
        pass
    venv.close()
    print(common.final_message(steps, wall, info["timesteps_per_second"], cb.eval_seconds, cb.rows), file=sys.stderr)
    if info["selected"]["by"] != "last":
        print(f"shipped the best quick evaluation, at {info['selected']['timesteps']} timesteps "
              f"(validation score {info['selected']['score']:.3f})", file=sys.stderr)
    print(f"wrote {out} (load with a1posture.policies.load_policy), logs in {logdir}", file=sys.stderr)
    return info


def breakdown(venv, cb, wall_train: float) -> dict[str, float]:
    """Where the learning time went: the native batch step, the adapter's Python around it
    (info dicts), the rest of the rollouts (policy inference, VecNormalize, VecMonitor, the
    rollout buffer), the PPO/SAC updates and the quick evaluations."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    v = venv
    while isinstance(v, VecEnvWrapper) and not hasattr(v, "core_seconds"):
        v = v.venv
    core, step = float(getattr(v, "core_seconds", float("nan"))), float(getattr(v, "seconds", float("nan")))
    rollout = cb.rollout_seconds
    return {
        "env_step_core": round(core, 1),
        "env_step_python": round(step - core, 1),
        "rollout_other": round(rollout - step, 1),
        "updates": round(wall_train - rollout - cb.eval_seconds, 1),
        "quick_eval": round(cb.eval_seconds, 1),
        "total": round(wall_train, 1),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_run_arguments(ap, out_help="final checkpoint directory (overrides the config's out)",
                             set_example="--set ppo.n_steps=64 --set env.w_height=2", config_required=False)
    ap.add_argument("--logdir", type=Path, help="TensorBoard logs and periodic checkpoints (default: <out>/logs)")
    ap.add_argument("--ship", action="store_true",
                    help="allow writing into training/checkpoints/ (the shipped policies); without it such an "
                         "output goes to runs/<name>/")
    ap.add_argument("--resume", type=Path, metavar="RUN",
                    help="continue the run whose output directory is RUN from its last periodic checkpoint "
                         "(its config.yaml; --timesteps may raise the total)")
    ap.add_argument("--plot-curves", nargs="+", type=Path, metavar="CSV",
                    help="instead of training: plot these learning_curve.csv files into --plot-out")
    ap.add_argument("--labels", nargs="+", help="labels of --plot-curves")
    ap.add_argument("--plot-out", type=Path, default=Path("docs/learning_curves.png"))
    args = ap.parse_args(argv)

    if args.plot_curves:
        if args.labels and len(args.labels) != len(args.plot_curves):
            ap.error("--labels: expected one label per CSV")
        # the IK controller on the same quick evaluation, as a reference line
        base = quick_eval(None, {"residual": True}, common.DEFAULTS["eval"])
        common.plot_curves(args.plot_curves, args.plot_out, args.labels, base)
        print(f"wrote {args.plot_out}")
        return 0
    if args.resume is not None:
        cfg = checkpointing.run_config(args.resume, args.timesteps)
        train(cfg, Path(cfg["out"]), Path(cfg["logdir"]), progress=not args.no_progress, resume=True)
        return 0
    if args.config is None:
        ap.error("--config is required (or --plot-curves, --resume)")
    cfg = common.config_from_args(ap, args)
    out = common.output_dir(cfg, args.out, args.ship)
    logdir = args.logdir or (Path(cfg["logdir"]) if cfg["logdir"] else out / "logs")
    cfg["out"], cfg["logdir"] = str(out), str(logdir)
    train(cfg, out, logdir, progress=not args.no_progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
