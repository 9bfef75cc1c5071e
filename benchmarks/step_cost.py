"""What one W1 step costs: instructions in the core (callgrind) and the wall time of a call.

For the default physics, rapier's impulse joints (`a1posture.IMPULSE_JOINTS`) and the
articulated solver (`joint_model="articulated"`, 4 substeps x 8 sweeps), one env on one
thread:

* instructions per W1 step inside `Robot::step` + `Robot::write_state` (valgrind callgrind on
  the core's `w1_bench` example, 200 steps, the two functions by exact name): the core
  without Python, repeatable to about 0.01 % where wall clock is not;
* microseconds per `Simulator.step` call through Python (the median of `--repeats` runs of
  `--steps` steps), with the 1-minute load average of the machine at the time.

Writes benchmarks/results/step_cost.json, which the docs' instruction figures are checked
against (tests/test_docs_figures.py), and prints a table.

Run (needs valgrind and cargo; builds the example, then about a minute a setting):
    python benchmarks/step_cost.py [--steps 2000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import sim_sweep
from a1posture import IMPULSE_JOINTS

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "step_cost.json"
#: Each setting as Simulator kwargs and as w1_bench's arguments (`impulse` starts from
#: SimConfig::impulse_joints(), the setting IMPULSE_JOINTS states).
SETTINGS: dict[str, tuple[dict, list[str]]] = {
    "default": ({}, []),
    "impulse_joints": (dict(IMPULSE_JOINTS), ["impulse"]),
    "articulated": ({"joint_model": "articulated", "solver_iterations": 4, "pgs_iterations": 8},
                    ["articulated", "4", "8"]),
}
CALLGRIND_STEPS = 200


def w1_bench() -> Path:
    """The core's w1_bench example, built in release mode."""
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "a1posture-core", "--example", "w1_bench"],
                   cwd=REPO, check=True)
    return REPO / "target" / "release" / "examples" / "w1_bench"


def instructions(bench: Path, args: list[str]) -> float:
    """Instructions per W1 step inside Robot::step + Robot::write_state."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={Path(tmp) / 'cg.out'}",
               "--collect-atstart=no", "--toggle-collect=a1posture_core::sim::Robot::step",
               "--toggle-collect=a1posture_core::sim::Robot::write_state",
               str(bench), str(CALLGRIND_STEPS), "1", *args]
        err = subprocess.run(cmd, capture_output=True, text=True, check=True).stderr
    collected = [int(line.split(":")[-1]) for line in err.splitlines() if "Collected :" in line]
    if not collected or collected[0] == 0:
        raise RuntimeError(f"callgrind counted nothing in Robot::step / write_state: {err[-500:]}")
    return collected[0] / CALLGRIND_STEPS


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000, help="W1 steps per timed run (default 2000)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per setting (default 5)")
    ap.add_argument("--json", type=Path, default=OUT, help=f"results file (default {OUT})")
    ap.add_argument("--w1-bench", type=Path, default=None,
                    help="a built w1_bench example (default: cargo builds target/release/examples/w1_bench)")
    args = ap.parse_args(argv)
    bench = args.w1_bench or w1_bench()
    rows = {}
    for name, (kw, bench_args) in SETTINGS.items():
        count = instructions(bench, bench_args)
        rates = [sim_sweep.w1_rate(kw, args.steps) for _ in range(args.repeats)]
        rows[name] = {"settings": kw, "instructions_per_step": count,
                      "call_us": 1e6 / float(np.median(rates)), "callgrind_steps": CALLGRIND_STEPS,
                      "timed_steps": args.steps, "repeats": args.repeats}
        print(f"{name:<16} {count / 1e6:5.2f} M instructions/step  {rows[name]['call_us']:6.1f} µs/call")
    out = {"rows": rows, "load_average_1min": os.getloadavg()[0], "cpus": os.cpu_count()}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
