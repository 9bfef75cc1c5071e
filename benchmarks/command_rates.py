"""How fast may posture commands change before the IK controller slips or falls?

Measures, per posture axis (roll, pitch, yaw, height) and ground friction (1.0, 0.4), the
largest command rate and acceleration the analytic IK controller (`residual=True`, zero
action) follows without falling and without extra foot slip, then checks a per-axis
second-order command limiter built from those limits against the default random command
generator on 128 episodes.

Parts (all run by default, `--parts` picks some):

* `rates`: single-axis moves. Each trial is one episode: hold the nominal posture 1 s, move
  one axis to `--reach` (default 85 %) of the way from nominal to the end of its feasible
  range, hold 1.5 s, move back, hold 1.5 s; both directions as separate episodes. The move
  profile is the second-order limiter below applied to a step goal, which is a trapezoidal
  (or triangular) velocity profile with peak rate R and acceleration A, sampled at the
  control step. Rate sweep at a very high acceleration (`--a-high`, effectively velocity
  steps), then acceleration sweeps at the rate limit found and at an unlimited rate
  (acceleration alone). Per move: fall, total foot slip (sum over the 4 feet of
  `info["foot_slip"]` over the move and the 1.5 s settle after it), peak tracking error of
  the moved axis (|posture - tracked command|, over the same window). A move passes when
  nothing fell and its slip exceeds the slip of the same move done quasi-statically
  (`--ref-rate`, `--ref-accel`) by at most `--slip-mm` (default 5 mm). The rolling foot
  spheres move the measured foot centres even in a quasi-static move (about 8 mm for a
  0.5 rad roll), hence the excess over the quasi-static move rather than an absolute bound.
  A setting passes when all four of its moves (out and back, both directions) pass; the
  limit is the largest grid value below which every tested value passes.
* `combined`: all four axes limited at once (each with its own limiter) toward random
  feasible combined targets, with the chosen limits.
* `baseline`: `--episodes` default episodes (seeds 0..N-1, random commands, friction 1.0):
  falls, fall steps, steps since the last raw command jump, slip per episode; saves the raw
  command sequences (`--raw-out`, npz).
* `filter`: replays those raw sequences as fixed schedules, unfiltered (a check that a
  replay reproduces the episode) and through the limiter at the chosen limits and scaled
  variants.

The limiter (per axis, state x, v): e = goal - x;
v_des = sign(e) * min(R, sqrt(2 A |e|), |e| / dt); v moves toward v_des by at most A dt;
x += v dt; x, v snap to (goal, 0) when |e| and |v| are tiny.

    PYTHONPATH=$PWD/python python benchmarks/command_rates.py            # everything
    PYTHONPATH=$PWD/python python benchmarks/command_rates.py --parts rates combined
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import a1posture
import numpy as np
from a1posture.evaluation import mean_interval
from a1posture.kinematics import AXES, feasible_range, nominal_posture, posture_limits, project

try:
    from tqdm import tqdm
except ImportError:  # pragma: no cover
    tqdm = None

REPO = Path(__file__).resolve().parents[1]
DT = 0.02
ZERO = np.zeros(12, np.float32)
UNITS = ("rad", "rad", "rad", "m")

RATE_GRID = {  # rad/s (roll, pitch, yaw) and m/s (height)
    "angle": [0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 16.0, 24.0, 48.0],
    "height": [0.025, 0.05, 0.075, 0.1, 0.125, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.6, 2.4, 4.8],
}
ACCEL_GRID = {  # rad/s^2 and m/s^2
    "angle": [1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 50.0, 75.0, 100.0, 150.0, 200.0, 300.0, 500.0, 1000.0],
    "height": [0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0],
}


def kind(axis: int) -> str:
    return "height" if axis == 3 else "angle"


class Progress:
    def __init__(self, total: int, desc: str):
        self.total, self.desc, self.n, self.t0 = total, desc, 0, time.time()
        self.bar = tqdm(total=total, desc=desc, file=sys.stderr, leave=False) if tqdm else None

    def update(self, k: int = 1):
        self.n += k
        if self.bar:
            self.bar.update(k)
        elif self.n % max(1, self.total // 10) == 0 or self.n == self.total:
            print(f"  {self.desc}: {self.n}/{self.total} ({time.time() - self.t0:.0f} s)", file=sys.stderr, flush=True)

    def close(self):
        if self.bar:
            self.bar.close()


# ---------------------------------------------------------------------------- the limiter
class Limiter:
    """Per-axis second-order limiter: rate <= R, acceleration <= A, no overshoot."""

    def __init__(self, rate, accel, x0, dt: float = DT):
        self.R = np.asarray(rate, float) * np.ones(4)
        self.A = np.asarray(accel, float) * np.ones(4)
        self.x = np.array(x0, float)
        self.v = np.zeros(4)
        self.dt = dt

    def step(self, goal) -> np.ndarray:
        dt = self.dt
        e = np.asarray(goal, float) - self.x
        ae = np.abs(e)
        v_des = np.sign(e) * np.minimum(np.minimum(self.R, np.sqrt(2.0 * self.A * ae)), ae / dt)
        dv = np.clip(v_des - self.v, -self.A * dt, self.A * dt)
        self.v = self.v + dv
        self.x = self.x + self.v * dt
        snap = (np.abs(np.asarray(goal) - self.x) < 1e-9) & (np.abs(self.v) < 1e-6)
        self.x = np.where(snap, goal, self.x)
        self.v = np.where(snap, 0.0, self.v)
        return self.x.copy()

    def settled(self, goal) -> bool:
        return bool(np.all(np.abs(np.asarray(goal) - self.x) < 1e-9) and np.all(np.abs(self.v) < 1e-6))


def filter_sequence(raw: np.ndarray, rate, accel, dt: float = DT) -> np.ndarray:
    lim = Limiter(rate, accel, raw[0], dt)
    out = np.empty_like(raw)
    out[0] = raw[0]
    for t in range(1, len(raw)):
        out[t] = lim.step(raw[t])
    return out


# ---------------------------------------------------------------------------- episodes
def run(env, schedule: np.ndarray | None, seed: int = 0, steps: int | None = None, continue_after_fall=False,
        policy=None):
    """One episode of the zero action (or of `policy`): per-step records and the fall step
    (None if it stood)."""
    opts = None if schedule is None else {"command_schedule": schedule}
    obs, _ = env.reset(seed=seed, options=opts)
    if policy is not None:
        policy.reset()
    T = len(schedule) if schedule is not None else steps
    rec = {k: [] for k in ("posture", "command", "command_raw", "slip")}
    fall = None
    for t in range(T):
        action = ZERO if policy is None else policy.predict(obs)[0]
        obs, _, term, trunc, info = env.step(action)
        rec["posture"].append(info["posture"])
        rec["command"].append(info["command"])
        rec["command_raw"].append(info["command_raw"])
        rec["slip"].append(info["foot_slip"])
        if term and fall is None:
            fall = t
            if not continue_after_fall:
                break
        if trunc:
            break
    return {k: np.asarray(v, float) for k, v in rec.items()}, fall


def axis_schedule(axis: int, target: float, rate: float, accel: float, hold0=1.0, settle=1.5):
    """Schedule (T, 4) and move windows [(start, end_of_move, end_of_settle)] of one trial."""
    nom = nominal_posture()
    goal_out = nom.copy()
    goal_out[axis] = target
    R = np.full(4, 1e9)
    A = np.full(4, 1e9)
    R[axis], A[axis] = rate, accel
    lim = Limiter(R, A, nom)
    rows = [nom.copy() for _ in range(int(round(hold0 / DT)))]
    windows = []
    for goal in (goal_out, nom):
        start = len(rows)
        while True:
            rows.append(lim.step(goal))
            if lim.settled(goal):
                break
        end = len(rows)
        rows += [goal.copy() for _ in range(int(round(settle / DT)))]
        windows.append((start, end, len(rows)))
    return np.asarray(rows), windows


def axis_targets(axis: int, reach: float) -> list[float]:
    nom = nominal_posture()
    lo, hi = feasible_range(axis, *nom)
    return [nom[axis] + reach * (hi - nom[axis]), nom[axis] + reach * (lo - nom[axis])]


def trial(env, axis, target, rate, accel, policy=None):
    """Per-move (slip mm, fell, peak error) for one trial episode."""
    sched, windows = axis_schedule(axis, target, rate, accel)
    rec, fall = run(env, sched, policy=policy)
    moves = []
    for (s, e, w) in windows:
        fell = fall is not None and fall < w
        got = rec["slip"][s:w]
        slip = 1000.0 * float(np.sum(got))
        err = np.abs(rec["posture"][s:w, axis] - rec["command"][s:w, axis]) if len(got) else np.array([np.nan])
        scale = 1000.0 if axis == 3 else 180.0 / math.pi
        moves.append({"slip_mm": slip, "fell": bool(fell or (fall is not None and fall < s)),
                      "peak_err": float(scale * np.max(err)) if len(err) else None,
                      "move_steps": e - s})
    return moves


def sweep_point(env, axis, targets, rate, accel, policy=None):
    moves = []
    for tg in targets:
        moves += trial(env, axis, tg, rate, accel, policy)
    return moves


def evaluate_point(moves, ref, slip_mm):
    fell = any(m["fell"] for m in moves)
    excess = [m["slip_mm"] - r["slip_mm"] for m, r in zip(moves, ref)]
    ok = (not fell) and max(excess) <= slip_mm
    return {"pass": bool(ok), "fell": bool(fell), "max_slip_mm": max(m["slip_mm"] for m in moves),
            "max_excess_slip_mm": float(max(excess)),
            "max_peak_err": float(max((m["peak_err"] or 0.0) for m in moves)), "moves": moves}


def limit_of(points: list[dict], key: str):
    """Largest grid value below which (inclusive) every tested value passes; None if the first fails."""
    best = None
    for p in points:
        if not p["pass"]:
            break
        best = p[key]
    return best


def part_rates(args, out):
    res = {}
    frictions = args.frictions
    n_axes = len(args.axes)
    total = len(frictions) * n_axes * (1 + len(RATE_GRID["angle"]) + 2 * len(ACCEL_GRID["angle"]))
    bar = Progress(total, "rates")
    for fr in frictions:
        policy = controller(args)
        kwargs = {"residual": True} if policy is None else dict(policy.env_kwargs)
        env = a1posture.A1PostureEnv(**{**kwargs, "friction": fr, "command_filter": "none"})
        res[str(fr)] = {}
        for name in args.axes:
            axis = AXES.index(name)
            k = kind(axis)
            targets = axis_targets(axis, args.reach)
            sc = 0.1 if axis == 3 else 1.0
            ref = sweep_point(env, axis, targets, args.ref_rate * sc, args.ref_accel * sc, policy)
            bar.update()
            rate_pts = []
            for r in RATE_GRID[k]:
                p = evaluate_point(sweep_point(env, axis, targets, r, args.a_high, policy), ref, args.slip_mm)
                p["rate"] = r
                rate_pts.append(p)
                bar.update()
            r_lim = limit_of(rate_pts, "rate")
            r_use = r_lim if r_lim is not None else RATE_GRID[k][0]
            acc_at_rate, acc_free = [], []
            for a in ACCEL_GRID[k]:
                p = evaluate_point(sweep_point(env, axis, targets, r_use, a, policy), ref, args.slip_mm)
                p["accel"] = a
                acc_at_rate.append(p)
                p = evaluate_point(sweep_point(env, axis, targets, 1e9, a, policy), ref, args.slip_mm)
                p["accel"] = a
                acc_free.append(p)
                bar.update(2)
            res[str(fr)][name] = {
                "targets": targets, "reference_moves": ref,
                "rate_sweep": rate_pts, "rate_limit": r_lim,
                "accel_sweep_at_rate_limit": acc_at_rate, "accel_limit_at_rate_limit": limit_of(acc_at_rate, "accel"),
                "accel_sweep_unlimited_rate": acc_free, "accel_limit_unlimited_rate": limit_of(acc_free, "accel"),
                # first failing values, for context
                "first_failing_rate": next((p["rate"] for p in rate_pts if not p["pass"]), None),
                "first_failing_accel_unlimited_rate": next((p["accel"] for p in acc_free if not p["pass"]), None),
            }
    bar.close()
    out["rates"] = res
    out["chosen_limits"] = choose_limits(res)


def controller(args):
    """The controller the rates part measures: None (the IK controller, zero action) or the
    feedback controller with its shipped gains (`--policy feedback`)."""
    if args.policy == "ik":
        return None
    from a1posture.policies import FeedbackController

    return FeedbackController()


def choose_limits(res):
    """Default limits: the smaller of the two frictions' limits (the low friction one in practice)."""
    chosen = {}
    for name in AXES:
        rates = [res[f][name]["rate_limit"] for f in res if name in res[f]]
        accs = [res[f][name]["accel_limit_unlimited_rate"] for f in res if name in res[f]]
        if not rates:
            continue
        k = kind(AXES.index(name))
        rr = [r if r is not None else RATE_GRID[k][0] for r in rates]
        aa = [a if a is not None else ACCEL_GRID[k][0] for a in accs]
        chosen[name] = {"rate": min(rr), "accel": min(aa)}
    return chosen


