"""Ray RLlib for A1Posture-v0: the native vector env on every env runner.

    from a1posture.rllib import ppo_config, trained_policy
    config = ppo_config({"residual": True, "randomize": "robust"}, num_env_runners=2,
                        num_envs_per_env_runner=32, seed=0)
    algo = config.build_algo()
    for _ in range(100):
        algo.train()
    trained_policy(algo).save("runs/rllib")   # a checkpoint `a1posture.policies.load_policy` reads

Needs the `rllib` extra (`pip install a1posture[rllib]`: ray[rllib] and torch). RLlib's new
API stack runs each env runner's envs as one native batch: the registration's vector entry
point (`gym_env_vectorize_mode=VECTOR_ENTRY_POINT`) builds a `RunnerVectorEnv`, an
`A1PostureVectorEnv` stepping all of the runner's envs in Rust, never Gymnasium's
SyncVectorEnv around single envs. Gymnasium's next-step autoreset is what RLlib expects.

Seeds: with `seed=s`, RLlib resets runner w with seed s + w; `RunnerVectorEnv` seeds its env i
with `runner_seed(s, w, i)`, a SeedSequence of (s, w, i): each env of each runner has its own
stream, the same in every run with the same seed and layout. Unseeded (seed=None), every env
draws fresh entropy.

The residual setting and the randomisation presets go through `env_config` (every
A1Posture-v0 keyword, checked before any runner starts); with `residual=True` the zero
action is the IK controller, as in stable-baselines3 training. `ppo_config` mirrors
`training/train.py`'s residual PPO (network, initial std, zero-initialised mean, observation
normalisation, clipping, GAE, minibatches, epochs, linear learning-rate decay).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np

from . import spec
from ._checks import require
from .policies import TrainedPolicy, action_dim
from .vector import A1PostureVectorEnv

__all__ = [
    "RunnerVectorEnv",
    "make_env",
    "ppo_config",
    "runner_seed",
    "sac_config",
    "trained_policy",
]

#: The name `make_env` is registered under with RLlib (`ray.tune.registry.register_env`), so
#: RLlib's env runners build `RunnerVectorEnv`s for it.
ENV_ID = "A1Posture-v0"

#: Keys of `env_config` that are the runner's own, not A1Posture-v0 settings.
RUNNER_KEYS = ("num_envs", "num_threads")


def runner_seed(seed: int, worker_index: int, env_index: int) -> int:
    """The seed of env `env_index` on env runner `worker_index` for the run seed `seed`: 63
    bits of a SeedSequence of the three, so runners and envs never share a stream."""
    state = np.random.SeedSequence([int(seed), int(worker_index), int(env_index)]).generate_state(2, np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1]))


class RunnerVectorEnv(A1PostureVectorEnv):
    """The native vector env of one RLlib env runner.

    The same batch as `A1PostureVectorEnv`; only an integer seed is spread differently:
    `reset(seed=s)` seeds env i with `runner_seed(s - w, w, i)` where w is the runner's
    `worker_index` (RLlib passes s = run seed + w), so no two envs of a run share a seed.
    `ppo_config`/`sac_config` set `worker_index` through RLlib's `on_environment_created`
    callback; without it, w = 0 and the seeds still differ between runners (their s differ).
    `seeds` holds the seeds of the last seeded reset.
    """

    def __init__(self, num_envs: int = 1, **kwargs: Any):
        super().__init__(num_envs=num_envs, **kwargs)
        self.worker_index = 0
        self.seeds: list[int] | None = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if seed is not None and not isinstance(seed, (list, tuple, np.ndarray)):
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
                raise TypeError(f"seed: expected an int, a list of ints or None, got {type(seed).__name__}")
            w = self.worker_index
            seed = [runner_seed(int(seed) - w, w, i) for i in range(self.num_envs)]
        if seed is not None:
            self.seeds = [int(s) for s in seed]
        return super().reset(seed=seed, options=options)


def make_env(config: dict[str, Any] | None = None) -> RunnerVectorEnv:
    """RLlib's env creator: `config` is the `env_config` (A1Posture-v0 settings) plus the
    runner's `num_envs` (RLlib adds it for the vector entry point) and `num_threads` (rayon
    threads of this runner's batch, default 1: one core per runner)."""
    kw = dict(config or {})
    num_envs = int(kw.pop("num_envs", 1))
    num_threads = int(kw.pop("num_threads", 1))
    return RunnerVectorEnv(num_envs=num_envs, num_threads=num_threads, **kw)


def _set_worker_index(*, env_runner: Any = None, env: Any = None, **_: Any) -> None:
    """`on_environment_created`: tells the runner's vector env its worker index (seeding)."""
    target = getattr(env, "unwrapped", env)
    if isinstance(target, RunnerVectorEnv) and env_runner is not None:
        target.worker_index = int(getattr(env_runner, "worker_index", 0) or 0)


