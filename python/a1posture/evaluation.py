"""The fixed evaluation set and its metrics: how well a policy tracks posture commands.

The set is seeded random schedules (as the env draws them) plus named scenarios: holds,
steps, slow sweeps, combined roll+pitch+yaw+height motion and fast drags. `evaluate` runs a
policy on every schedule in one native vector env and returns per-episode metrics:

- RMS and max |error| of roll, pitch, yaw (deg), RMS height error (mm), over the episode;
- fell: the episode terminated (trunk on the ground or tilted past `max_tilt`);
- foot slip (mm): horizontal travel of the feet while touching the ground, summed over the
  four feet and the episode;
- mean |torque| (N·m) over joints and steps.

The errors are measured against `info["command"]`, the command the env tracks: with the
command filter on (`command_filter="limit"`, the default) that is the filtered command. The
same errors against `info["command_goal"]` (the command as given, projected, before the
filter) are the `goal_*` fields, so runs with and without the filter compare on one
reference. `CONDITIONS` names env-kwarg overrides to evaluate under (payload, low friction,
latency, pushes, the `robust` randomisation preset); `bootstrap_intervals` gives 95 %
intervals over episodes. `evaluate` warns when a policy runs in an env other than the one
of its `env_kwargs` (`env_mismatch`), except for the overrides it is told are intended.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from . import spec
from .kinematics import nominal_posture, project
from .spec import ENV_KWARGS, setting
from .vector import A1PostureVectorEnv

__all__ = [
    "CONDITIONS",
    "INTERVAL_KEYS",
    "EpisodeMetrics",
    "bootstrap_intervals",
    "deployment_kwargs",
    "env_mismatch",
    "episode_metrics",
    "evaluate",
    "evaluation_set",
    "mean_interval",
    "named_scenarios",
    "non_default_settings",
    "summarize",
    "warn_env_mismatch",
]

#: The control step the scenarios are laid out at by default: the env's declared default.
DT = float(ENV_KWARGS["control_dt"])

#: Named evaluation conditions: env-kwarg overrides applied on top of a policy's env kwargs.
CONDITIONS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "payload_3kg": {"payload_mass": 3.0},
    "friction_0.4": {"friction": 0.4},
    "latency_10ms": {"latency": 0.01},
    "pushes": {"push_velocity": 0.5, "push_interval": (3.0, 6.0)},
    "robust": {"randomize": "robust"},
}


#: Task settings that only shape the episodes a policy is trained on.
TRAINING_ONLY = ("command_start", "command_hold")


def deployment_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env kwargs a policy is evaluated with: those it was trained with, less what only
    shaped its training (reward weights, randomisation, how training episodes start and how
    long their targets are held). What stays defines its actions and observations (residual,
    action head and scale, filters, control rate, physics); an evaluation condition then sets
    the robot and the floor."""
    return {
        k: v
        for k, v in env_kwargs.items()
        if k not in TRAINING_ONLY and setting(k).group not in ("reward", "randomization")
    }


def _hold(p, seconds: float, dt: float) -> np.ndarray:
    return np.repeat(np.asarray(p, dtype=np.float64)[None], max(1, int(round(seconds / dt))), axis=0)


def _ramp(a, b, seconds: float, dt: float) -> np.ndarray:
    n = max(1, int(round(seconds / dt)))
    s = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, n + 1) / n)
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a[None] + s[:, None] * (b - a)[None]


def _offsets(*pairs) -> list[np.ndarray]:
    nom = nominal_posture()
    out = []
    for axis, value in pairs:
        p = nom.copy()
        p[axis] += value
        out.append(p)
    return out


#: Trunk heights of the low and high static holds, m (the feasible range at the nominal
#: orientation is 0.13-0.36 m).
HOLD_HEIGHTS = {"hold_low": 0.14, "hold_high": 0.34}