def limits_arrays(chosen, scale=1.0):
    R = np.array([chosen[n]["rate"] for n in AXES]) * scale
    A = np.array([chosen[n]["accel"] for n in AXES]) * scale
    return R, A


def part_combined(args, out):
    chosen = out.get("chosen_limits") or args.limits
    R, A = limits_arrays(chosen)
    lo, hi = posture_limits()
    nom = nominal_posture()
    res = {}
    bar = Progress(len(args.frictions) * args.combined_episodes, "combined")
    for fr in args.frictions:
        policy = controller(args)
        kwargs = {"residual": True} if policy is None else dict(policy.env_kwargs)
        env = a1posture.A1PostureEnv(**{**kwargs, "friction": fr, "command_filter": "none"})
        rng = np.random.default_rng(1000)
        falls, slips, errs, excess = 0, [], [], []
        for _episode in range(args.combined_episodes):
            goals = [nom]
            for _ in range(args.combined_targets):
                p = rng.uniform(lo, hi)
                pp, _ = project(*p)
                goals.append(nom + args.reach * (np.asarray(pp) - nom))
            goals.append(nom)
            lim = Limiter(R, A, nom)
            rows = [nom.copy() for _ in range(50)]
            windows = []
            for g in goals[1:]:
                s = len(rows)
                while not lim.settled(g):
                    rows.append(lim.step(g))
                rows += [g.copy() for _ in range(75)]
                windows.append((s, len(rows)))
            sched = np.asarray(rows)
            rec, fall = run(env, sched)
            # quasi-static reference of the same path at a tenth of the limits
            lim2 = Limiter(R * 0.1, A * 0.1, nom)
            rows2 = [nom.copy() for _ in range(50)]
            win2 = []
            for g in goals[1:]:
                s = len(rows2)
                while not lim2.settled(g):
                    rows2.append(lim2.step(g))
                rows2 += [g.copy() for _ in range(75)]
                win2.append((s, len(rows2)))
            rec2, _ = run(env, np.asarray(rows2))
            falls += fall is not None
            for (s, w), (s2, w2) in zip(windows, win2):
                if fall is not None and fall < w:
                    break
                sl = 1000 * float(np.sum(rec["slip"][s:w]))
                sl2 = 1000 * float(np.sum(rec2["slip"][s2:w2]))
                slips.append(sl)
                excess.append(sl - sl2)
                e = np.abs(rec["posture"][s:w] - rec["command"][s:w])
                errs.append([float(np.degrees(e[:, :3].max())), float(1000 * e[:, 3].max())])
            bar.update()
        errs = np.asarray(errs)
        res[str(fr)] = {"episodes": args.combined_episodes, "moves": len(slips), "falls": falls,
                        "slip_per_move_mm_mean": float(np.mean(slips)), "slip_per_move_mm_max": float(np.max(slips)),
                        "excess_slip_per_move_mm_max": float(np.max(excess)),
                        "moves_over_slip_criterion": int(np.sum(np.asarray(excess) > args.slip_mm)),
                        "peak_angle_err_deg": float(errs[:, 0].max()), "peak_height_err_mm": float(errs[:, 1].max())}
    bar.close()
    out["combined"] = {"limits": {n: {"rate": float(R[i]), "accel": float(A[i])} for i, n in enumerate(AXES)},
                       "reach": args.reach, "targets_per_episode": args.combined_targets, "by_friction": res}


