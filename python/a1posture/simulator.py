"""`Simulator`: N bare A1 robots in rapier3d with PD joint control, stepped in parallel."""

from __future__ import annotations

import numpy as np

from . import _native, spec
from ._checks import float_array
from ._model import model_text

__all__ = ["IMPULSE_JOINTS", "Simulator"]

#: rapier's impulse joints (twelve revolute joints between 13 rigid bodies) at the setting
#: that holds every fidelity tolerance (docs/physics.md): ``Simulator(**IMPULSE_JOINTS)``, or
#: ``gym.make("A1Posture-v0", **IMPULSE_JOINTS)``. The default is one rapier multibody with
#: its motors in its dynamics, 2.6x cheaper a step.
IMPULSE_JOINTS: dict[str, object] = dict(_native.IMPULSE_JOINTS)  # SimConfig::impulse_joints() in the core


def _short(value) -> str:
    """`value` for an error message: long integers in e-notation."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and abs(int(value)) >= 10**6:
        return f"{float(value):.5e}" if abs(int(value)) < 10**300 else f"an integer of {int(value).bit_length()} bits"
    return repr(value)


class Simulator:
    """N simulated A1 robots on flat ground, each in its own rapier3d world.

    The PD law `tau = kp (q* - q) - kd qdot`, clipped to the URDF efforts, runs inside
    rapier: the spring acts on the measured angle and the damping is implicit (MuJoCo's
    implicitfast), which keeps the default 5 ms solver substep stable. By default the robot is
    one rapier multibody whose motors act in its dynamics; `IMPULSE_JOINTS` gives rapier's
    impulse joints at their own calibrated setting. Joints are
    ordered FR, FL, RR, RL x (hip, thigh, calf). Joint angles are continuous over each joint's
    whole range in every joint model (the thigh's reaches 4.19 rad).

    Bad input raises `ValueError` (or `TypeError` for a wrong type) saying what was expected
    and what arrived; physics that diverges to non-finite numbers raises
    `a1posture.A1PostureError` instead of returning NaN.

    Args:
        num_envs: robots in the batch.
        num_threads: worker threads stepping them (None: all cores).
        model_path: a URDF of the same shape as the shipped A1 model (None: the shipped one).
        **physics: the physics settings of `a1posture.spec.PHYSICS_KWARGS` (`physics_dt`,
            `control_dt`, `kp`, `kd`, `friction`, `gravity`, `joint_model`, ...; see
            docs/physics.md); one left out or given as None takes its default.
    """

    def __init__(
        self,
        num_envs: int = 1,
        num_threads: int | None = None,
        model_path: str | None = None,
        **physics,
    ):
        physics = {k: v for k, v in physics.items() if v is not None}
        spec.check_kwargs(physics, "Simulator", allowed=spec.PHYSICS_KWARGS)
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or not 1 <= num_envs <= 65536:
            raise ValueError(f"num_envs: expected an integer in [1, 65536], got {_short(num_envs)}")
        if num_threads is not None and (
            not isinstance(num_threads, (int, np.integer)) or isinstance(num_threads, bool) or not 1 <= num_threads <= 1024
        ):
            raise ValueError(f"num_threads: expected None or an integer in [1, 1024], got {_short(num_threads)}")
        self._sim = _native.Simulator(
            model_urdf=model_text(model_path),
            num_envs=int(num_envs),
            num_threads=None if num_threads is None else int(num_threads),
            **physics,
        )
        self.num_envs = int(num_envs)
        #: The physics settings in force.
        self.config: dict = dict(self._sim.config())

    @property
    def num_threads(self) -> int:
        """Worker threads stepping the batch."""
        return self._sim.num_threads

    def reset(self, base_height: float = 0.32, joint_pos=None) -> dict[str, np.ndarray]:
        """Rebuilds every robot at rest and returns the state.

        `base_height` is a scalar or (N,), the trunk height in [0.1, 10] m; `joint_pos` is
        (12,) or (N, 12), default the standing pose (0, 0.83, -1.66) per leg, each angle
        within its joint's limits (`ValueError` otherwise, naming the joint: clip it first).
        On an error no robot changes.
        """
        if joint_pos is None:
            joint_pos = np.array(_native.STANDING_POSE)
        h = float_array("base_height", base_height)
        q = float_array("joint_pos", joint_pos)
        self._sim.reset(h, q)
        return self.state()

    def step(self, joint_targets) -> dict[str, np.ndarray]:
        """Sets the joint targets, (N, 12) or (12,), advances one control step, returns the state.

        Targets outside a joint's range `[lower, upper]` (the URDF limits) are clipped to it, so
        the PD torque never pushes a joint into its limit; `joint_torque` is computed from the
        clipped targets. NaN or inf raise `ValueError` before any robot moves.
        """
        self._sim.step(float_array("joint_targets", joint_targets))
        return self.state()

    def state(self) -> dict[str, np.ndarray]:
        """Arrays with leading N: base_pos (3), base_quat (4, w x y z), base_linvel, base_angvel
        (world frame), joint_pos, joint_vel, joint_torque (12), foot_contact (4, bool)."""
        return self._sim.state()

    def link_poses(self, env: int = 0) -> np.ndarray:
        """World poses of the 13 links of robot `env`, (13, 7) rows of (x, y, z, qw, qx, qy, qz)."""
        return self._sim.link_poses(env)
