"""Train a posture-tracking policy on A1Posture-v0 with Ray RLlib (PPO), locally or on a cluster.

    python training/train_rllib.py --config training/configs/residual_ppo.yaml
    python training/train_rllib.py --config training/configs/residual_ppo.yaml --timesteps 400000 \
        --num-env-runners 2 --out runs/rllib_ppo
    python training/train_rllib.py --config training/configs/residual_ppo.yaml --address auto  # a cluster
    python training/train_rllib.py --resume runs/rllib_ppo   # go on from its last periodic checkpoint

The same configs as `training/train.py` (`env`, `policy`, `ppo`, `eval`, `seed`,
`total_timesteps`, `budget_seconds`, `num_envs`), run through `a1posture.rllib.ppo_config`:
`num_envs` envs in all, split over `--num-env-runners` RLlib env runners (the config's
`rllib.num_env_runners`, default 2), each a native batch on one thread; the train batch is
`ppo.n_steps` x `num_envs`, as SB3's. Observations are normalised by RLlib's MeanStdFilter;
rewards are not scaled (RLlib has no counterpart of VecNormalize's reward scaling), so the
value function sees the env's own reward.

Every `eval.every` timesteps the deterministic policy runs the same quick evaluation as
`train.py` and a row goes to `learning_curve.csv` (the same columns, so
`train.py --plot-curves` draws both side by side). The output directory holds what
`a1posture.policies.load_policy` and `training/evaluate.py` read (policy.json + policy.npz),
the RLlib checkpoint (`rllib_checkpoint/`, `Algorithm.from_checkpoint`), config.yaml,
learning_curve.csv/.png and train_info.json. Every `checkpoint_every` timesteps a periodic
checkpoint goes to `<out>/logs/checkpoints/step_<timesteps>/` (training/checkpointing.py:
RLlib's checkpoint of the algorithm, the training loop's state and the RNG states, written to a
temporary name and renamed, with a manifest of checksums); `--resume <out>` continues from the
last one. The env runners restart after a fault (`a1posture.rllib`'s fault tolerance): a killed
runner is replaced and training goes on.

`--address` joins a running Ray cluster (`ray start --head` on one node, `ray start
--address=<head>:6379` on the others; see docs/scale-out.md); without it Ray starts locally
with `--num-cpus` (default: all cores).
"""

from __future__ import annotations

import argparse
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
import common

#: The config keys of train.py and the rllib-only ones, with their defaults.
DEFAULTS: dict[str, Any] = {**common.DEFAULTS, "rllib": {"num_env_runners": 2}}


def ppo_config_of(cfg: dict[str, Any], num_env_runners: int):
    """`a1posture.rllib.ppo_config` from a train.py config: the same env, network, initial
    std, PPO hyperparameters and train batch."""
    from a1posture.rllib import ppo_config

    if cfg["algo"] != "ppo":
        raise ValueError(f"algo: train_rllib.py trains PPO, got {cfg['algo']!r}")
    runners = max(int(num_env_runners), 1)
    if cfg["num_envs"] % runners:
        raise ValueError(f"num_envs ({cfg['num_envs']}) must split evenly over {runners} env runners")
    p, a = cfg["policy"], cfg["ppo"]
    if a.get("target_kl") is not None:
        raise ValueError("ppo.target_kl: not supported with RLlib (its PPO has a KL penalty instead)")
    return ppo_config(
        common.env_kwargs_of(cfg),
        num_env_runners=int(num_env_runners),
        num_envs_per_env_runner=cfg["num_envs"] // runners,
        num_threads_per_env_runner=1,
        seed=int(cfg["seed"]),
        hidden=list(p["net_arch"]),
        activation=str(p["activation"]),
        log_std_init=float(p["log_std_init"]),
        last_layer_scale=float(p["last_layer_scale"]),
        normalize_obs=bool(cfg["normalize"]["obs"]),
        clip_obs=float(cfg["normalize"]["clip_obs"]),
        n_steps=int(a["n_steps"]),
        minibatch_size=int(a["batch_size"]),
        num_epochs=int(a["n_epochs"]),
        learning_rate=float(a["learning_rate"]),
        lr_schedule=str(a["lr_schedule"]),
        total_timesteps=int(cfg["total_timesteps"]),
        gamma=float(a["gamma"]),
        gae_lambda=float(a["gae_lambda"]),
        clip_range=float(a["clip_range"]),
        ent_coef=float(a["ent_coef"]),
        vf_coef=float(a["vf_coef"]),
        max_grad_norm=float(a["max_grad_norm"]),
    )


