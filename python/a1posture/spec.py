"""The env's declared spec, read from the Rust core: settings, observation, info, reward.

Every setting, observation segment, info key and reward term is declared once in the core
(`rust/core/src/spec.rs` and the tables beside the code that uses them); this module turns
the declarations into what Python needs: `ENV_KWARGS`, the allowed keyword arguments, the
observation structure and the docstring tables.

    >>> from a1posture import spec
    >>> spec.ENV_KWARGS["kp"]
    60.0
    >>> spec.setting("kp").expected
    'a finite number in [0, 1000]'
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import _native

__all__ = [
    "ENV_KWARGS",
    "EPISODE_INFO",
    "INFO",
    "OBSERVATION",
    "OBSERVATION_GROUPS",
    "PHYSICS_KWARGS",
    "PRIVILEGED",
    "REWARD",
    "SENSORS",
    "SETTINGS",
    "InfoKey",
    "ObsSegment",
    "RewardTerm",
    "Sensor",
    "Setting",
    "check_kwargs",
    "env_defaults",
    "observation_structure",
    "setting",
]


@dataclass(frozen=True)
class Setting:
    """One declared setting: an env keyword argument."""

    name: str
    group: str  # physics | task | reward | render | randomization
    type: str  # float | int | bool | choice | range (a (lo, hi) tuple drawn per episode)
    default: Any
    unit: str
    doc: str
    expected: str  # the accepted values in words
    default_note: str = ""  # the default in words when it depends on other settings
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class ObsSegment:
    """One named slice `obs[start:start + size]` of the observation."""

    name: str
    start: int
    size: int
    unit: str
    doc: str
    noise: str = ""  # the setting holding its noise scale ("" for none)
    sensors: str = ""  # the sensors of the record it is computed from, comma-separated ("" for none)


@dataclass(frozen=True)
class Sensor:
    """One reading of the sensor record the controller reads each control step."""

    name: str
    size: int
    unit: str
    frame: str
    required: bool
    doc: str


@dataclass(frozen=True)
class InfoKey:
    """One key of the per-step info dict: `size` values of `dtype` per env (1: a scalar)."""

    name: str
    size: int
    dtype: str
    unit: str
    doc: str


@dataclass(frozen=True)
class RewardTerm:
    """One reward term, reported unweighted as `info["reward_<name>"]`, weighted by `weight`."""

    name: str
    weight: str
    doc: str


SETTINGS: tuple[Setting, ...] = tuple(
    Setting(**{**row, "choices": tuple(row.get("choices", ()))}) for row in _native.SETTINGS
)
OBSERVATION: tuple[ObsSegment, ...] = tuple(ObsSegment(**row) for row in _native.OBSERVATION)
#: The privileged observation (`info["privileged"]`): the simulator's truth, for critics.
PRIVILEGED: tuple[ObsSegment, ...] = tuple(ObsSegment(**row) for row in _native.PRIVILEGED)
#: The observation groups: the policy's (`obs`), and the critic's (`info["observation_clean"]`
#: followed by `info["privileged"]`).
OBSERVATION_GROUPS: dict[str, tuple[str, ...]] = {
    "policy": tuple(seg.name for seg in OBSERVATION),
    "critic": tuple(seg.name for seg in OBSERVATION) + tuple(seg.name for seg in PRIVILEGED),
}
#: The sensor record of the controller (`a1posture.Controller`).
SENSORS: tuple[Sensor, ...] = tuple(Sensor(**row) for row in _native.SENSORS)
INFO: tuple[InfoKey, ...] = tuple(InfoKey(**row) for row in _native.INFO)
#: The episode's randomised values, in the reset info and `episode_parameters()`.
EPISODE_INFO: tuple[InfoKey, ...] = tuple(InfoKey(**row) for row in _native.EPISODE_INFO)
REWARD: tuple[RewardTerm, ...] = tuple(RewardTerm(**row) for row in _native.REWARD)

#: Every env keyword argument declared by the core, with its default.
ENV_KWARGS: dict[str, Any] = {s.name: s.default for s in SETTINGS}
#: The physics settings, which are also the `Simulator`'s keyword arguments.
PHYSICS_KWARGS: dict[str, Any] = {s.name: s.default for s in SETTINGS if s.group == "physics"}

_BY_NAME = {s.name: s for s in SETTINGS}


def setting(name: str) -> Setting:
    """The declaration of setting `name` (KeyError naming the known ones otherwise)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"no setting {name!r}; known: {sorted(_BY_NAME)}") from None


def env_defaults(residual: bool = False) -> dict[str, Any]:
    """The settings an env built with only `residual` given runs with (`action_scale` is 0.1
    with `residual=True`, else 1.0)."""
    out = dict(ENV_KWARGS, residual=bool(residual))
    if residual:
        out["action_scale"] = 0.1
    return out


