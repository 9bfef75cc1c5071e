"""Where a PPO update of the shipped training config spends its time.

Builds the environments and the model exactly as `training/train.py` does for
`training/configs/residual_ppo.yaml` (64 envs x 2 rayon threads, VecNormalize, SB3 PPO on the
CPU), then times `--updates` updates after one warm-up, each split into

* the native batch step (the Rust `step` of all envs: `last_step_seconds`),
* the rest of the env step (Python around it: info dicts, VecNormalize, VecMonitor),
* the rest of the rollout (policy inference, the rollout buffer, GAE),
* the PPO update (`model.train()`: `n_epochs` passes of minibatch gradient steps),

for each torch thread setting: `1` (the config's `torch_threads`), `2`, and `split` (one
thread while the rollout steps the envs, two for the update). The table gives the medians
per update and the samples per second; JSON to benchmarks/results/train_loop.json.

Run:  .venv/bin/python benchmarks/train_loop.py [--updates 5] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import common as bench  # benchmarks/common.py; training/ has a `common` of its own

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "training" / "configs" / "residual_ppo.yaml"
MODES = {"1": (1, 1), "2": (2, 2), "split": (1, 2)}  # torch threads in the rollout, in the update


def _train_module():
    """training/train.py (make_env, make_model: as a training run builds them), with its own
    `common` in place of this directory's."""
    if "train" not in sys.modules:
        sys.modules.pop("common", None)
        sys.path.insert(0, str(ROOT / "training"))
    import train

    return train


def time_updates(updates: int, mode: str) -> list[dict[str, float]]:
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.utils import configure_logger

    train = _train_module()
    cfg = train.common.load_config(CONFIG)
    venv = train.make_env(cfg, seed=0)
    model = train.make_model(cfg, venv, seed=0, tb_dir=None)
    model._logger = configure_logger(0, None, "", False)
    model._setup_learn(10**9, None)
    callback = CallbackList([])
    callback.init_callback(model)
    timer = venv.venv  # VecNormalize -> VecMonitor -> StepTimer
    while not hasattr(timer, "core_seconds"):
        timer = timer.venv
    rollout_threads, update_threads = MODES[mode]
    rows = []
    for k in range(updates + 1):
        step0, core0 = timer.seconds, timer.core_seconds
        torch.set_num_threads(rollout_threads)
        t0 = time.perf_counter()
        model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)
        t1 = time.perf_counter()
        torch.set_num_threads(update_threads)
        model.train()
        t2 = time.perf_counter()
        if k == 0:
            continue  # warm-up
        core = timer.core_seconds - core0
        step = timer.seconds - step0
        rows.append({"native_step": core, "env_step_python": step - core, "rollout_rest": (t1 - t0) - step,
                     "update": t2 - t1, "total": t2 - t0})
    venv.close()
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates", type=int, default=5, help="timed updates per mode (after one warm-up)")
    ap.add_argument("--modes", nargs="+", choices=tuple(MODES), default=tuple(MODES))
    ap.add_argument("--json", type=Path, default=bench.RESULTS_DIR / "train_loop.json")
    args = ap.parse_args()
    if args.updates < 1:
        ap.error(f"--updates: expected >= 1, got {args.updates}")
    import yaml

    cfg = yaml.safe_load(CONFIG.read_text())
    samples = int(cfg["num_envs"]) * int(cfg["ppo"]["n_steps"])
    results = {}
    for mode in args.modes:
        rows = time_updates(args.updates, mode)
        results[mode] = {key: statistics.median(r[key] for r in rows) for key in rows[0]}
        results[mode]["runs"] = rows
        print(f"torch threads {mode}: {results[mode]['total']:.3f} s per update", file=sys.stderr)
    parts = ("native_step", "env_step_python", "rollout_rest", "update", "total")
    print(f"\nPPO update of {CONFIG.name} ({samples} samples: {cfg['num_envs']} envs x {cfg['ppo']['n_steps']} steps; "
          f"{cfg['ppo']['n_epochs']} epochs of minibatches of {cfg['ppo']['batch_size']}), "
          f"median of {args.updates} updates, seconds:")
    header = ["torch threads", *parts, "samples/s"]
    table = [[mode, *(f"{results[mode][p]:.3f}" for p in parts), f"{samples / results[mode]['total']:,.0f}"]
             for mode in results]
    widths = [max(len(str(r[i])) for r in [header, *table]) for i in range(len(header))]
    for r in [header, ["-" * w for w in widths], *table]:
        print("  ".join(str(c).rjust(w) for c, w in zip(r, widths)))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"machine": bench.machine_info(), "config": str(CONFIG.relative_to(ROOT)),
                                     "samples_per_update": samples, "updates": args.updates,
                                     "modes": results}, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
