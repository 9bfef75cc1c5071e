"""Evaluate posture-tracking policies on the fixed evaluation set and compare them.

    python training/evaluate.py --policy baseline
    python training/evaluate.py --policy baseline --policy training/checkpoints/residual_ppo

`baseline` is the analytic IK controller (the zero action of the residual env). `feedback`
is that controller plus PID posture feedback behind its own, faster command filter
(`a1posture.policies.FeedbackController`, the classical controller a learnt policy is
compared with); `feedback-xF` the same gains behind the default filter's limits times F. A path
ending in `.onnx` is an exported model (`training/export_onnx.py`), run with ONNX Runtime in
the env of its metadata. Any other value is a checkpoint (its directory, policy.json or
model.zip) loaded with
`a1posture.policies.load_policy`, run in the env it was trained in less what only shaped its
training (`a1posture.evaluation.deployment_kwargs`: reward weights, randomisation, training
episode starts), so every policy meets the same robot under each condition; or a plain
stable-baselines3 zip (PPO, A2C, SAC, TD3), run in the env `--env` describes (its zip does
not record one): `--policy ppo.zip --env residual=True`. Prints a table (one row
per policy, pooled over the set), writes JSON with the per-episode metrics and a PNG of
command against measured posture for one episode per policy. `--video out.mp4` (or `.gif`) also records that episode of each policy, replayed in a
rendering env (needs the render extra: imageio, imageio-ffmpeg):

    python training/evaluate.py --policy baseline --video runs/eval/combined.mp4

`baseline-nofilter` is the same IK controller in an env with `command_filter="none"` (the
command jumps as given). `--conditions nominal robust ...` (default nominal; `all`: every
one of `a1posture.evaluation.CONDITIONS`) runs each policy under each condition, the
condition's env kwargs on top of the policy's, and prints one table per condition: the
errors against the tracked command (`info["command"]`, filtered when the filter is on), the
same against the goal command (`info["command_goal"]`, before the filter) and 95 % bootstrap
intervals over episodes. The JSON is report[condition][policy]:

    python training/evaluate.py --policy baseline --policy baseline-nofilter --conditions all

Each policy runs in the env of its env kwargs. `--env KEY=VALUE` changes a setting for every
policy (`--env friction=0.4`): each difference from a policy's own env kwargs is warned
about, and one that changes what an action or observation means (`residual`, `action_scale`,
the action settings) is refused unless `--allow-env-mismatch`. Under each table, the
settings each row ran under (those that differ from the defaults).

`--engine mujoco` runs the same episodes with the robot in MuJoCo (`a1posture.mujoco`, the
mujoco extra): the same commands, drawn robots and pushes, the controller fed the MuJoCo
A1's sensor record (docs/mujoco.md). `--engine rapier mujoco` runs both and adds a table of
the two side by side, with each policy's cut against the first row in each engine:

    python training/evaluate.py --engine mujoco --policy baseline --policy training/checkpoints/residual_ppo
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
import time
from pathlib import Path

import a1posture
import numpy as np
from a1posture import evaluation

COLUMNS = [
    ("goal_rms_orientation_deg", "goal RMS°", "{:.2f}"),
    ("goal_rms_height_mm", "goal h mm", "{:.1f}"),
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

#: The interval table: (summary key, header, format of the value and its bounds). The goal
#: error (what the user asked for) leads; the tracked-command error follows.
INTERVAL_COLUMNS = [
    ("goal_rms_orientation_deg", "goal RMS°", "{:.2f}"),
    ("goal_rms_height_mm", "goal h mm", "{:.1f}"),
    ("rms_orientation_deg", "tracked RMS°", "{:.2f}"),
    ("rms_height_mm", "tracked h mm", "{:.1f}"),
    ("fall_rate", "falls", "{:.0%}"),
    ("foot_slip_mm", "slip mm", "{:.0f}"),
]

#: --policy values that are the IK controller: label and env kwargs.
BASELINES = {
    "baseline": ("IK baseline", {"residual": True}),
    "baseline-nofilter": ("IK baseline, no filter", {"residual": True, "command_filter": "none"}),
}

#: --policy values that are the feedback controller: `feedback` (its shipped gains behind its
#: own command filter) or `feedback-xF` (the same gains behind the default filter's limits times F).
FEEDBACK = "feedback"


def feedback_controller(spec: str):
    """The FeedbackController a `feedback` / `feedback-xF` value names, or None."""
    from a1posture.policies import FeedbackController

    if spec == FEEDBACK:
        return "feedback", FeedbackController.default()
    head, sep, factor = spec.partition("-x")
    if head == FEEDBACK and sep:
        try:
            value = float(factor)
        except ValueError:
            value = float("nan")
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"--policy {spec}: expected feedback-xF with F a number > 0, e.g. feedback-x2")
        return f"feedback, filter x{factor}", FeedbackController.with_filter_scale(value)
    return None


def load(spec: str, env_args: dict | None = None):
    """(label, policy or None, env kwargs) for a --policy value; a plain SB3 zip records no
    env settings, so its env is that of `env_args` (--env)."""
    if spec in BASELINES:
        label, kwargs = BASELINES[spec]
        return label, None, dict(kwargs)
    feedback = feedback_controller(spec)
    if feedback is not None:
        label, controller = feedback
        return label, controller, dict(controller.env_kwargs)
    if spec.endswith(".onnx"):
        from a1posture.onnx_export import OnnxPolicy

        policy = OnnxPolicy(spec)
        return f"{Path(spec).parent.name}.onnx", policy, evaluation.deployment_kwargs(policy.env_kwargs)
    from a1posture.policies import is_plain_sb3_zip, load_policy

    policy = load_policy(spec, env_kwargs=dict(env_args or {})) if is_plain_sb3_zip(spec) else load_policy(spec)
    return Path(spec).stem, policy, evaluation.deployment_kwargs(policy.env_kwargs)


def env_setting(text: str) -> tuple[str, object]:
    """A --env KEY=VALUE: VALUE a Python literal (0.4, True, (0, 3)) or else a string."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, e.g. friction=0.4, got {text!r}")
    try:
        parsed = ast.literal_eval(value.strip())
    except (ValueError, SyntaxError):
        parsed = {"true": True, "false": False}.get(value.strip().lower(), value.strip())
    return key.strip(), parsed


