"""Joint speeds against the motors' velocity limits under bang-bang actions in the env.

`gym.make("A1Posture-v0", **settings)` at its defaults (or `name=value` settings), each action
entry +1 or -1 drawn from `numpy.random.default_rng(seed)` every step, for `--steps` steps from
`reset(seed=seed)` for each seed in 0..`--episodes`, resetting whenever an episode ends. The
joint rates are the privileged clean observation's (`info["observation_clean"]`, clipped at
`JOINT_SPEED_BOUND` times the limit). The table gives per joint kind the largest |q̇| / v_max,
its 99th percentile and the samples above 1.1 v_max, as `joint_speeds_mujoco.py` does for
limit-to-limit targets in MuJoCo.

Run:  .venv/bin/python benchmarks/joint_speeds_env.py [--episodes 128] [--steps 500]
      [kd=0 ...] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import a1posture  # noqa: F401  (registers A1Posture-v0)
import gymnasium as gym
import numpy as np
from a1posture import _native, spec
from joint_speeds_mujoco import summary
from tqdm import tqdm


def ratios(episodes: int, steps: int, settings: dict) -> np.ndarray:
    """(episodes · steps, 12) samples of |q̇| / v_max after each step."""
    env = gym.make("A1Posture-v0", **settings)
    seg = next(s for s in spec.OBSERVATION if s.name == "joint_vel")
    vmax = np.asarray(_native.JOINT_VELOCITY_LIMITS)
    out = []
    for seed in tqdm(range(episodes), desc="episodes", leave=False):
        rng = np.random.default_rng(seed)
        env.reset(seed=seed)
        for _ in range(steps):
            action = np.where(rng.random(env.action_space.shape) < 0.5, 1.0, -1.0).astype(np.float32)
            _, _, terminated, truncated, info = env.step(action)
            out.append(np.abs(np.asarray(info["observation_clean"])[seg.start:seg.start + seg.size]) / vmax)
            if terminated or truncated:
                env.reset()
    env.close()
    return np.array(out)


def parse_settings(pairs: list[str]) -> dict:
    out = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep:
            raise SystemExit(f"settings: expected name=value, got {pair!r}")
        lowered = value.lower()
        if lowered in ("true", "false"):
            out[name] = lowered == "true"
        else:
            try:
                out[name] = float(value)
            except ValueError:
                out[name] = value
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=128)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("settings", nargs="*", help="env settings as name=value")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    if args.steps < 1 or args.episodes < 1:
        ap.error(f"--steps and --episodes: expected positive integers, got {args.steps} and {args.episodes}")
    settings = parse_settings(args.settings)
    rows = summary(ratios(args.episodes, args.steps, settings))
    print(f"A1Posture-v0 {settings or '(defaults)'}, bang-bang actions, {args.steps} steps x {args.episodes} seeds")
    print("| joint | max |q̇|/v_max | 99 % | samples > 1.1 v_max |")
    print("|---|---|---|---|")
    for name, row in rows.items():
        print(f"| {name} | {row['max']:.2f} | {row['p99']:.2f} | {row['above_1_1']} of {row['samples']} |")
    if args.json:
        args.json.write_text(json.dumps({"settings": settings, "episodes": args.episodes, "steps": args.steps,
                                         "joints": rows}, indent=2))


if __name__ == "__main__":
    main()
