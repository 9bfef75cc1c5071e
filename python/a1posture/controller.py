"""The robot side of the env as one object: sensors and a command in, joint targets out.

`Controller` runs exactly the code the env runs between the simulated world and the policy
(the Rust core's `controller` module): the command projected onto the feasible set and
rate-limited, the trunk height estimated from the legs and the IMU, the observation built
from the sensor record, the policy, the action filter, the posture head's integrator, the
action map and the posture IK. It knows nothing of the simulator, so the same object drives
rapier, another engine or the robot:

    ctrl = Controller.from_onnx("training/checkpoints/residual_ppo/policy.onnx")
    ctrl.reset(sensors, command)
    while True:
        targets = ctrl.step(sensors, command)  # (12,) rad, to the joints' PD (ctrl.kp, ctrl.kd)
        ...  # hold targets for ctrl.control_dt, then read the sensors again

`sensors` is a dict of arrays with the keys of `a1posture.spec.SENSORS`: `imu_quat` (4,),
`gyro` (3,), `q` (12,), `dq` (12,), optionally `accel` (3,) and `foot_contact` (4,).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from . import _native, spec
from ._model import model_text

__all__ = ["Controller"]

_SENSORS = {s.name: s for s in spec.SENSORS}


def sensor_arrays(sensors: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The record as contiguous arrays (float64; bool for `foot_contact`), checked: a missing
    required key, an unknown key, a wrong shape or a non-finite value is a ValueError."""
    if not isinstance(sensors, Mapping):
        raise TypeError(f"sensors: expected a dict of arrays, got {type(sensors).__name__}")
    unknown = set(sensors) - set(_SENSORS)
    if unknown:
        raise ValueError(f"sensors: unknown keys {sorted(unknown)}; expected {sorted(_SENSORS)}")
    out: dict[str, np.ndarray] = {}
    for name, s in _SENSORS.items():
        value = sensors.get(name)
        if value is None:
            if s.required:
                raise ValueError(f"sensors: {name!r} is required ({s.doc}, shape ({s.size},)); got keys {sorted(sensors)}")
            continue
        dtype = bool if name == "foot_contact" else np.float64
        a = np.ascontiguousarray(np.asarray(value).reshape(-1) if np.ndim(value) else value, dtype=dtype)
        if a.shape != (s.size,):
            raise ValueError(f"sensors[{name!r}]: expected shape ({s.size},), got {np.shape(value)}")
        if dtype is not bool and not np.all(np.isfinite(a)):
            raise ValueError(f"sensors[{name!r}]: expected finite values, got {a.tolist()}")
        out[name] = a
    return out


def _command(command: Any) -> np.ndarray:
    c = np.ascontiguousarray(command, dtype=np.float64)
    if c.shape != (4,):
        raise ValueError(f"command: expected shape (4,) (roll, pitch, yaw, height), got {np.shape(command)}")
    return c