def check_env_settings(label: str, policy_kwargs: dict, env_args: dict, allow: bool) -> str | None:
    """Warns for each setting --env changes from a policy's env kwargs; returns an error
    message when one changes what an action or observation means and `allow` is off."""
    import warnings

    mismatch = evaluation.env_mismatch(policy_kwargs, {**policy_kwargs, **env_args})
    interface = {k: v for k, v in mismatch.items() if k in evaluation.interface_settings()}
    if interface and not allow:
        shown = "; ".join(f"{k}: expected {a!r} (the policy's), got {b!r}" for k, (a, b) in interface.items())
        return (f"--env changes what {label}'s actions or observations mean ({shown}); "
                "pass --allow-env-mismatch to run it anyway")
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        evaluation.warn_env_mismatch(policy_kwargs, {**policy_kwargs, **env_args}, who=label)
    return None


def settings_lines(rows: list[tuple[str, dict]]) -> str:
    """What each row ran under: its settings that differ from the defaults."""
    width = max(len(label) for label, _ in rows)
    lines = ["settings of each row (those other than the defaults; reward weights and render settings aside):"]
    for label, env_kwargs in rows:
        shown = ", ".join(f"{k}={v!r}" for k, v in evaluation.non_default_settings(env_kwargs).items())
        lines.append(f"  {label.ljust(width)}  {shown or 'the defaults'}")
    return "\n".join(lines)


def env_difference(base: dict, other: dict) -> str:
    """The settings two rows ran under differently, beyond the action and observation
    interface of their policies, as words ('' if none)."""
    diff = {k: v for k, v in evaluation.env_mismatch(base, other).items() if k not in evaluation.interface_settings()}
    return "; ".join(f"{k} {a!r} vs {b!r}" for k, (a, b) in diff.items())