# ---------------------------------------------------------------------------- 128 episodes
def jumps_of(raw: np.ndarray, ang=0.05, hgt=0.01) -> np.ndarray:
    d = np.abs(np.diff(raw, axis=0))
    big = (d[:, :3] > ang).any(axis=1) | (d[:, 3] > hgt)
    return np.flatnonzero(big) + 1  # step index whose raw command differs from the previous step's


def fall_info(fall, raw):
    if fall is None:
        return None
    j = jumps_of(raw)
    prev = j[j <= fall]
    k = int(prev[-1]) if len(prev) else None
    size = None
    if k is not None:
        size = (raw[k] - raw[k - 1]).tolist()
    return {"step": int(fall), "last_jump_step": k, "steps_after_jump": None if k is None else int(fall - k),
            "jump": size}


def bootstrap(x, n=10000, seed=0):
    lo, hi = mean_interval(x, resamples=n, seed=seed)
    return [float(np.mean(x)), lo, hi]


def summarize_runs(falls, slips, raws, label):
    fl = [fall_info(f, raws[i]) for i, f in enumerate(falls)]
    eps = [i for i, f in enumerate(falls) if f is not None]
    return {"label": label, "falls": len(eps), "fallen_episodes": eps,
            "fall_details": {str(i): fl[i] for i in eps},
            "falls_within_30_steps_of_jump": sum(1 for i in eps if fl[i]["steps_after_jump"] is not None
                                                 and fl[i]["steps_after_jump"] <= 30),
            "slip_mm_per_episode": bootstrap(slips), "slip_mm_per_episode_values": [float(s) for s in slips]}