def train(cfg: dict[str, Any], out: Path, progress: bool = True, resume: bool = False) -> dict[str, Any]:
    """Trains `cfg` into `out`; with `resume`, goes on from the last periodic checkpoint in
    `cfg["logdir"]` (the algorithm, its optimiser and observation filter, the schedules, the
    learning curve and the evaluation and checkpoint schedule, the RNG states, the wall clock)."""
    import ray
    import torch
    import yaml
    from a1posture.rllib import trained_policy

    seed = int(cfg["seed"])
    runners = int(cfg["rllib"]["num_env_runners"])
    out.mkdir(parents=True, exist_ok=True)
    logdir = Path(cfg["logdir"])
    if not resume:
        (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    config = ppo_config_of(cfg, runners)
    if resume:  # a missing or corrupt checkpoint fails here, before any runner starts
        ck = checkpointing.latest(logdir)
        manifest = checkpointing.verify(ck)
    algo = config.build_algo()
    env_kwargs = common.env_kwargs_of(cfg)
    total, budget, every = int(cfg["total_timesteps"]), cfg["budget_seconds"], int(cfg["eval"]["every"])
    select_best = cfg["eval"]["select"] == "best"
    curve_path = out / "learning_curve.csv"
    common.start_curve(curve_path)
    rows: list[dict[str, Any]] = []
    best: tuple[float, dict[str, Any]] | None = None
    best_dir = out / "logs" / "best"
    clock = {"sample": 0.0, "learn": 0.0, "iterations": 0.0, "eval": 0.0}
    returns: list[float] = []
    t_start = time.perf_counter()
    steps, next_eval, next_ck = 0, every, int(cfg["checkpoint_every"] or 0)
    ck_every = next_ck
    # Lifetime env steps RLlib counts from, when a resumed algorithm's metrics start over.
    offset, resumed_from = None, None
    if resume:
        loop = checkpointing.load_rllib(ck, algo)
        steps, next_eval, next_ck = loop["steps"], loop["next_eval"], loop["next_ck"]
        rows[:], best, returns[:] = loop["rows"], loop["best"], loop["returns"]
        clock.update(loop["clock"])
        t_start = time.perf_counter() - float(manifest["wall_seconds"])
        with curve_path.open("w", newline="") as f:
            w = csv.DictWriter(f, list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        resumed_from = str(ck)
        print(f"resuming from {ck} at {steps} timesteps", file=sys.stderr)

    def checkpoint_now() -> None:
        state = {"steps": steps, "next_eval": next_eval, "next_ck": next_ck, "rows": rows, "best": best,
                 "clock": clock, "returns": returns}
        policy = trained_policy(algo, {"name": cfg["name"], "seed": seed, "timesteps": steps})
        checkpointing.save_rllib(logdir / "checkpoints" / f"{checkpointing.PREFIX}{steps:09d}", algo, policy,
                                 state, steps, time.perf_counter() - t_start)

    def evaluate_now(steps: int) -> dict[str, Any]:
        nonlocal best
        t0 = time.perf_counter()
        policy = trained_policy(algo, {"name": cfg["name"], "seed": seed, "timesteps": steps})
        s = common.quick_eval(policy, env_kwargs, cfg["eval"])
        dt = time.perf_counter() - t0
        clock["eval"] += dt
        row = common.curve_row(steps, time.perf_counter() - t_start, s, dt,
                               train_ep_return=returns[-1] if returns else float("nan"))
        rows.append(row)
        common.append_curve(curve_path, row)
        if select_best:
            score = common.validation_score(row, rows[0])
            if best is None or score < best[0]:
                best = (score, row)
                policy.save(best_dir)
        return row

    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=total, unit="step", unit_scale=True, desc=f"{cfg['name']} (RLlib PPO)")
        except ImportError:
            print("progress bar needs tqdm; training without it", file=sys.stderr)
    print(f"training {cfg['name']} with RLlib: PPO seed {seed}, {total} timesteps, {cfg['num_envs']} envs on "
          f"{max(runners, 1)} env runner(s), Ray resources {ray.cluster_resources()}", file=sys.stderr)
    if bar is not None:
        bar.update(steps)
    if not resume:
        evaluate_now(0)
    stopped_by_budget = False
    while steps < total:
        t0 = time.perf_counter()
        result = algo.train()
        clock["iterations"] += time.perf_counter() - t0
        timers = result.get("timers", {})
        clock["sample"] += float(timers.get("env_runner_sampling_timer", float("nan")))
        clock["learn"] += float(timers.get("learner_update_timer", float("nan")))
        lifetime = int(result["num_env_steps_sampled_lifetime"])
        if offset is None:
            # A restored algorithm may count its lifetime steps from zero again.
            offset = steps if lifetime <= steps else 0
        new = offset + lifetime
        ret = result.get("env_runners", {}).get("episode_return_mean")
        if ret is not None and math.isfinite(ret):
            returns.append(float(ret))
        if bar is not None:
            bar.update(new - steps)
        steps = new
        if steps >= next_eval:
            evaluate_now(steps)
            while next_eval <= steps:
                next_eval += every
        if ck_every and steps >= next_ck and steps < total:
            while next_ck <= steps:
                next_ck += ck_every
            checkpoint_now()
        if budget is not None and time.perf_counter() - t_start > float(budget):
            stopped_by_budget = True
            break
    if bar is not None:
        bar.close()
    wall_train = time.perf_counter() - t_start
    if rows[-1]["timesteps"] != steps:
        evaluate_now(steps)
    wall = time.perf_counter() - t_start

    meta = {"name": cfg["name"], "algo": "rllib-ppo", "seed": seed, "timesteps": steps,
            "wall_seconds": round(wall, 1), "num_env_runners": runners}
    if resumed_from is not None:
        meta["resumed_from"] = resumed_from
    learning = wall_train - clock["eval"]
    info: dict[str, Any] = {
        **meta,
        "train_seconds_excluding_eval": round(learning, 1),
        "eval_seconds": round(clock["eval"], 1),
        "timesteps_per_second": round(steps / max(learning, 1e-9), 1),
        "stopped_by_budget": stopped_by_budget,
        "breakdown_seconds": {
            "sampling": round(clock["sample"], 1),
            "learner_updates": round(clock["learn"], 1),
            "iteration_other": round(clock["iterations"] - clock["sample"] - clock["learn"], 1),
            "quick_eval": round(clock["eval"], 1),
            "total": round(wall_train, 1),
        },
        "final_quick_eval": rows[-1],
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "torch": torch.__version__,
                    "ray": ray.__version__},
        "command": " ".join(sys.argv),
    }
    if select_best and best is not None:
        score, row = best
        info["selected"] = {"by": "validation_score", "score": round(score, 4), "timesteps": row["timesteps"],
                            "quick_eval": row}
        meta.update(selected_at_timesteps=row["timesteps"])
        shutil.copy2(best_dir / "policy.npz", out / "policy.npz")
        pj = json.loads((best_dir / "policy.json").read_text())
        pj["metadata"] = meta
        (out / "policy.json").write_text(json.dumps(pj, indent=2) + "\n")
    else:
        info["selected"] = {"by": "last", "timesteps": steps}
        trained_policy(algo, meta).save(out)
    ck = out / "rllib_checkpoint"
    if ck.exists():
        shutil.rmtree(ck)
    algo.save_to_path(str(ck.resolve()))
    (out / "train_info.json").write_text(json.dumps(info, indent=2) + "\n")
    try:
        common.plot_curves([curve_path], out / "learning_curve.png", [f"{cfg['name']} (RLlib)"], rows[0])
    except ImportError:
        pass
    algo.stop()
    print(common.final_message(steps, wall, info["timesteps_per_second"], clock["eval"], rows), file=sys.stderr)
    print(f"wrote {out} (load with a1posture.policies.load_policy; RLlib checkpoint in {ck})", file=sys.stderr)
    return info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_run_arguments(ap, out_help="output directory (default: runs/<name>_rllib)",
                             set_example="--set ppo.n_epochs=5 --set budget_seconds=null", config_required=False)
    ap.add_argument("--num-env-runners", type=int, help="RLlib env runners (0: sample in the driver)")
    ap.add_argument("--address", help="join this Ray cluster ('auto': the one this node belongs to)")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local Ray instance (without --address)")
    ap.add_argument("--resume", type=Path, metavar="RUN",
                    help="continue the run whose output directory is RUN from its last periodic checkpoint "
                         "(its config.yaml; --timesteps may raise the total)")
    args = ap.parse_args(argv)
    if args.resume is not None:
        try:
            cfg = checkpointing.run_config(args.resume, args.timesteps)
        except checkpointing.CheckpointError as e:
            ap.error(str(e))
    elif args.config is None:
        ap.error("--config is required (or --resume)")
    else:
        cfg = common.config_from_args(ap, args, DEFAULTS)
    try:
        import ray
    except ImportError:
        ap.error("ray is not installed: pip install 'a1posture[rllib]'")
    if args.num_env_runners is not None:
        if args.num_env_runners < 0:
            ap.error(f"--num-env-runners: expected >= 0, got {args.num_env_runners}")
        cfg["rllib"]["num_env_runners"] = args.num_env_runners
    if args.resume is not None:
        out = Path(cfg["out"])
    else:
        out = common.outside_shipped(ap, args.out or Path("runs") / f"{cfg['name']}_rllib")
        cfg["out"], cfg["logdir"] = str(out), str(out / "logs")
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(address="local", num_cpus=args.num_cpus, include_dashboard=False)
    try:
        train(cfg, out, progress=not args.no_progress, resume=args.resume is not None)
    except (ValueError, checkpointing.CheckpointError) as e:
        ap.error(str(e))
    finally:
        ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
