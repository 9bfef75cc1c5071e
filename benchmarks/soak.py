"""Soak test: many env steps with random actions, watching memory and non-finite outputs.

Steps an `A1PostureVectorEnv` (same-step autoreset) with uniform random actions in
[-1, 1] for `--steps` env steps in all (default 10^6), counting the episodes that ended
and every NaN or inf in observations, rewards and infos, and sampling the process's
resident set size (RSS). The RSS growth is measured from the end of a warm-up (the first
10 % of the steps: allocator pools, rayon threads and numpy caches settle there) to the
end. Prints a table and writes JSON with `--json`.

Run:  .venv/bin/python benchmarks/soak.py [--steps 1000000] [--num-envs 16] [--json out.json]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import common
import numpy as np


def rss_mb() -> float:
    """Resident set size of this process, MB (Linux /proc)."""
    return common.rss_kib() / 1024.0


def non_finite(value) -> int:
    """NaN/inf count in an array, a float or a dict of them."""
    if isinstance(value, dict):
        return sum(non_finite(v) for k, v in value.items() if not k.startswith("_"))
    arr = np.asarray(value)
    if arr.dtype.kind != "f":
        return 0
    return int((~np.isfinite(arr)).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000, help="env steps in all (default 10^6)")
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--num-threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    from a1posture.vector import A1PostureVectorEnv

    env = A1PostureVectorEnv(num_envs=args.num_envs, num_threads=args.num_threads, autoreset_mode="same_step")
    rng = np.random.default_rng(args.seed)
    obs, _ = env.reset(seed=args.seed)
    calls = max(1, args.steps // args.num_envs)
    warmup = max(1, calls // 10)
    counts = {"obs": non_finite(obs), "reward": 0, "info": 0, "final_obs": 0}
    resets = 0
    rss_start = rss_mb()
    rss_warm = rss_start
    rss_peak = rss_start
    t0 = time.perf_counter()
    for k in range(calls):
        actions = rng.uniform(-1.0, 1.0, (args.num_envs, 12))
        obs, rew, term, trunc, info = env.step(actions)
        counts["obs"] += non_finite(obs)
        counts["reward"] += non_finite(rew)
        done = term | trunc
        resets += int(done.sum())
        if done.any():
            counts["final_obs"] += sum(non_finite(o) for o in info["final_obs"][done])
            info = {k: v for k, v in info.items() if not k.startswith("final")}
        counts["info"] += non_finite(info)
        if k + 1 == warmup:
            rss_warm = rss_mb()
        if k % 1000 == 0:
            rss_peak = max(rss_peak, rss_mb())
    wall = time.perf_counter() - t0
    rss_end = rss_mb()
    rss_peak = max(rss_peak, rss_end)
    steps = calls * args.num_envs
    growth = 100.0 * (rss_end - rss_warm) / rss_warm
    result = {
        "steps": steps,
        "num_envs": args.num_envs,
        "num_threads": args.num_threads,
        "resets": resets,
        "seconds": wall,
        "steps_per_second": steps / wall,
        "rss_start_mb": rss_start,
        "rss_after_warmup_mb": rss_warm,
        "rss_end_mb": rss_end,
        "rss_peak_mb": rss_peak,
        "rss_growth_percent": growth,
        "non_finite": counts,
    }
    rows = [
        ("env steps", steps),
        ("episodes ended (resets)", resets),
        ("wall time, s", f"{wall:.1f}"),
        ("env steps/s", f"{steps / wall:.0f}"),
        ("RSS at start, MB", f"{rss_start:.1f}"),
        ("RSS after warm-up, MB", f"{rss_warm:.1f}"),
        ("RSS at end, MB", f"{rss_end:.1f}"),
        ("RSS growth after warm-up, %", f"{growth:+.2f}"),
        *((f"non-finite values in {k}", v) for k, v in counts.items()),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"| {'quantity'.ljust(width)} | value |")
    print(f"|{'-' * (width + 2)}|-------|")
    for name, value in rows:
        print(f"| {name.ljust(width)} | {value} |")
    import json

    print(json.dumps(result))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
