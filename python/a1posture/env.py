"""`A1Posture-v0`: the Unitree A1 tracking body-posture commands in rapier3d."""

from __future__ import annotations

import textwrap
from typing import Any

import gymnasium as gym
import numpy as np

from . import _native, spec
from ._checks import float_array
from ._model import model_text
from .spec import ENV_KWARGS

__all__ = ["A1PostureEnv", "ENV_KWARGS", "check_kwargs"]

#: Keyword arguments of the env classes that are not settings of the core.
FRONT_KWARGS = ("render_mode", "model_path")


def check_kwargs(kwargs: dict[str, Any], owner: str = "A1PostureEnv") -> dict[str, Any]:
    """Raises TypeError in Python's own wording for a keyword argument no env takes."""
    return spec.check_kwargs(kwargs, owner)


def _check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(action)
    if arr.dtype.kind != "f":
        raise TypeError(f"action: expected a float32 or float64 array of shape {shape}, got dtype {arr.dtype}")
    return float_array("action", arr, shape)


def command_vector(roll: Any, pitch: Any, yaw: Any, height: Any) -> np.ndarray:
    """(roll, pitch, yaw, height) as a checked float64 (4,) array."""
    for name, v in zip(("roll", "pitch", "yaw", "height"), (roll, pitch, yaw, height)):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TypeError(f"{name}: expected a real number, got {type(v).__name__} {v!r}")
    return float_array("command", [roll, pitch, yaw, height], (4,))


def render_fps(control_dt: float) -> float:
    """Frames per second of a video with one frame per control step."""
    fps = 1.0 / float(control_dt)
    return float(round(fps)) if abs(fps - round(fps)) < 1e-9 else fps


