"""A stable-baselines3 `VecEnv` over the native A1Posture batch: no subprocesses, no pickling.

    from a1posture.sb3 import make_vec_env
    venv = make_vec_env(64, num_threads=2, seed=0, residual=True)
    model = stable_baselines3.PPO("MlpPolicy", venv)

All N worlds are stepped in one call into Rust (`num_threads` threads: the caller and
rayon helpers; GIL released)
and finished envs are reset inside that same call (SB3's same-step autoreset): the returned
observation of a done env is the first one of its next episode, and
`infos[i]["terminal_observation"]` holds the observation before the reset.
`infos[i]["TimeLimit.truncated"]` is True when env i ran out of time without terminating.

Every info dict also carries the env's per-step scalars: the unweighted reward terms
(`reward_orientation`, ...), `posture` and `command` (roll, pitch, yaw, height),
`command_clamped`, `foot_slip` (4,), `trunk_contact`.

stable-baselines3 is imported when this module is imported, never by `import a1posture`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from . import _native, spec
from ._checks import float_array, missing_extra, num_envs_arg, num_threads_arg, seed_arg
from ._model import model_text
from .env import check_kwargs, render_fps
from .vector import _fresh_seed

try:
    from stable_baselines3.common.vec_env.base_vec_env import (
        VecEnv,
        VecEnvIndices,
        VecEnvStepReturn,
    )
except ImportError as e:
    raise missing_extra("stable_baselines3", "training", "a1posture.sb3") from e

__all__ = ["A1PostureSB3VecEnv", "make_vec_env"]

# Per-env entries copied from the native info arrays into each SB3 info dict: every declared
# info key, scalars as Python scalars and rows as arrays.
_SCALAR_INFO = tuple(k.name for k in spec.INFO if k.size == 1)
_ROW_INFO = tuple(k.name for k in spec.INFO if k.size > 1)


class _EnvView:
    """What `get_attr`/`set_attr`/`env_method` see as env i of the batch.

    Other attributes set with `set_attr` are stored here (per env), for wrappers and
    callbacks; the env's settings (`a1posture.ENV_KWARGS`) are fixed at construction and
    `set_attr` of one raises.
    """

    def __init__(self, owner: A1PostureSB3VecEnv, index: int):
        self._owner = owner
        self._index = index
        self._np_random: np.random.Generator | None = None

    def __setattr__(self, name: str, value: Any) -> None:
        if name in spec.ENV_KWARGS or name in ("config", "render_mode", "model_path"):
            raise AttributeError(
                f"set_attr: {name!r} is a setting of the A1Posture env, fixed when the batch is built; "
                f"build a new one, e.g. make_vec_env(num_envs, {name}=...)"
            )
        object.__setattr__(self, name, value)

    @property
    def render_mode(self) -> str | None:
        return self._owner._render_mode

    @property
    def spec(self) -> gym.envs.registration.EnvSpec:
        """The `A1Posture-v0` registration with this batch's keyword arguments."""
        base = gym.spec("A1Posture-v0")
        kwargs = {**base.kwargs, **self._owner.env_kwargs}
        if self.render_mode is not None:
            kwargs["render_mode"] = self.render_mode
        return dataclasses.replace(base, kwargs=kwargs)

    @property
    def np_random(self) -> np.random.Generator:
        """A generator seeded by this env's last seeded reset (fresh entropy before one)."""
        if self._np_random is None:
            self._np_random, _ = gym.utils.seeding.np_random()
        return self._np_random

    def _seed(self, seed: int) -> None:
        self._np_random, _ = gym.utils.seeding.np_random(int(seed))

    # attributes every env has
    @property
    def config(self) -> dict[str, Any]:
        return dict(self._owner.config)

    @property
    def observation_space(self) -> gym.spaces.Box:
        return self._owner.observation_space

    @property
    def action_space(self) -> gym.spaces.Box:
        return self._owner.action_space

    @property
    def metadata(self) -> dict[str, Any]:
        return dict(self._owner.metadata)

    @property
    def unwrapped(self) -> _EnvView:
        return self

    # methods
    def ik_targets(self) -> np.ndarray:
        """The IK controller's joint targets for this env's current command, (12,)."""
        return self._owner._live().ik_targets()[self._index].copy()

    def link_poses(self) -> np.ndarray:
        """World poses of the 13 links of this env, (13, 7)."""
        return self._owner._live().link_poses(self._index)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        """Resets this env only (optionally with `options={"command_schedule": S}`); (obs, {})."""
        return self._owner._reset_one(self._index, seed, dict(options or {})), {}

    def set_command_schedule(self, schedule, seed: int | None = None) -> np.ndarray:
        """Resets this env with a fixed (T, 4) command schedule; returns its observation."""
        return self._owner._reset_one(self._index, seed, {"command_schedule": schedule})

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)

    def __repr__(self) -> str:
        return f"<A1Posture env {self._index} of {self._owner.num_envs}>"