def _env_config(env_kwargs: dict[str, Any] | None, num_threads: int) -> dict[str, Any]:
    kw = dict(env_kwargs or {})
    clash = sorted(set(kw) & set(RUNNER_KEYS))
    if clash:
        raise ValueError(f"env_kwargs: {clash} are set by the runner layout, not env settings; "
                         "use num_envs_per_env_runner and num_threads_per_env_runner")
    spec.check_kwargs(kw, "env_kwargs")
    # Every value is checked here, in the driver, before any runner starts: one env, built
    # and dropped (a bad setting raises its ValueError now, not inside a remote actor).
    A1PostureVectorEnv(num_envs=1, num_threads=1, **kw).close()
    if not isinstance(num_threads, int) or isinstance(num_threads, bool) or num_threads < 1:
        raise ValueError(f"num_threads_per_env_runner: expected an integer >= 1, got {num_threads!r}")
    kw.setdefault("action_scale", spec.env_defaults(bool(kw.get("residual", False)))["action_scale"])
    return {**kw, "num_threads": num_threads}


def _check_layout(num_env_runners: int, num_envs_per_env_runner: int) -> None:
    for name, v, lo in (("num_env_runners", num_env_runners, 0), ("num_envs_per_env_runner", num_envs_per_env_runner, 1)):
        if not isinstance(v, int) or isinstance(v, bool) or v < lo:
            raise ValueError(f"{name}: expected an integer >= {lo}, got {v!r}")


#: Env runner restarts allowed over a run, and the wait before each (RLlib's default is 60 s).
RUNNER_RESTARTS = 1000
RUNNER_RESTART_DELAY_S = 1.0


def _common(config: Any, env_kwargs: dict[str, Any] | None, num_env_runners: int, num_envs_per_env_runner: int,
            num_threads_per_env_runner: int, seed: int | None, normalize_obs: bool, clip_obs: float) -> Any:
    require("ray.rllib", "rllib", "a1posture.rllib")
    from ray.rllib.connectors.env_to_module import MeanStdFilter
    from ray.tune.registry import register_env

    _check_layout(num_env_runners, num_envs_per_env_runner)
    register_env(ENV_ID, make_env)
    connector = None
    if normalize_obs:
        connector = lambda env=None, spaces=None, device=None: MeanStdFilter(clip_by_value=float(clip_obs))  # noqa: E731
    return (
        config.environment(env=ENV_ID, env_config=_env_config(env_kwargs, num_threads_per_env_runner))
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=num_envs_per_env_runner,
            gym_env_vectorize_mode=gym.VectorizeMode.VECTOR_ENTRY_POINT,
            env_to_module_connector=connector,
            num_cpus_per_env_runner=1,
        )
        .callbacks(on_environment_created=_set_worker_index)
        # A runner that dies (a killed process, a lost node) is replaced by a copy that gets
        # the latest weights and connector state; training goes on meanwhile with the others.
        .fault_tolerance(
            restart_failed_env_runners=True,
            max_num_env_runner_restarts=RUNNER_RESTARTS,
            delay_between_env_runner_restarts_s=RUNNER_RESTART_DELAY_S,
        )
        .debugging(seed=seed)
        .framework("torch")
    )


def _module_spec(module_class: Any, hidden: list[int], activation: str, log_std_init: float,
                 last_layer_scale: float, free_log_std: bool) -> Any:
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    model = DefaultModelConfig(
        fcnet_hiddens=list(hidden), fcnet_activation=activation, vf_share_layers=False,
        fcnet_kernel_initializer="orthogonal_", fcnet_kernel_initializer_kwargs={"gain": math.sqrt(2.0)},
        fcnet_bias_initializer="zeros_", head_fcnet_hiddens=[], free_log_std=free_log_std,
    )
    extra = {"a1_log_std_init": float(log_std_init), "a1_last_layer_scale": float(last_layer_scale)}
    return RLModuleSpec(module_class=module_class, model_config={**dataclasses.asdict(model), **extra})


def _residual_ppo_module():
    """RLlib's default PPO torch module with the residual start of `training/train.py`: the
    mean layer scaled by `a1_last_layer_scale` (0: the first policy is exactly the zero action,
    the IK controller) and a state-independent log-std starting at `a1_log_std_init`."""
    import torch
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule

    class ResidualPPOTorchRLModule(DefaultPPOTorchRLModule):
        def setup(self):
            super().setup()
            cfg = self.model_config
            last = _last_linear(self.pi)
            with torch.no_grad():
                last.weight.mul_(float(cfg.get("a1_last_layer_scale", 1.0)))
                last.bias.zero_()
                log_std = getattr(self.pi, "log_std", None)
                if log_std is not None:
                    log_std.fill_(float(cfg.get("a1_log_std_init", 0.0)))

    return ResidualPPOTorchRLModule


