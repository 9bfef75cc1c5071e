"""The task's env steps/s of this build against another build of the project, in one run.

A change's cost is read as the ratio of two builds timed side by side, round by round, on the
same machine at the same moment: a figure from another day on a shared 2-core machine says
little. Each build runs in a worker process of its own that imports `a1posture` from that
build (`PYTHONPATH`), steps `A1PostureVectorEnv(num_envs, num_threads, residual=True)` with
zero actions (the IK controller tracking the drawn commands; episodes reset inside the run),
and reports env steps/s for each timed run. Rounds interleave the rows; the ratio of each
round is current / other, and the verdict is read on the median of those ratios.

Make the other build's package with, for example:

    git worktree add /tmp/base <commit>
    (cd /tmp/base && maturin build --release --out dist)
    pip install --no-deps --target runs/builds/base /tmp/base/dist/a1posture-*.whl

Run:  .venv/bin/python benchmarks/compare_builds.py --other runs/builds/base
      .venv/bin/python benchmarks/compare_builds.py --other runs/builds/base --presets nominal robust --repeats 9
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import textwrap
from pathlib import Path

import common

WORKER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    import a1posture
    from a1posture.vector import A1PostureVectorEnv

    num_envs, num_threads, preset = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    env = A1PostureVectorEnv(num_envs=num_envs, num_threads=num_threads, residual=True, randomize=preset)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(50):
        env.step(zero)
    print("ready", a1posture.__file__, flush=True)
    for line in sys.stdin:
        seconds = float(line)
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            env.step(zero)
            steps += 1
        print(steps * num_envs / (time.perf_counter() - t0), flush=True)
    """
)


class Worker:
    """One build's env in its own process, timed on request."""

    def __init__(self, build: Path | None, num_envs: int, num_threads: int, preset: str):
        env = dict(os.environ)
        if build is not None:
            env["PYTHONPATH"] = f"{build}{os.pathsep}{env.get('PYTHONPATH', '')}"
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WORKER, str(num_envs), str(num_threads), preset],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
        )
        ready = self.proc.stdout.readline().split()
        if not ready or ready[0] != "ready":
            raise RuntimeError(f"the worker for {build or 'this build'} did not start (see its stderr above)")
        self.module = ready[1]

    def run(self, seconds: float) -> float:
        self.proc.stdin.write(f"{seconds}\n")
        self.proc.stdin.flush()
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--other", type=Path, required=True, help="directory holding the other build's a1posture package")
    parser.add_argument("--label", default=None, help="name of the other build in the table (default: the directory's name)")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--num-threads", type=int, default=2)
    parser.add_argument("--presets", nargs="+", default=["nominal"], choices=["nominal", "robust"])
    parser.add_argument("--seconds", type=float, default=2.0, help="duration of one timed run (s)")
    parser.add_argument("--repeats", type=int, default=7, help="interleaved rounds")
    parser.add_argument("--threshold", type=float, default=0.95, help="the least acceptable current / other ratio")
    parser.add_argument("--json", type=Path, default=common.RESULTS_DIR / "compare_builds.json")
    args = parser.parse_args(argv)
    if not (args.other / "a1posture").is_dir():
        parser.error(f"--other: expected a directory with an a1posture package in it, got {args.other}")
    other = args.label or args.other.name
    rows: dict[str, dict] = {}
    workers: dict[tuple[str, str], Worker] = {}
    try:
        for preset in args.presets:
            for name, build in (("current", None), (other, args.other.resolve())):
                workers[(preset, name)] = Worker(build, args.num_envs, args.num_threads, preset)
                print(f"{preset} / {name}: {workers[(preset, name)].module}")
        samples = {key: [] for key in workers}
        loads = []
        for r in range(args.repeats):
            loads.append(os.getloadavg()[0])
            line = []
            for key, w in workers.items():
                samples[key].append(w.run(args.seconds))
                line.append(f"{key[0]}/{key[1]} {samples[key][-1]:,.0f}")
            print(f"round {r + 1}/{args.repeats} (load {loads[-1]:.2f}): " + ", ".join(line))
    finally:
        for w in workers.values():
            w.close()
    headers = ["preset", "current env steps/s", f"{other} env steps/s", "current / other (per-round median)",
               "of medians", f">= {args.threshold}"]
    table = []
    for preset in args.presets:
        cur, oth = samples[(preset, "current")], samples[(preset, other)]
        per_round = statistics.median(c / o for c, o in zip(cur, oth))
        of_medians = statistics.median(cur) / statistics.median(oth)
        rows[preset] = {"current": cur, other: oth, "ratio_per_round_median": per_round,
                        "ratio_of_medians": of_medians, "met": per_round >= args.threshold}
        table.append([preset, f"{statistics.median(cur):,.0f}", f"{statistics.median(oth):,.0f}",
                      f"{per_round:.3f}", f"{of_medians:.3f}", "met" if per_round >= args.threshold else "NOT met"])
    print(f"\nA1PostureVectorEnv, {args.num_envs} envs x {args.num_threads} threads, IK controller, "
          f"{args.repeats} interleaved rounds of {args.seconds:g} s:")
    common.print_table(headers, table)
    common.write_json(args.json, {
        "num_envs": args.num_envs, "num_threads": args.num_threads, "seconds": args.seconds,
        "repeats": args.repeats, "other": other, "other_path": str(args.other), "load_per_round": loads,
        "threshold": args.threshold, "rows": rows,
    })
    return 0 if all(r["met"] for r in rows.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
