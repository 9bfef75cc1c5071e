"""Sweep the rapier simulator's physics settings: fidelity against MuJoCo and W1 speed.

For each setting (joint model x physics dt x solver iterations x internal PGS iterations x
contact softness, plus a few friction-model and PD-discretisation rows) this measures

* fidelity: `a1posture.fidelity` replays of the MuJoCo references F1-F3 (tests/data/
  mujoco_f{1,2,3}.npz, the "rigid" MuJoCo setting of benchmarks/mujoco_reference.py) and
  their errors against WORKLOAD.md's tolerances (height 5 mm RMS, roll / pitch 10 mrad RMS,
  yaw 20 mrad RMS, drift 1 cm); the errors against WORKLOAD.md's own MuJoCo setup
  (tests/data/mujoco_workload_f*.npz) are recorded beside them for information;
* speed: W1 (stand-and-squat, one env, one thread, `Simulator.step`, Python included),
  env steps/s, median of `--repeats` runs interleaved over the settings so that the load of
  the shared machine hits every setting alike; the 1-minute load average is recorded;
* optionally (`--callgrind`, needs valgrind) instructions per W1 step inside
  `Robot::step` + `Robot::write_state` (the core without Python), which is repeatable where
  wall-clock is not (for the settings within tolerance and the pre-sweep default;
  `--callgrind-all` for every setting).

It prints a table, writes benchmarks/results/sim_sweep.json and names the fastest setting
within every tolerance (by instructions per step when measured, else by steps/s).

Run (after building the extension, see docs/physics.md):
    python benchmarks/sim_sweep.py                     # the grid, fidelity + speed
    python benchmarks/sim_sweep.py --callgrind         # + instructions per step
    python benchmarks/sim_sweep.py --quick             # a handful of settings
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"
RESULTS = REPO / "benchmarks" / "results"
STAND = np.tile([0.0, 0.83, -1.66], 4)
THIGH = [1, 4, 7, 10]

STIFF = {"contact_frequency": 200.0, "contact_damping_ratio": 1.0}
RAPIER_SOFT = {"contact_frequency": 60.0, "contact_damping_ratio": 10.0}  # rapier's static default


def grid(quick: bool) -> list[dict]:
    """The settings to sweep, each a dict of Simulator keyword arguments."""
    rows: list[dict] = []

    def add(**kw):
        # Every row names every swept setting, so a change of SimConfig::default() cannot
        # change what a row measures.
        kw = {"coulomb_friction": False, "explicit_pd_spring": True, "contact_prediction": 0.02, **kw}
        if kw not in rows:
            rows.append(kw)

    # The pre-sweep default (rapier's motor discretisation, soft contacts, one step).
    add(joint_model="multibody", physics_dt=0.02, solver_iterations=1, pgs_iterations=16,
        explicit_pd_spring=False, **RAPIER_SOFT)
    if quick:
        add(joint_model="multibody", physics_dt=0.02, solver_iterations=5, pgs_iterations=8, **STIFF)
        add(joint_model="impulse", physics_dt=0.02, solver_iterations=8, pgs_iterations=16,
            coulomb_friction=True, **STIFF)
        add(joint_model="impulse", physics_dt=0.02, solver_iterations=9, pgs_iterations=16, **STIFF)
        add(joint_model="impulse", physics_dt=0.02, solver_iterations=10, pgs_iterations=16, **STIFF)
        return rows
    for soft in (RAPIER_SOFT, STIFF):
        # Multibody: one physics step per control step with k substeps ("solver iterations"),
        # or a finer physics step.
        for si in (1, 2, 4, 5, 6, 8):
            for pgs in (4, 8, 16):
                add(joint_model="multibody", physics_dt=0.02, solver_iterations=si, pgs_iterations=pgs, **soft)
        for dt in (0.01, 0.005, 0.002):
            add(joint_model="multibody", physics_dt=dt, solver_iterations=1, pgs_iterations=16, **soft)
        # Impulse joints need many PGS iterations to hold the joints together.
        for si in (1, 4, 6, 8, 9, 10):
            for pgs in (8, 16, 24):
                add(joint_model="impulse", physics_dt=0.02, solver_iterations=si, pgs_iterations=pgs, **soft)
        add(joint_model="impulse", physics_dt=0.002, solver_iterations=1, pgs_iterations=16, **soft)
    for cf, zeta in ((100.0, 1.0), (400.0, 1.0), (200.0, 0.5)):
        add(joint_model="multibody", physics_dt=0.02, solver_iterations=6, pgs_iterations=8,
            contact_frequency=cf, contact_damping_ratio=zeta)
        add(joint_model="impulse", physics_dt=0.02, solver_iterations=9, pgs_iterations=16,
            contact_frequency=cf, contact_damping_ratio=zeta)
    # Friction model (rigid-body contacts only) and the PD discretisation.
    for si in (8, 9):
        add(joint_model="impulse", physics_dt=0.02, solver_iterations=si, pgs_iterations=16,
            coulomb_friction=True, **STIFF)
    add(joint_model="impulse", physics_dt=0.02, solver_iterations=9, pgs_iterations=16,
        explicit_pd_spring=False, **STIFF)
    add(joint_model="multibody", physics_dt=0.02, solver_iterations=6, pgs_iterations=8,
        explicit_pd_spring=False, **STIFF)
    add(joint_model="multibody", physics_dt=0.005, solver_iterations=1, pgs_iterations=16,
        explicit_pd_spring=False, **RAPIER_SOFT)
    # The multibody with its motors in its dynamics: substeps, contact stiffness and the
    # prediction distance (a calf within 2 cm of the floor in W1 is a speculative row).
    for si in (2, 3, 4, 6):
        for cf in (100.0, 200.0):
            for pred in (0.0125, 0.02):
                add(joint_model="multibody_implicit", physics_dt=0.02, solver_iterations=si,
                    pgs_iterations=4, contact_frequency=cf, contact_damping_ratio=1.0,
                    contact_prediction=pred)
    return rows


def label(kw: dict) -> str:
    parts = [
        kw["joint_model"][:5],
        f"dt {kw['physics_dt']:g}",
        f"si {kw['solver_iterations']}",
        f"pgs {kw['pgs_iterations']}",
        f"{kw['contact_frequency']:g}Hz/{kw['contact_damping_ratio']:g}",
        f"pred {kw['contact_prediction'] * 1e3:g}mm",
    ]
    parts.append("coulomb" if kw.get("coulomb_friction") else "simplified")
    if kw.get("explicit_pd_spring") is False:
        parts.append("rapier-PD")
    return " ".join(parts)


def fidelity(kw: dict, prefix: str) -> dict:
    from a1posture import fidelity as F

    out = {}
    for n in (1, 2, 3):
        ref = F.load_reference(DATA / f"{prefix}_f{n}.npz")
        e = F.compare(F.replay(ref, **kw), ref)
        out[f"F{n}"] = {**e.as_dict(), "within": e.within()}
    return out


def w1_rate(kw: dict, steps: int) -> float:
    from a1posture import Simulator

    sim = Simulator(1, 1, **kw)
    sim.reset(0.32)
    targets = STAND.copy()
    t0 = time.perf_counter()
    for k in range(steps):
        targets[THIGH] = STAND[THIGH] + 0.1 * np.sin(np.pi * 0.02 * k)
        sim.step(targets)
    return steps / (time.perf_counter() - t0)


def callgrind(kw: dict, steps: int) -> float | None:
    """Instructions per W1 step inside Robot::step + Robot::write_state (valgrind callgrind)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        cmd = [
            "valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", "--collect-atstart=no",
            "--toggle-collect=*sim*Robot*step*", "--toggle-collect=*sim*Robot*write_state*",
            sys.executable, __file__, "--w1-only", json.dumps(kw), str(steps),
        ]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        except (FileNotFoundError, subprocess.TimeoutExpired):
            return None
        for line in proc.stderr.splitlines():
            if "Collected :" in line:
                return int(line.split(":")[-1]) / steps
    return None


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--w1-only":  # the callgrind child
        w1_rate(json.loads(sys.argv[2]), int(sys.argv[3]))
        return
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a handful of settings")
    parser.add_argument("--repeats", type=int, default=3, help="W1 timing repeats (median)")
    parser.add_argument("--steps", type=int, default=500, help="W1 steps per timing run")
    parser.add_argument(
        "--callgrind",
        action="store_true",
        help="also count instructions per step (settings within tolerance and the pre-sweep default)",
    )
    parser.add_argument("--callgrind-all", action="store_true", help="count instructions for every setting")
    parser.add_argument("--callgrind-steps", type=int, default=200)
    parser.add_argument("--out", type=Path, default=RESULTS / "sim_sweep.json")
    args = parser.parse_args()

    settings = grid(args.quick)
    print(f"{len(settings)} settings; fidelity against {DATA}/mujoco_f*.npz", flush=True)
    results = []
    for kw in settings:
        t0 = time.perf_counter()
        fid = fidelity(kw, "mujoco")
        fid_workload = fidelity(kw, "mujoco_workload")
        results.append({
            "settings": kw,
            "label": label(kw),
            "fidelity": fid,
            "fidelity_vs_workload_mujoco": fid_workload,
            "within": all(v["within"] for v in fid.values()),
        })
        print(f"  {label(kw):48s} {'OK  ' if results[-1]['within'] else 'fail'} "
              f"({time.perf_counter() - t0:.1f} s)", flush=True)
    rates: list[list[float]] = [[] for _ in settings]
    loads = []
    for _ in range(args.repeats):
        loads.append(os.getloadavg()[0])
        for i, kw in enumerate(settings):
            rates[i].append(w1_rate(kw, args.steps))
    for r, samples in zip(results, rates):
        r["w1_steps_per_s"] = float(np.median(samples))
        r["w1_samples"] = samples
    args.callgrind = args.callgrind or args.callgrind_all
    if args.callgrind:
        for i, r in enumerate(results):
            if not (args.callgrind_all or r["within"] or i == 0):
                continue
            r["instructions_per_step"] = callgrind(r["settings"], args.callgrind_steps)
            print(f"  callgrind {r['label']}: {r['instructions_per_step']}", flush=True)

    def cell(e: dict) -> str:
        return (f"{1e3 * e['height']:.1f}/{1e3 * e['roll']:.1f}/{1e3 * e['pitch']:.1f}/"
                f"{1e3 * e['yaw']:.1f}/{1e3 * e['drift']:.1f}{'' if e['within'] else '!'}")

    print(f"\nW1 one env one thread (Python Simulator), median of {args.repeats}; "
          f"1-min load average during timing {min(loads):.1f}-{max(loads):.1f} on {os.cpu_count()} cores")
    print("errors h/r/p/y/d in mm/mrad/mrad/mrad/mm against the rigid MuJoCo reference; ! = out of tolerance\n")
    header = "| setting | F1 | F2 | F3 | within | W1 steps/s |" + (" instr/step |" if args.callgrind else "")
    print(header)
    print("|" + "|".join(["---"] * (header.count("|") - 1)) + "|")
    for r in results:
        f = r["fidelity"]
        row = (f"| {r['label']} | {cell(f['F1'])} | {cell(f['F2'])} | {cell(f['F3'])} | "
               f"{'yes' if r['within'] else 'no'} | {r['w1_steps_per_s']:.0f} |")
        if args.callgrind:
            ins = r.get("instructions_per_step")
            row += f" {ins / 1e6:.2f} M |" if ins else " — |"
        print(row)
    passing = [r for r in results if r["within"]]
    best = None
    if passing:
        if args.callgrind and all(r.get("instructions_per_step") for r in passing):
            best = min(passing, key=lambda r: r["instructions_per_step"])
            how = "fewest instructions per step"
        else:
            best = max(passing, key=lambda r: r["w1_steps_per_s"])
            how = "most W1 steps/s"
        print(f"\nfastest setting within every tolerance ({how}): {best['label']}")
        print(f"  {json.dumps(best['settings'])}")
    else:
        print("\nno setting is within every tolerance")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "cpus": os.cpu_count(),
        "load_average_during_timing": loads,
        "repeats": args.repeats,
        "steps": args.steps,
        "results": results,
        "fastest_within_tolerance": best["settings"] if best else None,
    }, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
