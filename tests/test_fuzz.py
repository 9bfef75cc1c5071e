"""Property-based fuzzing of the public API: nothing a user passes crashes, hangs or yields NaN.

Every case runs in a worker process of its own (tests/_fuzz_worker.py) with a timeout, so a
crash (a signal or an abort) or a hang is caught and reported instead of taking pytest down.
A case passes when it returns finite outputs or raises `ValueError`, `TypeError` or
`a1posture.A1PostureError`. The search is derandomised with a fixed number of examples per
group, so the file runs the same cases every time in a few minutes.

`A1POSTURE_FUZZ_REPORT=path.json` writes the per-group counts (docs/robustness.md).
"""

from __future__ import annotations

import json
import os
import re
import selectors
import subprocess
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

settings.register_profile(
    "fuzz",
    max_examples=300,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
FUZZ = settings.get_profile("fuzz")

WORKER = Path(__file__).with_name("_fuzz_worker.py")
MODEL = Path(__file__).resolve().parents[1] / "rust" / "core" / "assets" / "a1.urdf"
ALLOWED = {"ValueError", "TypeError", "A1PostureError"}
TIMEOUT = 60.0
STATS: dict[str, Counter] = defaultdict(Counter)


class Worker:
    """A process running fuzz cases; restarted after a crash or a hang."""

    def __init__(self) -> None:
        self.stderr = tempfile.TemporaryFile(mode="w+")
        self.proc: subprocess.Popen | None = None
        self.start()

    def start(self) -> None:
        self.stderr.seek(0)
        self.stderr.truncate()
        self.proc = subprocess.Popen(
            [sys.executable, str(WORKER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            text=True,
            env={**os.environ, "PYTHONFAULTHANDLER": "1"},
        )

    def run(self, case: str, args: dict) -> dict:
        assert self.proc is not None and self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps({"case": case, "args": args}) + "\n")
        self.proc.stdin.flush()
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        ready = sel.select(TIMEOUT)
        sel.close()
        if not ready:
            self.proc.kill()
            self.proc.wait()
            self.proc.stdin.close()
            self.proc.stdout.close()
            self.start()
            return {"status": "hang"}
        line = self.proc.stdout.readline()
        if not line:
            code = self.proc.wait()
            self.stderr.seek(0)
            tail = self.stderr.read()[-2000:]
            self.proc.stdin.close()
            self.proc.stdout.close()
            self.start()
            return {"status": "crash", "returncode": code, "stderr": tail}
        return json.loads(line)

    def close(self) -> None:
        if self.proc is not None:
            self.proc.stdin.close()
            self.proc.wait(timeout=30)
            self.proc.stdout.close()
        self.stderr.close()


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    yield w
    w.close()
    report = os.environ.get("A1POSTURE_FUZZ_REPORT")
    if report:
        Path(report).write_text(json.dumps({k: dict(v) for k, v in sorted(STATS.items())}, indent=2) + "\n")


def check(worker: Worker, group: str, case: str, args: dict, finite_required: bool = True) -> None:
    """Runs one case and asserts it neither crashed, hung, returned NaN nor raised badly."""
    reply = worker.run(case, args)
    status = reply["status"]
    STATS[group]["cases"] += 1
    if status == "ok" and not reply["finite"] and finite_required:
        status = "non_finite"
    elif status == "error":
        status = "rejected" if reply["type"] in ALLOWED else "bad_exception"
        STATS[group][reply["type"]] += 1
    STATS[group][status] += 1
    assert status in ("ok", "rejected"), f"{case}({str(args)[:400]}): {reply}"


# ------------------------------------------------------------------ strategies

# Mostly ordinary numbers, often an extreme one: NaN, inf, huge, tiny, negative zero.
FLOATS = st.one_of(
    st.floats(-5.0, 5.0),
    st.floats(-5.0, 5.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e39, -1e39, 1e308, 3.6, 4.19, -2.7]),
)
# Mostly float64, sometimes another dtype the API must refuse or convert.
DTYPES = st.sampled_from(["float64", "float64", "float64", "float32", "int64", "bool", "<U3", "object"])


@st.composite
def arrays(draw, shape=None, dtype=None, elements=FLOATS):
    """An array as JSON for the worker: a shape near the expected one, any dtype, any values."""
    if shape is None:
        shape = draw(st.lists(st.integers(0, 13), min_size=0, max_size=3).map(tuple))
    dtype = dtype or draw(DTYPES)
    n = int(np.prod(shape)) if shape else 1
    if n > 4096:
        shape, n = (n % 4096,), n % 4096
    values = draw(st.lists(elements, min_size=n, max_size=n))
    arr = np.array(values, dtype=np.float64).reshape(shape)
    if dtype in ("<U3", "object"):
        return {"array": np.array(arr, dtype=str).tolist() if dtype == "<U3" else arr.tolist(), "dtype": dtype}
    with np.errstate(all="ignore"):
        cast = np.nan_to_num(arr, nan=0, posinf=0, neginf=0) if dtype in ("int64", "bool") else arr
        cast = np.clip(cast, -1e18, 1e18) if dtype == "int64" else cast
        return {"array": np.asarray(cast).astype(dtype).tolist(), "dtype": dtype}


def near_shape(expected: tuple[int, ...]):
    """The expected shape three times in four, else any small shape."""
    wrong = st.lists(st.integers(0, 13), min_size=0, max_size=3).map(tuple)
    return st.one_of(st.just(expected), st.just(expected), st.just(expected), wrong)


INTS = st.one_of(
    st.integers(-3, 5),
    st.sampled_from([-1, 2**31, 2**40, 2**63, 2**64, -(2**64), 10**300]),
)
STAND = np.tile([0.0, 0.83, -1.66], 4)


@st.composite
def joint_vectors(draw):
    """(12,) joint angles: near the standing pose, anywhere in a wide box, or any values."""
    kind = draw(st.sampled_from(["near", "near", "wide", "wild"]))
    if kind == "wild":
        return draw(arrays(shape=draw(near_shape((12,)))))
    scale = 0.3 if kind == "near" else 3.0
    noise = draw(st.lists(st.floats(-scale, scale), min_size=12, max_size=12))
    return {"array": (STAND + np.array(noise)).tolist(), "dtype": "float64"}


# ------------------------------------------------------------------ groups


@FUZZ
@given(data=st.data())
def test_fuzz_actions_never_crash_or_return_nan(worker, data):
    shape = data.draw(near_shape((12,)))
    dtype = data.draw(st.sampled_from(["float64", "float32", "float64", "int64", "bool", "<U3"]))
    action = data.draw(arrays(shape=shape, dtype=dtype))
    check(worker, "actions", "action", {"action": action})


@FUZZ
@given(data=st.data())
def test_fuzz_command_schedules_never_crash_or_return_nan(worker, data):
    rows = data.draw(st.integers(0, 60))
    shape = data.draw(st.one_of(st.just((rows, 4)), near_shape((rows, 4))))
    elements = st.one_of(FLOATS, st.floats(-0.4, 0.4), st.floats(0.15, 0.4))
    schedule = data.draw(arrays(shape=shape, dtype="float64", elements=elements))
    check(worker, "schedules", "schedule", {"schedule": schedule, "steps": data.draw(st.integers(0, 5))})


NUMBER = re.compile(r'(?<=[" ])-?[0-9][0-9.e+-]*(?=[" ])')
ELEMENT = re.compile(r"<(?:origin|mass|inertia|axis|limit|box|cylinder|sphere|parent|child)\b[^>]*/>")
SHIPPED = MODEL.read_text(encoding="utf-8")


@FUZZ
@given(data=st.data())
def test_fuzz_model_file_mutations_never_crash_or_return_nan(worker, data):
    text = SHIPPED
    for _ in range(data.draw(st.integers(1, 3))):
        kind = data.draw(st.sampled_from(["number", "number", "number", "element", "attribute"]))
        if kind == "number":
            spans = [m.span() for m in NUMBER.finditer(text)]
            a, b = spans[data.draw(st.integers(0, len(spans) - 1))]
            old = float(text[a:b])
            new = data.draw(
                st.one_of(
                    st.sampled_from(["-1", "0", "1e-30", "1e308", "-1e308", "nan", "inf", "-inf", "abc", "", "1 2"]),
                    st.floats(-10.0, 10.0).map(repr),
                    st.floats(0.5, 2.0).map(lambda f, old=old: repr(old * f)),
                    st.just(repr(-old)),
                )
            )
            text = text[:a] + new + text[b:]
        elif kind == "element":
            spans = [m.span() for m in ELEMENT.finditer(text)]
            a, b = spans[data.draw(st.integers(0, len(spans) - 1))]
            text = text[:a] + text[b:]
        else:
            spans = [m.span() for m in re.finditer(r' [a-z]+="[^"]*"', text)]
            a, b = spans[data.draw(st.integers(0, len(spans) - 1))]
            text = text[:a] + text[b:]
    which = data.draw(st.sampled_from(["sim", "env"]))
    check(worker, "model files", "model", {"text": text, "steps": 3, "which": which})


@FUZZ
@given(data=st.data())
def test_fuzz_simulator_reset_and_step_never_crash_or_return_nan(worker, data):
    joint_model = data.draw(st.sampled_from(["impulse", "multibody"]))
    height = data.draw(st.one_of(st.floats(0.05, 1.0), st.floats(0.05, 1.0), FLOATS))
    joint_pos = data.draw(st.one_of(st.none(), joint_vectors()))
    targets = data.draw(st.lists(joint_vectors(), max_size=3))
    check(
        worker,
        "simulator",
        "sim",
        {"joint_model": joint_model, "base_height": height, "joint_pos": joint_pos, "targets": targets},
    )


@FUZZ
@given(
    width=st.one_of(st.integers(-3, 200), INTS),
    height=st.one_of(st.integers(-3, 200), INTS),
    view=st.sampled_from(["follow", "side", "top", "bottom", "nope"]),
)
def test_fuzz_render_sizes_never_crash(worker, width, height, view):
    check(worker, "render sizes", "render", {"width": width, "height": height, "view": view})


@FUZZ
@given(method=st.sampled_from(["frame", "link_poses", "reset_one"]), index=INTS)
def test_fuzz_vector_env_indices_never_crash(worker, method, index):
    check(worker, "indices", "vec_index", {"method": method, "index": index})


@FUZZ
@given(data=st.data())
def test_fuzz_kinematics_never_crash_or_return_nan(worker, data):
    fn = data.draw(st.sampled_from(["leg_fk", "leg_ik", "posture_ik", "project", "feasible_range"]))
    elements = st.one_of(FLOATS, st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
    dtype = data.draw(st.one_of(st.just("float64"), st.just("float64"), DTYPES))
    if fn in ("leg_fk", "leg_ik"):
        shape = data.draw(st.one_of(st.just((12,)), st.just((3, 12)), st.just((4, 3)), near_shape((12,))))
        args = [data.draw(arrays(shape=shape, dtype=dtype, elements=elements))]
    else:
        shape = data.draw(near_shape((3,)))
        args = [data.draw(arrays(shape=shape, dtype=dtype, elements=elements)) for _ in range(4)]
        args[3] = data.draw(st.one_of(st.just({"array": [0.28] * len(args[3]["array"]), "dtype": "float64"}), st.just(args[3]))) if shape == (3,) else args[3]
        if fn == "feasible_range":
            args = [data.draw(st.one_of(st.integers(-1, 4), st.sampled_from(["roll", 2**64])))] + args
    # feasible_range returns NaN by design where no value of the axis is feasible.
    check(worker, "kinematics", "kinematics", {"fn": fn, "args": args}, finite_required=fn != "feasible_range")


# Settings whose in-range extremes only cost time: kept where a case stays within seconds.
_COSTLY = {"solver_iterations": 16, "pgs_iterations": 32}


@st.composite
def env_settings(draw):
    """A random subset of the declared settings in range (from the spec), in one case of four
    with one of them out of range; physics_dt and control_dt drawn as a whole multiple of each
    other."""
    from a1posture import spec

    out = {}
    for s in spec.SETTINGS:
        if s.name in ("physics_dt", "control_dt") or not draw(st.booleans()) or not draw(st.booleans()):
            continue
        if s.type == "float":
            v = draw(st.floats(s.min, s.max, exclude_min=s.min_exclusive))
        elif s.type == "int":
            v = draw(st.integers(int(s.min), int(min(s.max, _COSTLY.get(s.name, s.max)))))
        elif s.type == "bool":
            v = draw(st.booleans())
        elif s.type == "choice":
            v = draw(st.sampled_from(s.choices))
        else:  # range
            lo, hi = sorted(draw(st.lists(st.floats(s.min, s.max), min_size=2, max_size=2)))
            v = [lo, hi]
        out[s.name] = v
    if out and draw(st.integers(0, 3)) == 0:  # one case in four: one setting out of its range
        name = draw(st.sampled_from(sorted(out)))
        s = spec.setting(name)
        if s.type in ("float", "int"):
            out[name] = type(s.default)(s.max * 2 + 1)
        elif s.type == "range":
            out[name] = [s.max + 1, s.max + 2]
        else:
            out[name] = "out of range"
    if draw(st.booleans()):
        physics_dt = draw(st.sampled_from([0.02, 0.01, 0.005, 0.0025]))
        out["physics_dt"] = physics_dt
        out["control_dt"] = physics_dt * draw(st.integers(1, 4))
    return out


@settings(FUZZ, max_examples=150)
@given(kwargs=env_settings(), seed=st.integers(0, 2**32))
def test_fuzz_env_settings_never_crash_or_return_nan(worker, kwargs, seed):
    check(worker, "env settings", "settings", {"kwargs": kwargs, "steps": 5, "seed": seed})
