"""Joint speeds against the motors' velocity limits under limit-to-limit targets, in MuJoCo.

The scenario of the core's `examples/joint_speeds.rs`: each joint's target is its lower or its
upper limit, redrawn every control step (50 Hz), for `--steps` control steps on each of
`--robots` robots (seeds 0..robots) standing at the W1 start, default gains. The world is
`a1posture.mujoco.MujocoWorld` with the physics default's motors (rotor inertia and
torque–speed curve, applied at every MuJoCo step). The table gives per joint kind the largest
|q̇| / v_max over every control step's end, its 99th percentile and the samples above 1.1 v_max.
`--joint-damping D --joint-friction F` add passive damping (D for thighs and calves, D / 2 for
hips, N·m·s/rad) and friction loss (N·m) to every joint, as MuJoCo Menagerie's A1 has (2 and 0.2).

Run:  .venv/bin/python benchmarks/joint_speeds_mujoco.py [--steps 500] [--robots 32]
      [--joint-damping 2 --joint-friction 0.2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from a1posture import _native
from a1posture.mujoco import Conditions, MujocoWorld
from tqdm import tqdm

KINDS = ("hip", "thigh", "calf")


def ratios(steps: int, robots: int, joint_damping: float, joint_friction: float) -> np.ndarray:
    """(robots · steps, 12) samples of |q̇| / v_max at the end of each control step."""
    world = MujocoWorld()
    conditions = Conditions(
        joint_damping=np.tile([joint_damping / 2, joint_damping, joint_damping], 4),
        joint_friction=joint_friction,
    )
    stand = np.asarray(_native.STANDING_POSE)
    out = []
    for seed in tqdm(range(robots), desc="robots", leave=False):
        rng = np.random.default_rng(seed)
        world.reset(seed=None, conditions=conditions, posture=[0.0, 0.0, 0.0, 0.32], joint_pos=stand)
        for _ in range(steps):
            targets = np.where(rng.random(12) < 0.5, world.upper, world.lower)
            out.append(np.abs(world.step(targets)["dq"]) / world.velocity_limits)
    return np.array(out)


def summary(r: np.ndarray) -> dict[str, dict[str, float]]:
    rows = {}
    for k, name in enumerate(KINDS):
        x = r[:, k::3].ravel()
        rows[name] = {
            "max": float(x.max()),
            "p99": float(np.percentile(x, 99)),
            "above_1_1": int((x > 1.1).sum()),
            "samples": int(x.size),
        }
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--robots", type=int, default=32)
    ap.add_argument("--joint-damping", type=float, default=0.0)
    ap.add_argument("--joint-friction", type=float, default=0.0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    if args.steps < 1 or args.robots < 1:
        ap.error(f"--steps and --robots: expected positive integers, got {args.steps} and {args.robots}")
    rows = summary(ratios(args.steps, args.robots, args.joint_damping, args.joint_friction))
    print(f"MuJoCo, limit-to-limit targets, {args.steps} control steps x {args.robots} robots; "
          f"passive damping {args.joint_damping:g}, friction loss {args.joint_friction:g}")
    print("| joint | max |q̇|/v_max | 99 % | samples > 1.1 v_max |")
    print("|---|---|---|---|")
    for name, row in rows.items():
        print(f"| {name} | {row['max']:.2f} | {row['p99']:.2f} | {row['above_1_1']} of {row['samples']} |")
    if args.json:
        args.json.write_text(json.dumps({"settings": vars(args) | {"json": str(args.json)}, "joints": rows}, indent=2))


if __name__ == "__main__":
    main()
