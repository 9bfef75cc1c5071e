"""Replay MuJoCo reference trajectories in our simulator and measure the differences.

The references (tests/data/mujoco_f{1,2,3}.npz, made by `make reference`) hold, per 50 Hz
control step, the joint targets MuJoCo was given and the state after the step. They are the
converged, creep-free MuJoCo setting ("rigid": elliptic cone, impratio 100, noslip, solref
0.005, dt 0.0005); tests/data/mujoco_workload_f*.npz hold WORKLOAD.md's own MuJoCo setup,
whose soft contacts creep (docs/physics.md). `replay`
feeds the same targets to `Simulator` with the given physics settings; `compare` gives the
errors WORKLOAD.md sets tolerances on:

- height: RMS of base-height difference, m (tolerance 5 mm);
- roll, pitch: RMS of attitude difference, rad (0.01); yaw: RMS, rad (0.02);
- drift: |our horizontal displacement - MuJoCo's| between t = 2 s and the end, m (1 cm).
  The first 2 s are left out: both robots drop 3 cm from the W1 start and land, which
  shifts the base a few centimetres in both engines and is not drift.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .simulator import Simulator

__all__ = ["TOLERANCES", "FidelityErrors", "compare", "load_reference", "replay", "quat_to_rpy"]

TOLERANCES = {"height": 0.005, "roll": 0.01, "pitch": 0.01, "yaw": 0.02, "drift": 0.01}
SETTLE_SECONDS = 2.0


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """(…, 4) quaternions (w, x, y, z) → (…, 3) roll, pitch, yaw (ZYX)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def load_reference(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of one reference file."""
    with np.load(path, allow_pickle=False) as d:
        return {k: d[k] for k in d.files}


def replay(ref: dict[str, np.ndarray], num_threads: int | None = 1, **physics: Any) -> dict[str, np.ndarray]:
    """Runs the reference's targets in `Simulator(**physics)`; returns base_pos and base_quat per step."""
    kwargs = dict(kp=float(ref["kp"]), kd=float(ref["kd"]), friction=float(ref["friction"]),
                  control_dt=float(ref["control_dt"]))
    kwargs.update(physics)
    sim = Simulator(num_envs=1, num_threads=num_threads, **kwargs)
    sim.reset(base_height=float(ref["base_height"]), joint_pos=ref["start_joint_pos"].astype(np.float64))
    targets = ref["joint_targets"].astype(np.float64)
    pos = np.empty((len(targets), 3))
    quat = np.empty((len(targets), 4))
    for k, t in enumerate(targets):
        s = sim.step(t)
        pos[k] = s["base_pos"][0]
        quat[k] = s["base_quat"][0]
    return {"base_pos": pos, "base_quat": quat}


@dataclass
class FidelityErrors:
    """Differences of one replay from its reference (SI units)."""

    height: float
    roll: float
    pitch: float
    yaw: float
    drift: float
    fell: bool

    def within(self, tolerances: dict[str, float] = TOLERANCES) -> bool:
        """All errors inside the tolerances and the robot upright."""
        return not self.fell and all(getattr(self, k) <= v for k, v in tolerances.items())

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def compare(ours: dict[str, np.ndarray], ref: dict[str, np.ndarray]) -> FidelityErrors:
    """Errors of a replay against its reference."""
    rms = lambda e: float(np.sqrt(np.mean(np.square(e))))
    rpy_o = quat_to_rpy(ours["base_quat"])
    rpy_r = quat_to_rpy(ref["base_quat"].astype(np.float64))
    d = rpy_o - rpy_r
    d[:, 2] = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
    k0 = int(round(SETTLE_SECONDS / float(ref["control_dt"]))) - 1
    k0 = min(max(k0, 0), len(rpy_o) - 1)
    move_o = ours["base_pos"][-1, :2] - ours["base_pos"][k0, :2]
    move_r = ref["base_pos"][-1, :2].astype(np.float64) - ref["base_pos"][k0, :2]
    return FidelityErrors(
        height=rms(ours["base_pos"][:, 2] - ref["base_pos"][:, 2]),
        roll=rms(d[:, 0]),
        pitch=rms(d[:, 1]),
        yaw=rms(d[:, 2]),
        drift=float(np.linalg.norm(move_o - move_r)),
        fell=bool(np.any(ours["base_pos"][:, 2] < 0.12)),
    )
