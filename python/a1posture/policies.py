"""Policies with stable-baselines3's `predict` interface: the IK baseline and trained checkpoints."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from . import _native
from . import spec as _spec
from .kinematics import posture_ik

__all__ = [
    "FeedbackController", "IKBaseline", "TrainedPolicy", "absolute_action", "is_plain_sb3_zip", "load_policy",
    "load_sb3_zip",
]

_STAND = np.array(_native.STANDING_POSE)
_LOWER = np.array(_native.JOINT_LOWER)
_UPPER = np.array(_native.JOINT_UPPER)


class IKBaseline:
    """The analytic posture IK as a policy for the `residual=False` env.

    It reads the command (observation indices 0-3) and returns the absolute action whose
    joint targets are the IK solution: per joint, `(ik(command) - standing_pose)` over the
    range from the standing pose to the limit on that side, times `1 / action_scale`. In a
    `residual=True` env the same controller is the zero action.

    Args:
        action_scale: the env's `action_scale` (default 1.0, the env's default for
            `residual=False`: an action of ±1 reaches the joint limits).
    """

    def __init__(self, action_scale: float = 1.0):
        if not np.isfinite(action_scale) or action_scale <= 0:
            raise ValueError(f"action_scale: expected a finite number > 0, got {action_scale!r}")
        self.action_scale = float(action_scale)
        self.env_kwargs: dict[str, Any] = {"residual": False, "action_scale": self.action_scale}

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Actions for one observation (OBS_DIM,) or a batch (N, OBS_DIM); returns (actions, None)."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape[-1:] != (_native.OBS_DIM,):
            raise ValueError(f"observation: expected shape (..., {_native.OBS_DIM}), got {obs.shape}")
        cmd = obs[..., :4]
        q, _ = posture_ik(cmd[..., 0], cmd[..., 1], cmd[..., 2], cmd[..., 3])
        return absolute_action(q, self.action_scale).astype(np.float32), None


#: Observation segment name -> its slice of the observation vector.
_SEGMENTS = {seg.name: slice(seg.start, seg.start + seg.size) for seg in _spec.OBSERVATION}


def measured_posture_error(observation: np.ndarray) -> np.ndarray:
    """Posture error (..., 4), measured minus commanded (roll, pitch, yaw in rad, height in
    m), from the policy observation alone: roll and pitch from the gravity direction in the
    trunk frame (the roll-pitch-yaw convention of `a1posture.kinematics`), yaw from the
    wrapped yaw error, height from the height segment."""
    seg = _SEGMENTS
    obs = np.asarray(observation, dtype=np.float64)
    g = obs[..., seg["gravity_body"]]
    cmd = obs[..., seg["command"]]
    roll = np.arctan2(-g[..., 1], -g[..., 2])
    pitch = np.arctan2(g[..., 0], np.hypot(g[..., 1], g[..., 2]))
    err = np.empty(obs.shape[:-1] + (4,))
    err[..., 0] = (roll - cmd[..., 0] + np.pi) % (2 * np.pi) - np.pi
    err[..., 1] = pitch - cmd[..., 1]
    err[..., 2] = obs[..., seg["yaw_error"]][..., 0]
    err[..., 3] = obs[..., seg["height"]][..., 0] - cmd[..., 3]
    return err


class FeedbackController:
    """The analytic IK controller plus PID feedback on the posture error: the classical
    controller a learnt residual has to beat.

    It runs in the residual env with the integrating posture head (`action_head="posture"`,
    `posture_integral`): the four posture actions move a correction `c` (held within ±1,
    observed as `prev_posture_action`) that the env adds to the command, times
    `posture_scale_*`, before the IK. Per axis, with `e` the measured minus the commanded
    posture (`measured_posture_error`: from the observation only, no simulator truth), the
    controller wants

        c* = clip(-(kp·e + ki·z + kd·ė) / posture_scale, -1, 1),   z = ∫ e dt,

    and sends the posture action `(c* - c) / posture_integral` (clipped to ±1, so `c` moves
    at most `posture_integral` per step); the joint residuals are zero. The integral takes
    the error as measured; the proportional and derivative parts take it through a
    first-order low-pass of time constant `error_tau` (the IMU's and the height's noise
    would otherwise shake the trunk), and `ė` is that filtered error's finite difference.
    The integrator stops where `c*` would pass ±1 (integrator clamping, the anti-windup).
    With all gains zero it is the IK controller.

    State (the integrator, the last error) is kept per env of a batch: pass
    `episode_start` to `predict` (a bool per env, as SB3 does) or call `reset()`; a batch
    of another size restarts the state.

    Args:
        kp: proportional gain per axis (roll, pitch, yaw, height), correction per unit of error.
        ki: integral gain per axis, 1/s.
        kd: derivative gain per axis, s.
        command_filter: the command filter the controller runs behind: `None` for the env's
            default limits, or a dict of `command_rate_*` / `command_accel_*` env settings.
        posture_integral, posture_scale: the posture head the controller acts through.
        control_dt: the env's control step, s.
    """

    #: Gains chosen by the sweep of `training/tune_feedback.py` on tuning seeds disjoint
    #: from the evaluation set (docs/results.md, "The feedback controller").
    DEFAULT_GAINS = {"kp": (0.25, 0.25, 0.25, 0.25), "ki": (2.5, 2.5, 2.5, 5.0), "kd": (0.0, 0.0, 0.0, 0.0)}
    DEFAULT_ERROR_TAU = 0.1
    #: Its command filter: the fastest rate and acceleration limits at which it meets the
    #: criterion the env's default limits were chosen by, at friction 0.4
    #: (`benchmarks/command_rates.py --policy feedback --parts rates --frictions 0.4`).
    DEFAULT_FILTER = {
        "command_rate_roll": 1.5, "command_accel_roll": 7.5,
        "command_rate_pitch": 0.5, "command_accel_pitch": 2.0,
        "command_rate_yaw": 0.25, "command_accel_yaw": 1.0,
        "command_rate_height": 0.1, "command_accel_height": 0.2,
    }

    def __init__(
        self,
        kp=None,
        ki=None,
        kd=None,
        command_filter: dict[str, float] | None = None,
        posture_integral: float = 0.1,
        posture_scale: tuple[float, float, float, float] = (0.06, 0.06, 0.15, 0.03),
        control_dt: float = float(_spec.ENV_KWARGS["control_dt"]),
        error_tau: float | None = None,
    ):
        def gains(name, value):
            g = np.asarray(self.DEFAULT_GAINS[name] if value is None else value, float)
            if g.shape not in ((), (4,)) or not np.all(np.isfinite(g)) or np.any(g < 0):
                raise ValueError(f"{name}: expected 4 finite gains >= 0 (roll, pitch, yaw, height), got {value!r}")
            return np.broadcast_to(g, (4,)).copy()

        self.kp, self.ki, self.kd = gains("kp", kp), gains("ki", ki), gains("kd", kd)
        if not (0.0 < posture_integral <= 1.0):
            raise ValueError(f"posture_integral: expected a number in (0, 1], got {posture_integral!r}")
        scale = np.asarray(posture_scale, float)
        if scale.shape != (4,) or not np.all(scale > 0):
            raise ValueError(f"posture_scale: expected 4 numbers > 0, got {posture_scale!r}")
        tau = self.DEFAULT_ERROR_TAU if error_tau is None else error_tau
        if not (control_dt > 0 and np.isfinite(tau) and tau >= 0):
            raise ValueError(f"control_dt > 0 and error_tau >= 0 expected, got {control_dt!r}, {error_tau!r}")
        self.rate, self.scale, self.dt, self.tau = float(posture_integral), scale, float(control_dt), float(tau)
        filt = dict(command_filter or {})
        unknown = [k for k in filt if not (k.startswith("command_rate_") or k.startswith("command_accel_"))]
        if unknown:
            raise ValueError(f"command_filter: expected command_rate_* / command_accel_* settings, got {unknown}")
        self.command_filter = filt
        self.env_kwargs: dict[str, Any] = {
            "residual": True,
            "action_head": "posture",
            "action_scale": 0.1,
            "posture_integral": self.rate,
            **{f"posture_scale_{a}": float(v) for a, v in zip(_AXES, scale)},
            "control_dt": self.dt,
            **filt,
        }
        self._z = self._ef = self._de = None

    @classmethod
    def with_filter_scale(cls, factor: float, axes=None, own: bool = False, **kwargs) -> FeedbackController:
        """The controller behind the env's default command filter (or, with `own`, its own
        filter `DEFAULT_FILTER`) with the rate and acceleration limits of `axes` (names from
        roll, pitch, yaw, height; default all four) multiplied by `factor`."""
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"factor: expected a finite number > 0, got {factor!r}")
        axes = list(_AXES) if axes is None else list(axes)
        unknown = [a for a in axes if a not in _AXES]
        if unknown or not axes:
            raise ValueError(f"axes: expected some of {list(_AXES)}, got {axes!r}")
        base = cls.DEFAULT_FILTER if own else _spec.ENV_KWARGS
        filt = {}
        for a in _AXES:
            for kind in ("rate", "accel"):
                name = f"command_{kind}_{a}"
                filt[name] = float(base[name]) * (float(factor) if a in axes else 1.0)
        return cls(command_filter=filt, **kwargs)

    @classmethod
    def default(cls, **kwargs) -> FeedbackController:
        """The shipped gains behind the controller's own command filter (`DEFAULT_FILTER`)."""
        return cls(command_filter=dict(cls.DEFAULT_FILTER), **kwargs)

    def reset(self, mask=None) -> None:
        """Restarts the state of every env (mask None) or of the envs where `mask` is True."""
        if mask is None or self._z is None:
            self._z = self._ef = self._de = None
            return
        m = np.asarray(mask, bool)
        self._z[m] = 0.0
        self._de[m] = 0.0
        self._ef[m] = np.nan

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Actions (16 or (N, 16)) for one observation (OBS_DIM,) or a batch (N, OBS_DIM)."""
        obs = np.asarray(observation)
        if obs.dtype.kind not in "fiu":
            raise TypeError(f"observation: expected a numeric array, got dtype {obs.dtype}")
        if obs.shape[-1:] != (_native.OBS_DIM,) or obs.ndim not in (1, 2):
            raise ValueError(f"observation: expected shape ({_native.OBS_DIM},) or (N, {_native.OBS_DIM}), got {obs.shape}")
        batch = obs.reshape(-1, _native.OBS_DIM).astype(np.float64)
        n = len(batch)
        if self._z is None or len(self._z) != n:
            self._z, self._de, self._ef = np.zeros((n, 4)), np.zeros((n, 4)), np.full((n, 4), np.nan)
        if episode_start is not None:
            self.reset(np.broadcast_to(np.asarray(episode_start, bool), (n,)))
        e = measured_posture_error(batch)
        fresh = np.isnan(self._ef)
        last = np.where(fresh, e, self._ef)
        ef = last + self.dt / (self.tau + self.dt) * (e - last)
        self._de = np.where(fresh, 0.0, (ef - last) / self.dt)
        self._ef = ef
        p = self.kp * ef + self.kd * self._de
        z_next = self._z + e * self.dt
        # Anti-windup (integrator clamping): integration stops where the correction would
        # pass ±1, the values of z for which -(p + ki·z) / scale stays within ±1; a z already
        # outside (the proportional part moved) is kept, not pulled in.
        ki = np.where(self.ki > 0, self.ki, 1.0)
        lo = np.where(self.ki > 0, (-self.scale - p) / ki, -np.inf)
        hi = np.where(self.ki > 0, (self.scale - p) / ki, np.inf)
        self._z = np.clip(z_next, np.minimum(lo, self._z), np.maximum(hi, self._z))
        want = np.clip(-(p + self.ki * self._z) / self.scale, -1.0, 1.0)
        held = batch[:, _SEGMENTS["prev_posture_action"]]
        actions = np.zeros((n, 16), np.float32)
        actions[:, :4] = np.clip((want - held) / self.rate, -1.0, 1.0)
        return (actions[0] if obs.ndim == 1 else actions), None


_AXES = ("roll", "pitch", "yaw", "height")


def action_dim(env_kwargs: dict[str, Any]) -> int:
    """Length of the action of an env built with `env_kwargs`: 16 with the posture head, else 12."""
    return _native.ACT_DIM + (4 if env_kwargs.get("action_head", "joint") == "posture" else 0)


def absolute_action(q, action_scale: float = 1.0) -> np.ndarray:
    """The absolute action (..., 12) whose joint targets are `q` (..., 12) rad: per joint
    and side, `(q - standing_pose) / (action_scale * (limit - standing_pose))`, clipped to
    [-1, 1] (the env's map from absolute actions to joint targets, inverted)."""
    d = np.asarray(q, dtype=np.float64) - _STAND
    side = np.where(d >= 0.0, _UPPER - _STAND, _STAND - _LOWER)
    return np.clip(d / (float(action_scale) * side), -1.0, 1.0)


# --------------------------------------------------------------------------------------------
# Trained policies: a checkpoint directory holding
#   policy.json  - format, algorithm, env_kwargs, observation normalisation, training metadata
#   policy.npz   - the deterministic actor's weights (numpy inference: no torch needed)
#   model.zip    - the full stable-baselines3 model (to resume or inspect; optional)
# --------------------------------------------------------------------------------------------

POLICY_FORMAT = "a1posture-policy/2"


_ACTIVATIONS = {
    "Tanh": np.tanh,
    "ReLU": lambda x: np.maximum(x, 0.0),
    "ELU": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "LeakyReLU": lambda x: np.where(x > 0, x, 0.01 * x),
    "SiLU": lambda x: x / (1.0 + np.exp(-x)),
    "Identity": lambda x: x,
}


class TrainedPolicy:
    """A trained actor with SB3's `predict`, run in numpy; observation normalisation inside.

    `env_kwargs` are the env settings it was trained with:
    `gym.make("A1Posture-v0", **policy.env_kwargs)` recreates its env. `metadata` holds what
    training recorded (algorithm, config, seed, timesteps, wall time).
    """

    def __init__(
        self,
        layers: list[tuple[np.ndarray, np.ndarray, str]],
        env_kwargs: dict[str, Any],
        obs_mean: np.ndarray | None = None,
        obs_var: np.ndarray | None = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        squash: bool = False,
        metadata: dict[str, Any] | None = None,
    ):
        if not layers:
            raise ValueError("layers: expected at least one (weight, bias, activation) layer")
        for w, b, act in layers:
            if w.ndim != 2 or b.shape != (w.shape[0],):
                raise ValueError(f"layers: weight (out, in) and bias (out,) expected, got {w.shape} and {b.shape}")
            if act not in _ACTIVATIONS:
                raise ValueError(f"layers: unknown activation {act!r}; known: {sorted(_ACTIVATIONS)}")
        n_out = action_dim(env_kwargs)
        if layers[0][0].shape[1] != _native.OBS_DIM or layers[-1][0].shape[0] != n_out:
            raise ValueError(
                f"layers: expected {_native.OBS_DIM} inputs and {n_out} outputs, "
                f"got {layers[0][0].shape[1]} and {layers[-1][0].shape[0]}"
            )
        self.layers = [(np.asarray(w, np.float32), np.asarray(b, np.float32), act) for w, b, act in layers]
        self.env_kwargs: dict[str, Any] = dict(env_kwargs)
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, np.float64)
        self.obs_var = None if obs_var is None else np.asarray(obs_var, np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self.squash = bool(squash)
        self.metadata: dict[str, Any] = dict(metadata or {})

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """VecNormalize's observation transform with the stored statistics (identity if none)."""
        if self.obs_mean is None:
            return np.asarray(obs, np.float32)
        z = (np.asarray(obs, np.float64) - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Actions for one observation (OBS_DIM,) or a batch (N, OBS_DIM); returns (actions, None).

        Always the deterministic action (the mean; tanh-squashed for SAC), clipped to [-1, 1].
        """
        obs = np.asarray(observation)
        if obs.dtype.kind not in "fiu":
            raise TypeError(f"observation: expected a numeric array, got dtype {obs.dtype}")
        if obs.shape[-1:] != (_native.OBS_DIM,) or obs.ndim not in (1, 2):
            raise ValueError(f"observation: expected shape ({_native.OBS_DIM},) or (N, {_native.OBS_DIM}), got {obs.shape}")
        actions = self.raw_predict(obs)
        return (actions[0] if obs.ndim == 1 else actions), None

    def raw_predict(self, observation) -> np.ndarray:
        """The network's clipped output (N, action_dim)."""
        x = self.normalize(np.asarray(observation).reshape(-1, _native.OBS_DIM))
        for w, b, act in self.layers:
            x = _ACTIVATIONS[act](x @ w.T + b).astype(np.float32, copy=False)
        return np.clip(np.tanh(x) if self.squash else x, -1.0, 1.0).astype(np.float32)

    def to_onnx(self, path: str | Path) -> Path:
        """Writes this actor as an ONNX model with its deployment metadata
        (`a1posture.onnx_export.export_onnx`; needs the `onnx` extra)."""
        from .onnx_export import export_onnx

        return export_onnx(self, path)

    def save(self, path: str | Path, model: Any = None) -> Path:
        """Writes policy.json + policy.npz (and model.zip when an SB3 `model` is given) into `path`."""
        out = Path(path)
        out.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {}
        acts = []
        for k, (w, b, act) in enumerate(self.layers):
            arrays[f"w{k}"], arrays[f"b{k}"] = w, b
            acts.append(act)
        np.savez_compressed(out / "policy.npz", **arrays)
        meta = {
            "format": POLICY_FORMAT,
            "weights": "policy.npz",
            "activations": acts,
            "squash": self.squash,
            "env_kwargs": self.env_kwargs,
            "obs_norm": None
            if self.obs_mean is None
            else {
                "mean": self.obs_mean.tolist(),
                "var": self.obs_var.tolist(),
                "clip_obs": self.clip_obs,
                "epsilon": self.epsilon,
            },
            "metadata": self.metadata,
        }
        if model is not None:
            model.save(out / "model.zip")
            meta["model"] = "model.zip"
        (out / "policy.json").write_text(json.dumps(meta, indent=2, default=_json_default) + "\n")
        return out

    @classmethod
    def from_sb3(
        cls,
        model: Any,
        env_kwargs: dict[str, Any],
        vec_normalize: Any = None,
        metadata: dict[str, Any] | None = None,
    ) -> TrainedPolicy:
        """The deterministic actor of an SB3 PPO/A2C (MlpPolicy) or SAC/TD3 model, with the
        observation statistics of `vec_normalize` (a VecNormalize with norm_obs, or None)."""
        policy = model.policy
        squash = False
        if hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net"):  # PPO / A2C
            from stable_baselines3.common.distributions import DiagGaussianDistribution

            if not isinstance(policy.action_dist, DiagGaussianDistribution) or policy.squash_output:
                raise ValueError("from_sb3: only diagonal-Gaussian PPO/A2C policies without gSDE are supported")
            hidden, head = policy.mlp_extractor.policy_net, policy.action_net
        elif hasattr(policy, "actor") and hasattr(policy.actor, "mu"):  # SAC / TD3
            actor = policy.actor
            hidden = actor.latent_pi if hasattr(actor, "latent_pi") else actor.mu[:-2]
            head = actor.mu if hasattr(actor, "latent_pi") else actor.mu[-2]
            squash = True
            if getattr(actor, "use_sde", False):
                raise ValueError("from_sb3: SAC with gSDE is not supported")
        else:
            raise ValueError(f"from_sb3: unsupported policy {type(policy).__name__}")
        if not _is_flatten(policy):
            raise ValueError("from_sb3: only the flat MlpPolicy feature extractor is supported")
        layers = _linear_stack(list(hidden) + [head])
        mean = var = None
        clip_obs, eps = 10.0, 1e-8
        if vec_normalize is not None and getattr(vec_normalize, "norm_obs", False):
            mean = np.array(vec_normalize.obs_rms.mean, np.float64)
            var = np.array(vec_normalize.obs_rms.var, np.float64)
            clip_obs, eps = float(vec_normalize.clip_obs), float(vec_normalize.epsilon)
        return cls(layers, env_kwargs, mean, var, clip_obs, eps, squash, metadata)


def _is_flatten(policy: Any) -> bool:
    fe = getattr(policy, "features_extractor", None)
    if fe is None and hasattr(policy, "actor"):
        fe = policy.actor.features_extractor
    return type(fe).__name__ == "FlattenExtractor"


def _linear_stack(modules: list[Any]) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """[(W, b, activation after it)] from an alternating torch Linear / activation sequence."""
    layers: list[tuple[np.ndarray, np.ndarray, str]] = []
    for m in modules:
        name = type(m).__name__
        if name == "Linear":
            layers.append((m.weight.detach().cpu().numpy().copy(), m.bias.detach().cpu().numpy().copy(), "Identity"))
        elif name in _ACTIVATIONS:
            if not layers or layers[-1][2] != "Identity":
                raise ValueError(f"unsupported layer sequence: activation {name} not after a Linear")
            w, b, _ = layers[-1]
            layers[-1] = (w, b, name)
        else:
            raise ValueError(f"unsupported layer {name}; supported: Linear and {sorted(_ACTIVATIONS)}")
    return layers


def _json_default(o: Any):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _policy_json(path: Path) -> Path:
    if path.is_dir():
        p = path / "policy.json"
    elif path.suffix == ".json":
        p = path
    elif path.suffix == ".zip":  # an SB3 zip next to its policy.json (or <stem>.json)
        p = path.with_suffix(".json")
        if not p.is_file():
            p = path.parent / "policy.json"
    else:
        p = path
    if not p.is_file():
        raise FileNotFoundError(
            f"policy: expected a checkpoint directory with policy.json (as written by training/train.py), "
            f"a policy.json file, or an SB3 .zip next to one; got {str(path)!r}"
        )
    return p


def load_policy(path: str | Path, env_kwargs: dict[str, Any] | None = None) -> TrainedPolicy:
    """Loads a checkpoint written by `training/train.py` (`TrainedPolicy.save`), or a plain
    stable-baselines3 zip (`load_sb3_zip`).

    `path` is the checkpoint directory, its policy.json, or its model.zip; a .zip with no
    policy.json beside it is read as a plain SB3 model, with `env_kwargs` the settings of the
    env it was trained in (for a checkpoint they come from its policy.json). The returned
    object has SB3's `predict(obs, state=None, episode_start=None, deterministic=True)` for
    one observation (OBS_DIM,) or a batch (N, OBS_DIM), the observation normalisation of
    training built in, and `env_kwargs`. Inference is numpy only: a checkpoint needs neither
    torch nor stable-baselines3 (reading a plain zip needs both, once).
    """
    if is_plain_sb3_zip(Path(path)):
        return load_sb3_zip(path, env_kwargs)
    if env_kwargs is not None:
        raise ValueError(
            f"env_kwargs: expected None for a checkpoint (its policy.json holds its env_kwargs), got {env_kwargs!r}"
        )
    meta_path = _policy_json(Path(path))
    meta = json.loads(meta_path.read_text())
    if meta.get("format") != POLICY_FORMAT:
        raise ValueError(f"{meta_path}: expected format {POLICY_FORMAT!r}, got {meta.get('format')!r}")
    weights = np.load(meta_path.parent / meta.get("weights", "policy.npz"))
    acts = meta["activations"]
    layers = [(weights[f"w{k}"], weights[f"b{k}"], act) for k, act in enumerate(acts)]
    norm = meta.get("obs_norm")
    kw: dict[str, Any] = {}
    if norm is not None:
        kw = dict(obs_mean=np.array(norm["mean"]), obs_var=np.array(norm["var"]),
                  clip_obs=norm["clip_obs"], epsilon=norm["epsilon"])
    return TrainedPolicy(layers, meta["env_kwargs"], squash=meta.get("squash", False),
                         metadata=meta.get("metadata", {}), **kw)


#: The file beside a plain SB3 zip holding its VecNormalize statistics (RL Zoo's name).
VECNORMALIZE_FILE = "vecnormalize.pkl"


def is_plain_sb3_zip(path: str | Path) -> bool:
    """A .zip file with no policy.json of a checkpoint beside it: a plain SB3 model, whose
    env settings are not recorded."""
    path = Path(path)
    return (
        path.suffix == ".zip" and path.is_file()
        and not path.with_suffix(".json").is_file() and not (path.parent / "policy.json").is_file()
    )


def _sb3_algorithm(path: Path, sb3: Any) -> Any:
    """The SB3 algorithm class that saved the zip: from its policy class (SAC, TD3) or, for
    the actor-critic policy PPO and A2C share, from PPO's clip range."""
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(path, device="cpu", load_data=True)
    module = getattr(data.get("policy_class"), "__module__", "") if data else ""
    if module.startswith("stable_baselines3.sac"):
        return sb3.SAC
    if module.startswith("stable_baselines3.td3"):
        return sb3.TD3
    if module.startswith("stable_baselines3.common.policies"):
        return sb3.PPO if "clip_range" in data else sb3.A2C
    raise ValueError(
        f"{path}: expected a stable-baselines3 PPO, A2C, SAC or TD3 model, got policy class "
        f"{getattr(data.get('policy_class'), '__qualname__', None) if data else None!r} from module {module!r}"
    )


def load_sb3_zip(path: str | Path, env_kwargs: dict[str, Any] | None = None) -> TrainedPolicy:
    """The deterministic actor of a plain stable-baselines3 zip (PPO, A2C, SAC or TD3 with
    MlpPolicy) as a numpy `TrainedPolicy`, with the observation statistics of the
    `vecnormalize.pkl` beside it when there is one. `env_kwargs` are the settings of the env
    it was trained in (None: the defaults); the zip does not hold them. Needs
    stable-baselines3 (the `training` extra) to read the zip."""
    from ._checks import require

    sb3 = require("stable_baselines3", "training", "reading a stable-baselines3 zip")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy: expected a stable-baselines3 .zip file, got {str(path)!r}")
    model = _sb3_algorithm(path, sb3).load(path, device="cpu")
    from .env import A1PostureEnv

    env = A1PostureEnv(**dict(env_kwargs or {}))  # the spaces of the env it is to run in
    want = (env.observation_space.shape, env.action_space.shape)
    got = (model.observation_space.shape, model.action_space.shape)
    env.close()
    if got != want:
        raise ValueError(
            f"{path}: expected a model of A1Posture-v0's spaces, observation {want[0]} and action {want[1]}, "
            f"got observation {got[0]} and action {got[1]}"
        )
    vec_normalize = None
    stats = path.parent / VECNORMALIZE_FILE
    if stats.is_file():
        import pickle

        with open(stats, "rb") as f:  # as VecNormalize.load reads it, without an env to attach
            vec_normalize = pickle.load(f)
    metadata = {"algorithm": type(model).__name__, "source": str(path),
                "vecnormalize": str(stats) if vec_normalize is not None else None}
    return TrainedPolicy.from_sb3(model, dict(env_kwargs or {}), vec_normalize, metadata)
