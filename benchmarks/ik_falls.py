"""Falls and foot slip of the IK controller on default random episodes, with and without the
command filter, under each evaluation condition.

    python benchmarks/ik_falls.py                        # 128 episodes (seeds 0..127), every condition
    python benchmarks/ik_falls.py --episodes 256 --conditions nominal robust

One episode is a default A1Posture-v0 episode (500 steps, random commands) driven by the
analytic IK controller (`residual=True`, zero action). Per run it reports the falls, how many
came within 30 steps of a command jump (a one-step change of the raw command over 0.05 rad or
0.01 m), and the foot slip per episode with a 95 % bootstrap interval over episodes. Writes
JSON (default benchmarks/results/ik_falls.json) and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from a1posture.evaluation import CONDITIONS, mean_interval
from a1posture.vector import A1PostureVectorEnv

JUMP_RAD, JUMP_M, AFTER_JUMP = 0.05, 0.01, 30


def run(kwargs: dict, episodes: int, seed0: int, steps: int = 500) -> dict:
    env = A1PostureVectorEnv(num_envs=episodes, residual=True, **kwargs)
    _, info = env.reset(seed=list(range(seed0, seed0 + episodes)))
    live = np.ones(episodes, bool)
    fell = np.zeros(episodes, bool)
    fall_step = np.full(episodes, -1)
    last_jump = np.full(episodes, -10**6)
    slip = np.zeros(episodes)
    prev = None
    for t in range(steps):
        _, _, term, trunc, info = env.step(np.zeros((episodes, 12), np.float32))
        raw = info["command_raw"]
        if prev is not None:
            d = np.abs(raw - prev)
            jump = (d[:, :3].max(axis=1) > JUMP_RAD) | (d[:, 3] > JUMP_M)
            last_jump[jump & live] = t
        prev = raw.copy()
        slip[live] += info["foot_slip"][live].sum(axis=1)
        new = live & term
        fall_step[new] = t
        fell |= new
        live &= ~(term | trunc)
        if not live.any():
            break
    env.close()
    lo, hi = mean_interval(1e3 * slip)
    since = (fall_step - last_jump)[fell]
    return {
        "falls": int(fell.sum()),
        "fell_seeds": (np.flatnonzero(fell) + seed0).tolist(),
        "fall_steps": fall_step[fell].tolist(),
        "steps_since_jump": since.tolist(),
        "falls_after_jump": int(np.sum(since <= AFTER_JUMP)),
        "slip_mm": 1e3 * float(slip.mean()),
        "slip_mm_95": [lo, hi],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=128)
    ap.add_argument("--seed", type=int, default=0, help="episodes use seeds seed .. seed + episodes - 1")
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    ap.add_argument("--json", type=Path, default=Path("benchmarks/results/ik_falls.json"))
    args = ap.parse_args(argv)
    results = {}
    rows = ["| condition | filter | falls | within 30 steps of a jump | slip / episode [95 %] |", "|---|---|---|---|---|"]
    for cond in args.conditions:
        for filt in ("limit", "none"):
            t0 = time.perf_counter()
            r = run({**CONDITIONS[cond], "command_filter": filt}, args.episodes, args.seed)
            results[f"{cond}/{filt}"] = r
            print(f"{cond} filter={filt}: {r['falls']} falls {r['fell_seeds']}, slip {r['slip_mm']:.0f} mm "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
            lo, hi = r["slip_mm_95"]
            rows.append(f"| {cond} | {filt} | {r['falls']}/{args.episodes} | {r['falls_after_jump']} | "
                        f"{r['slip_mm']:.0f} mm [{lo:.0f}, {hi:.0f}] |")
    print("\n".join(rows))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"episodes": args.episodes, "seed": args.seed, "results": results}, indent=2))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