class A1PostureEnv(gym.Env):
    """## Description
    The Unitree A1 quadruped stands on flat ground and must make its trunk follow a posture
    command, roll, pitch, yaw and height, alone or combined, while its feet stay where they
    stand. Physics is rapier3d (by default one reduced-coordinate multibody with its PD
    position control in its dynamics: the spring on the measured angle, the damping implicit,
    clipped to the URDF torque limits); the analytic posture IK of the student report (its eqs 2.1-2.24,
    generalised to any combination as one rigid transform) gives the baseline controller.

    Every control step tracks one command, from one of three sources:
    - the random generator (`commands="random"`, the default): an opening hold at the
      nominal posture, then targets (half moving one axis, like one slider, half moving all
      four) reached by steps, cosine sweeps over 0.5-2 s or fast drags over 0.15-0.4 s and
      held `command_hold` seconds (1-3 s), produced as the episode runs;
    - a fixed schedule, `reset(options={"command_schedule": S})` with S a float array
      (T, 4) of (roll, pitch, yaw, height) rows, one per control step; that episode
      truncates after T steps;
    - a live command, `env.unwrapped.set_command(roll, pitch, yaw, height)` at any step,
      held until changed (`commands="live"` starts every episode live at the nominal
      posture).
    Commands outside the feasible set (every leg reaches its foot, the centre of mass stays
    `stability_margin` inside the feet, the trunk and knees stay `ground_clearance` above the
    ground) are projected onto it, then followed through the command filter
    (`info["command_raw"]` is the command as given, `info["command_goal"]` it projected,
    `info["command"]` the one tracked, `info["command_clamped"]` says the projection moved
    it); they never produce NaN joint targets.

    ## Action Space
    `Box(-1, 1, (12,), float32)`, joints ordered FR, FL, RR, RL x (hip, thigh, calf), or
    `(16,)` with `action_head="posture"`. Actions are clipped to [-1, 1], then passed through
    the action filter (`action_filter=α`: the applied action is α times the previous applied
    action plus 1 - α times the new one; 0, the default, applies it as it is), and targets
    are clipped to the joint limits.
    - `residual=False`: absolute joint actions around the standing pose (0, 0.83, -1.66) rad
      per leg. Per joint and side, `a * action_scale` is the fraction of the range from the
      standing pose to the limit on that side: with the default `action_scale=1.0`, 0 stands
      and ±1 reach the joint limits, so every posture the IK can solve is reachable
      (`a1posture.policies.absolute_action` inverts the map).
    - `residual=True`: targets `ik(command) + action_scale * a`, so a zero action is exactly
      the IK controller.
    - `action_head="posture"` (residual only): the first four actions are a posture
      correction, `(roll, pitch, yaw, height) * posture_scale_*`, added to the command before
      the IK (the feet stay where the IK puts them); the other twelve are joint residuals.
      A zero action is again the IK controller.

    ## Observation Space
    `Box(-inf, inf, ({obs_dim},), float32)`, segments in order (`observation_structure`
    maps each name to its size):

{observation_table}

    ## Rewards
    `reward = sum(w_term * term)`, each unweighted term reported as `info["reward_<term>"]`:

{reward_table}

    `info` also holds:

{info_table}

    ## Randomisation
    Off by default: the nominal robot on the nominal floor, exact sensors, no delay. Each
    range setting (`payload_mass=(0, 3)`; a single number fixes it) is drawn once per episode
    from the episode's seed, in a fixed order, so that a seed gives the same robot on any
    number of threads and widening one range changes no other draw. `randomize="robust"`
    sets these (settings given beside it override them):

{preset_table}

    The values drawn are in the reset info, in every step's info (the reset and step infos
    share their keys, as vectorising wrappers expect) and in `episode_parameters()`:

{episode_info_table}

    Sensor noise is drawn every step on the sensor record the controller reads (the IMU
    attitude, the gyroscope, the joint angles and velocities; each segment above names its
    noise setting and the sensors it is computed from); `info["observation_clean"]` and
    `observation_clean()` give the controller's observation of the noise-free sensors.
    `sensors()` is the record as read, `a1posture.Controller` the controller alone.
    `info["privileged"]` and `privileged()` hold what no sensor gives, for critics:

{privileged_table}

    Latency delays the joint targets by whole solver substeps
    (`physics_dt / solver_iterations`, 5 ms by default): a physics step in which targets
    change is split there into two rapier steps of the same substep length.

    ## Command Filter
    `command_filter="limit"` (the default): each axis of the tracked command follows the
    projected command at most at its `command_rate_*` and `command_accel_*`, the fastest
    the IK controller's feet follow on a floor of friction 0.4 (docs/command_rates.md);
    `info["command_goal"]` is the command before the filter, `info["command"]` the one
    tracked. `"none"` tracks every jump as it comes.

    ## State Snapshots
    `env.unwrapped.get_state()` returns the whole simulation and task state as a plain
    picklable object, and `set_state(s)` restores it: the rollout that follows is
    bit-identical to the one that followed the snapshot (tree search, MPC, checkpointed
    rollouts). `copy.deepcopy(env)` and `pickle` go through them. A state only fits an env
    built with the same settings and model (ValueError otherwise).

    ## Starting State
    The trunk at the first command's posture with the joints at its IK solution (feet just
    touching the ground), at rest, plus uniform joint noise of +-`reset_noise_scale` rad.
    Random episodes start at the nominal posture, or with `command_start="random"` at a
    feasible posture drawn as the generator draws its targets; the generator holds each
    target for `command_hold` seconds (drawn per target, 1-3 s by default). The action
    filter starts at the action that holds the starting pose. The same seed gives
    bit-identical episodes.

    ## Episode End
    Terminated when the trunk touches the ground, tilts more than `max_tilt` from upright,
    its origin drops below `min_base_height`, it moves faster than `max_base_speed`, the
    simulated state stops being finite, or it leaves the physical bounds (a joint faster than
    3 times its motor's velocity limit, the trunk origin above 2 m; the observation reports
    joint speeds clipped to that bound). Truncated after a fixed schedule's T steps, or after
    `max_episode_steps` control steps: `gym.make` applies it as Gymnasium's `TimeLimit`
    (`gym.make("A1Posture-v0", max_episode_steps=1000)`); the vector envs truncate
    themselves; an `A1PostureEnv` built directly runs until told otherwise.

    ## Arguments
    `gym.make("A1Posture-v0", **kwargs)`, with `render_mode` ("rgb_array" or "human"),
    `model_path` (a URDF shaped like the shipped one) and these settings (`ENV_KWARGS`
    lists them with defaults; an unknown one raises TypeError, a value outside its range
    ValueError):

{arguments_table}

    ## Version History
    - v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": render_fps(ENV_KWARGS["control_dt"])}

    def __init__(
        self,
        render_mode: str | None = None,
        model_path: str | None = None,
        max_episode_steps: int | None = None,
        **kwargs: Any,
    ):
        check_kwargs(kwargs)
        # What a copy or an unpickled env is built from before its state is restored.
        self._init_kwargs = dict(
            kwargs, render_mode=render_mode, model_path=model_path, max_episode_steps=max_episode_steps
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self._window = None
        self.render_mode = render_mode
        # Under gym.make the episode length is TimeLimit's; the env itself only truncates when
        # told to here.
        native_kwargs = dict(kwargs, max_episode_steps=0 if max_episode_steps is None else max_episode_steps)
        # The native batch, of one env here, on one thread, seeded by reset.
        self._native = _native.NativeVecEnv(model_text(model_path), 1, 1, 0, **native_kwargs)
        self.config: dict[str, Any] = dict(self._native.config())
        self.metadata = dict(self.metadata, render_fps=render_fps(self.config["control_dt"]))
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self._native.action_dim,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (_native.OBS_DIM,), np.float32)
        #: Name to size of each observation segment, in order.
        self.observation_structure: dict[str, int] = spec.observation_structure()

    @property
    def dt(self) -> float:
        """Seconds of simulated time per step (`control_dt`)."""
        return float(self.config["control_dt"])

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
        obs = self._native.reset_one(0, schedule, native_seed)
        return obs, {"command": self._native.command()[0], **self._native.episode_parameters(0)}

    def episode_parameters(self) -> dict[str, Any]:
        """This episode's randomised values (`spec.EPISODE_INFO`), also in the reset info."""
        return self._native.episode_parameters(0)

    def sensors(self) -> dict[str, np.ndarray]:
        """The sensor record after the last step or reset, as the controller read it (noise
        and encoder bias included): what `a1posture.Controller.step` takes."""
        return self._native.sensors(0)

    def privileged(self) -> np.ndarray:
        """The privileged observation after the last step or reset (`a1posture.spec.PRIVILEGED`)."""
        return self._native.privileged()[0]

    def observation_clean(self) -> np.ndarray:
        """The current observation without noise or encoder bias, (OBS_DIM,)."""
        return self._native.observation_clean()[0]

    def set_command(self, roll: float, pitch: float, yaw: float, height: float) -> dict[str, Any]:
        """Tracks this posture (rad, rad, rad, m) from the next step on, until changed or the
        episode ends. Returns `{"command": projected (4,), "command_clamped": bool}`; a command
        outside the feasible set is projected onto it."""
        projected, clamped = self._native.set_command(command_vector(roll, pitch, yaw, height)[None])
        return {"command": projected[0], "command_clamped": bool(clamped[0])}

    def observation(self) -> np.ndarray:
        """The current observation (after the last step, reset or `set_command`), (OBS_DIM,)."""
        return self._native.obs()[0]

    def step(self, action):
        a = _check_action(action, self.action_space.shape)
        obs, reward, terminated, truncated, info, _ = self._native.step(a[None], False, None, True)
        info.update(self._native.episode_parameters(0))
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def ik_targets(self) -> np.ndarray:
        """The analytic IK controller's joint targets for the current command, (12,)."""
        return self._native.ik_targets()[0]

    def get_state(self) -> _native.EnvState:
        """A snapshot of the whole simulation and task state: the rapier world, the actuator
        delay line, the command source and filter, the generators, the noise and push
        schedule, the episode's randomised values and step count.

        `set_state` returns this env, or another one built with the same arguments, to it:
        the steps that follow are bit-identical to those that followed the snapshot. The
        snapshot is independent of the env (stepping on does not change it) and pickles as
        bytes.
        """
        return self._native.get_state(0)

    def set_state(self, state: _native.EnvState) -> None:
        """Restores a snapshot of `get_state`; `observation()` is then the observation at the
        snapshot. A snapshot of an env with other settings or another model raises
        ValueError and changes nothing."""
        self._native.set_state(0, state)

    def __getstate__(self) -> dict[str, Any]:
        # Pickling and copy.deepcopy rebuild the env from its arguments, then restore its state.
        return {
            "kwargs": self._init_kwargs,
            "state": self._native.get_state(0),
            "seeded": hasattr(self, "_seeded"),
            "np_random": self._np_random,
            "np_random_seed": self._np_random_seed,
        }

    def __setstate__(self, d: dict[str, Any]) -> None:
        self.__init__(**d["kwargs"])
        self._native.set_state(0, d["state"])
        if d["seeded"]:
            self._seeded = True
        self._np_random = d["np_random"]
        self._np_random_seed = d["np_random_seed"]

    def render(self):
        """`rgb_array`: an (H, W, 3) uint8 frame from the CPU renderer (no GPU, no display).
        `human`: shows that frame in a pygame window, at most `render_fps` frames a second (so
        a loop of `step` and `render` plays in real time); needs a display."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        frame = self.frame()
        if self.render_mode == "rgb_array":
            return frame
        from ._viewer import Window

        if self._window is None:
            self._window = Window("A1Posture-v0", self.metadata["render_fps"])
        self._window.show(frame)
        return None

    def frame(self, view: str | None = None, width: int | None = None, height: int | None = None,
              distance: float | None = None) -> np.ndarray:
        """An (H, W, 3) uint8 frame with the env's render settings, any of them overridden.

        Views: follow (3/4 chase), side, front, rear, top, bottom (through the floor).
        """
        return self._native.render(0, width, height, view, distance)

    def close(self):
        if self._window is not None:
            self._window.close()
            self._window = None

    def link_poses(self) -> np.ndarray:
        """World poses of the 13 links, (13, 7) rows of (x, y, z, qw, qx, qy, qz)."""
        return self._native.link_poses(0)

    @property
    def elapsed_steps(self) -> int:
        """Control steps taken in this episode."""
        return self._native.elapsed_steps()[0]


def _generated_doc(template: str) -> str:
    """The env docstring with its tables generated from the declared spec."""
    tables = {
        "{obs_dim}": str(_native.OBS_DIM),
        "{observation_table}": spec.observation_table(),
        "{privileged_table}": spec.observation_table(spec.PRIVILEGED),
        "{reward_table}": spec.reward_table(),
        "{info_table}": spec.info_table(),
        "{arguments_table}": spec.arguments_table(),
        "{preset_table}": spec.preset_table(),
        "{episode_info_table}": spec.episode_info_table(),
    }
    for key, table in tables.items():
        template = template.replace(key, table if key == "{obs_dim}" else textwrap.indent(table, "    "))
    return template


A1PostureEnv.__doc__ = _generated_doc(A1PostureEnv.__doc__)