def _steps(targets, seconds, dt: float) -> np.ndarray:
    """Holds of `seconds[i]` at `targets[i]`, one after the other: jumps the command filter
    turns into motion at its rate and acceleration limits."""
    return np.concatenate([_hold(p, t, dt) for p, t in zip(targets, seconds)])


def named_scenarios(dt: float = DT) -> dict[str, np.ndarray]:
    """The named command schedules (T, 4), 10 s each at control step `dt`, all inside the
    feasible set: static holds at the nominal posture and at the low and high ends of the
    height range, one-second steps on each axis (eight targets, then the nominal posture
    again), a roll+pitch sweep, a combined four-axis motion, fast drags (0.2 s ramps between
    one-second holds) and two drags at the command filter's limits (roll and pitch; yaw and
    height: jumps long enough apart that the filtered command moves at its largest rate and
    acceleration between them)."""
    nom = nominal_posture()
    n = int(round(10.0 / dt))
    t = np.arange(n) * dt
    targets = _offsets((0, 0.3), (0, -0.3), (1, 0.25), (1, -0.25), (2, 0.4), (2, -0.4), (3, -0.06), (3, 0.05))
    steps = [_hold(nom, 1.0, dt)]
    for p in targets:
        steps.append(_hold(p, 1.0, dt))
    steps.append(_hold(nom, 10.0, dt))
    steps = np.concatenate(steps)[:n]
    sweep = np.repeat(nom[None], n, axis=0)
    sweep[:, 0] = 0.3 * np.sin(2 * np.pi * 0.2 * t)
    sweep[:, 1] = 0.2 * np.sin(2 * np.pi * 0.1 * t)
    combined = np.repeat(nom[None], n, axis=0)
    combined[:, 0] = 0.2 * np.sin(2 * np.pi * 0.25 * t)
    combined[:, 1] = 0.15 * np.sin(2 * np.pi * 0.17 * t + 1.0)
    combined[:, 2] = 0.3 * np.sin(2 * np.pi * 0.13 * t + 2.0)
    combined[:, 3] = nom[3] + 0.04 * np.sin(2 * np.pi * 0.21 * t)
    drag = [_hold(nom, 1.0, dt)]
    prev = nom
    for p in _offsets((0, 0.35), (0, -0.35), (1, 0.3), (3, -0.08), (2, 0.5), (1, -0.3), (3, 0.06)):
        drag += [_ramp(prev, p, 0.2, dt), _hold(p, 1.0, dt)]
        prev = p
    drag = np.concatenate(drag)
    drag = np.concatenate([drag, _hold(prev, 10.0, dt)])[:n]
    rp = _offsets((0, 0.45), (0, -0.45), (0, 0.0), (1, 0.35), (1, -0.35), (1, 0.0))
    limit_rp = _steps([nom] + rp + [nom], [0.5, 1.0, 1.4, 0.9, 1.6, 2.0, 1.3, 10.0], dt)[:n]
    yh = _offsets((2, 0.35), (2, -0.35), (2, 0.0), (3, 0.18 - nom[3]), (3, 0.34 - nom[3]))
    limit_yh = _steps([nom] + yh + [nom], [0.5, 1.6, 3.0, 1.6, 1.4, 1.9, 10.0], dt)[:n]
    raw = {
        "hold": _hold(nom, 10.0, dt),
        **{name: _hold(_offsets((3, h - nom[3]))[0], 10.0, dt) for name, h in HOLD_HEIGHTS.items()},
        "steps": steps,
        "sweep": sweep,
        "combined": combined,
        "fast_drag": drag,
        "limit_drag_rp": limit_rp,
        "limit_drag_yh": limit_yh,
    }
    out = {}
    for name, s in raw.items():
        p, _ = project(s[:, 0], s[:, 1], s[:, 2], s[:, 3])
        out[name] = p
    return out