class Controller:
    """The posture controller of one robot: `targets = controller.step(sensors, command)`.

    Args:
        policy: a function from the observation (OBS_DIM,) float32 to the action
            (action_dim,), or None for the zero action (with `residual=True`: the analytic IK
            controller).
        model_path: the robot's URDF (default: the shipped A1).
        **env_kwargs: the env settings the policy was trained with (the controller's:
            `residual`, `action_scale`, `action_head`, `posture_scale_*`, `action_filter`,
            `posture_integral`, `command_filter`, `command_rate_*`, `command_accel_*`,
            `stability_margin`, `ground_clearance`, `control_dt`, `kp`, `kd`; the others are
            accepted and ignored).
    """

    def __init__(self, policy: Callable[[np.ndarray], Any] | None = None, model_path: str | None = None, **env_kwargs: Any):
        self._native = _native.NativeController(model_text(model_path), **env_kwargs)
        self._policy = policy
        self.env_kwargs = dict(env_kwargs)
        self.action_dim: int = self._native.action_dim()
        self.control_dt: float = self._native.control_dt()
        self.kp: np.ndarray = self._native.kp()
        self.kd: np.ndarray = self._native.kd()
        self.observation: np.ndarray = np.zeros(_native.OBS_DIM, np.float32)
        self.action: np.ndarray = np.zeros(self.action_dim, np.float32)
        # A policy with state (the feedback controller's integrators) starts each episode fresh.
        self._policy_reset: Callable[[], Any] | None = None

    @classmethod
    def from_policy(cls, policy: Any, **env_kwargs: Any) -> Controller:
        """A controller around a trained policy (a `TrainedPolicy`, or a path `load_policy`
        reads) or `"baseline"` (the IK controller: the zero residual). `env_kwargs` go over
        the policy's own."""
        if isinstance(policy, str) and policy == "baseline":
            return cls(None, **{"residual": True, **env_kwargs})
        if isinstance(policy, (str, Path)):
            from .policies import load_policy

            policy = load_policy(policy)
        kwargs = {**dict(getattr(policy, "env_kwargs", {})), **env_kwargs}

        def act(obs: np.ndarray) -> np.ndarray:
            return policy.predict(obs, deterministic=True)[0]

        ctrl = cls(act, **kwargs)
        reset = getattr(policy, "reset", None)
        ctrl._policy_reset = reset if callable(reset) else None
        return ctrl

    @classmethod
    def from_onnx(cls, path: str | Path, providers: list[str] | None = None) -> Controller:
        """A controller from an exported ONNX model alone: its metadata's `env_kwargs` give
        the settings, ONNX Runtime runs the graph (the `onnx` extra's onnxruntime)."""
        try:
            import onnxruntime as ort
        except ImportError as e:  # pragma: no cover - the onnx extra is missing
            raise ImportError("Controller.from_onnx needs onnxruntime: pip install 'a1posture[onnx]'") from e
        session = ort.InferenceSession(str(path), providers=providers or ["CPUExecutionProvider"])
        meta = {k: json.loads(v) for k, v in session.get_modelmeta().custom_metadata_map.items()}
        if "env_kwargs" not in meta:
            raise ValueError(f"{path}: expected an a1posture ONNX export (metadata 'env_kwargs'), got keys {sorted(meta)}")

        def act(obs: np.ndarray) -> np.ndarray:
            return session.run(["action"], {"observation": obs[None]})[0][0]

        ctrl = cls(act, **meta["env_kwargs"])
        ctrl.metadata = meta
        return ctrl

    def reset(self, sensors: Mapping[str, Any], command: Any) -> np.ndarray:
        """Starts an episode at `command` (tracked as it is, projected) with the sensors read;
        returns the observation."""
        self._native.reset(_command(command), **sensor_arrays(sensors))
        if self._policy_reset is not None:
            self._policy_reset()
        self.observation = self._native.observation()
        self.action = np.zeros(self.action_dim, np.float32)
        return self.observation

    def observe(self, sensors: Mapping[str, Any], command: Any) -> np.ndarray:
        """The first half of a step: the command filter moves, the observation is built."""
        self._native.observe(_command(command), **sensor_arrays(sensors))
        self.observation = self._native.observation()
        return self.observation

    def act(self, action: Any) -> np.ndarray:
        """The second half: joint targets (12,) rad of an action (action_dim,)."""
        a = np.ascontiguousarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (self.action_dim,):
            raise ValueError(f"action: expected shape ({self.action_dim},), got {np.shape(action)}")
        self.action = a.astype(np.float32)
        return self._native.act(a)

    def step(self, sensors: Mapping[str, Any], command: Any) -> np.ndarray:
        """One control step: joint position targets (12,) float64, rad, for the PD
        controllers, from the sensors read and the command asked for."""
        obs = self.observe(sensors, command)
        action = np.zeros(self.action_dim) if self._policy is None else self._policy(obs)
        return self.act(action)

    @property
    def command(self) -> np.ndarray:
        """The command tracked (4,): projected, after the command filter."""
        return self._native.command()

    @property
    def height(self) -> float:
        """The trunk height estimated from the last sensors, m."""
        return self._native.height()