def _last_linear(module: Any) -> Any:
    import torch

    linears = [m for m in module.modules() if isinstance(m, torch.nn.Linear)]
    if not linears:
        raise ValueError(f"{type(module).__name__}: no Linear layer")
    return linears[-1]


def ppo_config(
    env_kwargs: dict[str, Any] | None = None,
    *,
    num_env_runners: int = 2,
    num_envs_per_env_runner: int = 32,
    num_threads_per_env_runner: int = 1,
    seed: int | None = 0,
    hidden: list[int] = (128, 128),
    activation: str = "tanh",
    log_std_init: float = -2.5,
    last_layer_scale: float = 0.0,
    normalize_obs: bool = True,
    clip_obs: float = 10.0,
    n_steps: int = 64,
    minibatch_size: int = 1024,
    num_epochs: int = 10,
    learning_rate: float = 5e-4,
    lr_schedule: str = "linear",
    total_timesteps: int = 1_600_000,
    gamma: float = 0.99,
    gae_lambda: float = 0.95,
    clip_range: float = 0.2,
    ent_coef: float = 0.0,
    vf_coef: float = 0.5,
    max_grad_norm: float = 0.5,
) -> Any:
    """An RLlib `PPOConfig` for A1Posture-v0 (residual by default through `env_kwargs`).

    Each of `num_env_runners` runners (0: sample in the driver) steps
    `num_envs_per_env_runner` envs as one native batch on `num_threads_per_env_runner`
    threads, `n_steps` steps per env per update (the train batch is n_steps x runners x envs,
    as SB3's n_steps x num_envs). The rest are SB3's PPO hyperparameters under their SB3
    names: no KL penalty, value clipping off (SB3's default), the learning rate falling
    linearly to zero over `total_timesteps` with `lr_schedule="linear"`. Returns the config;
    `config.build_algo()` builds the algorithm."""
    require("ray.rllib", "rllib", "a1posture.rllib")
    from ray.rllib.algorithms.ppo import PPOConfig

    if lr_schedule not in ("linear", "constant"):
        raise ValueError(f"lr_schedule: expected 'linear' or 'constant', got {lr_schedule!r}")
    for name, v in (("n_steps", n_steps), ("minibatch_size", minibatch_size), ("num_epochs", num_epochs),
                    ("total_timesteps", total_timesteps)):
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")
    _check_layout(num_env_runners, num_envs_per_env_runner)
    batch = n_steps * max(num_env_runners, 1) * num_envs_per_env_runner
    lr: Any = float(learning_rate)
    if lr_schedule == "linear":
        lr = [[0, float(learning_rate)], [int(total_timesteps), 0.0]]
    config = _common(PPOConfig(), env_kwargs, num_env_runners, num_envs_per_env_runner,
                     num_threads_per_env_runner, seed, normalize_obs, clip_obs)
    return (
        config.env_runners(rollout_fragment_length=n_steps)
        .training(
            lr=lr, gamma=gamma, lambda_=gae_lambda, clip_param=clip_range, entropy_coeff=ent_coef,
            vf_loss_coeff=vf_coef, grad_clip=max_grad_norm, grad_clip_by="global_norm",
            use_kl_loss=False, kl_coeff=0.0, vf_clip_param=float("inf"),
            train_batch_size_per_learner=batch, minibatch_size=minibatch_size, num_epochs=num_epochs,
        )
        .rl_module(rl_module_spec=_module_spec(_residual_ppo_module(), list(hidden), activation,
                                               log_std_init, last_layer_scale, free_log_std=True))
    )


def sac_config(
    env_kwargs: dict[str, Any] | None = None,
    *,
    num_env_runners: int = 1,
    num_envs_per_env_runner: int = 32,
    num_threads_per_env_runner: int = 1,
    seed: int | None = 0,
    hidden: list[int] = (256, 256),
    normalize_obs: bool = True,
    clip_obs: float = 10.0,
    learning_rate: float = 3e-4,
    gamma: float = 0.98,
    tau: float = 0.005,
    batch_size: int = 256,
    buffer_size: int = 1_000_000,
    learning_starts: int = 10_000,
) -> Any:
    """An RLlib `SACConfig` for A1Posture-v0 with the same runner layout and seeding as
    `ppo_config`; the hyperparameters are `training/train.py`'s SAC defaults."""
    require("ray.rllib", "rllib", "a1posture.rllib")
    from ray.rllib.algorithms.sac import SACConfig

    config = _common(SACConfig(), env_kwargs, num_env_runners, num_envs_per_env_runner,
                     num_threads_per_env_runner, seed, normalize_obs, clip_obs)
    return (
        config.env_runners(rollout_fragment_length=1)
        .training(
            actor_lr=learning_rate, critic_lr=learning_rate, alpha_lr=learning_rate, gamma=gamma, tau=tau,
            train_batch_size_per_learner=batch_size, num_steps_sampled_before_learning_starts=learning_starts,
            replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": int(buffer_size),
                                  "alpha": 0.0, "beta": 0.0},
        )
        .rl_module(model_config={"fcnet_hiddens": list(hidden), "fcnet_activation": "relu"})
    )


