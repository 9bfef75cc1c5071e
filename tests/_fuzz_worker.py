"""Runs fuzz cases sent by tests/test_fuzz.py, one per line, in a process of its own.

Each request is a JSON line `{"case": name, "args": {...}}`; each reply a JSON line with the
outcome: `ok` (and whether every float output was finite) or the exception's type and
message. A crash or hang of this process is what the test looks for, so nothing here
catches more than `Exception`.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import traceback
import warnings

import numpy as np

warnings.simplefilter("ignore")
import a1posture  # noqa: E402
from a1posture import kinematics  # noqa: E402

_ENV = None
_SIM: dict[str, a1posture.Simulator] = {}


def _decode(value):
    """Arrays arrive as {"array": nested list, "dtype": str} (JSON carries NaN and inf)."""
    if isinstance(value, dict) and "array" in value:
        return np.array(_decode(value["array"]), dtype=value["dtype"])
    if isinstance(value, dict):
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def _finite(out) -> bool:
    """Whether every float in a (nested) result is finite."""
    if isinstance(out, dict):
        return all(_finite(v) for v in out.values())
    if isinstance(out, (tuple, list)):
        return all(_finite(v) for v in out)
    if isinstance(out, np.ndarray) and out.dtype.kind in "fc":
        return bool(np.isfinite(out).all())
    if isinstance(out, (float, np.floating)):
        return bool(np.isfinite(out))
    return True


def env():
    global _ENV
    if _ENV is None:
        _ENV = a1posture.A1PostureEnv()
        _ENV.reset(seed=0)
    return _ENV


def sim(joint_model: str = "impulse") -> a1posture.Simulator:
    if joint_model not in _SIM:
        _SIM[joint_model] = a1posture.Simulator(num_envs=1, num_threads=1, joint_model=joint_model)
    return _SIM[joint_model]


def case_action(action):
    e = env()
    out = e.step(action)
    if out[2] or out[3]:
        e.reset()
    return out[:2]


def case_schedule(schedule, steps):
    e = env()
    try:
        obs, _ = e.reset(options={"command_schedule": schedule})
    except Exception:
        e.reset()
        raise
    outs = [obs]
    for _ in range(steps):
        obs, reward, term, trunc, _ = e.step(np.zeros(12, dtype=np.float32))
        outs += [obs, reward]
        if term or trunc:
            break
    return outs


def case_model(text, steps, which):
    fd, path = tempfile.mkstemp(suffix=".urdf")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        if which == "env":
            e = a1posture.A1PostureEnv(model_path=path)
            outs = [e.reset(seed=0)[0]]
            for _ in range(steps):
                outs.append(e.step(np.zeros(12))[:2])
        else:
            s = a1posture.Simulator(model_path=path, num_threads=1)
            outs = [s.reset()]
            for _ in range(steps):
                outs.append(s.step(np.array(a1posture._native.STANDING_POSE)))
        return outs
    finally:
        os.unlink(path)


def case_sim(joint_model, base_height, joint_pos, targets):
    s = sim(joint_model)
    try:
        outs = [s.reset(base_height, joint_pos)]
        for t in targets:
            outs.append(s.step(t))
        return outs
    finally:
        s.reset()


def case_render(width, height, view):
    frame = env()._native.render(0, width, height, view)
    assert frame.shape == (height, width, 3), frame.shape
    return []


def case_vec_index(method, index):
    from a1posture.vector import A1PostureVectorEnv

    v = A1PostureVectorEnv(num_envs=2, num_threads=1)
    v.reset(seed=0)
    if method == "frame":
        return v.frame(index)
    if method == "link_poses":
        return v._native.link_poses(index)
    return v._native.reset_one(index, np.array([[0.0, 0.0, 0.0, 0.28]]))


def case_kinematics(fn, args):
    return getattr(kinematics, fn)(*args)


def case_settings(kwargs, steps, seed):
    """An env built with these settings (ranges arrive as lists), reset and stepped."""
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}
    e = a1posture.A1PostureEnv(**kwargs)
    obs, _ = e.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(steps):
        o, r, term, trunc, _ = e.step(rng.uniform(-1, 1, 12).astype(np.float32))
        out += [o, r]
        if term or trunc:
            out.append(e.reset()[0])
    return out


def main() -> None:
    for line in sys.stdin:
        req = json.loads(line)
        try:
            out = globals()["case_" + req["case"]](**_decode(req["args"]))
            reply = {"status": "ok", "finite": _finite(out)}
        except Exception as exc:  # the test decides which types are acceptable
            reply = {
                "status": "error",
                "type": type(exc).__name__,
                "message": str(exc)[:500],
                "trace": traceback.format_exc()[-1500:],
            }
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