def table(rows: list[tuple[str, dict]], layout=None) -> str:
    head = ["policy"] + [c[1] for c in COLUMNS]
    body = [[label] + [fmt.format(summary[key]) for key, _, fmt in COLUMNS] for label, summary in rows]
    return (layout or _layout)(head, body)


def interval_table(rows: list[tuple[str, dict, dict]], layout=None) -> str:
    """One row per policy: each INTERVAL_COLUMNS value with its 95 % interval, `6.21 [5.80, 6.70]`."""
    head = ["policy (95% CI)"] + [c[1] for c in INTERVAL_COLUMNS]
    body = []
    for label, summary, ci in rows:
        cells = [label]
        for key, _, fmt in INTERVAL_COLUMNS:
            lo, hi = ci[key]
            cells.append(f"{fmt.format(summary[key])} [{fmt.format(lo)}, {fmt.format(hi)}]")
        body.append(cells)
    return (layout or _layout)(head, body)


def scenario_table(rows: list[tuple[str, list]], layout=None) -> str:
    """One row per named scenario (and the worst random episode): each policy's RMS
    orientation (deg) / RMS height (mm) error against the goal command, `F` after a fall;
    rows[i] = (label, metrics)."""
    named = evaluation.named_scenarios()
    head = ["scenario"] + [label for label, _ in rows]
    by_name = [{m.name: m for m in metrics} for _, metrics in rows]

    def cell(m) -> str:
        return f"{m.goal_rms_orientation_deg:.2f}° / {m.goal_rms_height_mm:.1f}" + (" F" if m.fell else "")

    body = [[name] + [cell(d[name]) for d in by_name] for name in named if all(name in d for d in by_name)]
    worst = []
    for _, metrics in rows:
        rnd = [m for m in metrics if m.name not in named]
        worst.append(max(rnd, key=lambda m: m.goal_rms_orientation_deg) if rnd else None)
    if all(w is not None for w in worst):
        body.append(["worst random"] + [f"{cell(w)} ({w.name})" for w in worst])
    return (layout or _layout)(head, body)


def markdown(head: list[str], body: list[list[str]]) -> str:
    """A GitHub table."""
    rows = [head, ["---"] * len(head)] + body
    return "\n".join("| " + " | ".join(r) + " |" for r in rows)


def _layout(head: list[str], body: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [head] + body) for i in range(len(head))]
    line = lambda r: "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
    return "\n".join([line(head), "  ".join("-" * w for w in widths)] + [line(r) for r in body])


