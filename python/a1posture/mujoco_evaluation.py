"""The evaluation set in MuJoCo: the same episodes, commands and robots as in rapier.

`evaluate_mujoco(policy, env_kwargs, schedules, seed)` runs a policy on every episode of an
evaluation set (`a1posture.evaluation.evaluation_set`) with the A1 in MuJoCo
(`a1posture.mujoco.MujocoWorld`) and returns the per-episode metrics of
`a1posture.evaluation.evaluate`, computed the same way, so the two engines' tables compare
row for row.

How an episode is made the same in both engines:

1. The rapier env of the evaluation (`A1PostureVectorEnv`, same settings, same seeds, same
   schedules) is run once with the zero action. What it gives does not depend on the robot:
   the command of every step (`info["command_raw"]`, random episodes included), the values
   the randomisation drew for each episode (`episode_parameters()`), and the pushes (the
   step of each and its velocity kick, `info["pushed"]`, `info["push_velocity"]`).
2. Each episode then runs in MuJoCo: the world gets the episode's drawn robot and floor
   (`Conditions.from_episode`), starts at the posture the rapier episode starts at, and
   receives each push at the same step; the controller (`Controller`) turns the world's sensor
   record and the step's command into joint targets at the controller's PD gains.
3. The metrics come from the world's truth as the rapier env computes them: posture (roll,
   pitch, yaw of the trunk, height of its origin) against the tracked and the goal command,
   foot slip (horizontal travel of the feet in contact), the mean |torque|, and the episode
   ends as the env ends it (trunk on the floor, tilt past `max_tilt`, origin below
   `min_base_height`, speed past `max_base_speed`, a non-finite state) or at the end of its
   schedule.

Sensor noise is drawn by the world, per step, at the env's noise scales and distribution
(`Conditions`): the same scales, not the same samples.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import evaluation, spec
from .controller import Controller
from .evaluation import EpisodeMetrics, episode_metrics, evaluation_set
from .fidelity import quat_to_rpy
from .mujoco import Conditions, MujocoWorld
from .onnx_export import resolved_env_kwargs
from .vector import A1PostureVectorEnv

__all__ = ["Controller", "command_streams", "evaluate_mujoco", "run_episode"]


def command_streams(env_kwargs: dict[str, Any], schedules: dict[str, np.ndarray | None], seed: int,
                    num_threads: int | None = None) -> list[dict[str, Any]]:
    """Per episode of `schedules`, what the rapier env of the evaluation gives that does not
    depend on the robot: `command_raw`, `command_goal` (T, 4), `pushed` (T,), `push_velocity`
    (T, 3) and the drawn `parameters`; run with the zero action, seeded as
    `evaluation.evaluate` seeds it. An episode the zero action ends early (a fall in rapier)
    has its commands up to that step, and `complete` False."""
    names = list(schedules)
    env = A1PostureVectorEnv(num_envs=len(names), num_threads=num_threads, **env_kwargs)
    env.reset(seed=seed)
    for i, name in enumerate(names):
        s = schedules[name]
        if s is not None:
            env.set_command_schedule(i, s, seed + i)
        else:
            env.reset_one(i, seed=evaluation._episode_seed(name, seed + i))
    drawn = env._live().episode_parameters()
    out = [{"name": name, "parameters": {k: np.asarray(v)[i] for k, v in drawn.items()}, "complete": True,
            **{k: [] for k in ("command_raw", "command_goal", "pushed", "push_velocity", "start")}}
           for i, name in enumerate(names)]
    live = np.ones(len(names), dtype=bool)
    zero = np.zeros(env.action_space.shape, np.float32)
    while live.any():
        _, _, term, trunc, info = env.step(zero)
        for i in np.flatnonzero(live):
            for key in ("command_raw", "command_goal", "pushed", "push_velocity"):
                out[i][key].append(np.asarray(info[key][i]))
        for i in np.flatnonzero(live & term):
            out[i]["complete"] = False
        live &= ~(term | trunc)
    env.close()
    for o in out:
        for key in ("command_raw", "command_goal", "pushed", "push_velocity"):
            o[key] = np.array(o[key])
    return out


def run_episode(world: MujocoWorld, controller: Any, stream: dict[str, Any], conditions: Conditions,
                seed: int, limits: dict[str, float]) -> tuple[EpisodeMetrics, dict[str, np.ndarray]]:
    """One episode of a `command_streams` entry in `world` under `controller`; returns its
    metrics and per-step records (`posture`, `command`, `command_goal`, `height_error`: the
    controller's height estimate minus the true height of the state it read)."""
    raw, goal = stream["command_raw"], stream["command_goal"]
    sensors = world.reset(seed, conditions, posture=goal[0])
    controller.reset(sensors, raw[0])
    keys = ("posture", "command", "foot_slip", "torque", "height_error")
    rec: dict[str, list] = {k: [] for k in keys}
    fell = False
    estimate = getattr(controller, "height", None)
    for k in range(len(raw)):
        if stream["pushed"][k]:
            world.push(stream["push_velocity"][k])
        targets = controller.step(sensors, raw[k])
        if estimate is not None:
            rec["height_error"].append(controller.height - world.data.qpos[2])
        sensors = world.step(targets, controller.kp, controller.kd)
        truth = world.truth()
        rpy = quat_to_rpy(truth["base_quat"])
        rec["posture"].append(np.r_[rpy, truth["base_pos"][2]])
        rec["command"].append(np.asarray(controller.command, dtype=np.float64))
        rec["foot_slip"].append(world.foot_slip())
        rec["torque"].append(truth["joint_torque"])
        up_z = 1.0 - 2.0 * (truth["base_quat"][1] ** 2 + truth["base_quat"][2] ** 2)
        finite = all(np.isfinite(truth[key]).all() for key in ("base_pos", "base_quat", "base_lin_vel", "joint_pos"))
        if (truth["trunk_contact"] or not finite or np.arccos(np.clip(up_z, -1.0, 1.0)) > limits["max_tilt"]
                or truth["base_pos"][2] < limits["min_base_height"]
                or np.linalg.norm(truth["base_lin_vel"]) > limits["max_base_speed"]):
            fell = True
            break
    n = len(rec["posture"])
    metrics = episode_metrics(
        stream["name"], np.array(rec["posture"]), np.array(rec["command"]), np.array(rec["foot_slip"]),
        np.array(rec["torque"]), fell, None, goal=goal[:n],
        parameters={k: np.asarray(v).tolist() for k, v in stream["parameters"].items()},
        pushed=stream["pushed"][:n],
    )
    trace = {"posture": np.array(rec["posture"]), "command": np.array(rec["command"]), "command_goal": goal[:n],
             "height_error": np.array(rec["height_error"])}
    return metrics, trace


def evaluate_mujoco(policy: Any, env_kwargs: dict[str, Any] | None = None,
                    schedules: dict[str, np.ndarray | None] | None = None, seed: int = 12345, *,
                    world: MujocoWorld | None = None, record: str | None = None, num_threads: int | None = None,
                    controller: Any = None) -> tuple[list[EpisodeMetrics], dict[str, np.ndarray], dict[str, Any]]:
    """`evaluation.evaluate` with the robot in MuJoCo. `policy`: None for the IK controller
    (the zero residual) or a policy with `predict` and `env_kwargs`; `env_kwargs` the env
    the evaluation's episodes are drawn in (the policy's deployment settings plus the
    condition's). `controller`: the robot side (default `a1posture.Controller.from_policy`
    of `policy` at those settings; any object with its `reset`, `step`, `command`, `height`,
    `kp` and `kd`). Returns the metrics per episode, the per-step trace of the episode named
    `record`, and a report: `height_estimate_rms_mm` (the controller's trunk-height estimate
    against the truth, RMS over every step of every episode), `max_target_error` (largest
    difference of the controller's joint targets from a reference map, rad, for a controller
    that checks itself against one and has `max_target_error`; else None) and
    `incomplete` (episodes whose command stream the zero action could not finish in rapier)."""
    kwargs = dict(env_kwargs or {})
    dt = float(kwargs.get("control_dt", evaluation.DT))
    schedules = evaluation_set(seed=seed, dt=dt) if schedules is None else schedules
    streams = command_streams(kwargs, schedules, seed, num_threads)
    config = resolved_env_kwargs(kwargs)
    limits = {k: float(config[k]) for k in ("max_tilt", "min_base_height", "max_base_speed")}
    world = world or MujocoWorld(control_dt=dt)
    # The controller's settings: the env's, less what belongs to the world (randomisation).
    side = {k: v for k, v in kwargs.items() if spec.setting(k).group not in ("randomization", "reward")}
    controller = Controller.from_policy("baseline" if policy is None else policy, **side) if controller is None else controller
    metrics, trace, errors = [], {}, []
    worst: float | None = None
    for i, stream in enumerate(streams):
        conditions = Conditions.from_episode(stream["parameters"], config, pushes=False)
        m, tr = run_episode(world, controller, stream, conditions, seed + i, limits)
        metrics.append(m)
        errors.append(tr["height_error"])
        if hasattr(controller, "max_target_error"):
            worst = max(worst or 0.0, float(controller.max_target_error))
        if stream["name"] == record:
            trace = {k: tr[k] for k in ("posture", "command", "command_goal")}
    err = np.concatenate(errors) if errors else np.zeros(0)
    report = {
        "height_estimate_rms_mm": float(1000 * np.sqrt(np.mean(err**2))) if err.size else float("nan"),
        "max_target_error": worst,
        "incomplete": [s["name"] for s in streams if not s["complete"]],
        "physics_dt": world.physics_dt,
        "contact": dict(world.contact),
    }
    return metrics, trace, report