def part_baseline(args, out):
    env = a1posture.A1PostureEnv(residual=True, command_filter="none")
    raws, cmds, falls, slips = [], [], [], []
    bar = Progress(args.episodes, "baseline")
    for s in range(args.episodes):
        rec, fall = run(env, None, seed=s, steps=args.steps, continue_after_fall=True)
        raws.append(rec["command_raw"])
        cmds.append(rec["command"])
        falls.append(fall)
        end = len(rec["slip"]) if fall is None else fall + 1
        slips.append(1000 * float(np.sum(rec["slip"][:end])))
        bar.update()
    bar.close()
    raws = np.asarray(raws)
    path = Path(args.raw_out)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, command_raw=raws.astype(np.float64), command=np.asarray(cmds),
                        seeds=np.arange(args.episodes))
    jumps = [jumps_of(r) for r in raws]
    d = np.abs(np.diff(raws, axis=1))
    out["baseline"] = summarize_runs(falls, slips, raws, "default generator, IK, friction 1.0")
    out["baseline"]["raw_file"] = str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path)
    out["baseline"]["jumps_per_episode_mean"] = float(np.mean([len(j) for j in jumps]))
    out["baseline"]["max_step_change"] = {n: float(d[:, :, i].max()) for i, n in enumerate(AXES)}
    out["baseline"]["note"] = ("slip summed over the four feet up to the fall (fallen episodes) or the 500 steps; "
                               "raw commands after a fall recorded by stepping on (they do not depend on the state)")


