"""A second, independent controller for the parity tests: the controller written out in numpy.

`MirrorController` turns a sensor record and a posture command into joint targets from the
rules in docs/deployment.md, written here again in numpy, with the command side (projection,
filter) taken from a rapier env stepped beside it with the same actions. Every step it checks
its map against that env (`max_target_error`: the largest difference between its targets and
the env's `info["joint_targets"]` for the same action and command). The tests run it beside
`a1posture.Controller` (the Rust core's controller) in the MuJoCo world: two implementations,
one checked against the env, agreeing step for step.

    ctrl = MirrorController.from_policy("training/checkpoints/residual_ppo")
    targets = ctrl.reset(sensors, command) or ctrl.step(sensors, command)
    world.step(targets, ctrl.kp, ctrl.kd)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from a1posture import _native, spec
from a1posture._checks import float_array
from a1posture.env import A1PostureEnv
from a1posture.kinematics import leg_fk, posture_ik, project
from a1posture.onnx_export import resolved_env_kwargs

__all__ = ["MirrorController", "estimate_height", "HIP_OFFSETS"]

#: Hip (abduction) joint of each leg in the trunk frame, m: FR, FL, RR, RL.
HIP_OFFSETS = np.array([[0.183, -0.047, 0.0], [0.183, 0.047, 0.0], [-0.183, -0.047, 0.0], [-0.183, 0.047, 0.0]])
FOOT_RADIUS = 0.02
_SEGMENTS = {s.name: slice(s.start, s.start + s.size) for s in spec.OBSERVATION}
_SENSORS = {"imu_quat": (4,), "gyro": (3,), "q": (12,), "dq": (12,)}
_OPTIONAL = {"accel": (3,), "foot_contact": (4,)}


def _rotation(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def estimate_height(imu_quat: np.ndarray, q: np.ndarray, foot_contact: np.ndarray | None = None) -> float:
    """Trunk height above a flat floor from the IMU orientation and the joint angles: the
    mean depth below the trunk origin of the feet in contact (all four when none is), plus
    the foot radius, m."""
    feet = HIP_OFFSETS + leg_fk(np.asarray(q, dtype=np.float64).reshape(4, 3))
    depth = -(feet @ _rotation(np.asarray(imu_quat, dtype=np.float64)).T)[:, 2]
    on = np.ones(4, dtype=bool) if foot_contact is None or not np.any(foot_contact) else np.asarray(foot_contact)
    return float(depth[on].mean() + FOOT_RADIUS)


def check_sensors(sensors: Any) -> dict[str, np.ndarray]:
    """The sensor record as float64 arrays (foot_contact bool), checked key by key."""
    if not isinstance(sensors, dict):
        raise TypeError(f"sensors: expected a dict of arrays with keys {sorted(_SENSORS)}, got {type(sensors).__name__}")
    out = {}
    for key, shape in _SENSORS.items():
        if key not in sensors:
            raise ValueError(f"sensors: expected key {key!r} {shape}, got keys {sorted(sensors)}")
        out[key] = float_array(f"sensors[{key!r}]", sensors[key], shape)
    for key, shape in _OPTIONAL.items():
        if key in sensors and sensors[key] is not None:
            v = np.asarray(sensors[key])
            if v.shape != shape:
                raise ValueError(f"sensors[{key!r}]: expected shape {shape}, got {v.shape}")
            out[key] = v.astype(bool) if key == "foot_contact" else float_array(f"sensors[{key!r}]", v, shape)
    return out


class MirrorController:
    """Sensors + command -> joint targets for one robot, with the env's command side
    beside it. Build with `from_policy` or `from_onnx`; `reset(sensors, command)` at an
    episode's start, then `targets = step(sensors, command)` every `control_dt`."""

    def __init__(self, act: Any, env_kwargs: dict[str, Any], label: str = "policy"):
        self._act = act
        self.label = label
        kw = resolved_env_kwargs(dict(env_kwargs))
        self.env_kwargs = kw
        # The env beside the robot: only its command side is used; nominal, exact sensors.
        side = {k: v for k, v in env_kwargs.items()
                if spec.setting(k).group not in ("randomization", "reward") and k not in ("commands",)}
        self._env = A1PostureEnv(**side)
        self.residual = bool(kw["residual"])
        self.posture_head = kw["action_head"] == "posture"
        self.alpha = float(kw["action_filter"])
        self.rate = float(kw["posture_integral"]) if self.posture_head else 0.0
        self.scale = float(kw["action_scale"])
        self.posture_scale = np.array([kw[f"posture_scale_{a}"] for a in ("roll", "pitch", "yaw", "height")])
        self.stand = np.array(_native.STANDING_POSE, dtype=np.float64)
        self.lower = np.array(_native.JOINT_LOWER, dtype=np.float64)
        self.upper = np.array(_native.JOINT_UPPER, dtype=np.float64)
        self.kp = np.full(12, float(kw["kp"]))
        self.kd = np.full(12, float(kw["kd"]))
        self.control_dt = float(kw["control_dt"])
        self.action_dim = 16 if self.posture_head else 12
        self.max_target_error = 0.0
        self.observation = np.zeros(_native.OBS_DIM, np.float32)
        self.action = np.zeros(self.action_dim, np.float32)
        self.command = np.zeros(4)
        self.height_estimate = float("nan")
        self._pending: tuple[np.ndarray, np.ndarray] | None = None
        self._policy_reset: Any = None

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_policy(cls, policy: Any, **env_kwargs: Any) -> MirrorController:
        """From "baseline" (the IK controller: the zero residual), a checkpoint path
        `load_policy` reads, or a policy with `predict` and `env_kwargs`; `env_kwargs`
        extend or override the policy's own settings."""
        from a1posture.evaluation import deployment_kwargs

        if isinstance(policy, str) and policy == "baseline":
            kw = {"residual": True, **env_kwargs}
            dim = 16 if kw.get("action_head") == "posture" else 12
            return cls(lambda obs: np.zeros(dim, np.float32), kw, "IK baseline")
        label = "policy"
        if isinstance(policy, (str, Path)):
            from a1posture.policies import load_policy

            label = Path(policy).stem
            policy = load_policy(policy)
        if not hasattr(policy, "predict"):
            raise TypeError(f"policy: expected 'baseline', a checkpoint path or a policy with predict, got {policy!r}")
        kw = {**deployment_kwargs(dict(getattr(policy, "env_kwargs", {}) or {})), **env_kwargs}
        act = lambda obs: np.asarray(policy.predict(obs[None], deterministic=True)[0], np.float32)[0]
        ctrl = cls(act, kw, label)
        # A policy with state (the feedback controller's integrators) starts each episode fresh.
        ctrl._policy_reset = policy.reset if callable(getattr(policy, "reset", None)) else None
        return ctrl

    @classmethod
    def from_onnx(cls, path: str | Path, **env_kwargs: Any) -> MirrorController:
        """From an exported ONNX model and its metadata alone (needs onnxruntime)."""
        from a1posture.onnx_export import OnnxPolicy

        ctrl = cls.from_policy(OnnxPolicy(path), **env_kwargs)
        ctrl.label = f"{Path(path).parent.name}.onnx"
        return ctrl

    # ----------------------------------------------------------------- stepping
    def reset(self, sensors: Any, command: Any) -> np.ndarray:
        """Starts an episode: the command filter at the projected `command` (roll, pitch,
        yaw, height), the action filter at its start state; returns the observation."""
        s = check_sensors(sensors)
        c = float_array("command", command, (4,))
        obs, _ = self._env.reset(seed=0, options={"command_schedule": c[None]})
        self._env.set_command(*c)
        self.applied = obs[_SEGMENTS["prev_action"]].astype(np.float64)
        if self.posture_head:
            self.applied = np.r_[obs[_SEGMENTS["prev_posture_action"]].astype(np.float64), self.applied]
        self._pending = None
        if self._policy_reset is not None:
            self._policy_reset()
        self.max_target_error = 0.0
        self.command = np.asarray(self._env._native.command()[0], dtype=np.float64)
        self.observation = self._observation(s, self._env.observation())
        self.action = np.zeros(self.action_dim, np.float32)
        return self.observation

    @property
    def height(self) -> float:
        """The trunk height estimated from the last sensors, m."""
        return self.height_estimate

    def step(self, sensors: Any, command: Any) -> np.ndarray:
        """Joint targets (12,) rad for this control step, from the sensors read now and the
        posture command (raw: projected and filtered here)."""
        s = check_sensors(sensors)
        c = float_array("command", command, (4,))
        self._env.set_command(*c)
        if self._pending is not None:
            action, targets = self._pending
            side_obs, _, _, _, info = self._env.step(action)
            self.max_target_error = max(self.max_target_error, float(np.max(np.abs(targets - info["joint_targets"]))))
        else:
            side_obs = self._env.observation()
        obs = self._observation(s, side_obs)
        action = np.asarray(self._act(obs), dtype=np.float32).reshape(self.action_dim)
        self.command = np.asarray(self._env._native.command()[0], dtype=np.float64)
        self.applied = self._filter(action)
        targets = self._targets(self.command, self.applied)
        self._pending = (action, targets)
        self.observation, self.action = obs, action
        return targets

    def _observation(self, s: dict[str, np.ndarray], side_obs: np.ndarray) -> np.ndarray:
        rot = _rotation(s["imu_quat"])
        command = side_obs[_SEGMENTS["command"]].astype(np.float64)
        yaw = np.arctan2(rot[1, 0], rot[0, 0])
        self.height_estimate = estimate_height(s["imu_quat"], s["q"], s.get("foot_contact"))
        obs = np.zeros(_native.OBS_DIM, np.float64)
        obs[_SEGMENTS["command"]] = command
        obs[_SEGMENTS["gravity_body"]] = rot.T @ np.array([0.0, 0.0, -1.0])
        obs[_SEGMENTS["yaw_error"]] = (yaw - command[2] + np.pi) % (2 * np.pi) - np.pi
        obs[_SEGMENTS["angular_velocity_body"]] = s["gyro"]
        obs[_SEGMENTS["height"]] = self.height_estimate
        obs[_SEGMENTS["joint_pos_rel"]] = s["q"] - self.stand
        obs[_SEGMENTS["joint_vel"]] = s["dq"]
        obs[_SEGMENTS["prev_action"]] = self.applied[4:] if self.posture_head else self.applied
        obs[_SEGMENTS["command_rate"]] = side_obs[_SEGMENTS["command_rate"]]
        if self.posture_head:
            obs[_SEGMENTS["prev_posture_action"]] = self.applied[:4]
        return obs.astype(np.float32)

    def _filter(self, action: np.ndarray) -> np.ndarray:
        a = np.clip(action.astype(np.float64), -1.0, 1.0)
        applied = self.alpha * self.applied + (1.0 - self.alpha) * a if self.alpha > 0 else a
        if self.posture_head and self.rate > 0:
            applied[:4] = np.clip(self.applied[:4] + self.rate * a[:4], -1.0, 1.0)
        return applied

    def _targets(self, command: np.ndarray, applied: np.ndarray) -> np.ndarray:
        joints = applied[4:] if self.posture_head else applied
        if not self.residual:
            q = self.stand + self.scale * joints * np.where(joints >= 0, self.upper - self.stand, self.stand - self.lower)
        else:
            if self.posture_head and np.any(applied[:4] != 0.0):
                command = np.asarray(project(*(command + self.posture_scale * applied[:4]))[0], dtype=np.float64)
            q = np.asarray(posture_ik(*command)[0], dtype=np.float64).reshape(12) + self.scale * joints
        return np.clip(q, self.lower, self.upper)