def plot(traces: dict[str, dict[str, dict[str, np.ndarray]]], episode: str, path: Path, dt: float) -> None:
    """traces[condition][policy]: one row of four panels (roll, pitch, yaw, height) per
    condition; the dashed line is the goal command (before the command filter)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(traces)
    one = n == 1
    fig, axes = plt.subplots(4 if one else n, 1 if one else 4, figsize=(9, 8) if one else (18, 2.8 * n + 0.6),
                             sharex=True, squeeze=False)
    labels = ["roll (deg)", "pitch (deg)", "yaw (deg)", "height (mm)"]
    scale = [np.degrees(1.0)] * 3 + [1000.0]
    for r, (condition, by_policy) in enumerate(traces.items()):
        if not by_policy:
            continue
        first = next(iter(by_policy.values()))
        ref = first.get("command_goal", first["command"])
        t = np.arange(len(ref)) * dt
        for k in range(4):
            ax = axes[k, 0] if one else axes[r, k]
            ax.plot(t, ref[:, k] * scale[k], "k--", lw=1.5, label="command (goal)")
            for label, tr in by_policy.items():
                tt = np.arange(len(tr["posture"])) * dt
                ax.plot(tt, tr["posture"][:, k] * scale[k], lw=1.2, label=label)
            ax.set_ylabel(labels[k] if one else f"{condition}\n{labels[k]}" if k == 0 else labels[k])
            if not one:
                ax.set_title(f"{condition}: {labels[k]}", fontsize=9)
            ax.grid(alpha=0.3)
    (axes[0, 0]).legend(loc="upper right", fontsize=8)
    title = f"A1Posture-v0, episode '{episode}': command vs measured"
    if one:
        axes[0, 0].set_title(f"{title} ({next(iter(traces))})")
        axes[-1, 0].set_xlabel("time (s)")
    else:
        fig.suptitle(title)
        for ax in axes[-1]:
            ax.set_xlabel("time (s)")
    fig.tight_layout(rect=None if one else (0, 0, 1, 1 - 0.4 / fig.get_figheight()))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def record_video(args, schedules, label, policy, env_kwargs, trace, n_policies: int) -> Path:
    """Replays the --episode episode of one policy in a rendering env and writes its video."""
    from a1posture.video import record_episode

    path = args.video
    if n_policies > 1:
        slug = "".join(c if c.isalnum() else "-" for c in label).strip("-").lower()
        path = path.with_name(f"{path.stem}-{slug}{path.suffix}")
        taken = vars(args).setdefault("_videos", set())
        k, stem = 2, path.stem
        while path in taken:
            path, k = path.with_name(f"{stem}-{k}{path.suffix}"), k + 1
        taken.add(path)
    gif = path.suffix.lower() == ".gif"
    w, h = map(int, (args.video_size or ("320x240" if gif else "640x480")).lower().split("x"))
    every = args.video_every or (3 if gif else 1)
    # The seed and schedule the evaluation gave this episode (env i of the batch: seed + i).
    seed = args.seed + list(schedules).index(args.episode)
    rec = record_episode(path, policy, env_kwargs, schedules[args.episode], seed, view=args.video_view,
                         width=w, height=h, every=every, label=f"{label}: {args.episode}")
    n = min(len(rec["posture"]), len(trace.get("posture", [])))
    dev = float(np.max(np.abs(rec["posture"][:n] - trace["posture"][:n]))) if n else float("nan")
    print(f"wrote {path} ({len(rec['posture'])} steps, every {every}, {w}x{h}; "
          f"max |posture - evaluated posture| {dev:.2g})", file=sys.stderr)
    return path


def reference_rows(rows: list[tuple[str, dict]]) -> list[int]:
    """The rows the others are compared with: the first row and the feedback controller's."""
    refs = [0] if len(rows) > 1 else []
    refs += [k for k, (label, _) in enumerate(rows) if label == "feedback" and k != 0]
    return refs


#: --engine values and their names in the tables.
ENGINES = ("rapier", "mujoco")
ENGINE_NAMES = {"rapier": "rapier", "mujoco": "MuJoCo"}


def engine_table(tables: list, conditions: list[str], layout=None) -> str:
    """Per condition and policy, each engine's RMS orientation and height error, falls and
    slip, and each engine's cut against the first policy; `kept` is the MuJoCo cut over the
    rapier cut (orientation / height). `tables` holds (key, condition, engine, rows, ...) per run."""
    by = {(condition, engine): dict(rows) for _, condition, engine, rows, *_ in tables}
    head = ["condition", "policy", "RMS orient° rapier / MuJoCo", "RMS h mm rapier / MuJoCo",
            "falls rapier / MuJoCo", "slip mm rapier / MuJoCo", "cut orient rapier / MuJoCo",
            "cut h rapier / MuJoCo", "kept orient / h"]
    body = []
    for condition in conditions:
        r, m = by.get((condition, "rapier")), by.get((condition, "mujoco"))
        if r is None or m is None:
            continue
        first = next(iter(r))
        for label in r:
            a, b = r[label], m[label]
            co, cm = (1 - s[label]["rms_orientation_deg"] / max(s[first]["rms_orientation_deg"], 1e-12) for s in (r, m))
            ho, hm = (1 - s[label]["rms_height_mm"] / max(s[first]["rms_height_mm"], 1e-12) for s in (r, m))
            kept = "—" if label == first else f"{cm / co:.0%} / {hm / ho:.0%}" if co and ho else "—"
            body.append([condition, label,
                         f"{a['rms_orientation_deg']:.2f} / {b['rms_orientation_deg']:.2f}",
                         f"{a['rms_height_mm']:.1f} / {b['rms_height_mm']:.1f}",
                         f"{a['fall_rate']:.0%} / {b['fall_rate']:.0%}",
                         f"{a['foot_slip_mm']:.0f} / {b['foot_slip_mm']:.0f}",
                         "—" if label == first else f"{co:.0%} / {cm:.0%}",
                         "—" if label == first else f"{ho:.0%} / {hm:.0%}", kept])
    return (layout or _layout)(head, body)


