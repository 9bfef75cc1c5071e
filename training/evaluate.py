"""Evaluate posture-tracking policies on the fixed evaluation set and compare them.

    python training/evaluate.py --policy baseline
    python training/evaluate.py --policy baseline --policy training/checkpoints/residual_ppo.zip

`baseline` is the analytic IK controller (the zero action of the residual env). Any other
value is a checkpoint loaded with `a1posture.policies.load_policy`, run in the env it was
trained in. Prints a table (one row per policy, pooled over the set), writes JSON with the
per-episode metrics and a PNG of command against measured posture for one episode per
policy.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from a1posture import evaluation

COLUMNS = [
    ("rms_roll_deg", "RMS roll°", "{:.2f}"),
    ("rms_pitch_deg", "RMS pitch°", "{:.2f}"),
    ("rms_yaw_deg", "RMS yaw°", "{:.2f}"),
    ("max_roll_deg", "max roll°", "{:.1f}"),
    ("max_pitch_deg", "max pitch°", "{:.1f}"),
    ("max_yaw_deg", "max yaw°", "{:.1f}"),
    ("rms_height_mm", "RMS h mm", "{:.1f}"),
    ("fall_rate", "falls", "{:.0%}"),
    ("foot_slip_mm", "slip mm", "{:.1f}"),
    ("mean_torque_nm", "|τ| N·m", "{:.2f}"),
]


def load(spec: str):
    """(label, policy or None, env kwargs) for a --policy value."""
    if spec == "baseline":
        return "IK baseline", None, {"residual": True}
    from a1posture.policies import load_policy

    policy = load_policy(spec)
    return Path(spec).stem, policy, dict(policy.env_kwargs)


def table(rows: list[tuple[str, dict]]) -> str:
    head = ["policy"] + [c[1] for c in COLUMNS]
    body = [[label] + [fmt.format(summary[key]) for key, _, fmt in COLUMNS] for label, summary in rows]
    widths = [max(len(r[i]) for r in [head] + body) for i in range(len(head))]
    line = lambda r: "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
    return "\n".join([line(head), "  ".join("-" * w for w in widths)] + [line(r) for r in body])


def plot(traces: dict[str, dict[str, np.ndarray]], episode: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    labels = ["roll (deg)", "pitch (deg)", "yaw (deg)", "height (mm)"]
    scale = [np.degrees(1.0)] * 3 + [1000.0]
    first = next(iter(traces.values()))
    t = np.arange(len(first["command"])) * 0.02
    for k, ax in enumerate(axes):
        ax.plot(t, first["command"][:, k] * scale[k], "k--", lw=1.5, label="command")
        for label, tr in traces.items():
            tt = np.arange(len(tr["posture"])) * 0.02
            ax.plot(tt, tr["posture"][:, k] * scale[k], lw=1.2, label=label)
        ax.set_ylabel(labels[k])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"A1Posture-v0, episode '{episode}': command vs measured")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append", help="'baseline' or a checkpoint path; repeat to compare")
    ap.add_argument("--episodes", type=int, default=8, help="seeded random episodes besides the named scenarios")
    ap.add_argument("--seed", type=int, default=12345, help="seed of the random episodes")
    ap.add_argument("--episode", default="combined", help="episode plotted in the PNG")
    ap.add_argument("--json", type=Path, default=Path("runs/eval/evaluation.json"), help="where to write JSON")
    ap.add_argument("--plot", type=Path, default=Path("runs/eval/evaluation.png"), help="where to write the PNG")
    ap.add_argument("--threads", type=int, default=None, help="worker threads (default: all cores)")
    ap.add_argument("--per-episode", action="store_true", help="also print one row per episode")
    args = ap.parse_args(argv)
    specs = args.policy or ["baseline"]
    if args.episodes < 0:
        ap.error(f"--episodes: expected >= 0, got {args.episodes}")

    schedules = evaluation.evaluation_set(args.episodes, args.seed)
    if args.episode not in schedules:
        ap.error(f"--episode: expected one of {sorted(schedules)}, got {args.episode!r}")
    rows, traces, report = [], {}, {}
    for spec in specs:
        label, policy, env_kwargs = load(spec)
        t0 = time.perf_counter()
        metrics, trace = evaluation.evaluate(
            policy, env_kwargs, schedules, seed=args.seed, num_threads=args.threads, record=args.episode
        )
        wall = time.perf_counter() - t0
        summary = evaluation.summarize(metrics)
        rows.append((label, summary))
        traces[label] = trace
        report[label] = {"spec": spec, "env_kwargs": env_kwargs, "summary": summary,
                         "episodes": evaluation.to_json(metrics), "wall_seconds": wall}
        print(f"evaluated {label}: {len(metrics)} episodes, {sum(m.steps for m in metrics)} steps in {wall:.1f} s",
              file=sys.stderr)
        if args.per_episode:
            print(table([(f"{label}:{m.name}", evaluation.summarize([m])) for m in metrics]))
            print()

    print(f"A1Posture-v0 evaluation set: {len(schedules)} episodes ({', '.join(evaluation.named_scenarios())}"
          f" + {args.episodes} random, seed {args.seed})")
    print(table(rows))
    if len(rows) > 1:
        base = rows[0][1]
        for label, s in rows[1:]:
            d_o = 1 - s["rms_orientation_deg"] / max(base["rms_orientation_deg"], 1e-12)
            d_h = 1 - s["rms_height_mm"] / max(base["rms_height_mm"], 1e-12)
            print(f"{label} vs {rows[0][0]}: RMS orientation error {d_o:+.0%} lower, RMS height error {d_h:+.0%} lower")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2))
    plot(traces, args.episode, args.plot)
    print(f"wrote {args.json} and {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
