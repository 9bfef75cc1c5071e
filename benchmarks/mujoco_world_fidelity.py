"""The MuJoCo world (a1posture.mujoco.MujocoWorld) on F1-F3 at several physics steps.

Feeds each scenario's joint targets (tests/data/mujoco_f*.npz) to the world at each
physics_dt and to the default rapier simulator, and prints the fidelity errors of the world
against its converged reference (the same MuJoCo setting at dt 0.0005) and against rapier,
with the control steps per second of each replay (one process, the machine's load aside).

Run:  .venv/bin/python benchmarks/mujoco_world_fidelity.py [--dt 0.004 0.0025 0.002]
"""

from __future__ import annotations

import argparse
import time

import common
import numpy as np
from a1posture import fidelity as F
from a1posture.mujoco import MujocoWorld


def replay(world: MujocoWorld, ref: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], float]:
    world.reset(0, posture=(0.0, 0.0, 0.0, float(ref["base_height"])), joint_pos=ref["start_joint_pos"])
    pos, quat = [], []
    t0 = time.perf_counter()
    for target in ref["joint_targets"].astype(np.float64):
        world.step(target, float(ref["kp"]), float(ref["kd"]))
        truth = world.truth()
        pos.append(truth["base_pos"])
        quat.append(truth["base_quat"])
    rate = len(pos) / (time.perf_counter() - t0)
    return {"base_pos": np.array(pos), "base_quat": np.array(quat)}, rate


def cells(e: F.FidelityErrors) -> str:
    mark = lambda k, v: f"{v:.1f}" + ("!" if getattr(e, k) > F.TOLERANCES[k] else "")
    return "/".join(mark(k, 1000 * getattr(e, k)) for k in ("height", "roll", "pitch", "yaw", "drift"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dt", type=float, nargs="+", default=[0.004, 0.0025, 0.002])
    args = ap.parse_args()
    refs = {n: F.load_reference(common.DATA_DIR / f"mujoco_{n}.npz") for n in ("f1", "f2", "f3")}
    rapier = {n: {**F.replay(r), "control_dt": r["control_dt"]} for n, r in refs.items()}
    rows = []
    for dt in args.dt:
        world = MujocoWorld(physics_dt=dt)
        row: list[object] = [f"{dt:g}"]
        within_ref = within_rapier = True
        rates = []
        for name, ref in refs.items():
            ours, rate = replay(world, ref)
            a, b = F.compare(ours, ref), F.compare(ours, rapier[name])
            within_ref &= a.within()
            within_rapier &= b.within()
            rates.append(rate)
            row += [cells(a), cells(b)]
        row += ["yes" if within_ref else "no", "yes" if within_rapier else "no", f"{np.median(rates):.0f}"]
        rows.append(row)
    head = ["physics_dt"]
    for name in refs:
        head += [f"{name.upper()} vs reference", f"{name.upper()} vs rapier"]
    head += ["within vs reference", "within vs rapier", "control steps/s"]
    print("errors h/roll/pitch/yaw/drift in mm / mrad / mrad / mrad / mm; ! = out of tolerance")
    common.print_table(head, rows)


if __name__ == "__main__":
    main()
