"""Choose the feedback controller's gains by a sweep on tuning episodes.

    python training/tune_feedback.py                       # the sweep, its table and JSON
    python training/tune_feedback.py --episodes 16 --quick # a smaller grid (for a smoke run)

`a1posture.policies.FeedbackController` is the analytic IK controller plus PID feedback on
the posture error, acting through the integrating posture head. Its gains are chosen here on
random episodes whose seeds (`--seed`, default 900000, onwards) are disjoint from the
evaluation set's (`training/evaluate.py`: 12345 onwards and the held-out 70000 onwards), under
the nominal and the robust condition, behind the default command filter.

The sweep is coordinate-wise, because the angle and height loops barely interact: first the
angle gains (kp, ki shared by roll, pitch and yaw) with the height loop at its start gains,
then the height gains with the best angle gains, then the time constant of the error filter,
then the derivative gains. A setting is scored by the mean over conditions of (RMS
orientation / the IK controller's) + (RMS height / the IK controller's) + (foot slip / the IK
controller's), the errors against the tracked command: tracking bought with sliding feet
does not count. Any fall disqualifies it. Prints a line per setting and writes the JSON
(default runs/tune_feedback.json) with every point.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

from a1posture import evaluation
from a1posture.policies import FeedbackController

CONDITIONS = ("nominal", "robust")
ANGLE_KP = (0.0, 0.25, 0.5, 1.0)
ANGLE_KI = (2.5, 5.0, 10.0, 20.0)
HEIGHT_KP = (0.0, 0.25, 0.5, 1.0)
HEIGHT_KI = (2.5, 5.0, 10.0, 20.0)
ERROR_TAU = (0.0, 0.02, 0.1, 0.2)
KD = (0.01, 0.03)


def run(controller, schedules: dict, seed: int, threads: int | None) -> dict[str, dict]:
    """Summary per condition of `controller` (None: the IK controller) on `schedules`."""
    out = {}
    kwargs = {"residual": True} if controller is None else dict(controller.env_kwargs)
    for condition in CONDITIONS:
        metrics, _ = evaluation.evaluate(controller, {**kwargs, **evaluation.CONDITIONS[condition]}, schedules,
                                         seed=seed, num_threads=threads,
                                         overrides=evaluation.CONDITIONS[condition])
        out[condition] = evaluation.summarize(metrics)
    return out


def score(result: dict[str, dict], ik: dict[str, dict]) -> float:
    """Lower is better (the IK controller scores 3); inf for a setting that fell."""
    total = 0.0
    for c in CONDITIONS:
        r, b = result[c], ik[c]
        if r["fall_rate"] > 0:
            return float("inf")
        total += (r["rms_orientation_deg"] / b["rms_orientation_deg"] + r["rms_height_mm"] / b["rms_height_mm"]
                  + r["foot_slip_mm"] / b["foot_slip_mm"])
    return total / len(CONDITIONS)


def gains(angle_kp, angle_ki, height_kp, height_ki, tau=None, angle_kd=0.0, height_kd=0.0) -> dict:
    return {"kp": (angle_kp,) * 3 + (height_kp,), "ki": (angle_ki,) * 3 + (height_ki,),
            "kd": (angle_kd,) * 3 + (height_kd,), "error_tau": tau}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=48, help="random tuning episodes (default 48)")
    ap.add_argument("--seed", type=int, default=900000, help="first tuning seed (default 900000)")
    ap.add_argument("--threads", type=int, default=None, help="worker threads (default: all cores)")
    ap.add_argument("--quick", action="store_true", help="a 2 x 2 grid per stage and no derivative stage")
    ap.add_argument("--json", type=Path, default=Path("runs/tune_feedback.json"))
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes: expected >= 1, got {args.episodes}")
    schedules = {f"random_{args.seed + i}": None for i in range(args.episodes)}
    t0 = time.perf_counter()
    ik = run(None, schedules, args.seed, args.threads)
    points: list[dict] = []

    def measure(stage: str, g: dict) -> float:
        result = run(FeedbackController(**g), schedules, args.seed, args.threads)
        s = score(result, ik)
        points.append({"stage": stage, "gains": g, "score": s, "result": result})
        row = "  ".join(f"{c} {result[c]['rms_orientation_deg']:.2f}° {result[c]['rms_height_mm']:.1f} mm "
                        f"{result[c]['foot_slip_mm']:.0f} slip {result[c]['fall_rate']:.0%} falls" for c in CONDITIONS)
        print(f"{stage:6s} kp {g['kp']} ki {g['ki']} kd {g['kd']} tau {g['error_tau']}: score {s:.3f}  {row}",
              file=sys.stderr, flush=True)
        return s

    a_kp, a_ki = (ANGLE_KP[1:3], ANGLE_KI[1:3]) if args.quick else (ANGLE_KP, ANGLE_KI)
    h_kp, h_ki = (HEIGHT_KP[1:3], HEIGHT_KI[1:3]) if args.quick else (HEIGHT_KP, HEIGHT_KI)
    start_h = (0.5, 10.0)
    tau0 = FeedbackController.DEFAULT_ERROR_TAU
    best_a = min(itertools.product(a_kp, a_ki), key=lambda p: measure("angle", gains(*p, *start_h, tau0)))
    best_h = min(itertools.product(h_kp, h_ki), key=lambda p: measure("height", gains(*best_a, *p, tau0)))
    best_tau, best_kd = tau0, (0.0, 0.0)
    if not args.quick:
        scores = {tau0: next(p["score"] for p in points if p["gains"] == gains(*best_a, *best_h, tau0))}
        for tau in ERROR_TAU:
            scores[tau] = measure("tau", gains(*best_a, *best_h, tau))
        best_tau = min(scores, key=scores.get)
        kd_scores = {(0.0, 0.0): scores[best_tau]}
        for d in itertools.product(KD, KD):
            kd_scores[d] = measure("kd", gains(*best_a, *best_h, best_tau, *d))
        best_kd = min(kd_scores, key=kd_scores.get)
    best = gains(*best_a, *best_h, best_tau, *best_kd)
    chosen = next(p for p in points if p["gains"] == best)
    wall = time.perf_counter() - t0

    print(f"\nIK controller on the tuning set ({args.episodes} random episodes, seeds {args.seed}-"
          f"{args.seed + args.episodes - 1}):")
    for c in CONDITIONS:
        r = ik[c]
        print(f"  {c:8s} RMS orientation {r['rms_orientation_deg']:.2f}°, height {r['rms_height_mm']:.1f} mm, "
              f"slip {r['foot_slip_mm']:.0f} mm, falls {r['fall_rate']:.0%}")
    print(f"chosen gains: kp {best['kp']}, ki {best['ki']} 1/s, kd {best['kd']} s, error_tau {best['error_tau']} s "
          f"(score {chosen['score']:.3f}; the IK controller 3)")
    for c in CONDITIONS:
        r = chosen["result"][c]
        print(f"  {c:8s} RMS orientation {r['rms_orientation_deg']:.2f}°, height {r['rms_height_mm']:.1f} mm, "
              f"slip {r['foot_slip_mm']:.0f} mm, falls {r['fall_rate']:.0%}")
    print(f"{len(points)} settings in {wall:.0f} s")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"episodes": args.episodes, "seed": args.seed, "ik": ik, "points": points,
                                     "chosen": best, "wall_seconds": wall}, indent=2))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
