"""Joint-limit overshoot under bang-bang targets: a1posture against rigid MuJoCo.

Every joint's target jumps between its lower and upper limit every `--hold` control steps
(default 5, i.e. 0.1 s), starting from the W1 stand, for `--seconds` (default 10). The
overshoot of a joint is how far its angle goes past the nearer limit; the table gives the
largest over time per joint kind (hip, thigh, calf) and over all joints. Both engines get
the same targets at 50 Hz:

* a1posture: `Simulator` with its defaults (and `--joint-model multibody` for the other
  joint model);
* MuJoCo: the project's model (`common.build_mujoco_model`, with the physics default's rotor
  inertia and torque–speed curve) in the rigid fidelity setting
  (`common.MUJOCO_CONTACT["rigid"]`: elliptic cone, impratio 100, 20 noslip iterations,
  solref 0.005, dt 0.0005), URDF limits active with MuJoCo's default limit softness.

Run:  .venv/bin/python benchmarks/limit_overshoot.py [--hold 5] [--seconds 10] [--json out.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import common
import numpy as np

KINDS = ("hip", "thigh", "calf")


def bang_bang(lower: np.ndarray, upper: np.ndarray, steps: int, hold: int) -> np.ndarray:
    """(steps, 12) targets: the upper limit for `hold` steps, then the lower one, and so on."""
    phase = (np.arange(steps) // hold) % 2
    return np.where(phase[:, None] == 0, upper[None, :], lower[None, :])


def overshoot(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Per joint, the largest excursion past a limit over the trajectory q (steps, 12), rad."""
    return np.maximum(np.maximum(q - upper, lower - q), 0.0).max(axis=0)


def run_ours(targets: np.ndarray, joint_model: str | None) -> np.ndarray:
    import a1posture

    # The impulse and motor-row multibody models at their calibrated setting; the default
    # (multibody_implicit) at its own.
    if joint_model in ("impulse", "multibody"):
        physics = {**a1posture.IMPULSE_JOINTS, "joint_model": joint_model}
    else:
        physics = {} if joint_model is None else {"joint_model": joint_model}
    sim = a1posture.Simulator(num_envs=1, num_threads=1, **physics)
    sim.reset(common.BASE_HEIGHT, common.STAND)
    return np.array([sim.step(t)["joint_pos"][0] for t in targets])


def run_mujoco(targets: np.ndarray) -> np.ndarray:
    import mujoco

    model = common.build_mujoco_model(**common.MUJOCO_CONTACT["rigid"], armature=common.default_armature())
    data = mujoco.MjData(model)
    common.mujoco_reset(model, data)
    substeps = round(common.CONTROL_DT / model.opt.timestep)
    out = np.empty_like(targets)
    for k, t in enumerate(targets):
        data.ctrl[:] = t
        for _ in range(substeps):
            common.mujoco_motor_step(model, data)
        out[k] = data.qpos[7:19]
    return out


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits of the 12 joints, read from the project's URDF."""
    import xml.etree.ElementTree as ET

    root = ET.parse(common.MODEL_PATH).getroot()
    limits = {j.get("name"): j.find("limit") for j in root.iter("joint")}
    lower = np.array([float(limits[n].get("lower")) for n in common.JOINT_NAMES])
    upper = np.array([float(limits[n].get("upper")) for n in common.JOINT_NAMES])
    return lower, upper


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hold", type=int, default=5, help="control steps per target (default 5)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument(
        "--joint-model", choices=["multibody_implicit", "impulse", "multibody", "both", "all"], default="all"
    )
    parser.add_argument("--no-mujoco", action="store_true")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    lower, upper = joint_limits()
    steps = int(round(args.seconds / common.CONTROL_DT))
    targets = bang_bang(lower, upper, steps, args.hold)
    runs: dict[str, np.ndarray] = {}
    models = {"both": ["impulse", "multibody"], "all": ["multibody_implicit", "impulse", "multibody"]}.get(
        args.joint_model, [args.joint_model]
    )
    for jm in models:
        runs[f"a1posture {jm}"] = run_ours(targets, jm)
    if not args.no_mujoco:
        runs["MuJoCo rigid"] = run_mujoco(targets)

    rows, payload = [], {}
    for name, q in runs.items():
        per_joint = overshoot(q, lower, upper)
        kinds = [float(per_joint[k::3].max()) for k in range(3)]
        rows.append([name, *kinds, float(per_joint.max()), bool(np.isfinite(q).all())])
        payload[name] = {"per_joint": per_joint.tolist(), **dict(zip(KINDS, kinds)), "max": float(per_joint.max())}
    print(f"bang-bang between the limits every {args.hold} control steps, {args.seconds:g} s; overshoot, rad")
    common.print_table(["engine", "hip", "thigh", "calf", "max", "finite"], rows)
    if args.json is not None:
        common.write_json(args.json, {"hold": args.hold, "seconds": args.seconds, "overshoot_rad": payload})


if __name__ == "__main__":
    main()