def _change(cut: float) -> str:
    """A relative cut as words: 0.58 -> '58.2% lower', -0.06 -> '6.2% higher'."""
    return f"{cut:.1%} lower" if cut >= 0 else f"{-cut:.1%} higher"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append",
                    help="'baseline', 'baseline-nofilter', 'feedback', 'feedback-xF' or a checkpoint path; "
                         "repeat to compare")
    ap.add_argument("--conditions", nargs="+", default=["nominal"], metavar="NAME",
                    help=f"evaluation conditions, each run for every policy: {', '.join(evaluation.CONDITIONS)}, "
                         "or 'all' (default nominal)")
    ap.add_argument("--episodes", type=int, default=64, help="seeded random episodes besides the named scenarios")
    ap.add_argument("--seed", type=int, default=12345,
                    help="the random episodes are random_<seed>, random_<seed + 1>, ..., each run with that "
                         "env seed; the named scenarios run with seed + their index")
    ap.add_argument("--episode", default="combined", help="episode plotted in the PNG")
    ap.add_argument("--json", type=Path, default=Path("runs/eval/evaluation.json"), help="where to write JSON")
    ap.add_argument("--markdown", type=Path, default=None,
                    help="also write the tables of every condition as Markdown to this file")
    ap.add_argument("--plot", type=Path, default=Path("runs/eval/evaluation.png"), help="where to write the PNG")
    ap.add_argument("--threads", type=int, default=None, help="worker threads (default: all cores)")
    ap.add_argument("--per-episode", action="store_true", help="also print one row per episode")
    ap.add_argument("--video", type=Path, default=None,
                    help="record the --episode episode of each policy to this .mp4 or .gif "
                         "(several policies: one file each, named <stem>-<policy><suffix>)")
    ap.add_argument("--video-view", default="follow", choices=["follow", "side", "front", "rear", "top", "bottom"],
                    help="camera of the video (default follow)")
    ap.add_argument("--video-size", default=None, help="WxH (default 640x480 for MP4, 320x240 for GIF)")
    ap.add_argument("--video-every", type=int, default=None,
                    help="keep every n-th control step as a frame (default 1 for MP4, 3 for GIF)")
    ap.add_argument("--env", type=env_setting, action="append", default=[], metavar="KEY=VALUE",
                    help="an env setting for every policy, on top of its env kwargs (repeat for more)")
    ap.add_argument("--allow-env-mismatch", action="store_true",
                    help="run policies even when --env changes what their actions or observations mean")
    ap.add_argument("--engine", nargs="+", default=["rapier"], choices=ENGINES, metavar="ENGINE",
                    help="physics engines to run the robot in: rapier (default), mujoco (the mujoco extra), or both")
    args = ap.parse_args(argv)
    engines = list(dict.fromkeys(args.engine))
    specs = args.policy or ["baseline"]
    conditions = list(evaluation.CONDITIONS) if "all" in args.conditions else list(dict.fromkeys(args.conditions))
    unknown = [c for c in conditions if c not in evaluation.CONDITIONS]
    if unknown:
        ap.error(f"--conditions: expected names from {list(evaluation.CONDITIONS)} or 'all', got {unknown}")
    if args.episodes < 0:
        ap.error(f"--episodes: expected >= 0, got {args.episodes}")
    env_args = dict(args.env)
    unknown = sorted(set(env_args) - set(a1posture.ENV_KWARGS))
    if unknown:
        ap.error(f"--env: expected settings of a1posture.ENV_KWARGS, got {unknown}")
    if args.video is not None:
        from a1posture.video import FFMPEG_SUFFIXES, GIF_SUFFIXES

        if args.video.suffix.lower() not in FFMPEG_SUFFIXES + GIF_SUFFIXES:
            ap.error(f"--video: expected a path ending in one of {', '.join(FFMPEG_SUFFIXES + GIF_SUFFIXES)}, "
                     f"got {str(args.video)!r}")
        size = (args.video_size or "640x480").lower().split("x")
        if len(size) != 2 or not all(v.isdigit() and 16 <= int(v) <= 4096 for v in size):
            ap.error(f"--video-size: expected WxH within 16-4096, e.g. 320x240, got {args.video_size!r}")
        if args.video_every is not None and args.video_every < 1:
            ap.error(f"--video-every: expected >= 1, got {args.video_every}")

    # Optional packages are checked before any evaluation runs, not after the table.
    from a1posture._checks import require

    require("matplotlib", "render", "evaluate.py's plot")
    if "mujoco" in engines:
        require("mujoco", "mujoco", "evaluate.py --engine mujoco")
        if args.video is not None:
            ap.error("--video: records rapier episodes only; run it with --engine rapier")
    if args.video is not None and args.video.suffix.lower() in FFMPEG_SUFFIXES:
        require("imageio", "render", f"evaluate.py --video {args.video.suffix}")
        require("imageio_ffmpeg", "render", f"evaluate.py --video {args.video.suffix}")

    schedules = evaluation.evaluation_set(args.episodes, args.seed)
    if args.episode not in schedules:
        ap.error(f"--episode: expected one of {sorted(schedules)}, got {args.episode!r}")
    loaded = [(spec, *load(spec, env_args)) for spec in specs]
    for _, label, _, policy_kwargs in loaded:
        error = check_env_settings(label, policy_kwargs, env_args, args.allow_env_mismatch)
        if error:
            ap.error(error)
    several = len(conditions) > 1
    traces: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    report: dict[str, dict[str, dict]] = {}
    tables: list[tuple] = []
    scenario_rows: dict[str, list[tuple[str, list]]] = {}
    runs = [(condition, engine) for condition in conditions for engine in engines]
    for condition, engine in runs:
        overrides = evaluation.CONDITIONS[condition]
        key = condition if len(engines) == 1 else f"{condition} [{ENGINE_NAMES[engine]}]"
        rows, ci_rows, settings = [], [], []
        traces[key], report[key], scenario_rows[key] = {}, {}, []
        for spec, label, policy, policy_kwargs in loaded:
            env_kwargs = {**policy_kwargs, **env_args, **overrides}
            settings.append((label, env_kwargs))
            t0 = time.perf_counter()
            extra = {}
            if engine == "mujoco":
                from a1posture.mujoco_evaluation import evaluate_mujoco

                if policy is not None and getattr(policy, "env_kwargs", None) is not None:
                    evaluation.warn_env_mismatch(evaluation.deployment_kwargs(policy.env_kwargs), env_kwargs,
                                                 {**env_args, **overrides})
                metrics, trace, extra = evaluate_mujoco(policy, env_kwargs, schedules, seed=args.seed,
                                                        num_threads=args.threads, record=args.episode)
            else:
                metrics, trace = evaluation.evaluate(
                    policy, env_kwargs, schedules, seed=args.seed, num_threads=args.threads, record=args.episode,
                    overrides={**env_args, **overrides},
                )
            wall = time.perf_counter() - t0
            summary = evaluation.summarize(metrics)
            ci = evaluation.bootstrap_intervals(metrics)
            rows.append((label, summary))
            ci_rows.append((label, summary, ci))
            scenario_rows[key].append((label, metrics))
            traces[key][label] = trace
            report[key][label] = {
                "spec": spec, "engine": engine, **({"mujoco": extra} if extra else {}),
                "condition": overrides, "env_kwargs": env_kwargs,
                "settings": evaluation.non_default_settings(env_kwargs), "summary": summary,
                "intervals_95": {k: list(v) for k, v in ci.items()},
                "episodes": evaluation.to_json(metrics), "wall_seconds": wall,
            }
            print(f"evaluated {label} [{key}]: {len(metrics)} episodes, {sum(m.steps for m in metrics)} steps "
                  f"in {wall:.1f} s", file=sys.stderr)
            if args.per_episode:
                print(table([(f"{label}:{m.name}", evaluation.summarize([m])) for m in metrics]))
                print()
            if args.video is not None:
                vlabel = f"{label} [{condition}]" if several else label
                record_video(args, schedules, vlabel, policy, env_kwargs, trace, len(specs) * len(conditions))
        tables.append((key, condition, engine, rows, ci_rows, settings))

    print(f"A1Posture-v0 evaluation set: {len(schedules)} episodes ({', '.join(evaluation.named_scenarios())}"
          f" + {args.episodes} random, seed {args.seed})")
    print("'goal': errors against the goal command (info['command_goal']: the command as given, projected, "
          "before the command filter); 'tracked': against the command the env tracks (info['command']).")
    for key, condition, engine, rows, ci_rows, settings in tables:
        overrides = evaluation.CONDITIONS[condition]
        shown = ", ".join(f"{k}={v!r}" for k, v in overrides.items()) or "the policy's env kwargs"
        if env_args:
            shown += "; --env " + ", ".join(f"{k}={v!r}" for k, v in env_args.items())
        print()
        print(f"== condition {condition}: {shown}" + ("" if engine == "rapier" else f"; engine {ENGINE_NAMES[engine]}"))
        print(table(rows))
        print(interval_table(ci_rows))
        print("per scenario: goal RMS orientation error / goal RMS height error mm (F: fell)")
        print(scenario_table(scenario_rows[key]))
        if engine == "mujoco":
            for label, entry in report[key].items():
                m = entry["mujoco"]
                check = m["max_target_error"]
                print(f"{label} in MuJoCo: trunk-height estimate RMS error {m['height_estimate_rms_mm']:.2f} mm"
                      + ("" if check is None else f", joint targets within {check:.1g} rad of the env's map")
                      + (f"; episodes the IK could not finish in rapier: {m['incomplete']}" if m["incomplete"] else ""))
        print(settings_lines(settings))
        for ref in reference_rows(rows):
            base = rows[ref][1]
            for k, ((label, s), (_, kwargs)) in enumerate(zip(rows, settings)):
                if k == ref or (ref != 0 and k == 0):
                    continue
                d_o = 1 - s["goal_rms_orientation_deg"] / max(base["goal_rms_orientation_deg"], 1e-12)
                d_h = 1 - s["goal_rms_height_mm"] / max(base["goal_rms_height_mm"], 1e-12)
                differ = env_difference(settings[ref][1], kwargs)
                print(f"{label} vs {rows[ref][0]}: goal RMS orientation error {_change(d_o)}, "
                      f"goal RMS height error {_change(d_h)}" + (f" (in another env: {differ})" if differ else ""))
    if args.markdown is not None:
        parts = [f"Evaluation set: {len(schedules)} episodes ({len(evaluation.named_scenarios())} named + "
                 f"{args.episodes} random, seed {args.seed}). 'goal': errors against the command as "
                 "given (before the command filter); 'tracked': against the filtered command the env tracks; "
                 "brackets: 95 % bootstrap intervals over episodes."]
        for key, condition, _engine, _rows, ci_rows, _settings in tables:
            shown = ", ".join(f"`{k}={v!r}`" for k, v in evaluation.CONDITIONS[condition].items()) or "no overrides"
            parts += [f"**{key}** ({shown})", interval_table(ci_rows, markdown),
                      "Per scenario, goal RMS orientation / goal RMS height mm (F: fell):", scenario_table(
                          scenario_rows[key], markdown)]
        if len(engines) > 1:
            parts += ["Engines side by side:", engine_table(tables, conditions, markdown)]
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("\n\n".join(parts) + "\n")
    if len(engines) > 1:
        print()
        print("== engines side by side (cut: against the first row in the same engine; kept: MuJoCo cut / rapier cut)")
        print(engine_table(tables, conditions))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2))
    dt = float(loaded[-1][3].get("control_dt", a1posture.ENV_KWARGS["control_dt"]))
    plot(traces, args.episode, args.plot, dt)
    print(f"wrote {args.json} and {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
