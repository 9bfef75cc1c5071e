"""Held-out random posture walk: our Simulator and coarser MuJoCo settings against rigid MuJoCo.

20 random postures (roll, pitch, yaw uniform in +-0.2 rad, height 0.28 +- 0.03 m, IK-feasible,
seed 20261216), each an instant jump of the IK targets held 1 s, from the W1 start. The
reference is MuJoCo's "rigid" setting (common.MUJOCO_CONTACT, as tests/data/mujoco_f*.npz),
made on the first run and cached in --ref. Prints the WORKLOAD.md errors (fidelity.compare) of
each Simulator setting given as JSON, and with --mujoco of MuJoCo's elliptic / impratio 100
settings at dt 0.002, 0.004, 0.005 (and without noslip at 0.005).

Run:  python benchmarks/posture_walk.py '{}' '{"joint_model": "impulse", "solver_iterations": 8, "pgs_iterations": 16, "contact_frequency": 200, "contact_prediction": 0.02}' --mujoco
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import common
import mujoco_reference
import numpy as np
from a1posture import fidelity as F
from a1posture.kinematics import posture_ik

SEED = 20261216
POSTURES = 20
HOLD = 1.0


def walk_targets() -> tuple[np.ndarray, np.ndarray]:
    """Joint targets (steps, 12) and the commands (steps, 4) of the walk."""
    rng = np.random.default_rng(SEED)
    postures = []
    while len(postures) < POSTURES:
        c = np.array(
            [
                rng.uniform(-0.2, 0.2),
                rng.uniform(-0.2, 0.2),
                rng.uniform(-0.2, 0.2),
                common.NOMINAL_HEIGHT + rng.uniform(-0.03, 0.03),
            ]
        )
        _, feasible = posture_ik(*c[:, None])
        if bool(np.asarray(feasible)[0]):
            postures.append(c)
    commands = np.repeat(np.array(postures), round(HOLD / common.CONTROL_DT), axis=0)
    q, _ = posture_ik(*commands.T)
    return np.asarray(q, dtype=np.float64), commands


def line(name: str, e: F.FidelityErrors) -> str:
    return (
        f"{name}: height {e.height * 1e3:.2f} mm, roll {e.roll * 1e3:.2f}, pitch {e.pitch * 1e3:.2f}, "
        f"yaw {e.yaw * 1e3:.2f} mrad, drift {e.drift * 1e3:.2f} mm, within {e.within()}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("settings", nargs="*", type=json.loads, help="Simulator settings (JSON)")
    parser.add_argument("--mujoco", action="store_true", help="also the coarser MuJoCo settings")
    parser.add_argument("--ref", type=Path, default=common.RESULTS_DIR / "posture_walk_ref.npz")
    args = parser.parse_args()
    if not args.ref.exists():
        targets, commands = walk_targets()
        model = common.build_mujoco_model(**common.MUJOCO_CONTACT["rigid"])
        traj = mujoco_reference.simulate(model, targets)
        args.ref.parent.mkdir(parents=True, exist_ok=True)
        mujoco_reference.save(args.ref, traj, {"commands": commands}, "rigid")
    ref = F.load_reference(args.ref)
    for settings in args.settings or [{}]:
        print(line(f"ours {json.dumps(settings)}", F.compare(F.replay(ref, **settings), ref)))
    if args.mujoco:
        rigid = common.MUJOCO_CONTACT["rigid"]
        for dt, noslip in ((0.002, 20), (0.004, 20), (0.005, 20), (0.005, 0)):
            model = common.build_mujoco_model(**{**rigid, "timestep": dt, "noslip_iterations": noslip})
            t = mujoco_reference.simulate(model, ref["joint_targets"].astype(np.float64))
            ours = {"base_pos": t["base_pos"], "base_quat": t["base_quat"]}
            print(line(f"mujoco elliptic dt {dt} noslip {noslip}", F.compare(ours, ref)))


if __name__ == "__main__":
    main()