class A1PostureSB3VecEnv(VecEnv):
    """`num_envs` A1Posture envs in one native batch, as a stable-baselines3 `VecEnv`.

    Args:
        num_envs: batch size N >= 1.
        num_threads: threads stepping the batch, the caller included (default: all cores).
        seed: seed of the first `reset()` (env i gets seed + i); `seed(s)` changes it for the
            next reset, as in SB3. None draws fresh entropy, so two unseeded batches differ.
        render_mode: None or "rgb_array" (`get_images()` gives one frame per env, which
            `VecVideoRecorder` needs).
        model_path: a URDF shaped like the shipped one (default: the shipped A1).
        **env_kwargs: those of `A1PostureEnv` (see `a1posture.ENV_KWARGS`).
    """

    def __init__(
        self,
        num_envs: int,
        num_threads: int | None = None,
        seed: int | None = 0,
        render_mode: str | None = None,
        model_path: str | None = None,
        **env_kwargs: Any,
    ):
        check_kwargs(env_kwargs, "a1posture.sb3.make_vec_env")
        num_envs, num_threads, seed = num_envs_arg(num_envs), num_threads_arg(num_threads), seed_arg(seed)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected 'rgb_array' or None, got {render_mode!r}")
        self._render_mode = render_mode
        env_kwargs = dict(env_kwargs)
        n = num_envs
        self._native = _native.NativeVecEnv(
            model_text(model_path), n, num_threads, _fresh_seed(n) if seed is None else seed, **env_kwargs
        )
        self.config: dict[str, Any] = dict(self._native.config())
        #: The keyword arguments this batch was built with (what `gym.make` needs to rebuild one env).
        self.env_kwargs: dict[str, Any] = dict(env_kwargs)
        if model_path is not None:
            self.env_kwargs["model_path"] = str(model_path)
        self._views = [_EnvView(self, i) for i in range(n)]
        super().__init__(
            n,
            gym.spaces.Box(-np.inf, np.inf, (_native.OBS_DIM,), np.float32),
            gym.spaces.Box(-1.0, 1.0, (self._native.action_dim,), np.float32),
        )
        self.metadata = dict(self.metadata, render_fps=render_fps(self.config["control_dt"]))
        self._actions: np.ndarray | None = None
        if seed is not None:
            VecEnv.seed(self, int(seed))

    # -- core API -------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        native = self._live()
        seeds, options = self._seeds, self._options
        self._reset_seeds()
        self._reset_options()
        for i, s in enumerate(seeds):
            if s is not None:
                self._views[i]._seed(s)
        if all(s is None for s in seeds):
            obs = native.reset(None, None)
        elif all(s is not None for s in seeds) and all(int(s) - i == int(seeds[0]) for i, s in enumerate(seeds)):
            obs = native.reset(int(seeds[0]), None)
        else:  # arbitrary per-env seeds: one masked reset per env (env i gets base + i)
            obs = native.reset(None, None)
            for i, s in enumerate(seeds):
                if s is not None:
                    obs[i] = self._reset_one(i, int(s), {})
        for i, opt in enumerate(options):
            if opt:
                obs[i] = self._reset_one(i, seeds[i], dict(opt))
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._actions = None
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions)
        dim = self.action_space.shape[0]
        if a.dtype.kind != "f":
            raise TypeError(
                f"actions: expected a float32 or float64 array of shape ({self.num_envs}, {dim}), got dtype {a.dtype}"
            )
        if a.shape != (self.num_envs, dim):
            if a.shape == (self.num_envs * dim,) or (self.num_envs == 1 and a.shape == (dim,)):
                a = a.reshape(self.num_envs, dim)
            else:
                raise ValueError(f"actions: expected shape ({self.num_envs}, {dim}) (one row per env), got {a.shape}")
        self._actions = float_array("actions", a, (self.num_envs, dim))

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait: call step_async(actions) first")
        actions, self._actions = self._actions, None
        obs, rew, term, trunc, info, final_obs = self._live().step(actions, True)
        dones = term | trunc
        infos = self._infos(info)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = final_obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        return obs, rew.astype(np.float32), dones, infos

    def close(self) -> None:
        self._native = None

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds for the next `reset()`: env i gets seed + i (a random seed when None)."""
        return VecEnv.seed(self, seed)

    # -- per-env access -------------------------------------------------------------------
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        out = []
        for i in self._get_indices(indices):
            out.append(getattr(self._view(i), attr_name))
        return out

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._get_indices(indices):
            setattr(self._view(i), attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        out = []
        for i in self._get_indices(indices):
            fn = getattr(self._view(i), method_name)
            if not callable(fn):
                raise AttributeError(f"env_method: {method_name!r} is not a method of the A1Posture env")
            out.append(fn(*method_args, **method_kwargs))
        return out

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """With render_mode "rgb_array": one (H, W, 3) uint8 frame per env."""
        if self.render_mode != "rgb_array":
            gym.logger.warn("get_images() needs render_mode='rgb_array'")
            return [None for _ in range(self.num_envs)]
        native = self._live()
        return [native.render(i) for i in range(self.num_envs)]

    def ik_targets(self) -> np.ndarray:
        """The IK controller's joint targets for each env's current command, (N, 12)."""
        return self._live().ik_targets()

    # -- helpers --------------------------------------------------------------------------
    def _live(self):
        if self._native is None:
            raise RuntimeError("the env is closed")
        return self._native

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        idx = list(super()._get_indices(indices))
        for i in idx:
            if not isinstance(i, (int, np.integer)) or not -self.num_envs <= i < self.num_envs:
                raise IndexError(f"indices: expected env indices in [0, {self.num_envs}), got {i!r}")
        return [int(i) % self.num_envs for i in idx]

    def _view(self, i: int) -> _EnvView:
        return self._views[i]

    def _reset_one(self, index: int, seed: int | None, options: dict[str, Any]) -> np.ndarray:
        schedule = options.pop("command_schedule", None)
        if options:
            raise ValueError(f"options: expected only 'command_schedule', got {sorted(options)}")
        if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
        if schedule is not None:
            s = float_array("command_schedule", schedule)
            if s.ndim != 2 or s.shape[1] != 4 or s.shape[0] < 1:
                raise ValueError(f"command_schedule: expected shape (T, 4) of (roll, pitch, yaw, height), got {s.shape}")
            return self._live().reset_one(int(index), s, None if seed is None else int(seed))
        return self._live().reset_one(int(index), None, None if seed is None else int(seed))

    def _infos(self, info: dict[str, np.ndarray]) -> list[dict[str, Any]]:
        keys = [k for k in _SCALAR_INFO if k in info]
        cols = [info[k].tolist() for k in keys]
        rows = [k for k in _ROW_INFO if k in info]
        infos = [dict(zip(keys, vals)) for vals in zip(*cols)] if keys else [{} for _ in range(self.num_envs)]
        for k in rows:
            arr = info[k]
            for i, d in enumerate(infos):
                d[k] = arr[i]
        return infos


def make_vec_env(
    num_envs: int, num_threads: int | None = None, seed: int | None = 0, **env_kwargs: Any
) -> A1PostureSB3VecEnv:
    """An SB3 `VecEnv` of `num_envs` A1Posture envs in one native batch (see the module doc);
    `render_mode` and `model_path` pass through with the settings."""
    return A1PostureSB3VecEnv(num_envs, num_threads=num_threads, seed=seed, **env_kwargs)