def part_filter(args, out):
    raws = np.load(args.raw_out)["command_raw"]
    chosen = out.get("chosen_limits") or args.limits
    variants = [("unfiltered replay", None)] + [(f"limiter x{s:g}", s) for s in args.scales]
    env = a1posture.A1PostureEnv(residual=True, command_filter="none")
    res = {}
    bar = Progress(len(variants) * len(raws), "filter")
    for label, scale in variants:
        falls, slips, maxstep, err_ang, err_h, lag_ang, lag_h = [], [], [], [], [], [], []
        for i, raw in enumerate(raws):
            if scale is None:
                sched = raw
            else:
                R, A = limits_arrays(chosen, scale)
                sched = filter_sequence(raw, R, A)
            rec, fall = run(env, sched, seed=i)
            falls.append(fall)
            end = len(rec["slip"])
            slips.append(1000 * float(np.sum(rec["slip"][:end])))
            # errors against the raw command as projected (what the generator asked for)
            goal, _ = project(raw[:end, 0], raw[:end, 1], raw[:end, 2], raw[:end, 3])
            e = rec["posture"][:end] - goal
            lag = rec["command"][:end] - goal
            err_ang.append(float(np.degrees(np.sqrt(np.mean(e[:, :3] ** 2)))))
            err_h.append(float(1000 * np.sqrt(np.mean(e[:, 3] ** 2))))
            lag_ang.append(float(np.degrees(np.sqrt(np.mean(lag[:, :3] ** 2)))))
            lag_h.append(float(1000 * np.sqrt(np.mean(lag[:, 3] ** 2))))
            if len(rec["command"]) > 1:
                maxstep.append(np.abs(np.diff(rec["command"], axis=0)).max(axis=0))
            bar.update()
        r = summarize_runs(falls, slips, raws, label)
        if scale is not None:
            R, A = limits_arrays(chosen, scale)
            r["limits"] = {n: {"rate": float(R[j]), "accel": float(A[j])} for j, n in enumerate(AXES)}
        r["rms_err_vs_raw_angle_deg"] = bootstrap(err_ang)
        r["rms_err_vs_raw_height_mm"] = bootstrap(err_h)
        r["rms_lag_angle_deg"] = float(np.mean(lag_ang))
        r["rms_lag_height_mm"] = float(np.mean(lag_h))
        r["max_tracked_step_change"] = {n: float(np.max(np.asarray(maxstep)[:, j])) for j, n in enumerate(AXES)}
        res[label] = r
    bar.close()
    base = out.get("baseline")
    if base is not None:
        b = np.asarray(base["slip_mm_per_episode_values"])
        for r in res.values():
            r["slip_diff_vs_baseline_mm"] = bootstrap(np.asarray(r["slip_mm_per_episode_values"]) - b)
    out["filter"] = res