def observation_structure() -> dict[str, int]:
    """Name to size of each observation segment, in order (Gymnasium v5's attribute)."""
    return {seg.name: seg.size for seg in OBSERVATION}


def check_kwargs(kwargs: dict[str, Any], owner: str, allowed: Any = None) -> dict[str, Any]:
    """Raises TypeError in Python's own wording for a keyword argument not in `allowed`
    (default: every declared setting)."""
    allowed = set(ENV_KWARGS if allowed is None else allowed)
    for key in kwargs:
        if key not in allowed:
            raise TypeError(
                f"{owner}.__init__() got an unexpected keyword argument {key!r}; "
                f"allowed: {', '.join(sorted(allowed))}"
            )
    return kwargs


# ------------------------------------------------------------------------------ docs
def _default_text(s: Setting) -> str:
    if s.default_note:
        return s.default_note
    if isinstance(s.default, str):
        return repr(s.default)
    if isinstance(s.default, tuple):
        lo, hi = s.default
        return f"{lo:g}" if lo == hi else f"({lo:g}, {hi:g})"
    return str(s.default)


def arguments_table(groups: tuple[str, ...] = ("task", "reward", "physics", "randomization", "render")) -> str:
    """A Markdown table of the settings of `groups`: name, default, range, unit, doc."""
    lines = ["| argument | default | accepts | unit | meaning |", "|---|---|---|---|---|"]
    for group in groups:
        for s in SETTINGS:
            if s.group == group:
                lines.append(f"| `{s.name}` | {_default_text(s)} | {s.expected} | {s.unit} | {s.doc} |")
    return "\n".join(lines)


def observation_table(segments: tuple[ObsSegment, ...] = OBSERVATION) -> str:
    """A Markdown table of the observation segments (or of the privileged ones)."""
    lines = ["| index | name | meaning | unit | sensors | noise |", "|---|---|---|---|---|---|"]
    for seg in segments:
        end = seg.start + seg.size - 1
        index = str(seg.start) if seg.size == 1 else f"{seg.start}-{end}"
        noise = f"`{seg.noise}`" if seg.noise else "-"
        sensors = ", ".join(f"`{s}`" for s in seg.sensors.split(", ")) if seg.sensors else "-"
        lines.append(f"| {index} | `{seg.name}` | {seg.doc} | {seg.unit} | {sensors} | {noise} |")
    return "\n".join(lines)


def sensors_table() -> str:
    """A Markdown table of the sensor record."""
    lines = ["| key | shape | unit | frame | required | meaning |", "|---|---|---|---|---|---|"]
    for s in SENSORS:
        lines.append(f"| `{s.name}` | ({s.size},) | {s.unit} | {s.frame or '-'} | {'yes' if s.required else 'no'} | {s.doc} |")
    return "\n".join(lines)


def reward_table() -> str:
    """A Markdown table of the reward terms with their weights' defaults."""
    lines = ["| term | formula | weight (default) |", "|---|---|---|"]
    for t in REWARD:
        lines.append(f"| `{t.name}` | {t.doc} | `{t.weight}` ({ENV_KWARGS[t.weight]}) |")
    return "\n".join(lines)


def info_table() -> str:
    """A Markdown table of the per-step info keys other than the reward terms."""
    lines = ["| key | per env | dtype | meaning | unit |", "|---|---|---|---|---|"]
    for k in INFO:
        if not k.name.startswith("reward_"):
            shape = "scalar" if k.size == 1 else f"({k.size},)"
            lines.append(f"| `{k.name}` | {shape} | {k.dtype} | {k.doc} | {k.unit} |")
    return "\n".join(lines)


def episode_info_table() -> str:
    """A Markdown table of the episode values in the reset info."""
    lines = ["| key | per env | meaning | unit |", "|---|---|---|---|"]
    for k in EPISODE_INFO:
        shape = "scalar" if k.size == 1 else f"({k.size},)"
        lines.append(f"| `{k.name}` | {shape} | {k.doc} | {k.unit} |")
    return "\n".join(lines)


def preset_table() -> str:
    """A Markdown table of the settings the `robust` randomisation preset sets."""
    lines = ["| setting | nominal | robust | unit |", "|---|---|---|---|"]
    robust = _native.PRESETS["robust"]
    for name, value in robust.items():
        s = setting(name)
        shown = f"({value[0]:g}, {value[1]:g})" if isinstance(value, tuple) else f"{value:g}"
        lines.append(f"| `{name}` | {_default_text(s)} | {shown} | {s.unit} |")
    return "\n".join(lines)
