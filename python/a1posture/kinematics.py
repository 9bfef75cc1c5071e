"""Analytic A1 kinematics: leg FK/IK and body posture → joint angles, batched with numpy.

Body frame x forward, y left, z up; metres and radians. Legs are ordered FR, FL, RR, RL and
each leg's joints (hip, thigh, calf), as in the URDF. Every function accepts any leading
batch dimensions and never returns NaN joint angles: an unreachable target is projected to
a feasible configuration and flagged.

A posture is (roll, pitch, yaw, height): the trunk turns to R = Rz(yaw)·Ry(pitch)·Rx(roll)
with its centre `height` above the ground while the feet stay where they stand
(`nominal_feet()`), the report's four transforms composed as one rigid transform.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import _native
from ._checks import float_array
from ._model import model_text

__all__ = [
    "AXES",
    "feasible_range",
    "leg_fk",
    "leg_ik",
    "nominal_feet",
    "nominal_posture",
    "posture_ik",
    "posture_limits",
    "project",
    "stability_margin",
    "ground_clearance",
]

AXES = ("roll", "pitch", "yaw", "height")


@lru_cache(maxsize=1)
def _kin() -> _native.Kinematics:
    # The env's feasible set: reach, static stability and ground clearance at the defaults.
    from .spec import ENV_KWARGS

    return _native.Kinematics(
        model_text(),
        stability_margin=ENV_KWARGS["stability_margin"],
        ground_clearance=ENV_KWARGS["ground_clearance"],
    )


def _trailing(name: str, value, tail: tuple[int, ...]) -> np.ndarray:
    arr = float_array(name, value)
    if arr.shape[arr.ndim - len(tail) :] != tail or arr.ndim < len(tail):
        raise ValueError(f"{name}: expected shape (..., {', '.join(map(str, tail))}), got {arr.shape}")
    return arr


def leg_fk(q) -> np.ndarray:
    """Foot centres relative to each leg's hip joint, (..., 4, 3), from joint angles (..., 4, 3)."""
    q = _trailing("q", q, (4, 3))
    return _kin().leg_fk(q.reshape(-1)).reshape(q.shape)


def leg_ik(p) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form leg IK: foot centres (..., 4, 3) → (angles (..., 4, 3), reachable (..., 4))."""
    p = _trailing("p", p, (4, 3))
    q, ok = _kin().leg_ik(p.reshape(-1))
    return q.reshape(p.shape), ok.reshape(p.shape[:-1])


def _postures(roll, pitch, yaw, height) -> tuple[np.ndarray, tuple[int, ...]]:
    parts = [float_array(n, v) for n, v in zip(AXES, (roll, pitch, yaw, height))]
    try:
        b = np.broadcast_arrays(*parts)
    except ValueError:
        raise ValueError(
            "roll, pitch, yaw, height: expected shapes that broadcast together, got "
            + ", ".join(str(p.shape) for p in parts)
        ) from None
    return np.ascontiguousarray(np.stack(b, axis=-1)), b[0].shape


def posture_ik(roll, pitch, yaw, height) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (..., 12) holding the feet still for the posture, and feasible (...) bool.

    Arguments broadcast together. An infeasible posture still gives finite angles within the
    joint limits (each leg projected), with feasible False.
    """
    p, shape = _postures(roll, pitch, yaw, height)
    q, ok = _kin().posture_ik(p.reshape(-1))
    return q.reshape(*shape, 12), ok.reshape(shape)


def project(roll, pitch, yaw, height) -> tuple[np.ndarray, np.ndarray]:
    """A feasible posture near the request, (..., 4), and whether it was clamped (...).

    Feasible as the env means it at its defaults: every leg reaches its foot, the centre of
    mass stays `stability_margin` inside the support polygon, and the trunk and knees stay
    `ground_clearance` above the ground.

    Not the nearest one: the request clamped into the command box if that is feasible, else
    the farthest feasible point on the segment from the nominal posture towards it, with each
    axis then pushed towards its requested value as far as stays feasible (docs/kinematics.md).
    """
    p, shape = _postures(roll, pitch, yaw, height)
    out, clamped = _kin().project(p.reshape(-1))
    return out.reshape(*shape, 4), clamped.reshape(shape)


def feasible_range(axis, roll, pitch, yaw, height) -> tuple[np.ndarray, np.ndarray]:
    """Feasible interval (low, high) of one posture axis with the other three held.

    `axis` is 0-3 or one of "roll", "pitch", "yaw", "height"; the value given for that axis
    picks the interval when the feasible set is not one piece. NaN where nothing is feasible.
    Scalars in give scalars out.
    """
    if isinstance(axis, str):
        if axis not in AXES:
            raise ValueError(f"axis: expected one of {AXES} or 0-3, got {axis!r}")
        axis = AXES.index(axis)
    if not isinstance(axis, (int, np.integer)) or not 0 <= int(axis) <= 3:
        raise ValueError(f"axis: expected one of {AXES} or 0-3, got {axis!r}")
    p, shape = _postures(roll, pitch, yaw, height)
    lo, hi = _kin().feasible_range(int(axis), p.reshape(-1))
    lo, hi = lo.reshape(shape), hi.reshape(shape)
    if shape == ():
        return float(lo), float(hi)
    return lo, hi


def posture_limits() -> tuple[np.ndarray, np.ndarray]:
    """The box posture commands are drawn from: (lower (4,), upper (4,)) of (roll, pitch, yaw, height)."""
    lo, hi = _kin().posture_limits()
    return np.array(lo), np.array(hi)


def nominal_posture() -> np.ndarray:
    """The default posture (roll, pitch, yaw, height), about the W1 standing pose."""
    return np.array(_kin().nominal_posture())


def nominal_feet() -> np.ndarray:
    """World positions (4, 3) of the foot centres the posture transforms keep still."""
    return np.array(_kin().nominal_feet())


def stability_margin(roll, pitch, yaw, height) -> np.ndarray:
    """Static stability margin (m) of each posture, (...); arguments broadcast together.

    Signed distance from the whole-robot centre of mass (trunk plus legs at the posture IK
    angles), projected onto the ground, to the nearest edge of the support polygon of the four
    nominal feet: positive inside, negative outside. NaN for a non-finite posture. The env's
    feasible set (`project`, `feasible_range`) requires at least `stability_margin`.
    """
    p, shape = _postures(roll, pitch, yaw, height)
    return _kin().stability_margin(p.reshape(-1)).reshape(shape)


def ground_clearance(roll, pitch, yaw, height) -> np.ndarray:
    """Height (m) of the lowest point of the trunk box and the knees above the ground for each
    posture, legs at the posture IK angles, (...); NaN where a leg cannot reach. The env's
    feasible set requires at least `ground_clearance`."""
    p, shape = _postures(roll, pitch, yaw, height)
    return _kin().ground_clearance(p.reshape(-1)).reshape(shape)