# ---------------------------------------------------------------------------- tables
def fmt(v, unit=""):
    if v is None:
        return "<min"
    return f"{v:g}{unit}"


def tables(out) -> str:
    lines = []
    if "rates" in out:
        who = "feedback controller" if out.get("settings", {}).get("policy") == "feedback" else "IK controller, zero action"
        lines += [f"### Single-axis limits ({who})", "",
                  "| axis | friction | max rate | first failing rate | max accel (rate unlimited) | "
                  "max accel at max rate | quasi-static slip per move (mm) |",
                  "|---|---|---|---|---|---|---|"]
        for name in AXES:
            for fr, d in out["rates"].items():
                if name not in d:
                    continue
                x = d[name]
                u = "m/s" if name == "height" else "rad/s"
                ref = ", ".join(f"{m['slip_mm']:.1f}" for m in x["reference_moves"])
                lines.append(f"| {name} | {fr} | {fmt(x['rate_limit'], ' ' + u)} | {fmt(x['first_failing_rate'])} | "
                             f"{fmt(x['accel_limit_unlimited_rate'], ' ' + u + '²')} | "
                             f"{fmt(x['accel_limit_at_rate_limit'])} | {ref} |")
        lines.append("")
        for fr, d in out["rates"].items():
            for name, x in d.items():
                lines += [f"Rate sweep, {name}, friction {fr}: " + "; ".join(
                    f"{p['rate']:g}:{'ok' if p['pass'] else ('FALL' if p['fell'] else 'slip')}"
                    f"({p['max_excess_slip_mm']:+.1f} mm, err {p['max_peak_err']:.1f})" for p in x["rate_sweep"]), ""]
                lines += [f"Accel sweep (rate unlimited), {name}, friction {fr}: " + "; ".join(
                    f"{p['accel']:g}:{'ok' if p['pass'] else ('FALL' if p['fell'] else 'slip')}"
                    f"({p['max_excess_slip_mm']:+.1f} mm)" for p in x["accel_sweep_unlimited_rate"]), ""]
    if "chosen_limits" in out:
        lines += ["### Chosen limits", "", "| axis | rate | accel |", "|---|---|---|"]
        for n, v in out["chosen_limits"].items():
            lines.append(f"| {n} | {v['rate']:g} | {v['accel']:g} |")
        lines.append("")
    if "combined" in out:
        lines += ["### Combined moves at the chosen limits", "",
                  "| friction | moves | falls | slip/move mean (mm) | max | max excess over 0.1x limits | "
                  "moves over criterion | peak angle err (deg) | peak height err (mm) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for fr, r in out["combined"]["by_friction"].items():
            lines.append(f"| {fr} | {r['moves']} | {r['falls']} | {r['slip_per_move_mm_mean']:.1f} | "
                         f"{r['slip_per_move_mm_max']:.1f} | {r['excess_slip_per_move_mm_max']:.1f} | "
                         f"{r['moves_over_slip_criterion']} | {r['peak_angle_err_deg']:.1f} | {r['peak_height_err_mm']:.1f} |")
        lines.append("")
    runs = []
    if "baseline" in out:
        runs.append(("default episodes (generator)", out["baseline"]))
    for label, r in out.get("filter", {}).items():
        runs.append((label, r))
    if runs:
        lines += [f"### {len(runs[0][1]['slip_mm_per_episode_values'])} default episodes (seeds 0..N-1, friction 1.0)", "",
                  "| commands | falls | fallen episodes (step, steps after last jump) | falls ≤30 steps after a jump | "
                  "slip/episode mm (mean [95% CI]) | RMS angle err vs raw (deg) | RMS height err vs raw (mm) | "
                  "RMS command lag, angles (deg) | lag, height (mm) |", "|---|---|---|---|---|---|---|---|---|"]
        for label, r in runs:
            det = ", ".join(f"{i} ({d['step']}, {d['steps_after_jump']})" for i, d in r["fall_details"].items())
            m, a, b = r["slip_mm_per_episode"]
            extra = ""
            if "rms_err_vs_raw_angle_deg" in r:
                extra = (f" {r['rms_err_vs_raw_angle_deg'][0]:.2f} | {r['rms_err_vs_raw_height_mm'][0]:.1f} |"
                         f" {r['rms_lag_angle_deg']:.2f} | {r['rms_lag_height_mm']:.1f} |")
            else:
                extra = " | | | |"
            lines.append(f"| {label} | {r['falls']} | {det or '-'} | {r['falls_within_30_steps_of_jump']} | "
                         f"{m:.1f} [{a:.1f}, {b:.1f}] |" + extra)
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--parts", nargs="+", default=["rates", "combined", "baseline", "filter"],
                    choices=["rates", "combined", "baseline", "filter"])
    ap.add_argument("--out", default=None,
                    help="JSON (default benchmarks/results/command_rates.json; with --policy feedback "
                         "command_rates_feedback.json)")
    ap.add_argument("--policy", default="ik", choices=["ik", "feedback"],
                    help="the controller of the rates part: the IK controller (zero action) or the feedback "
                         "controller (a1posture.policies.FeedbackController, its shipped gains)")
    ap.add_argument("--raw-out", default=str(REPO / "benchmarks" / "results" / "command_raw_128.npz"))
    ap.add_argument("--axes", nargs="+", default=list(AXES), choices=list(AXES))
    ap.add_argument("--frictions", nargs="+", type=float, default=[1.0, 0.4])
    ap.add_argument("--reach", type=float, default=0.85, help="fraction of the way to the feasible range end")
    ap.add_argument("--slip-mm", type=float, default=5.0, help="allowed slip per move over the quasi-static move")
    ap.add_argument("--a-high", type=float, default=1e4, help="acceleration of the rate sweep (rad/s², x0.1 m/s²... "
                    "used as is for height too: effectively unlimited)")
    ap.add_argument("--ref-rate", type=float, default=0.2, help="quasi-static reference rate, rad/s (height x0.1 m/s)")
    ap.add_argument("--ref-accel", type=float, default=1.0, help="reference accel, rad/s² (height x0.1 m/s²)")
    ap.add_argument("--combined-episodes", type=int, default=16)
    ap.add_argument("--combined-targets", type=int, default=4)
    ap.add_argument("--episodes", type=int, default=128)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--scales", nargs="+", type=float, default=[1.0, 0.5, 2.0],
                    help="limiter variants: the chosen limits times these")
    ap.add_argument("--limits", type=json.loads, default=None,
                    help='limits when the rates part is not run: {"roll": {"rate": r, "accel": a}, ...}')
    args = ap.parse_args(argv)
    if args.out is None:
        name = "command_rates.json" if args.policy == "ik" else f"command_rates_{args.policy}.json"
        args.out = str(REPO / "benchmarks" / "results" / name)
    outp = Path(args.out)
    out = json.loads(outp.read_text()) if outp.exists() else {}
    if args.limits is not None:
        out["chosen_limits"] = args.limits
    out.setdefault("settings", {})
    out["settings"].update({k: v for k, v in vars(args).items() if k not in ("limits",)})
    out["settings"]["criterion"] = (f"no fall and, for every move, slip (sum over 4 feet, move + 1.5 s settle) at most "
                                    f"{args.slip_mm} mm above the same move done quasi-statically")
    t0 = time.time()
    for part in ("rates", "combined", "baseline", "filter"):
        if part in args.parts:
            t = time.time()
            globals()[f"part_{part}"](args, out)
            out.setdefault("timings_s", {})[part] = round(time.time() - t, 1)
            outp.parent.mkdir(parents=True, exist_ok=True)
            outp.write_text(json.dumps(out, indent=1))
    print(tables(out))
    print(f"\nwrote {outp} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