# ------------------------------------------------------------------------------- export
def trained_policy(algo: Any, metadata: dict[str, Any] | None = None) -> TrainedPolicy:
    """The deterministic actor of an RLlib PPO or SAC `algo` (built by `ppo_config` or
    `sac_config`) as a `TrainedPolicy`, with the env runners' observation statistics built
    in: `.save(path)` writes the checkpoint `load_policy` and `training/evaluate.py` read."""
    env_kwargs = {k: v for k, v in algo.config.env_config.items() if k not in RUNNER_KEYS}
    module = algo.get_module()
    n_act = action_dim(env_kwargs)
    if hasattr(module, "pi_encoder"):  # SAC: encoder, then a head giving mean and log-std
        encoder, head, squash = module.pi_encoder, module.pi, True
    else:  # PPO
        encoder = module.encoder.actor_encoder if hasattr(module.encoder, "actor_encoder") else module.encoder
        head, squash = module.pi, False
    layers = _torch_layers(encoder) + _torch_layers(head)
    w, b, act = layers[-1]
    if w.shape[0] == 2 * n_act:  # mean rows, then log-std rows
        layers[-1] = (w[:n_act], b[:n_act], act)
    if layers[-1][0].shape[0] != n_act:
        raise ValueError(f"trained_policy: the policy head gives {layers[-1][0].shape[0]} outputs, expected {n_act}")
    mean = var = None
    clip_obs = 10.0
    stats = _obs_filter_state(algo)
    if stats is not None:
        mean, std, clip_obs = stats
        # MeanStdFilter divides by (std + 1e-8): the same with var = (std + 1e-8)^2, epsilon 0.
        var = (std + _small_number()) ** 2
    meta = {"algorithm": f"rllib-{type(algo).__name__.lower()}", **(metadata or {})}
    return TrainedPolicy(layers, env_kwargs, mean, var, clip_obs, 0.0, squash, meta)


def _small_number() -> float:
    from ray.rllib.utils.filter import SMALL_NUMBER

    return float(SMALL_NUMBER)


def _torch_layers(module: Any) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """[(W, b, activation after it)] of the Linear layers of an RLlib MLP in order."""
    import torch

    acts = {torch.nn.Tanh: "Tanh", torch.nn.ReLU: "ReLU", torch.nn.ELU: "ELU", torch.nn.SiLU: "SiLU",
            torch.nn.LeakyReLU: "LeakyReLU"}
    layers: list[tuple[np.ndarray, np.ndarray, str]] = []
    for m in module.modules():
        if isinstance(m, torch.nn.Linear):
            b = m.bias if m.bias is not None else torch.zeros(m.out_features)
            layers.append((m.weight.detach().cpu().numpy().copy(), b.detach().cpu().numpy().copy(), "Identity"))
        elif type(m) in acts:
            if not layers or layers[-1][2] != "Identity":
                raise ValueError(f"unsupported layer sequence: {type(m).__name__} not after a Linear")
            w, b, _ = layers[-1]
            layers[-1] = (w, b, acts[type(m)])
        elif isinstance(m, torch.nn.LayerNorm):
            raise ValueError("trained_policy: LayerNorm layers are not supported")
    return layers


def _obs_filter_state(algo: Any) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(mean, std, clip) of the MeanStdFilter in the env-to-module pipeline of the local env
    runner (RLlib merges the runners' statistics into it after every iteration), or None."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    runner = algo.env_runner_group.local_env_runner if algo.env_runner_group is not None else None
    if runner is None:
        runner = getattr(algo, "env_runner", None)
    pipeline = getattr(runner, "_env_to_module", None)
    if pipeline is None:
        return None
    for piece in getattr(pipeline, "connectors", []):
        if isinstance(piece, MeanStdFilter):
            if piece._filters is None:
                return None
            (filt,) = piece._filters.values()
            rs = filt.running_stats
            return np.asarray(rs.mean, np.float64), np.asarray(rs.std, np.float64), float(piece.clip_by_value)
    return None
