"""Frame time of `env.render()` per camera view: the IK controller runs the 'combined'
evaluation episode and one frame is timed after each control step.

    python benchmarks/render_frames.py --frames 300 --size 640x480   # median, p10, p90 per view, ms
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from a1posture.demo import VIEWS, frame_size


def bench_frames(frames: int = 200, width: int = 640, height: int = 480, views=VIEWS) -> dict[str, dict[str, float]]:
    """Times `env.render()` of `A1Posture-v0` (rgb_array) per view: the IK controller runs the
    'combined' evaluation episode and one frame is timed after each control step (the step
    itself is not timed). Returns {view: {median_ms, p10_ms, p90_ms, frames}}."""
    import gymnasium as gym
    from a1posture.evaluation import named_scenarios

    schedule = named_scenarios()["combined"]
    out = {}
    for view in views:
        env = gym.make("A1Posture-v0", residual=True, render_mode="rgb_array", render_width=width,
                       render_height=height, camera_view=view)
        env.reset(seed=0, options={"command_schedule": schedule})
        env.render()  # warm-up: buffers and meshes
        times = []
        for _ in range(frames):
            _, _, term, trunc, _ = env.step(np.zeros(12, np.float32))
            if term or trunc:
                env.reset(seed=0, options={"command_schedule": schedule})
            t0 = time.perf_counter()
            env.render()
            times.append(time.perf_counter() - t0)
        env.close()
        ms = 1000.0 * np.array(times)
        out[view] = {"median_ms": float(np.median(ms)), "p10_ms": float(np.percentile(ms, 10)),
                     "p90_ms": float(np.percentile(ms, 90)), "frames": frames}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=300, help="frames timed per view (default 300)")
    ap.add_argument("--size", type=frame_size, default=(640, 480), help="frame size WxH (default 640x480)")
    args = ap.parse_args(argv)
    if args.frames < 1:
        ap.error(f"--frames: expected >= 1, got {args.frames}")
    w, h = args.size
    print(f"env.render() at {w}x{h}, {args.frames} frames per view (ms): median  p10  p90")
    for view, r in bench_frames(args.frames, w, h).items():
        print(f"  {view:<7} {r['median_ms']:6.2f} {r['p10_ms']:5.2f} {r['p90_ms']:5.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
