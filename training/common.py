"""What the training scripts share: the config, the quick evaluation and the learning curve,
the plots and where a run's output goes.

`training/train.py` (stable-baselines3), `training/train_rllib.py` (Ray RLlib) and
`training/seeds.py` import it as `common` (each script's own folder is on `sys.path` when it
runs). A config is `DEFAULTS` updated by a YAML file and `--set KEY=VALUE` overrides;
a script with keys of its own passes `load_config(..., defaults={**DEFAULTS, "mine": {...}})`.
Every learning curve has the columns `CURVE_FIELDS`, one row per quick evaluation
(`curve_row`), so `plot_curves` draws runs of any trainer side by side.
"""

from __future__ import annotations

import copy
import csv
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: The shipped checkpoints: written only with `--ship` (`output_dir`).
SHIPPED = ROOT / "training" / "checkpoints"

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


def load_config(path: Path | None, overrides: list[str] = (), defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """`defaults` (`DEFAULTS` unless given) updated by the YAML file at `path` and the `--set`
    overrides; unknown keys and bad values raise KeyError / ValueError."""
    import yaml

    cfg = copy.deepcopy(DEFAULTS if defaults is None else defaults)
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


def curve_row(timesteps: int, wall_seconds: float, summary: dict[str, float], eval_seconds: float,
              train_ep_return: float = float("nan"), train_ep_length: float = float("nan")) -> dict[str, Any]:
    """One learning-curve row: the step count, the wall clock, the training episodes' mean
    return and length, the quick evaluation's `summary` and how long it took."""
    return {"timesteps": int(timesteps), "wall_seconds": round(wall_seconds, 2),
            "train_ep_return": train_ep_return, "train_ep_length": train_ep_length,
            **{k: summary[k] for k in CURVE_FIELDS if k in summary}, "eval_seconds": round(eval_seconds, 2)}


def start_curve(path: Path) -> None:
    """A new learning_curve.csv at `path` holding only the header."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        csv.DictWriter(f, CURVE_FIELDS).writeheader()


def append_curve(path: Path, row: dict[str, Any]) -> None:
    """`row` (a `curve_row`) appended to the learning_curve.csv at `path`."""
    with path.open("a", newline="") as f:
        csv.DictWriter(f, CURVE_FIELDS).writerow(row)


#: The quality "time to a policy" is measured to: the quick evaluation of the shipped residual
#: (RMS orientation, deg; RMS height, mm; no fall).
POLICY_QUALITY = {"rms_orientation_deg": 0.51, "rms_height_mm": 2.40}


def time_to_policy(rows: list[dict[str, Any]], quality: dict[str, float] | None = None) -> dict[str, Any] | None:
    """The first quick evaluation of a run at `quality` or better (every figure, at the two
    decimals the threshold is stated in, at most its threshold; no fall): {"wall_seconds",
    "timesteps", "quality"}, or None when the run never got there."""
    quality = POLICY_QUALITY if quality is None else quality
    for r in rows:
        if float(r["fall_rate"]) == 0.0 and all(round(float(r[k]), 2) <= v for k, v in quality.items()):
            return {"wall_seconds": float(r["wall_seconds"]), "timesteps": int(float(r["timesteps"])),
                    "quality": dict(quality)}
    return None


def final_message(steps: int, wall: float, timesteps_per_second: float, eval_seconds: float,
                  rows: list[dict[str, Any]]) -> str:
    """The lines a training script prints at its end: speed, the last quick evaluation against
    the first, and the time to a policy (`time_to_policy`)."""
    first, last = rows[0], rows[-1]
    reached = time_to_policy(rows)
    q = POLICY_QUALITY
    when = (f"{reached['wall_seconds']:.0f} s, at {reached['timesteps']} timesteps" if reached
            else "not reached in this run")
    return (f"done: {steps} timesteps in {wall:.0f} s ({timesteps_per_second:.0f} timesteps/s "
            f"excluding {eval_seconds:.0f} s of evaluation); quick eval: RMS orientation "
            f"{last['rms_orientation_deg']:.2f} deg (start {first['rms_orientation_deg']:.2f}), "
            f"RMS height {last['rms_height_mm']:.1f} mm (start {first['rms_height_mm']:.1f}), "
            f"falls {last['fall_rate']:.0%}\n"
            f"time to a policy (quick eval <= {q['rms_orientation_deg']:.2f} deg and <= {q['rms_height_mm']:.2f} mm, "
            f"no fall): {when}")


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


# ------------------------------------------------------------------------------ output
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


def add_run_arguments(ap, *, out_help: str, set_example: str, config_required: bool = True) -> None:
    """The arguments every training script takes: --config, --seed, --timesteps, --out, --set,
    --no-progress (`config_from_args` applies them)."""
    ap.add_argument("--config", type=Path, required=config_required, help="YAML config (training/configs/*.yaml)")
    ap.add_argument("--seed", type=int, help="override the config's seed")
    ap.add_argument("--timesteps", type=int, help="override total_timesteps")
    ap.add_argument("--out", type=Path, help=out_help)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help=f"override any config entry, e.g. {set_example}")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")


def outside_shipped(ap, out: Path) -> Path:
    """`out`, unless it lies inside the shipped checkpoints (a usage error)."""
    if out.resolve().is_relative_to(SHIPPED.resolve()):
        ap.error(f"--out: {out} is inside the shipped checkpoints; choose another directory")
    return out


def config_from_args(ap, args, defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """The config of `--config` with `--set`, `--seed` and `--timesteps` applied; a missing
    file or a bad config is a usage error."""
    if not args.config.is_file():
        ap.error(f"--config: no such file {args.config}")
    try:
        cfg = load_config(args.config, args.set, defaults)
    except (KeyError, ValueError) as e:
        ap.error(str(e))
    if args.seed is not None:
        cfg["seed"] = args.seed
    if args.timesteps is not None:
        if args.timesteps < 1:
            ap.error(f"--timesteps: expected >= 1, got {args.timesteps}")
        cfg["total_timesteps"] = args.timesteps
    return cfg
