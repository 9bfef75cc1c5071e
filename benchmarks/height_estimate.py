"""RMS error of the controller's trunk-height estimate against the simulator's truth, per
evaluation condition, with the IK controller and with a policy.

    python benchmarks/height_estimate.py [--policy PATH] [--episodes 8] [--json out.json]

Each condition runs `--episodes` random-command episodes of 500 steps (seeds 0..N-1) in the
residual env (or the policy's evaluation env) with `evaluation.CONDITIONS`' overrides; per step it compares the estimate
(`Controller.height`, the observation's `height` segment of the noise-free sensors) with the
true trunk height (`info["posture"][3]`) and prints the RMS and largest error in mm, and the
RMS of the estimate the policy sees (from the sensors with their noise and encoder bias).
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from a1posture import A1PostureEnv, evaluation, spec

HEIGHT = next(s.start for s in spec.OBSERVATION if s.name == "height")


def measure(overrides: dict, episodes: int, policy=None) -> dict:
    kwargs = evaluation.deployment_kwargs(policy.env_kwargs) if policy is not None else {"residual": True}
    kwargs.update(overrides)
    errors, noisy = [], []
    for seed in range(episodes):
        env = A1PostureEnv(**kwargs)
        obs, _ = env.reset(seed=seed)
        for _ in range(500):
            action = policy.predict(obs)[0] if policy is not None else np.zeros(env.action_space.shape)
            obs, _, terminated, truncated, info = env.step(action)
            errors.append(float(info["observation_clean"][HEIGHT]) - float(info["posture"][3]))
            noisy.append(float(obs[HEIGHT]) - float(info["posture"][3]))
            if terminated or truncated:
                break
    e, n = np.array(errors), np.array(noisy)
    return {"steps": len(e), "rms_mm": 1e3 * float(np.sqrt(np.mean(e**2))), "max_mm": 1e3 * float(np.abs(e).max()),
            "mean_mm": 1e3 * float(e.mean()), "rms_noisy_mm": 1e3 * float(np.sqrt(np.mean(n**2)))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", default=None, help="a checkpoint load_policy reads (default: the IK controller)")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    policy = None
    if args.policy:
        from a1posture.policies import load_policy

        policy = load_policy(args.policy)
    conditions = evaluation.CONDITIONS
    rows = {}
    print("| condition | steps | RMS error, mm | mean, mm | largest, mm | RMS with the sensor noise, mm |")
    print("|---|---|---|---|---|---|")
    for name, overrides in conditions.items():
        r = measure(overrides, args.episodes, policy)
        rows[name] = r
        print(f"| {name} | {r['steps']} | {r['rms_mm']:.2f} | {r['mean_mm']:+.2f} | {r['max_mm']:.2f} | {r['rms_noisy_mm']:.2f} |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
