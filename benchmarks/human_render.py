"""Frames per second of `render_mode="human"`: a loop of `step` and `render` into the window.

    python benchmarks/human_render.py                 # 640x480, 300 frames, on $DISPLAY
    python benchmarks/human_render.py --xvfb          # on a private Xvfb server

The window is capped at the env's `render_fps` (50 with the default control_dt), so a loop
faster than that plays in real time. Prints a row per size, capped and uncapped, and JSON
with the frames, wall time, fps (frames over the loop's wall time, after 10 warm-up frames)
and the median ms of the render call (step excluded; capped, it includes the wait).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np


def measure(width: int, height: int, frames: int, capped: bool) -> dict:
    import a1posture  # noqa: F401
    import gymnasium as gym

    env = gym.make("A1Posture-v0", residual=True, render_mode="human", render_width=width, render_height=height)
    env.reset(seed=0)
    window_fps = env.unwrapped.metadata["render_fps"]
    zero = np.zeros(env.action_space.shape, np.float32)
    env.render()  # opens the window
    if not capped:
        env.unwrapped._window.fps = 0  # pygame's Clock.tick(0) does not wait
    render_ms = []
    for k in range(10 + frames):
        if k == 10:
            t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(zero)
        if term or trunc:
            env.reset()
        r0 = time.perf_counter()
        env.render()
        render_ms.append(1000 * (time.perf_counter() - r0))
    wall = time.perf_counter() - t0
    env.close()
    return {"size": f"{width}x{height}", "capped_at": window_fps if capped else None, "frames": frames,
            "seconds": wall, "fps": frames / wall, "render_median_ms": float(np.median(render_ms[10:]))}


def start_xvfb() -> tuple[subprocess.Popen, str]:
    exe = shutil.which("Xvfb")
    if exe is None:
        raise SystemExit("--xvfb: Xvfb is not installed (apt-get install xvfb)")
    read, write = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(write), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        return proc, ":" + f.readline().strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--size", nargs="+", default=["640x480"], help="WxH, one or more")
    ap.add_argument("--xvfb", action="store_true", help="run on a private Xvfb server")
    ap.add_argument("--json", default=None, help="also write the rows to this file")
    args = ap.parse_args(argv)
    proc = None
    if args.xvfb:
        proc, os.environ["DISPLAY"] = start_xvfb()
    try:
        rows = []
        for size in args.size:
            w, h = map(int, size.lower().split("x"))
            for capped in (True, False):
                rows.append(measure(w, h, args.frames, capped))
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=10)
    print(f"{'size':>9}  {'cap':>5}  {'fps':>6}  {'render ms':>9}  (load {os.getloadavg()[0]:.1f})")
    for r in rows:
        print(f"{r['size']:>9}  {str(r['capped_at'] or '-'):>5}  {r['fps']:6.1f}  {r['render_median_ms']:9.2f}")
    text = json.dumps(rows, indent=2)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