def evaluation_set(random_episodes: int = 64, seed: int = 12345, dt: float = DT) -> dict[str, np.ndarray | None]:
    """Named scenarios plus `random_episodes` random episodes (None: commands drawn by the
    env). A random episode named `random_<s>` runs with env seed s: seeds `seed`, `seed + 1`, ..."""
    out: dict[str, np.ndarray | None] = dict(named_scenarios(dt))
    for i in range(random_episodes):
        out[f"random_{seed + i}"] = None
    return out


def _episode_seed(name: str, fallback: int) -> int:
    """The env seed of an episode: s for `random_<s>`, else `fallback`."""
    head, _, tail = name.rpartition("_")
    return int(tail) if head == "random" and tail.isdigit() else fallback


@dataclass
class EpisodeMetrics:
    """Tracking metrics of one episode."""

    name: str
    steps: int
    rms_roll_deg: float
    rms_pitch_deg: float
    rms_yaw_deg: float
    max_roll_deg: float
    max_pitch_deg: float
    max_yaw_deg: float
    rms_height_mm: float
    fell: bool
    foot_slip_mm: float
    mean_torque_nm: float
    clamped_steps: int
    #: The RMS errors against the goal command (`info["command_goal"]`: projected, before the
    #: command filter); NaN when no goal was recorded.
    goal_rms_roll_deg: float = float("nan")
    goal_rms_pitch_deg: float = float("nan")
    goal_rms_yaw_deg: float = float("nan")
    goal_rms_height_mm: float = float("nan")
    #: The values the env drew for the episode (`episode_parameters()`: payload_mass, friction, ...).
    parameters: dict[str, Any] = field(default_factory=dict)
    #: How many pushes the env gave the trunk during the episode (`info["pushed"]`).
    pushes: int = 0

    @property
    def rms_orientation_deg(self) -> float:
        """RMS of the three angle errors together."""
        return float(np.sqrt((self.rms_roll_deg**2 + self.rms_pitch_deg**2 + self.rms_yaw_deg**2) / 3.0))

    @property
    def goal_rms_orientation_deg(self) -> float:
        """RMS of the three angle errors against the goal command together."""
        return float(np.sqrt((self.goal_rms_roll_deg**2 + self.goal_rms_pitch_deg**2 + self.goal_rms_yaw_deg**2) / 3.0))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _errors(posture: np.ndarray, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angle errors (T, 3) in degrees (wrapped) and height errors (T,) in m."""
    deg = np.degrees(_wrap(posture[:, :3] - command[:, :3]))
    return deg, posture[:, 3] - command[:, 3]


def episode_metrics(
    name: str,
    posture: np.ndarray,
    command: np.ndarray,
    foot_slip: np.ndarray,
    torque: np.ndarray,
    fell: bool,
    clamped: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    parameters: dict[str, Any] | None = None,
    pushed: np.ndarray | None = None,
) -> EpisodeMetrics:
    """Metrics from per-step records: posture, command (T, 4), foot_slip (T, 4) m, torque
    (T, 12); `goal` (T, 4), the command before the filter, gives the `goal_*` errors."""
    deg, dh = _errors(posture, command)
    rms = np.sqrt(np.mean(deg**2, axis=0))
    mx = np.max(np.abs(deg), axis=0)
    if goal is not None:
        gdeg, gdh = _errors(posture, goal)
        grms = np.sqrt(np.mean(gdeg**2, axis=0))
        gh = float(1000 * np.sqrt(np.mean(gdh**2)))
    else:
        grms, gh = np.full(3, np.nan), float("nan")
    return EpisodeMetrics(
        name=name,
        steps=int(len(posture)),
        rms_roll_deg=float(rms[0]),
        rms_pitch_deg=float(rms[1]),
        rms_yaw_deg=float(rms[2]),
        max_roll_deg=float(mx[0]),
        max_pitch_deg=float(mx[1]),
        max_yaw_deg=float(mx[2]),
        rms_height_mm=float(1000 * np.sqrt(np.mean(dh**2))),
        fell=bool(fell),
        foot_slip_mm=float(1000 * np.sum(foot_slip)),
        mean_torque_nm=float(np.mean(np.abs(torque))),
        clamped_steps=int(0 if clamped is None else np.sum(clamped)),
        goal_rms_roll_deg=float(grms[0]),
        goal_rms_pitch_deg=float(grms[1]),
        goal_rms_yaw_deg=float(grms[2]),
        goal_rms_height_mm=gh,
        parameters=dict(parameters or {}),
        pushes=int(0 if pushed is None else np.sum(pushed)),
    )


PolicyFn = Callable[[np.ndarray], np.ndarray]


def evaluate(
    policy: Any,
    env_kwargs: dict[str, Any] | None = None,
    schedules: dict[str, np.ndarray | None] | None = None,
    seed: int = 12345,
    num_threads: int | None = None,
    record: str | None = None,
    overrides: dict[str, Any] | None = None,
) -> tuple[list[EpisodeMetrics], dict[str, np.ndarray]]:
    """Runs `policy` (an object with SB3's `predict`, or None for the zero action) on every
    schedule at once. A schedule of None is a random episode, seeded with s when it is named
    `random_<s>` (else `seed + its index`). Returns the metrics per episode and, for the
    episode named `record`, its per-step `posture`, `command` and `command_goal` arrays (for
    plots). Each episode's drawn values (payload, friction, latency, ...) are in its
    metrics' `parameters`.

    When `policy` has `env_kwargs` (the env it was made for) and `env_kwargs` differ from
    them in a setting not in `overrides` (the settings meant to differ, such as an
    evaluation condition's), a UserWarning names each such setting with both values."""
    if policy is not None and getattr(policy, "env_kwargs", None) is not None:
        warn_env_mismatch(deployment_kwargs(policy.env_kwargs), env_kwargs, overrides, stacklevel=3)
    if policy is not None and callable(getattr(policy, "reset", None)):
        policy.reset()  # a controller with state (the feedback controller's integrators) starts fresh
    kwargs = dict(env_kwargs or {})
    dt = float(kwargs.get("control_dt", DT))
    schedules = evaluation_set(seed=seed, dt=dt) if schedules is None else schedules
    names = list(schedules)
    env = A1PostureVectorEnv(num_envs=len(names), num_threads=num_threads, **kwargs)
    obs, _ = env.reset(seed=seed)
    for i, name in enumerate(names):
        s = schedules[name]
        if s is not None:
            obs[i] = env.set_command_schedule(i, s, seed + i)
        else:
            obs[i] = env.reset_one(i, seed=_episode_seed(name, seed + i))
    drawn = env._live().episode_parameters()
    parameters = [{k: np.asarray(v)[i].tolist() for k, v in drawn.items()} for i in range(len(names))]
    live = np.ones(len(names), dtype=bool)
    keys = ("posture", "command", "command_goal", "foot_slip", "torque", "clamped", "pushed")
    records: dict[str, list] = {k: [[] for _ in names] for k in keys}
    fell = np.zeros(len(names), dtype=bool)
    while live.any():
        if policy is None:
            actions = np.zeros(env.action_space.shape, np.float32)
        else:
            actions, _ = policy.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(np.asarray(actions, dtype=np.float32))
        for i in np.flatnonzero(live):
            records["posture"][i].append(info["posture"][i])
            records["command"][i].append(info["command"][i])
            records["command_goal"][i].append(info["command_goal"][i])
            records["foot_slip"][i].append(info["foot_slip"][i])
            records["torque"][i].append(info["joint_torque"][i])
            records["clamped"][i].append(info["command_clamped"][i])
            records["pushed"][i].append(info["pushed"][i])
        fell |= live & term
        live &= ~(term | trunc)
    env.close()
    metrics = [
        episode_metrics(
            name,
            np.array(records["posture"][i]),
            np.array(records["command"][i]),
            np.array(records["foot_slip"][i]),
            np.array(records["torque"][i]),
            bool(fell[i]),
            np.array(records["clamped"][i]),
            goal=np.array(records["command_goal"][i]),
            parameters=parameters[i],
            pushed=np.array(records["pushed"][i]),
        )
        for i, name in enumerate(names)
    ]
    trace = {}
    if record is not None and record in names:
        i = names.index(record)
        trace = {k: np.array(records[k][i]) for k in ("posture", "command", "command_goal")}
    return metrics, trace


def summarize(metrics: list[EpisodeMetrics]) -> dict[str, float]:
    """Aggregates over episodes: RMS errors pooled over episodes, max of maxima, fall rate."""

    def pooled(attr: str) -> float:
        v = np.array([getattr(m, attr) for m in metrics])
        w = np.array([m.steps for m in metrics], dtype=float)
        return float(np.sqrt(np.sum(w * v**2) / np.sum(w)))

    return {
        "episodes": len(metrics),
        "rms_roll_deg": pooled("rms_roll_deg"),
        "rms_pitch_deg": pooled("rms_pitch_deg"),
        "rms_yaw_deg": pooled("rms_yaw_deg"),
        "rms_orientation_deg": pooled("rms_orientation_deg"),
        "max_roll_deg": max(m.max_roll_deg for m in metrics),
        "max_pitch_deg": max(m.max_pitch_deg for m in metrics),
        "max_yaw_deg": max(m.max_yaw_deg for m in metrics),
        "rms_height_mm": pooled("rms_height_mm"),
        "fall_rate": float(np.mean([m.fell for m in metrics])),
        "foot_slip_mm": float(np.mean([m.foot_slip_mm for m in metrics])),
        "mean_torque_nm": float(np.mean([m.mean_torque_nm for m in metrics])),
        "goal_rms_orientation_deg": pooled("goal_rms_orientation_deg"),
        "goal_rms_height_mm": pooled("goal_rms_height_mm"),
    }


#: The summary keys `bootstrap_intervals` gives intervals for.
INTERVAL_KEYS = (
    "rms_orientation_deg",
    "rms_height_mm",
    "fall_rate",
    "foot_slip_mm",
    "goal_rms_orientation_deg",
    "goal_rms_height_mm",
)


def mean_interval(
    values, level: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of `values`: `resamples` resamplings with
    replacement from a fixed-seed generator, so the same values give the same interval."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("mean_interval: expected at least one value")
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), (resamples, len(x)))].mean(axis=1)
    alpha = 100 * (1 - level) / 2
    lo, hi = np.percentile(means, [alpha, 100 - alpha])
    return float(lo), float(hi)


def bootstrap_intervals(
    metrics: list[EpisodeMetrics],
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> dict[str, tuple[float, float]]:
    """Percentile bootstrap intervals over episodes for the `INTERVAL_KEYS` of `summarize`:
    `resamples` resamplings of the episodes with replacement (a fixed-seed generator, so the
    same metrics give the same intervals), each aggregated as `summarize` does (RMS errors
    pooled with step weights, fall rate and slip as means over episodes)."""
    if not metrics:
        raise ValueError("bootstrap_intervals: expected at least one episode")
    rng = np.random.default_rng(seed)
    n = len(metrics)
    idx = rng.integers(0, n, size=(resamples, n))
    w = np.array([m.steps for m in metrics], dtype=float)[idx]
    alpha = 100 * (1 - level) / 2

    def interval(stat: np.ndarray) -> tuple[float, float]:
        if np.all(np.isnan(stat)):
            return float("nan"), float("nan")
        lo, hi = np.percentile(stat, [alpha, 100 - alpha])
        return float(lo), float(hi)

    out = {}
    for key in INTERVAL_KEYS:
        if key == "fall_rate":
            v = np.array([m.fell for m in metrics], dtype=float)[idx]
            out[key] = interval(v.mean(axis=1))
        elif key == "foot_slip_mm":
            v = np.array([m.foot_slip_mm for m in metrics])[idx]
            out[key] = interval(v.mean(axis=1))
        else:
            v = np.array([getattr(m, key) for m in metrics])[idx]
            out[key] = interval(np.sqrt(np.sum(w * v**2, axis=1) / np.sum(w, axis=1)))
    return out


def to_json(metrics: list[EpisodeMetrics]) -> list[dict[str, Any]]:
    """Episode metrics as plain dicts."""
    return [asdict(m) for m in metrics]


# ------------------------------------------------------------------------------ env settings
#: Settings groups that change neither what a policy sees nor how the robot moves: left out
#: of the comparisons below.
_UNCOMPARED_GROUPS = ("render", "reward")


#: The settings that change what an action or an observation means.
_INTERFACE_SETTINGS = (
    "residual", "action_scale", "action_filter", "action_head",
    "posture_scale_roll", "posture_scale_pitch", "posture_scale_yaw", "posture_scale_height", "posture_integral",
)


def interface_settings() -> tuple[str, ...]:
    """The settings that change what an action or an observation means (`residual`, the
    action scale, filter and head, the posture head's scales and integrator): a policy run
    under other values of these acts on another interface than the one it learnt."""
    declared = {s.name for s in spec.SETTINGS}
    missing = [n for n in _INTERFACE_SETTINGS if n not in declared]
    if missing:
        raise RuntimeError(f"interface settings not declared by the env: {missing}")
    return _INTERFACE_SETTINGS


def _resolved(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """Every compared setting of an env built with `env_kwargs`, defaults filled in."""
    kwargs = dict(env_kwargs or {})
    out = spec.env_defaults(bool(kwargs.get("residual", ENV_KWARGS["residual"])))
    out.update(kwargs)
    skip = {s.name for s in spec.SETTINGS if s.group in _UNCOMPARED_GROUPS}
    return {k: v for k, v in out.items() if k not in skip}


def _plain(v: Any) -> Any:
    """A value comparable across JSON and Python: tuples and arrays as lists, numpy scalars unboxed."""
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x) for x in v]
    return v.item() if isinstance(v, np.generic) else v


def env_mismatch(expected: dict[str, Any] | None, actual: dict[str, Any] | None) -> dict[str, tuple[Any, Any]]:
    """The settings in which an env built with `actual` differs from one built with
    `expected` (defaults filled in; reward weights and render settings left out, since the
    evaluation depends on neither): name -> (expected value, actual value)."""
    a, b = _resolved(expected), _resolved(actual)
    return {k: (a.get(k), b.get(k)) for k in sorted(set(a) | set(b)) if _plain(a.get(k)) != _plain(b.get(k))}


def warn_env_mismatch(
    expected: dict[str, Any] | None,
    actual: dict[str, Any] | None,
    intended: dict[str, Any] | None = None,
    stacklevel: int = 2,
    who: str = "the policy",
) -> dict[str, tuple[Any, Any]]:
    """Warns (UserWarning) for each setting in which `actual` differs from a policy's
    `expected` env kwargs, except those in `intended`; returns them."""
    diff = {k: v for k, v in env_mismatch(expected, actual).items() if k not in (intended or {})}
    if diff:
        import warnings

        warnings.warn(
            f"{who} runs in an env other than the one of its env_kwargs: "
            + "; ".join(f"{k}: expected {a!r} (the policy's), got {b!r}" for k, (a, b) in diff.items()),
            UserWarning, stacklevel=stacklevel + 1,
        )
    return diff


def non_default_settings(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """The settings of an env built with `env_kwargs` that differ from the defaults (with
    `action_scale`'s default that of its `residual`), reward weights and render settings
    left out: what a table row ran under."""
    resolved = _resolved(env_kwargs)
    defaults = _resolved({"residual": resolved["residual"]})
    out = {k: v for k, v in resolved.items() if _plain(v) != _plain(defaults[k])}
    if resolved["residual"] != ENV_KWARGS["residual"]:
        out = {"residual": resolved["residual"], **out}
    return out
