"""Train one config with several seeds, compare them, and ship the median one.

    python training/seeds.py --config training/configs/residual_ppo.yaml --seeds 0 1 2
    python training/seeds.py --config training/configs/residual_ppo.yaml --seeds 0 1 2 --ship

Each seed runs `training/train.py` alone (one after the other, so each gets the whole
machine and its wall clock means what it says), into `runs/<name>_seed<k>/`. Then it prints
one row per seed (timesteps, wall clock, the final quick evaluation and its validation score
against step 0), plots the learning curves of every seed in one figure
(`runs/<name>_seeds.png`, against timesteps and wall clock), and names the median seed by
validation score: the seed a reader should expect, not the luckiest. `--ship` copies that
seed's checkpoint into the config's `out` (the shipped checkpoint directory). `--skip-train`
reuses runs already there.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import common


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, required=True, help="YAML config (training/configs/*.yaml)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds to train (default 0 1 2)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides, as train.py")
    ap.add_argument("--runs", type=Path, default=Path("runs"), help="where the seed runs go (default runs/)")
    ap.add_argument("--skip-train", action="store_true", help="only compare runs already in --runs")
    ap.add_argument("--ship", action="store_true", help="copy the median seed into the config's out directory")
    args = ap.parse_args(argv)
    if len(set(args.seeds)) != len(args.seeds):
        ap.error(f"--seeds: expected distinct seeds, got {args.seeds}")
    cfg = common.load_config(args.config, args.set)
    dirs = {s: args.runs / f"{cfg['name']}_seed{s}" for s in args.seeds}
    for seed, out in dirs.items():
        if args.skip_train:
            if not (out / "train_info.json").is_file():
                ap.error(f"--skip-train: no finished run in {out}")
            continue
        cmd = [sys.executable, str(common.ROOT / "training" / "train.py"), "--config", str(args.config),
               "--seed", str(seed), "--out", str(out), "--no-progress"]
        for kv in args.set:
            cmd += ["--set", kv]
        print(f"seed {seed}: {' '.join(cmd[1:])}", file=sys.stderr)
        subprocess.run(cmd, check=True)

    rows = []
    for seed, out in dirs.items():
        info = json.loads((out / "train_info.json").read_text())
        curve = common.read_curve(out / "learning_curve.csv")
        final = info["selected"].get("quick_eval", info["final_quick_eval"])
        rows.append({"seed": seed, "dir": out, "info": info, "final": final,
                     "score": common.validation_score(final, curve[0])})
    print(f"{'seed':>4}  {'timesteps':>9}  {'wall s':>6}  {'orient °':>8}  {'height mm':>9}  {'slip mm':>7}  "
          f"{'falls':>5}  {'score':>6}")
    for r in rows:
        f = r["final"]
        print(f"{r['seed']:>4}  {r['info']['timesteps']:>9}  {r['info']['wall_seconds']:>6.0f}  "
              f"{f['rms_orientation_deg']:>8.3f}  {f['rms_height_mm']:>9.2f}  {f['foot_slip_mm']:>7.0f}  "
              f"{f['fall_rate']:>5.0%}  {r['score']:>6.3f}")
    ranked = sorted(rows, key=lambda r: r["score"])
    median = ranked[(len(ranked) - 1) // 2]
    print(f"median seed by validation score: {median['seed']} ({median['dir']})")
    plot = args.runs / f"{cfg['name']}_seeds.png"
    base = common.read_curve(rows[0]["dir"] / "learning_curve.csv")[0]
    common.plot_curves([r["dir"] / "learning_curve.csv" for r in rows], plot,
                      [f"seed {r['seed']}" for r in rows], base)
    print(f"wrote {plot}")
    if args.ship:
        dest = common.output_dir(cfg, None, ship=True)
        dest.mkdir(parents=True, exist_ok=True)
        for item in median["dir"].iterdir():
            if item.is_file():
                shutil.copy2(item, dest / item.name)
        (dest / "seeds.json").write_text(json.dumps(
            {"median_seed": median["seed"], "by": "validation_score",
             "seeds": [{"seed": r["seed"], "timesteps": r["info"]["timesteps"],
                        "wall_seconds": r["info"]["wall_seconds"], "score": round(r["score"], 4),
                        "final_quick_eval": r["final"]} for r in rows]}, indent=2) + "\n")
        print(f"shipped seed {median['seed']} to {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
