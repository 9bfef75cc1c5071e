"""A native Gymnasium `VectorEnv` of A1Posture: N envs stepped in parallel inside Rust."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _native, spec
from ._checks import float_array, num_envs_arg
from ._model import model_text
from .env import check_kwargs, render_fps

__all__ = ["A1PostureVectorEnv", "VectorState"]


@dataclass(frozen=True)
class VectorState:
    """A snapshot of every env of an `A1PostureVectorEnv` (`get_state()` with no index)."""

    #: One state per env, in order.
    envs: tuple[_native.EnvState, ...]
    #: The envs whose next step resets them first (next-step autoreset), (N,) bool.
    needs_reset: np.ndarray


class A1PostureVectorEnv(gym.vector.VectorEnv):
    """`num_envs` A1Posture envs in one native batch; not a Sync/AsyncVectorEnv.

    The worlds are stepped by `num_threads` threads (default: all cores): the calling thread
    and `num_threads - 1` rayon helpers take the envs one at a time, with the GIL released.

    Seeding: `reset(seed=s)` seeds env i with s + i; `reset(seed=[s0, s1, ...])` seeds env i
    with s_i (None entries continue their env's generator); the first reset without a seed
    draws fresh entropy, as Gymnasium's envs do, so two unseeded batches differ.
    `reset(options={"reset_mask": m})` resets only the envs where m is True. Infos are dicts
    of arrays with `_key` masks; the reset info holds each reset env's first `command` (N, 4)
    and the values drawn for its episode (`A1PostureEnv.episode_parameters`), which every
    step's info holds too.

    Autoreset: `autoreset_mode="next_step"` (default, Gymnasium's NEXT_STEP) resets an env on
    the step after it ended, ignoring that step's action; `"same_step"` resets it within the
    step that ended it and puts the last observation in `info["final_obs"]` and its info in
    `info["final_info"]`, with masks `_final_obs` and `_final_info`; `"disabled"` never resets
    by itself: the caller resets ended envs with `reset(options={"reset_mask": m})`, and
    stepping an env that ended without a reset raises RuntimeError.

    Snapshots: `get_state(i)` / `set_state(state, i)` for env i, `get_state()` / `set_state(state)`
    for all of them with their pending autoresets; each replays the batch bit for bit.

    Keyword arguments are those of `A1PostureEnv` (see `a1posture.ENV_KWARGS`); episodes
    with random or live commands truncate after `max_episode_steps` (0: never).
    """

    metadata = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": render_fps(spec.ENV_KWARGS["control_dt"]),
    }

    def __init__(
        self,
        num_envs: int = 1,
        num_threads: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        model_path: str | None = None,
        **kwargs: Any,
    ):
        check_kwargs(kwargs, "A1PostureVectorEnv")
        num_envs = num_envs_arg(num_envs)
        mode = AutoresetMode(autoreset_mode) if not isinstance(autoreset_mode, str) else {
            "next_step": AutoresetMode.NEXT_STEP,
            "nextstep": AutoresetMode.NEXT_STEP,
            "same_step": AutoresetMode.SAME_STEP,
            "samestep": AutoresetMode.SAME_STEP,
            "disabled": AutoresetMode.DISABLED,
        }.get(autoreset_mode.lower().replace("-", "_"))
        if mode is None:
            raise ValueError(
                f"autoreset_mode: expected 'next_step', 'same_step' or 'disabled', got {autoreset_mode!r}"
            )
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected 'rgb_array' or None, got {render_mode!r}")
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self._native = _native.NativeVecEnv(model_text(model_path), self.num_envs, num_threads, 0, **kwargs)
        self.config: dict[str, Any] = dict(self._native.config())
        self.metadata = dict(self.metadata, autoreset_mode=mode, render_fps=render_fps(self.config["control_dt"]))
        #: Name to size of each observation segment, in order.
        self.observation_structure: dict[str, int] = spec.observation_structure()
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (self._native.action_dim,), np.float32)
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (_native.OBS_DIM,), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._seeded = False
        self._all = np.ones(self.num_envs, dtype=bool)
        self._all.flags.writeable = False

    @property
    def autoreset_mode(self) -> AutoresetMode:
        return self.metadata["autoreset_mode"]

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(f"options: expected only 'reset_mask', got {sorted(options)}")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(
                    f"reset_mask: expected a bool array of shape ({self.num_envs},), got {mask.dtype} {mask.shape}"
                )
        native = self._live()
        reset = self._all if mask is None else mask
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [_check_seed(s, f"seed[{i}]") for i, s in enumerate(_seed_list(seed, self.num_envs))]
            if not self._seeded:
                seeds = [_fresh_seed() if s is None else s for s in seeds]
            first = next((s for s in seeds if s is not None), None)
            if first is not None:
                self._np_random, self._np_random_seed = gym.utils.seeding.np_random(first)
            for i in np.flatnonzero(reset):
                native.reset_one(int(i), None, seeds[i])
            obs = native.obs()
        else:
            seed = _check_seed(seed, "seed")
            if seed is None and not self._seeded:
                # No seed on the first reset: fresh entropy, as Gymnasium's envs draw it.
                seed = _fresh_seed(self.num_envs)
            if seed is not None:
                self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
            obs = native.reset(seed, mask)
        self._seeded = True
        self._needs_reset[reset] = False
        info = {"command": native.command(), **native.episode_parameters()}
        return obs, _with_masks(info, reset)

    def step(self, actions):
        a = np.asarray(actions)
        if a.dtype.kind != "f":
            raise TypeError(f"actions: expected a float32 or float64 array of shape {self.action_space.shape}, got dtype {a.dtype}")
        if a.shape != self.action_space.shape:
            raise ValueError(f"actions: expected shape {self.action_space.shape}, got {a.shape}")
        # NaN and inf are rejected by the core ("actions: expected finite values ...") before
        # any env moves, so the hot path only converts.
        a = np.ascontiguousarray(a, dtype=np.float64)
        native = self._live()
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            ended = native.episode_parameters()  # of the episodes this step may end
            obs, rew, term, trunc, step_info, final_obs = native.step(a, True)
            done = term | trunc
            info = _with_masks({**step_info, **native.episode_parameters()}, self._all)
            if done.any():
                objs = np.empty(self.num_envs, dtype=object)
                for i in np.flatnonzero(done):
                    objs[i] = final_obs[i].copy()
                info["final_obs"] = objs
                info["_final_obs"] = done.copy()
                info["final_info"] = _with_masks({**step_info, **ended}, done)
                info["_final_info"] = done.copy()
            return obs, rew, term, trunc, info

        resetting = self._needs_reset
        if resetting.any() and self.autoreset_mode == AutoresetMode.DISABLED:
            raise RuntimeError(
                f"step: envs {np.flatnonzero(resetting).tolist()} ended and autoreset_mode is 'disabled'; "
                "reset them first with reset(options={'reset_mask': mask})"
            )
        if resetting.any():
            native.reset(None, resetting)
            active = ~resetting
            obs, rew, term, trunc, info, _ = native.step(a, False, active)
        else:
            active = self._all
            obs, rew, term, trunc, info, _ = native.step(a, False)
        info = _with_masks({**info, **native.episode_parameters()}, active)
        self._needs_reset = term | trunc
        return obs, rew, term, trunc, info

    def ik_targets(self) -> np.ndarray:
        """The IK controller's joint targets for each env's current command, (N, 12)."""
        return self._live().ik_targets()

    def set_command(self, commands, mask=None) -> tuple[np.ndarray, np.ndarray]:
        """Tracks `commands` (N, 4) of (roll, pitch, yaw, height) from the next step on, in the
        envs where `mask` (N,) is True (all by default), until changed or the episode ends.
        Returns the commands after projection (N, 4) and the clamped flags (N,)."""
        c = float_array("commands", commands, (self.num_envs, 4))
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(f"mask: expected a bool array of shape ({self.num_envs},), got {mask.dtype} {mask.shape}")
        return self._live().set_command(c, mask)

    def reset_one(self, index: int, seed: int | None = None) -> np.ndarray:
        """Resets env `index` alone (random or live commands, per `commands`); returns its
        observation."""
        obs = self._live().reset_one(int(index), None, _check_seed(seed, "seed"))
        self._needs_reset[index] = False
        return obs

    def set_command_schedule(self, index: int, schedule, seed: int | None = None) -> np.ndarray:
        """Resets env `index` with a fixed (T, 4) command schedule; returns its observation."""
        s = float_array("command_schedule", schedule)
        if s.ndim != 2 or s.shape[1] != 4 or s.shape[0] < 1:
            raise ValueError(f"command_schedule: expected shape (T, 4), got {s.shape}")
        obs = self._live().reset_one(int(index), s, _check_seed(seed, "seed"))
        self._needs_reset[index] = False
        return obs

    def get_state(self, index: int | None = None) -> VectorState | _native.EnvState:
        """A snapshot of env `index` (an `EnvState`, the same an `A1PostureEnv` gives), or of
        every env and the pending autoresets (a `VectorState`); both pickle.

        `set_state` restores it: the steps that follow are bit-identical to those that
        followed the snapshot."""
        native = self._live()
        if index is None:
            return VectorState(
                tuple(native.get_state(i) for i in range(self.num_envs)), self._needs_reset.copy()
            )
        return native.get_state(index)

    def set_state(self, state: VectorState | _native.EnvState, index: int | None = None) -> None:
        """Restores `get_state()` (a `VectorState`, index None) or one env's state into env
        `index` (an `EnvState` from this batch, another one or an `A1PostureEnv` with the
        same settings; that env then has no autoreset pending). A state of an env with other
        settings raises ValueError and changes nothing."""
        native = self._live()
        if index is None:
            if not isinstance(state, VectorState) or len(state.envs) != self.num_envs:
                raise ValueError(
                    f"state: expected a VectorState of {self.num_envs} envs (or pass index=), got {state!r:.80}"
                )
            before = self.get_state()
            try:
                for i, s in enumerate(state.envs):
                    native.set_state(i, s)
            except BaseException:
                # A refused state changes nothing.
                for i, s in enumerate(before.envs):
                    native.set_state(i, s)
                raise
            self._needs_reset = np.array(state.needs_reset, dtype=bool)
            return
        native.set_state(index, state)
        self._needs_reset[index] = False

    def render(self):
        """With render_mode 'rgb_array': a tuple of one (H, W, 3) uint8 frame per env."""
        if self.render_mode != "rgb_array":
            gym.logger.warn("render() needs render_mode='rgb_array'")
            return None
        return tuple(self.frame(i) for i in range(self.num_envs))

    def frame(self, index: int, view: str | None = None) -> np.ndarray:
        """An (H, W, 3) uint8 frame of env `index` (view: follow, side, front, rear, top, bottom)."""
        return self._live().render(int(index), None, None, view, None)

    def close_extras(self, **kwargs):
        self._native = None

    def _live(self):
        if self._native is None:
            raise RuntimeError("A1PostureVectorEnv is closed; build a new one")
        return self._native


def _check_seed(seed: Any, name: str) -> int | None:
    """`seed` as an int, or None; ValueError for anything but a non-negative integer."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name}: expected a non-negative integer or None, got {seed!r}")
    return int(seed)


def _fresh_seed(num_envs: int = 1) -> int:
    """A seed from OS entropy, small enough that seed + i stays a valid u64 seed."""
    return int(np.random.SeedSequence().entropy % (2**63 - num_envs))


def _seed_list(seed: Any, num_envs: int) -> list[Any]:
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed: expected one seed per env ({num_envs}), got {len(seeds)}")
    return seeds


def _with_masks(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """Adds Gymnasium's `_key` masks; every key of one step shares one read-only mask."""
    if mask.flags.writeable:
        mask = mask.copy()
        mask.flags.writeable = False
    out = dict(info)
    out.update({"_" + k: mask for k in info})
    return out
