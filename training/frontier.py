"""Goal error against foot slip: the feedback controller's frontier and policies as points.

    python training/frontier.py                                        # the frontier alone
    python training/frontier.py --policy training/checkpoints/residual_ppo --policy baseline

A faster command filter follows the goal sooner and slides the feet more. The feedback
controller (`a1posture.policies.FeedbackController`, its shipped gains) behind the default
filter's rate and acceleration limits times F, for each F of `--factors`, traces that trade:
its frontier. `--axes` scales only some axes' limits (`--axes yaw`: the yaw pace alone),
`--own-filter` the controller's own filter instead of the env's default. Each `--policy` (as `training/evaluate.py` takes them) is a point beside it. A
learnt policy earns its place by lying below the frontier: less goal error at the same slip.

Runs on the evaluation set of `training/evaluate.py` (`--episodes`, `--seed`) under each of
`--conditions`, prints a table per condition and writes a figure (goal RMS orientation and
goal RMS height against mean foot slip per episode, one column per condition) and JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from a1posture import evaluation
from a1posture.policies import FeedbackController
from evaluate import load  # training/evaluate.py, beside this script

DEFAULT_FACTORS = (0.5, 1.0, 2.0, 4.0)


def point(policy, env_kwargs: dict, condition: str, schedules: dict, seed: int, threads: int | None) -> dict:
    overrides = evaluation.CONDITIONS[condition]
    metrics, _ = evaluation.evaluate(policy, {**env_kwargs, **overrides}, schedules, seed=seed,
                                     num_threads=threads, overrides=overrides)
    s = evaluation.summarize(metrics)
    ci = evaluation.bootstrap_intervals(metrics)
    keys = ("goal_rms_orientation_deg", "goal_rms_height_mm", "foot_slip_mm", "fall_rate",
            "rms_orientation_deg", "rms_height_mm")
    return {**{k: s[k] for k in keys}, "intervals_95": {k: list(ci[k]) for k in keys if k in ci}}


def figure(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions = list(report)
    fig, axes = plt.subplots(2, len(conditions), figsize=(5.2 * len(conditions), 7.5), squeeze=False)
    for col, condition in enumerate(conditions):
        front = report[condition]["frontier"]
        for row, (key, unit) in enumerate((("goal_rms_orientation_deg", "goal RMS orientation (deg)"),
                                           ("goal_rms_height_mm", "goal RMS height (mm)"))):
            ax = axes[row, col]
            xs = [p["foot_slip_mm"] for p in front]
            ys = [p[key] for p in front]
            ax.plot(xs, ys, "o-", color="tab:blue", label="feedback, filter x F")
            for p in front:
                ax.annotate(f"x{p['factor']:g}", (p["foot_slip_mm"], p[key]), textcoords="offset points",
                            xytext=(4, 4), fontsize=7, color="tab:blue")
            for k, (label, p) in enumerate(report[condition]["points"].items()):
                lo, hi = p["intervals_95"][key]
                slo, shi = p["intervals_95"]["foot_slip_mm"]
                ax.errorbar([p["foot_slip_mm"]], [p[key]], yerr=[[p[key] - lo], [hi - p[key]]],
                            xerr=[[p["foot_slip_mm"] - slo], [shi - p["foot_slip_mm"]]], fmt="s", ms=6,
                            capsize=2, color=f"C{k + 1}", label=label)
            ax.set_xlabel("foot slip per episode (mm)")
            ax.set_ylabel(unit)
            ax.set_title(f"{condition}", fontsize=10)
            ax.grid(alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=7)
    fig.suptitle("Goal error against foot slip (95 % intervals over episodes)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append", default=[], help="a point: as training/evaluate.py's --policy")
    ap.add_argument("--factors", nargs="+", type=float, default=list(DEFAULT_FACTORS),
                    help="filter speed factors of the frontier")
    ap.add_argument("--axes", nargs="+", default=None, choices=["roll", "pitch", "yaw", "height"],
                    help="the axes whose filter limits the factors scale (default all four)")
    ap.add_argument("--own-filter", action="store_true",
                    help="scale the feedback controller's own filter, not the env's default one")
    ap.add_argument("--conditions", nargs="+", default=["nominal", "robust"])
    ap.add_argument("--episodes", type=int, default=64)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--plot", type=Path, default=Path("runs/frontier.png"))
    ap.add_argument("--json", type=Path, default=Path("runs/frontier.json"))
    args = ap.parse_args(argv)
    unknown = [c for c in args.conditions if c not in evaluation.CONDITIONS]
    if unknown:
        ap.error(f"--conditions: expected names from {list(evaluation.CONDITIONS)}, got {unknown}")
    if any(not (f > 0) for f in args.factors):
        ap.error(f"--factors: expected numbers > 0, got {args.factors}")
    schedules = evaluation.evaluation_set(args.episodes, args.seed)
    loaded = [load(spec) for spec in args.policy]
    report: dict[str, dict] = {}
    for condition in args.conditions:
        front = []
        for f in args.factors:
            c = FeedbackController.with_filter_scale(f, axes=args.axes, own=args.own_filter)
            front.append({"factor": f, **point(c, c.env_kwargs, condition, schedules, args.seed, args.threads)})
            print(f"[{condition}] feedback x{f:g}: goal {front[-1]['goal_rms_orientation_deg']:.2f}° "
                  f"{front[-1]['goal_rms_height_mm']:.1f} mm, slip {front[-1]['foot_slip_mm']:.0f} mm, "
                  f"falls {front[-1]['fall_rate']:.0%}", file=sys.stderr)
        points = {label: point(policy, kwargs, condition, schedules, args.seed, args.threads)
                  for label, policy, kwargs in loaded}
        report[condition] = {"frontier": front, "points": points}
        print(f"\n== {condition}: goal RMS orientation / goal RMS height / slip per episode / falls")
        for p in front:
            print(f"  feedback, filter x{p['factor']:<4g} {p['goal_rms_orientation_deg']:6.2f}°  "
                  f"{p['goal_rms_height_mm']:6.1f} mm  {p['foot_slip_mm']:6.0f} mm  {p['fall_rate']:.0%}")
        for label, p in points.items():
            print(f"  {label:24s} {p['goal_rms_orientation_deg']:6.2f}°  {p['goal_rms_height_mm']:6.1f} mm  "
                  f"{p['foot_slip_mm']:6.0f} mm  {p['fall_rate']:.0%}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"episodes": args.episodes, "seed": args.seed, "report": report}, indent=2))
    figure(report, args.plot)
    print(f"wrote {args.json} and {args.plot}")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
