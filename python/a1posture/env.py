"""`A1Posture-v0`: the Unitree A1 tracking body-posture commands in rapier3d."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from . import _native
from ._checks import float_array
from ._model import model_text

__all__ = ["A1PostureEnv", "ENV_KWARGS", "check_kwargs"]

#: Every keyword argument the env accepts, with its default (physics ones from docs/physics.md).
ENV_KWARGS: dict[str, Any] = dict(_native.NativeEnv(model_text()).config())


def check_kwargs(kwargs: dict[str, Any], owner: str = "A1PostureEnv") -> dict[str, Any]:
    """Raises TypeError naming any keyword argument the env does not know."""
    unknown = sorted(set(kwargs) - set(ENV_KWARGS))
    if unknown:
        raise TypeError(
            f"{owner} got unexpected keyword arguments {unknown}; "
            f"allowed: {sorted(ENV_KWARGS) + ['camera_distance', 'camera_view', 'model_path', 'render_height', 'render_mode', 'render_width']}"
        )
    return kwargs


def _check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(action)
    if arr.dtype.kind != "f":
        raise TypeError(f"action: expected a float32 or float64 array of shape {shape}, got dtype {arr.dtype}")
    return float_array("action", arr, shape)


class A1PostureEnv(gym.Env):
    """## Description
    The Unitree A1 quadruped stands on flat ground and must make its trunk follow a posture
    command, roll, pitch, yaw and height, alone or combined, while its feet stay where they
    stand. Physics is rapier3d (multibody joints, PD position control clipped to the URDF
    torque limits); the analytic posture IK of the student report (its eqs 2.1-2.24,
    generalised to any combination as one rigid transform) gives the baseline controller.

    Each episode follows a command schedule, one (roll, pitch, yaw, height) per control
    step. By default it is drawn per episode from the feasible set: an opening hold at the
    nominal posture, then targets (half moving one axis, like one slider, half moving all
    four) reached by steps, cosine sweeps over 0.5-2 s or fast drags over 0.15-0.4 s and held
    1-3 s. `reset(options={"command_schedule": S})` with S a float array (T, 4) fixes it; that
    episode truncates after T steps. Commands outside the feasible set are projected onto it
    and flagged with `info["command_clamped"]`; they never produce NaN joint targets.

    ## Action Space
    `Box(-1, 1, (12,), float32)`, joints ordered FR, FL, RR, RL x (hip, thigh, calf). With
    `residual=False` the joint targets are `standing_pose + action_scale * a` (standing pose
    (0, 0.83, -1.66) rad per leg); with `residual=True` they are `ik(command) + action_scale * a`,
    so a zero action is exactly the IK baseline. Actions are clipped to [-1, 1] and targets
    to the joint limits. Default `action_scale`: 1.0 rad (absolute), 0.1 rad (residual).

    ## Observation Space
    `Box(-inf, inf, (48,), float32)`:

    | index | field | unit |
    |---|---|---|
    | 0-3 | command (roll, pitch, yaw, height) after projection | rad, m |
    | 4-6 | gravity direction in the trunk frame | unit vector |
    | 7 | yaw error (measured yaw - commanded), wrapped | rad |
    | 8-10 | trunk angular velocity, trunk frame | rad/s |
    | 11 | trunk height above the ground | m |
    | 12-23 | joint angles minus the standing pose | rad |
    | 24-35 | joint velocities | rad/s |
    | 36-47 | previous action (clipped) | - |

    ## Rewards
    `reward = sum(w_term * term)`, each unweighted term reported as `info["reward_<term>"]`:
    - `orientation` = exp(-|e_rpy|^2 / orientation_sigma^2), e_rpy the wrapped roll, pitch,
      yaw errors; weight `w_orientation` (1.0), sigma 0.1 rad.
    - `height` = exp(-e_h^2 / height_sigma^2); weight `w_height` (1.0), sigma 0.02 m.
    - `action_rate` = -|a_t - a_{t-1}|^2; weight `w_action_rate` (0.01).
    - `torque` = -|tau|^2, (N·m)^2; weight `w_torque` (1e-4).
    - `joint_limit` = -sum max(0, 1 - d / joint_limit_margin), d each joint's distance to its
      nearest limit; weight `w_joint_limit` (0.1), margin 0.1 rad.

    `info` also holds `posture` (measured roll, pitch, yaw, height), `command`,
    `command_clamped`, `joint_targets`, `joint_torque`, `foot_contact`, `foot_slip`
    (horizontal foot travel this step while in contact, m) and `trunk_contact`.

    ## Starting State
    The trunk at the first command's posture with the joints at its IK solution (feet just
    touching the ground), at rest, plus uniform joint noise of +-`reset_noise_scale` rad
    (default 0). The same seed gives bit-identical episodes.

    ## Episode End
    Terminated when the trunk touches the ground or tilts more than `max_tilt` (0.8 rad) from
    upright. Truncated after `episode_seconds` (10 s, 500 steps) or the given schedule's T steps.

    ## Arguments
    `gym.make("A1Posture-v0", **kwargs)`: `residual`, `action_scale`, `episode_seconds`, the
    reward weights and sigmas above, `max_tilt`, `reset_noise_scale`, physics settings
    (`physics_dt`, `control_dt` 0.02, `kp` 60, `kd` 2, `friction` 1.0, `gravity`,
    `solver_iterations`, `pgs_iterations`, `contact_frequency`, `contact_damping_ratio`,
    `coulomb_friction`), `model_path` (a URDF shaped like the shipped one), `render_mode`
    ("rgb_array" or "human"), `render_width` (640), `render_height` (480), `camera_view`
    ("follow", "side", "front", "rear", "top", "bottom") and `camera_distance` (1.2 m).
    `ENV_KWARGS` lists them with defaults; an unknown one raises TypeError.

    ## Version History
    - v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(
        self,
        render_mode: str | None = None,
        model_path: str | None = None,
        render_width: int = 640,
        render_height: int = 480,
        camera_view: str = "follow",
        camera_distance: float = 1.2,
        **kwargs: Any,
    ):
        check_kwargs(kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self._camera = dict(width=int(render_width), height=int(render_height), view=str(camera_view), distance=float(camera_distance))
        self._window = None
        if "action_scale" not in kwargs:
            kwargs["action_scale"] = 0.1 if kwargs.get("residual", False) else 1.0
        self.render_mode = render_mode
        self._native = _native.NativeEnv(model_text(model_path), **kwargs)
        self.config: dict[str, Any] = dict(self._native.config())
        self.action_space = gym.spaces.Box(-1.0, 1.0, (12,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (_native.OBS_DIM,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        schedule = None
        options = dict(options or {})
        if "command_schedule" in options:
            schedule = float_array("command_schedule", options.pop("command_schedule"))
            if schedule.ndim != 2 or schedule.shape[1] != 4 or schedule.shape[0] < 1:
                raise ValueError(
                    f"command_schedule: expected shape (T, 4) of (roll, pitch, yaw, height), got {schedule.shape}"
                )
        if options:
            raise ValueError(f"options: expected only 'command_schedule', got {sorted(options)}")
        native_seed = None
        if seed is not None:
            if not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
            native_seed = int(seed)
        elif not hasattr(self, "_seeded"):
            # Unseeded first reset: draw a seed from Gymnasium's generator, like other envs.
            native_seed = int(self.np_random.integers(0, 2**63 - 1))
        self._seeded = True
        obs = self._native.reset(native_seed, schedule)
        return obs, {"command_schedule": self._native.command_schedule()}

    def step(self, action):
        a = _check_action(action, (12,))
        obs, reward, terminated, truncated, info = self._native.step(a)
        return obs, float(reward), bool(terminated), bool(truncated), info

    def ik_targets(self) -> np.ndarray:
        """The analytic IK controller's joint targets for the current command, (12,)."""
        return self._native.ik_targets()

    def render(self):
        """`rgb_array`: an (H, W, 3) uint8 frame from the CPU renderer (no GPU, no display).
        `human`: shows that frame in a matplotlib window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        frame = self.frame()
        if self.render_mode == "rgb_array":
            return frame
        from ._viewer import Window

        if self._window is None:
            self._window = Window("A1Posture-v0")
        self._window.show(frame)
        return None

    def frame(self, view: str | None = None, width: int | None = None, height: int | None = None,
              distance: float | None = None) -> np.ndarray:
        """An (H, W, 3) uint8 frame with the env's camera, any setting overridden.

        Views: follow (3/4 chase), side, front, rear, top, bottom (through the floor).
        """
        c = self._camera
        return self._native.render(
            int(width or c["width"]), int(height or c["height"]), view or c["view"], float(distance or c["distance"])
        )

    def close(self):
        if self._window is not None:
            self._window.close()
            self._window = None

    def link_poses(self) -> np.ndarray:
        """World poses of the 13 links, (13, 7) rows of (x, y, z, qw, qx, qy, qz)."""
        return self._native.link_poses()

    @property
    def elapsed_steps(self) -> int:
        """Control steps taken in this episode."""
        return self._native.elapsed_steps
