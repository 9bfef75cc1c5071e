"""Export a trained checkpoint as ONNX, with its deployment metadata, and check it.

    python training/export_onnx.py training/checkpoints/residual_ppo
    python training/export_onnx.py training/checkpoints/residual_ppo --out deploy/a1.onnx

CHECKPOINT is what `a1posture.policies.load_policy` reads (a checkpoint directory, its
policy.json or its model.zip). The model goes to CHECKPOINT/policy.onnx unless `--out` says
otherwise. The export is then run with ONNX Runtime on observations from a rollout of the
policy in the env it was trained in and on random ones, and must give the actions of the
numpy inference to within `--tolerance`; the script exits with status 1 if it does not.
Needs the onnx extra (onnx, onnxruntime). docs/deployment.md describes the metadata.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from a1posture import onnx_export
from a1posture.policies import load_policy


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", type=Path, help="checkpoint directory, policy.json or model.zip")
    ap.add_argument("--out", type=Path, default=None, help="output file (default: CHECKPOINT/policy.onnx)")
    ap.add_argument("--steps", type=int, default=500, help="rollout steps to check the export on (default 500)")
    ap.add_argument("--random", type=int, default=2000, help="random observations to check it on (default 2000)")
    ap.add_argument("--tolerance", type=float, default=1e-5, help="largest action difference accepted (default 1e-5)")
    args = ap.parse_args(argv)

    try:
        policy = load_policy(args.checkpoint)
    except (FileNotFoundError, ValueError) as e:
        raise SystemExit(f"export_onnx.py: {e}") from None
    ckpt_dir = args.checkpoint if args.checkpoint.is_dir() else args.checkpoint.parent
    out = args.out if args.out is not None else ckpt_dir / "policy.onnx"
    try:
        onnx_export.export_onnx(policy, out)
        obs = onnx_export.check_observations(policy, steps=args.steps, random=args.random)
        diff = onnx_export.max_difference(out, policy, obs)
    except ImportError as e:
        raise SystemExit(f"export_onnx.py: {e}") from None

    meta = onnx_export.load_onnx_metadata(out)
    print(f"wrote {out} ({out.stat().st_size / 1024:.1f} KiB)")
    print(f"  action: {meta['action_dim']} ({meta['action_head']} head), {meta['action_map']['kind']}, "
          f"action_scale {meta['action_scale']:g}, filter alpha {meta['action_filter']['alpha']:g}, "
          f"posture integral {meta['action_filter']['posture_integral']:g}, {meta['control_rate_hz']:g} Hz")
    print(f"  observation: {meta['observation_dim']} float32, normalisation "
          f"{'inside the graph' if meta['normalization'] else 'none'}")
    print(f"  ONNX Runtime vs numpy on {len(obs)} observations: max |difference| {diff:.2e}")
    if not diff <= args.tolerance:
        print(f"export_onnx.py: the export differs from the numpy inference by {diff:.2e} "
              f"(more than --tolerance {args.tolerance:g})", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
