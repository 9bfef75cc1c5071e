"""Evaluate posture-tracking policies on the fixed evaluation set and compare them.

    python training/evaluate.py --policy baseline
    python training/evaluate.py --policy baseline --policy training/checkpoints/residual_ppo.zip

`baseline` is the analytic IK controller (the zero action of the residual env). Any other
value is a checkpoint loaded with `a1posture.policies.load_policy`, run in the env it was
trained in. Prints a table (one row per policy, pooled over the set), writes JSON with the
per-episode metrics and a PNG of command against measured posture for one episode per
policy. `--video out.mp4` (or `.gif`) also records that episode of each policy, replayed in a
rendering env (needs the render extra: imageio, imageio-ffmpeg):

    python training/evaluate.py --policy baseline --video runs/eval/combined.mp4
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import a1posture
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


def plot(traces: dict[str, dict[str, np.ndarray]], episode: str, path: Path, dt: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    labels = ["roll (deg)", "pitch (deg)", "yaw (deg)", "height (mm)"]
    scale = [np.degrees(1.0)] * 3 + [1000.0]
    first = next(iter(traces.values()))
    t = np.arange(len(first["command"])) * dt
    for k, ax in enumerate(axes):
        ax.plot(t, first["command"][:, k] * scale[k], "k--", lw=1.5, label="command")
        for label, tr in traces.items():
            tt = np.arange(len(tr["posture"])) * dt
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


def _change(cut: float) -> str:
    """A relative cut as words: 0.58 -> '58.2% lower', -0.06 -> '6.2% higher'."""
    return f"{cut:.1%} lower" if cut >= 0 else f"{-cut:.1%} higher"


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
    ap.add_argument("--video", type=Path, default=None,
                    help="record the --episode episode of each policy to this .mp4 or .gif "
                         "(several policies: one file each, named <stem>-<policy><suffix>)")
    ap.add_argument("--video-view", default="follow", choices=["follow", "side", "front", "rear", "top", "bottom"],
                    help="camera of the video (default follow)")
    ap.add_argument("--video-size", default=None, help="WxH (default 640x480 for MP4, 320x240 for GIF)")
    ap.add_argument("--video-every", type=int, default=None,
                    help="keep every n-th control step as a frame (default 1 for MP4, 3 for GIF)")
    args = ap.parse_args(argv)
    specs = args.policy or ["baseline"]
    if args.episodes < 0:
        ap.error(f"--episodes: expected >= 0, got {args.episodes}")
    if args.video is not None:
        from a1posture.video import FFMPEG_SUFFIXES, GIF_SUFFIXES

        if args.video.suffix.lower() not in FFMPEG_SUFFIXES + GIF_SUFFIXES:
            ap.error(f"--video: expected a path ending in .mp4 or .gif, got {str(args.video)!r}")
        size = (args.video_size or "640x480").lower().split("x")
        if len(size) != 2 or not all(v.isdigit() and 16 <= int(v) <= 4096 for v in size):
            ap.error(f"--video-size: expected WxH within 16-4096, e.g. 320x240, got {args.video_size!r}")
        if args.video_every is not None and args.video_every < 1:
            ap.error(f"--video-every: expected >= 1, got {args.video_every}")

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
        if args.video is not None:
            record_video(args, schedules, label, policy, env_kwargs, trace, len(specs))

    print(f"A1Posture-v0 evaluation set: {len(schedules)} episodes ({', '.join(evaluation.named_scenarios())}"
          f" + {args.episodes} random, seed {args.seed})")
    print(table(rows))
    if len(rows) > 1:
        base = rows[0][1]
        for label, s in rows[1:]:
            d_o = 1 - s["rms_orientation_deg"] / max(base["rms_orientation_deg"], 1e-12)
            d_h = 1 - s["rms_height_mm"] / max(base["rms_height_mm"], 1e-12)
            print(f"{label} vs {rows[0][0]}: RMS orientation error {_change(d_o)}, RMS height error {_change(d_h)}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2))
    plot(traces, args.episode, args.plot, float(env_kwargs.get("control_dt", a1posture.ENV_KWARGS["control_dt"])))
    print(f"wrote {args.json} and {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
