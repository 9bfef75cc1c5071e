"""An rsl_rl 5.x `VecEnv` over the native A1Posture batch, for rsl_rl's `OnPolicyRunner`.

    from a1posture.rsl_rl import OBS_GROUPS, A1PostureRslRlVecEnv
    from rsl_rl.runners import OnPolicyRunner
    env = A1PostureRslRlVecEnv(64, num_threads=2, seed=0, residual=True)
    runner = OnPolicyRunner(env, {..., "obs_groups": OBS_GROUPS}, log_dir="runs/rsl_rl")
    runner.learn(num_learning_iterations=100)

`trained_policy(runner.alg.get_policy(), env_kwargs).save(path)` writes the checkpoint
`a1posture.policies.load_policy`, `training/evaluate.py` and the ONNX export read.

Needs the `rsl_rl` extra (`pip install a1posture[rsl_rl]`: rsl-rl-lib 5.x, which brings
torch and tensordict). All N worlds step in one call into Rust (GIL released), as in
`a1posture.sb3`; tensors live on `device` (default "cpu").

Observations: a `TensorDict` of batch size (N,) with two groups, routed by rsl_rl's
`obs_groups` (`OBS_GROUPS` is the mapping to pass):

- `"policy"` (N, OBS_DIM): what the actor sees, the env's observation (with its noise and
  encoder bias under randomisation).
- `"critic"` (N, OBS_DIM + PRIV_DIM): the critic's group of `a1posture.spec.OBSERVATION_GROUPS`
  (`privileged_observation`): the policy's quantities without noise or bias, then the
  privileged observation (`a1posture.spec.PRIVILEGED`: the true trunk height and velocity, foot
  contacts, the episode's friction, payload and gains).

Episodes: a finished env is reset inside the same step (same-step autoreset, as Isaac Lab's
envs do): the returned observation of a done env is the first of its next episode. `dones` is
terminated or truncated; `extras["time_outs"]` marks the envs that ran out of time without
terminating, so rsl_rl's PPO bootstraps their value. `extras["log"]` holds, on the steps where
episodes ended, the mean over those episodes of `Episode_Reward/<term>` (each reward term,
weighted, summed over the episode), `Episode/return`, `Episode/length` (steps),
`Episode_Termination/fall` and `Episode_Termination/time_out` (fractions), and on every step
`Metrics/foot_slip_mm` and `Metrics/command_clamped` (batch means); rsl_rl's logger writes each
key to TensorBoard under its own name.

`actions` are clipped to the action space [-1, 1] before stepping (rsl_rl's Gaussian policy
is unbounded; SB3 clips the same way). `episode_length_buf` counts the steps of each env's
current episode; it is a report: the native env keeps its own clock, so rsl_rl's
`init_at_random_ep_len=True` has no effect here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _native, spec
from ._checks import missing_extra, num_envs_arg, num_threads_arg, seed_arg
from ._model import model_text
from .env import check_kwargs
from .policies import TrainedPolicy, _linear_stack, action_dim
from .vector import _fresh_seed

try:
    import torch
    from rsl_rl.env import VecEnv
    from tensordict import TensorDict
except ImportError as e:
    raise missing_extra(e.name or "rsl_rl", "rsl_rl", "a1posture.rsl_rl") from e

__all__ = ["OBS_GROUPS", "A1PostureRslRlVecEnv", "privileged_observation", "trained_policy"]

#: rsl_rl's `obs_groups` for this env: the actor reads the "policy" group, the critic the
#: privileged "critic" group.
OBS_GROUPS: dict[str, list[str]] = {"actor": ["policy"], "critic": ["critic"]}

_TERMS = tuple(t.name for t in spec.REWARD)


def privileged_observation(native: Any) -> np.ndarray:
    """The critic's observation of every env of a native batch, (N, OBS_DIM + PRIV_DIM)
    float32, the critic group of `spec.OBSERVATION_GROUPS`: the observation without noise or
    encoder bias (`observation_clean`), then the privileged observation (`spec.PRIVILEGED`)."""
    return np.concatenate(
        [np.asarray(native.observation_clean(), dtype=np.float32), np.asarray(native.privileged(), dtype=np.float32)],
        axis=1,
    )


class A1PostureRslRlVecEnv(VecEnv):
    """`num_envs` A1Posture envs in one native batch, as an rsl_rl 5.x `VecEnv`.

    Args:
        num_envs: batch size N >= 1.
        num_threads: threads stepping the batch, the caller included (default: all cores).
        seed: seed of the batch (env i gets seed + i); None draws fresh entropy.
        device: torch device of the returned tensors (rsl_rl's runner moves them to its own).
        clip_actions: clip actions to [-1, 1] before stepping (default True).
        model_path: a URDF shaped like the shipped one (default: the shipped A1).
        **env_kwargs: those of `A1PostureEnv` (see `a1posture.ENV_KWARGS`).
    """

    def __init__(
        self,
        num_envs: int,
        num_threads: int | None = None,
        seed: int | None = 0,
        device: str | torch.device = "cpu",
        clip_actions: bool = True,
        model_path: str | None = None,
        **env_kwargs: Any,
    ):
        check_kwargs(env_kwargs, "a1posture.rsl_rl.A1PostureRslRlVecEnv")
        num_envs, num_threads, seed = num_envs_arg(num_envs), num_threads_arg(num_threads), seed_arg(seed)
        n = num_envs
        self.num_envs = n
        self.device = torch.device(device)
        self.clip_actions = bool(clip_actions)
        self._native = _native.NativeVecEnv(
            model_text(model_path), n, num_threads, _fresh_seed(n) if seed is None else seed, **env_kwargs
        )
        #: The settings of the batch's envs (rsl_rl's logger stores it as the env config).
        self.cfg: dict[str, Any] = dict(self._native.config())
        #: The keyword arguments this batch was built with.
        self.env_kwargs: dict[str, Any] = dict(env_kwargs)
        self.num_actions = int(self._native.action_dim)
        self.max_episode_length = int(self.cfg["max_episode_steps"])
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=self.device)
        self._weights = np.array([float(self.cfg[t.weight]) for t in spec.REWARD])
        self._ep_terms = np.zeros((n, len(_TERMS)))
        self._ep_return = np.zeros(n)
        self._ep_length = np.zeros(n, dtype=np.int64)
        self._obs = self._native.reset(None if seed is None else int(seed), None)

    # -- rsl_rl's VecEnv ------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        """The current observations: groups "policy" (N, OBS_DIM) and "critic" (N, OBS_DIM + PRIV_DIM)."""
        return self._observations(self._obs)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, Any]]:
        """One control step of every env: (observations, rewards (N,), dones (N,), extras)."""
        a = self._actions(actions)
        obs, rew, term, trunc, info, _ = self._live().step(a, True)
        self._obs = obs
        done = term | trunc
        self._ep_return += rew
        self._ep_length += 1
        terms = np.stack([np.asarray(info[f"reward_{t}"], np.float64) for t in _TERMS], axis=1) * self._weights
        self._ep_terms += terms
        log: dict[str, Any] = {
            "Metrics/foot_slip_mm": float(np.mean(np.sum(info["foot_slip"], axis=1)) * 1000.0),
            "Metrics/command_clamped": float(np.mean(info["command_clamped"])),
        }
        ended = np.flatnonzero(done)
        if ended.size:
            for k, t in enumerate(_TERMS):
                log[f"Episode_Reward/{t}"] = float(np.mean(self._ep_terms[ended, k]))
            log["Episode/return"] = float(np.mean(self._ep_return[ended]))
            log["Episode/length"] = float(np.mean(self._ep_length[ended]))
            log["Episode_Termination/fall"] = float(np.mean(term[ended]))
            log["Episode_Termination/time_out"] = float(np.mean(trunc[ended] & ~term[ended]))
            self._ep_terms[ended] = 0.0
            self._ep_return[ended] = 0.0
            self._ep_length[ended] = 0
        self.episode_length_buf = torch.as_tensor(self._ep_length, device=self.device)
        extras = {
            "time_outs": torch.as_tensor(trunc & ~term, device=self.device),
            "log": log,
        }
        rewards = torch.as_tensor(np.asarray(rew, np.float32), device=self.device)
        dones = torch.as_tensor(done, device=self.device).to(torch.long)
        return self._observations(obs), rewards, dones, extras

    # -- the rest -------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> TensorDict:
        """Resets every env (seed s: env i gets s + i; None continues each env's generator)."""
        self._obs = self._live().reset(seed_arg(seed), None)
        self._ep_terms[:] = 0.0
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        self.episode_length_buf.zero_()
        return self.get_observations()

    @property
    def last_step_seconds(self) -> float:
        """Wall time of the last native batch step."""
        return float(self._live().last_step_seconds)

    def close(self) -> None:
        self._native = None

    def _live(self):
        if self._native is None:
            raise RuntimeError("the env is closed")
        return self._native

    def _observations(self, obs: np.ndarray) -> TensorDict:
        policy = torch.as_tensor(np.asarray(obs, np.float32), device=self.device)
        critic = torch.as_tensor(privileged_observation(self._live()), device=self.device)
        return TensorDict({"policy": policy, "critic": critic}, batch_size=[self.num_envs], device=self.device)

    def _actions(self, actions: Any) -> np.ndarray:
        if isinstance(actions, torch.Tensor):
            if not actions.dtype.is_floating_point:
                raise TypeError(f"actions: expected a float tensor of shape ({self.num_envs}, {self.num_actions}), "
                                f"got dtype {actions.dtype}")
            a = actions.detach().to("cpu", torch.float32).numpy()
        else:
            a = np.asarray(actions)
            if a.dtype.kind != "f":
                raise TypeError(f"actions: expected a float array of shape ({self.num_envs}, {self.num_actions}), "
                                f"got dtype {a.dtype}")
        if a.shape != (self.num_envs, self.num_actions):
            raise ValueError(f"actions: expected shape ({self.num_envs}, {self.num_actions}) (one row per env), "
                             f"got {tuple(a.shape)}")
        if not np.all(np.isfinite(a)):
            raise ValueError("actions: expected finite values, got NaN or inf")
        a = np.asarray(a, np.float64)
        return np.clip(a, -1.0, 1.0) if self.clip_actions else a


#: rsl_rl's observation normaliser has no clip; the checkpoint's clip is set past any value.
_NO_CLIP = 1e6


def trained_policy(actor: Any, env_kwargs: dict[str, Any], metadata: dict[str, Any] | None = None) -> TrainedPolicy:
    """The deterministic actor of an rsl_rl `MLPModel` (`runner.alg.get_policy()`) as a numpy
    `TrainedPolicy`: its MLP and, with `obs_normalization`, its normaliser's statistics
    ((x - mean) / (std + eps), which is the checkpoint's formula with var = (std + eps)^2,
    epsilon 0 and no clip). `env_kwargs` are the settings of the env it was trained in."""
    mlp = getattr(actor, "mlp", None)
    if mlp is None or getattr(actor, "is_recurrent", False):
        raise ValueError(f"trained_policy: expected an rsl_rl MLPModel, got {type(actor).__name__}")
    layers = _linear_stack(list(mlp))
    n_act = action_dim(env_kwargs)
    if layers[-1][0].shape[0] != n_act:
        raise ValueError(f"trained_policy: the actor gives {layers[-1][0].shape[0]} outputs, expected {n_act}")
    mean = var = None
    norm = actor.obs_normalizer
    if getattr(actor, "obs_normalization", False):
        mean = norm.mean.detach().cpu().numpy().astype(np.float64)
        var = (norm.std.detach().cpu().numpy().astype(np.float64) + float(norm.eps)) ** 2
    meta = {"algorithm": "rsl_rl-ppo", **(metadata or {})}
    return TrainedPolicy(layers, env_kwargs, mean, var, _NO_CLIP, 0.0, False, meta)
