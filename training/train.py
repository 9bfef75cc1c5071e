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
import copy
import csv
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
import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: Every config key with its default; a config file overrides any subset.
DEFAULTS: dict[str, Any] = {
    "name": None,  # default: the config file's stem
    "algo": "ppo",  # ppo | sac
    "seed": 0,
    "total_timesteps": 2_000_000,
    "num_envs": 32,
    "num_threads": 2,  # rayon threads stepping the batch
    "torch_threads": 1,
    "out": None,  # default: runs/<name>; into training/checkpoints only with --ship
    "logdir": None,  # default: <out>/logs
    "env": {"residual": True},  # A1Posture-v0 kwargs (action_scale default: 0.1 residual, 1.0 otherwise)
    # Stop learning after this many seconds of wall clock (None: run total_timesteps); the
    # final evaluation and saving come after it.
    "budget_seconds": None,
    "normalize": {"obs": True, "reward": True, "clip_obs": 10.0, "clip_reward": 10.0, "gamma": None},
    "policy": {
        "net_arch": [128, 128],
        "activation": "tanh",
        "log_std_init": -1.5,  # PPO: initial action std exp(-1.5) = 0.22 (x action_scale rad)
        "ortho_init": True,
        "last_layer_scale": 0.0,  # scale of the policy-mean layer at init: 0 = start exactly at zero action
    },
    "ppo": {
        "n_steps": 128,
        "batch_size": 1024,
        "n_epochs": 5,
        "learning_rate": 3e-4,
        "lr_schedule": "constant",  # constant | linear
        "gamma": 0.98,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "vf_coef": 0.5,
        "max_grad_norm": 0.5,
        "target_kl": None,
    },
    "sac": {
        "learning_rate": 3e-4,
        "buffer_size": 1_000_000,
        "learning_starts": 10_000,
        "batch_size": 256,
        "tau": 0.005,
        "gamma": 0.98,
        "train_freq": 1,
        "gradient_steps": 2,
        "ent_coef": "auto",
        "target_entropy": "auto",
    },
    # select: "last" ships the final policy; "best" ships the quick-evaluation best (a
    # validation set: other random episodes than the final evaluation's), scored by
    # validation_score() against the step-0 policy.
    "eval": {"every": 200_000, "random_episodes": 4, "seed": 777, "num_threads": None, "select": "last"},
    "checkpoint_every": 1_000_000,  # periodic checkpoints in logdir (0: none)
}


