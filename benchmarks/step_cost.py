"""What one W1 step costs: instructions in the core (callgrind) and the wall time of a call.

For the default physics, rapier's impulse joints (`a1posture.IMPULSE_JOINTS`) and the
articulated solver (`joint_model="articulated"`, 4 substeps x 8 sweeps), one env on one
thread:

* instructions per W1 step inside `Robot::step` + `Robot::write_state` (valgrind callgrind,
  `sim_sweep.callgrind`, 200 steps): the core without Python, repeatable to about 0.01 %
  where wall clock is not;
* microseconds per `Simulator.step` call through Python (the median of `--repeats` runs of
  `--steps` steps), with the 1-minute load average of the machine at the time.

Writes benchmarks/results/step_cost.json, which the docs' instruction figures are checked
against (tests/test_docs_figures.py), and prints a table.

Run (needs valgrind; about a minute a setting):
    python benchmarks/step_cost.py [--steps 2000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np
import sim_sweep
from a1posture import IMPULSE_JOINTS

OUT = Path(__file__).resolve().parent / "results" / "step_cost.json"
SETTINGS: dict[str, dict] = {
    "default": {},
    "impulse_joints": dict(IMPULSE_JOINTS),
    "articulated": {"joint_model": "articulated", "solver_iterations": 4, "pgs_iterations": 8},
}
CALLGRIND_STEPS = 200


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000, help="W1 steps per timed run (default 2000)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per setting (default 5)")
    ap.add_argument("--json", type=Path, default=OUT, help=f"results file (default {OUT})")
    args = ap.parse_args(argv)
    rows = {}
    for name, kw in SETTINGS.items():
        instructions = sim_sweep.callgrind(kw, CALLGRIND_STEPS)
        if instructions is None:
            print("valgrind (callgrind) did not run; install valgrind", file=sys.stderr)
            return 1
        rates = [sim_sweep.w1_rate(kw, args.steps) for _ in range(args.repeats)]
        rows[name] = {"settings": kw, "instructions_per_step": instructions,
                      "call_us": 1e6 / float(np.median(rates)), "callgrind_steps": CALLGRIND_STEPS,
                      "timed_steps": args.steps, "repeats": args.repeats}
        print(f"{name:<16} {instructions / 1e6:5.2f} M instructions/step  {rows[name]['call_us']:6.1f} µs/call")
    out = {"rows": rows, "load_average_1min": os.getloadavg()[0], "cpus": os.cpu_count()}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
