"""Size and cost of env state snapshots (`get_state`/`set_state`, pickle, `copy.deepcopy`).

For each joint model and for the default and the `randomize="robust"` settings, an env is
stepped 100 control steps into an episode, then timed (median of repeats, wall clock):

* `get_state`: the in-memory copy of the whole world and task state;
* `set_state`: restoring it (the settings check, the copy back, the observation rewritten);
* `to_bytes` / `EnvState(bytes)`: the serialised form that pickling uses;
* `pickle.dumps(env)` / `pickle.loads`: the whole env, rebuilt from its arguments;
* `copy.deepcopy(env)`;
* one `step`, for scale.

The machine is shared: compare the rows of one run, not absolute figures across runs.

Run:  .venv/bin/python benchmarks/snapshots.py [--repeats 200] [--json out.json]
"""

from __future__ import annotations

import argparse
import copy
import pickle
import time
from pathlib import Path

import a1posture
import common
import numpy as np
from a1posture import _native

ROWS = [
    ("impulse", {}),
    ("impulse", {"randomize": "robust", "residual": True}),
    ("multibody", {}),
    ("articulated", {}),
]


def median_us(fn, repeats: int) -> float:
    """Median wall time of `fn()` over `repeats` calls, µs."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times))


def measure(joint_model: str, kwargs: dict, repeats: int) -> dict[str, object]:
    env = a1posture.A1PostureEnv(joint_model=joint_model, **kwargs)
    env.reset(seed=0)
    action = np.zeros(12, np.float32)
    for _ in range(100):
        env.step(action)
    state = env.get_state()
    data = state.to_bytes()
    pickled = pickle.dumps(env)
    slow = max(5, repeats // 20)
    return {
        "joint_model": joint_model,
        "settings": ", ".join(f"{k}={v}" for k, v in kwargs.items()) or "defaults",
        "state_bytes": len(data),
        "pickled_env_bytes": len(pickled),
        "get_state_us": median_us(env.get_state, repeats),
        "set_state_us": median_us(lambda: env.set_state(state), repeats),
        "to_bytes_us": median_us(state.to_bytes, repeats),
        "from_bytes_us": median_us(lambda: _native.EnvState(data), repeats),
        "pickle_dumps_us": median_us(lambda: pickle.dumps(env), slow),
        "pickle_loads_us": median_us(lambda: pickle.loads(pickled), slow),
        "deepcopy_us": median_us(lambda: copy.deepcopy(env), slow),
        "step_us": median_us(lambda: env.step(action), repeats),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args()
    rows = [measure(model, kwargs, args.repeats) for model, kwargs in ROWS]
    keys = list(rows[0])
    common.print_table(keys, [[r[k] for k in keys] for r in rows])
    if args.json is not None:
        common.write_json(args.json, {"repeats": args.repeats, "rows": rows})


if __name__ == "__main__":
    main()