# -------------------------------------------------------------------------------- config
def deep_update(base: dict[str, Any], upd: dict[str, Any], path: str = "") -> dict[str, Any]:
    """`base` updated with `upd` recursively; unknown keys raise (typos must not pass silently),
    except inside `env`, whose keys are checked by the env itself."""
    out = copy.deepcopy(base)
    for k, v in (upd or {}).items():
        key = f"{path}{k}"
        if k not in out and not path.startswith("env"):
            raise KeyError(f"config: unknown key {key!r}; known here: {sorted(out)}")
        if isinstance(out.get(k), dict) and isinstance(v, dict) and not (path + k).startswith("env"):
            out[k] = deep_update(out[k], v, key + ".")
        elif isinstance(out.get(k), dict) and isinstance(v, dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """'ppo.learning_rate=1e-4' -> (['ppo', 'learning_rate'], 0.0001); values parsed as YAML."""
    import yaml

    if "=" not in text:
        raise ValueError(f"--set: expected KEY=VALUE (e.g. ppo.n_steps=64), got {text!r}")
    key, val = text.split("=", 1)
    return key.strip().split("."), yaml.safe_load(val)


def load_config(path: Path | None, overrides: list[str] = ()) -> dict[str, Any]:
    import yaml

    cfg = copy.deepcopy(DEFAULTS)
    if path is not None:
        data = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a mapping at the top level")
        cfg = deep_update(cfg, data)
        cfg["name"] = cfg["name"] or Path(path).stem
    for text in overrides:
        keys, val = parse_override(text)
        upd: dict[str, Any] = val
        for k in reversed(keys):
            upd = {k: upd}
        cfg = deep_update(cfg, upd)
    cfg["name"] = cfg["name"] or "run"
    if cfg["algo"] not in ("ppo", "sac"):
        raise ValueError(f"algo: expected 'ppo' or 'sac', got {cfg['algo']!r}")
    if cfg["eval"]["select"] not in ("last", "best"):
        raise ValueError(f"eval.select: expected 'last' or 'best', got {cfg['eval']['select']!r}")
    from a1posture import spec

    spec.check_kwargs(cfg["env"], "config env")
    return cfg


def env_kwargs_of(cfg: dict[str, Any]) -> dict[str, Any]:
    """The env kwargs with mode-dependent defaults resolved (what the policy records as
    env_kwargs): every reward term trained on is a setting of the env itself."""
    from a1posture import spec

    kw = dict(cfg["env"])
    kw.setdefault("action_scale", spec.env_defaults(bool(kw.get("residual", False)))["action_scale"])
    return kw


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


# ------------------------------------------------------------------------- evaluation
CURVE_FIELDS = [
    "timesteps", "wall_seconds", "train_ep_return", "train_ep_length",
    "rms_orientation_deg", "rms_roll_deg", "rms_pitch_deg", "rms_yaw_deg", "rms_height_mm",
    "fall_rate", "foot_slip_mm", "mean_torque_nm", "eval_seconds",
]


def quick_eval(policy, env_kwargs: dict[str, Any], ecfg: dict[str, Any]) -> dict[str, float]:
    """`a1posture.evaluation.evaluate` on the named scenarios + a few random episodes, in the
    nominal deployment env (`evaluation.deployment_kwargs`)."""
    from a1posture import evaluation

    schedules = evaluation.evaluation_set(int(ecfg["random_episodes"]), int(ecfg["seed"]))
    metrics, _ = evaluation.evaluate(policy, evaluation.deployment_kwargs(env_kwargs), schedules, seed=int(ecfg["seed"]),
                                     num_threads=ecfg.get("num_threads"))
    return evaluation.summarize(metrics)


def read_curve(path: Path) -> list[dict[str, float]]:
    """The rows of a learning_curve.csv, as floats (NaN where empty)."""
    with Path(path).open() as f:
        return [{k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()}
                for row in csv.DictReader(f)]


def validation_score(row: dict[str, Any], start: dict[str, Any]) -> float:
    """Lower is better: RMS orientation and RMS height error, each relative to the step-0
    policy's (the IK controller for a residual run), plus 10 per unit of extra fall rate."""
    ratio = row["rms_orientation_deg"] / max(start["rms_orientation_deg"], 1e-9)
    ratio += row["rms_height_mm"] / max(start["rms_height_mm"], 1e-9)
    return ratio + 10.0 * max(0.0, row["fall_rate"] - start["fall_rate"])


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
            curve_path.parent.mkdir(parents=True, exist_ok=True)
            with curve_path.open("w", newline="") as f:
                csv.DictWriter(f, CURVE_FIELDS).writeheader()

        def policy(self) -> TrainedPolicy:
            vn = _find_vecnormalize(venv)
            return TrainedPolicy.from_sb3(self.model, env_kwargs, vn)

        def evaluate_now(self) -> dict[str, Any]:
            t0 = time.perf_counter()
            s = quick_eval(self.policy(), env_kwargs, cfg["eval"])
            dt = time.perf_counter() - t0
            self.eval_seconds += dt
            buf = self.model.ep_info_buffer
            row = {
                "timesteps": int(self.num_timesteps),
                "wall_seconds": round(time.perf_counter() - t_start, 2),
                "train_ep_return": float(np.mean([e["r"] for e in buf])) if buf else float("nan"),
                "train_ep_length": float(np.mean([e["l"] for e in buf])) if buf else float("nan"),
                **{k: s[k] for k in CURVE_FIELDS if k in s},
                "eval_seconds": round(dt, 2),
            }
            self.rows.append(row)
            if select_best:  # step 0 is a candidate: its score is the reference, 2.0
                score = validation_score(row, self.rows[0])
                if self.best is None or score < self.best[0]:
                    self.best = (score, row)
                    self.policy().save(self.best_dir, self.model)
                    vn = _find_vecnormalize(venv)
                    if vn is not None:
                        vn.save(str(self.best_dir / "vecnormalize.pkl"))
            with curve_path.open("a", newline="") as f:
                csv.DictWriter(f, CURVE_FIELDS).writerow(row)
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


# ------------------------------------------------------------------------------- plots
def plot_curves(csvs: list[Path], out: Path, labels: list[str] | None = None, baseline: dict | None = None) -> None:
    """Learning curves of one or more runs: RMS orientation and height error, foot slip and
    fall rate of the quick evaluation, against timesteps (top row) and wall clock (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("rms_orientation_deg", "RMS orientation error (deg)"), ("rms_height_mm", "RMS height error (mm)"),
              ("foot_slip_mm", "foot slip per episode (mm)"), ("fall_rate", "fall rate")]
    fig, axes = plt.subplots(2, len(panels), figsize=(4.2 * len(panels), 7), squeeze=False)
    for j, path in enumerate(csvs):
        rows = read_curve(path)
        label = labels[j] if labels else Path(path).parent.name
        x = {"timesteps (M)": np.array([float(r["timesteps"]) for r in rows]) / 1e6,
             "wall clock (min)": np.array([float(r["wall_seconds"]) for r in rows]) / 60}
        for i, xs in enumerate(x.values()):
            for ax, (key, _) in zip(axes[i], panels):
                ax.plot(xs, [float(r[key]) for r in rows], marker=".", label=label, color=f"C{j}")
    for i, xlabel in enumerate(("timesteps (M)", "wall clock (min)")):
        for ax, (key, title) in zip(axes[i], panels):
            if baseline and key in baseline:
                ax.axhline(baseline[key], color="k", ls="--", lw=1, label="IK baseline")
            ax.set_title(title, fontsize=10)
            ax.set_xlabel(xlabel)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("A1Posture-v0: quick evaluation during training (named scenarios + random episodes, nominal)",
                 fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)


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
    (out / "train_info.json").write_text(json.dumps(info, indent=2) + "\n")
    try:
        plot_curves([out / "learning_curve.csv"], out / "learning_curve.png", [cfg["name"]], cb.rows[0])
    except ImportError:
        pass
    venv.close()
    print(f"done: {steps} timesteps in {wall:.0f} s ({info['timesteps_per_second']:.0f} timesteps/s "
          f"excluding {cb.eval_seconds:.0f} s of evaluation); quick eval: RMS orientation "
          f"{cb.rows[-1]['rms_orientation_deg']:.2f} deg (start {cb.rows[0]['rms_orientation_deg']:.2f}), "
          f"RMS height {cb.rows[-1]['rms_height_mm']:.1f} mm (start {cb.rows[0]['rms_height_mm']:.1f}), "
          f"falls {cb.rows[-1]['fall_rate']:.0%}", file=sys.stderr)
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


SHIPPED = ROOT / "training" / "checkpoints"


def output_dir(cfg: dict[str, Any], cli_out: Path | None, ship: bool) -> Path:
    """Where the run's policy goes: `--out`, else the config's `out:` (relative to the
    checkout when it names training/checkpoints/), else runs/<name>. An output inside the
    shipped checkpoints needs `ship`; without it the run goes to runs/<name> and says so."""
    default = Path("runs") / cfg["name"]
    if cli_out is not None:
        out, where = cli_out, cli_out.resolve()
    elif cfg["out"]:
        out = Path(cfg["out"])
        where = ROOT / out if not out.is_absolute() and out.parts[:2] == ("training", "checkpoints") else out.resolve()
        out = where if where.is_relative_to(SHIPPED.resolve()) else out
    else:
        return default
    if where.resolve().is_relative_to(SHIPPED.resolve()) and not ship:
        print(f"{out} is a shipped checkpoint; writing to {default} instead (pass --ship to update it)",
              file=sys.stderr)
        return default
    return out


def config_from_args(ap: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, Any]:
    """The config of `--config` with `--set`, `--seed` and `--timesteps` applied; a bad one is
    a usage error."""
    try:
        cfg = load_config(args.config, args.set)
    except (KeyError, ValueError) as e:
        ap.error(str(e))
    if args.seed is not None:
        cfg["seed"] = args.seed
    if args.timesteps is not None:
        if args.timesteps < 1:
            ap.error(f"--timesteps: expected >= 1, got {args.timesteps}")
        cfg["total_timesteps"] = args.timesteps
    return cfg


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, help="YAML config (training/configs/*.yaml)")
    ap.add_argument("--seed", type=int, help="override the config's seed")
    ap.add_argument("--timesteps", type=int, help="override total_timesteps")
    ap.add_argument("--out", type=Path, help="final checkpoint directory (overrides the config's out)")
    ap.add_argument("--logdir", type=Path, help="TensorBoard logs and periodic checkpoints (default: <out>/logs)")
    ap.add_argument("--ship", action="store_true",
                    help="allow writing into training/checkpoints/ (the shipped policies); without it such an "
                         "output goes to runs/<name>/")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override any config entry, e.g. --set ppo.n_steps=64 --set env.w_height=2")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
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
        base = quick_eval(None, {"residual": True}, DEFAULTS["eval"])
        plot_curves(args.plot_curves, args.plot_out, args.labels, base)
        print(f"wrote {args.plot_out}")
        return 0
    if args.resume is not None:
        cfg = checkpointing.run_config(args.resume, args.timesteps)
        train(cfg, Path(cfg["out"]), Path(cfg["logdir"]), progress=not args.no_progress, resume=True)
        return 0
    if args.config is None:
        ap.error("--config is required (or --plot-curves, --resume)")
    if not args.config.is_file():
        ap.error(f"--config: no such file {args.config}")
    cfg = config_from_args(ap, args)
    out = output_dir(cfg, args.out, args.ship)
    logdir = args.logdir or (Path(cfg["logdir"]) if cfg["logdir"] else out / "logs")
    cfg["out"], cfg["logdir"] = str(out), str(logdir)
    train(cfg, out, logdir, progress=not args.no_progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
