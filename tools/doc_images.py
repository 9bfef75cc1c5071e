"""The docs' robot images: docs/frame.png (640x480, follow view) and docs/views.png (the six
views, 2x3), rendered by the core's CPU renderer with the demo's live robot.

    python tools/doc_images.py docs
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from a1posture.demo import DT, VIEWS, LiveRobot, SliderModel


def write_stills(out: str | Path, posture=(0.18, -0.2, 0.3, 0.25), settle: float = 2.0) -> list[Path]:
    """docs images: frame.png (640x480, follow view) and views.png (the six views, 2x3), of the
    robot holding `posture` under the IK controller after `settle` seconds."""
    from a1posture.video import overlay
    from PIL import Image

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    robot = LiveRobot(width=640, height=480)
    target = SliderModel().set_all(posture)
    for _ in range(round(settle / DT)):
        robot.step(target)
    frame_path = out / "frame.png"
    Image.fromarray(robot.frame("follow", 640, 480)).save(frame_path)
    tiles = [overlay(robot.frame(v, 400, 300), [v], size=16) for v in VIEWS]
    grid = np.concatenate([np.concatenate(tiles[:3], axis=1), np.concatenate(tiles[3:], axis=1)], axis=0)
    views_path = out / "views.png"
    Image.fromarray(grid).save(views_path)
    robot.close()
    return [frame_path, views_path]



def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path, help="directory for frame.png and views.png (docs/)")
    args = ap.parse_args(argv)
    for p in write_stills(args.out):
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
