"""Throughput of a1posture next to MuJoCo and PyBullet, with the speed targets (`make bench`).

Rows, all timed in one invocation, round-robin (see peers.py for the method):

* W1 (WORKLOAD.md) on the bare `a1posture.Simulator` batch: set (N, 12) targets,
  step, read the full state dict; N in {1, 8, 64, 256} x threads {1, 2};
* the A1Posture task step: `A1PostureVectorEnv.step` (the native Gymnasium vector
  env, next-step autoreset) at the same N x threads, and one `gym.make("A1Posture-v0")`
  env (wrappers included) stepped and reset by hand. Task rows run `residual=True` with
  zero actions, i.e. the analytic-IK baseline tracking the drawn posture commands,
  episodes of 500 steps reset inside the run (their cost is included);
* the peers on W1 from peers.py: MuJoCo one and two processes at physics dt 0.002 and
  0.005, `mujoco.rollout` (64 envs, nthread 2) at both dts, PyBullet one and two
  processes at dt 0.002.

a1posture runs at its default physics settings (physics dt = control dt = 0.02 s, see
docs/physics.md). Ratios are wall-clock env steps/s against MuJoCo in one process at its
fastest setting within the fidelity tolerances of the rigid reference (elliptic cone,
impratio 100, noslip, dt 0.004), MuJoCo 2 processes at dt 0.002 and 0.005 and PyBullet 2
processes, measured in the same run.

Then three in-process measurements, each in a fresh spawned process:

* scaling: W1 and task at N = 64, 2 threads / 1 thread, from the table's interleaved
  rounds (median of the per-round ratios), plus a load-free estimate from CPU time;
* overhead: time outside the Rust step at N = 64: a batch step's wall time minus the
  core's own wall time of that step (`last_step_seconds`, timed inside the core around
  the envs' physics and task), over the batch step's wall time. It is split into the
  Python wrapper (calling-thread CPU outside the `_native` call) and the binding (wall
  time inside the `_native` call but outside the core step: argument copy, GIL release,
  pool dispatch, the output arrays and the info dict). A load-free fraction divides the
  caller's own work by (that + the step's critical path: the busier of the calling
  thread's share of the core step and the busiest pool helper);
* memory: VmRSS (/proc/self/status) of a process stepping N = 64 (2 threads) after
  10^5 and after 10^6 env steps (1563 and 15625 batch steps), task and W1.

The machine is shared (2 cores, another engineer's training): every wall-clock figure
is a median of interleaved repeats and the load average is printed and stored; compare
ratios from one run, not absolute figures across runs.

Run:  .venv/bin/python benchmarks/throughput.py            (about 15 min)
      .venv/bin/python benchmarks/throughput.py --quick    (smoke test, about 4 min)
      .venv/bin/python benchmarks/throughput.py --only ours task --no-memory
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import common
import numpy as np
import peers

SIZES = (1, 8, 64, 256)
THREADS = (1, 2)
PROBE_N = 64
ENGINES = ("mujoco", "rollout", "pybullet", "ours", "task", "gym")
TARGET_SCALING = 1.8
TARGET_OVERHEAD = 0.05
TARGET_GROWTH = 0.01
#: The robust randomisation preset keeps at least this fraction of the nominal task's env steps/s.
TARGET_ROBUST = 0.9


def _zero_actions(shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    """peers.time_w1 indexes targets[k % PERIOD_STEPS]: PERIOD_STEPS views of one zero action."""
    return np.broadcast_to(np.zeros(shape, dtype), (peers.PERIOD_STEPS, *shape))


class TaskVecEnv:
    """A1PostureVectorEnv: N task envs, IK baseline (residual, zero actions), next-step autoreset."""

    def __init__(self, num_envs: int, num_threads: int, randomize: str = "nominal"):
        from a1posture.vector import A1PostureVectorEnv

        self.env = A1PostureVectorEnv(
            num_envs=num_envs, num_threads=num_threads, residual=True, randomize=randomize
        )
        self.num_envs = num_envs
        self.targets = _zero_actions((num_envs, 12))

    def reset(self) -> None:
        self.env.reset(seed=0)

    def step(self, actions: np.ndarray):
        return self.env.step(actions)

    def close(self) -> None:
        self.env.close()


class GymEnv:
    """One `gym.make("A1Posture-v0", residual=True)` env, reset by hand when an episode ends."""

    def __init__(self):
        import a1posture  # noqa: F401 - registers A1Posture-v0
        import gymnasium as gym

        self.env = gym.make("A1Posture-v0", residual=True)
        self.num_envs = 1
        self.targets = _zero_actions((12,), np.float32)

    def reset(self) -> None:
        self.env.reset(seed=0)

    def step(self, action: np.ndarray):
        out = self.env.step(action)
        if out[2] or out[3]:
            self.env.reset()
        return out

    def close(self) -> None:
        self.env.close()


FACTORIES = {**peers.ENVS, "task": TaskVecEnv, "gym": GymEnv}
WORKLOAD = {"mujoco": "W1", "rollout": "W1", "pybullet": "W1", "ours": "W1", "task": "task", "gym": "task"}
BASELINES = (
    ("mj1_e004", "MJ 1p ell .004"),
    ("mj2_002", "MJ 2p .002"),
    ("mj2_005", "MJ 2p .005"),
    ("pb2", "PB 2p"),
)


def unavailable(engine: str) -> str | None:
    """Why an engine cannot run here, or None."""
    if engine in ("task", "gym"):
        try:
            import a1posture.vector  # noqa: F401
            import gymnasium  # noqa: F401
        except ImportError as exc:
            return f"{type(exc).__name__}: {exc}"
        return None
    return peers.unavailable(engine)


def cases(args: argparse.Namespace) -> list[peers.Case]:
    peer_args = argparse.Namespace(
        rollout_envs=64, nthread=2, ours_physics_dt=None, only=("mujoco", "rollout", "pybullet")
    )
    out = peers.cases(peer_args)
    for n in SIZES:
        for t in THREADS:
            out.append(
                peers.Case(
                    f"w1_{n}x{t}",
                    "ours",
                    f"Simulator, {n} env{'s' if n > 1 else ''}",
                    {"num_envs": n, "num_threads": t, "physics_dt": None},
                    threads=t,
                )
            )
    for n in SIZES:
        for t in THREADS:
            out.append(
                peers.Case(
                    f"task_{n}x{t}",
                    "task",
                    f"A1PostureVectorEnv, {n} env{'s' if n > 1 else ''}",
                    {"num_envs": n, "num_threads": t},
                    threads=t,
                )
            )
    for n, t in ((1, 1), (64, 2)):
        out.append(
            peers.Case(
                f"task_robust_{n}x{t}",
                "task",
                f"A1PostureVectorEnv, {n} env{'s' if n > 1 else ''}, randomize='robust'",
                {"num_envs": n, "num_threads": t, "randomize": "robust"},
                threads=t,
            )
        )
    out.append(peers.Case("gym_1", "gym", "gym.make, 1 env", {}))
    return [c for c in out if c.engine in args.only]


# ---------------------------------------------------------------- in-process probes


def _thread_ids() -> list[str]:
    return os.listdir("/proc/self/task")


def _schedstat() -> dict[int, tuple[int, int]]:
    """Per thread of this process: (ns on a CPU, ns runnable but waiting for one)."""
    out = {}
    for tid in _thread_ids():
        try:
            with open(f"/proc/self/task/{tid}/schedstat") as f:
                run, wait = f.read().split()[:2]
            out[int(tid)] = (int(run), int(wait))
        except (OSError, ValueError):
            pass
    return out


class _Timed:
    """Proxy of a native object that adds up wall and calling-thread CPU time of some methods."""

    def __init__(self, inner, names: tuple[str, ...]):
        self._inner = inner
        self.cpu = dict.fromkeys(names, 0)
        self.wall = dict.fromkeys(names, 0)
        self.calls = dict.fromkeys(names, 0)
        self.core = dict.fromkeys(names, 0)  # ns inside the core's step (`last_step_seconds`)
        for name in names:
            setattr(self, name, self._timed(name, getattr(inner, name)))

    def _timed(self, name: str, fn):
        cpu, wall, calls, core, inner = self.cpu, self.wall, self.calls, self.core, self._inner

        def call(*args, **kwargs):
            c, w = time.thread_time_ns(), time.perf_counter_ns()
            try:
                return fn(*args, **kwargs)
            finally:
                cpu[name] += time.thread_time_ns() - c
                wall[name] += time.perf_counter_ns() - w
                calls[name] += 1
                if name == "step":
                    core[name] += round(inner.last_step_seconds * 1e9)

        return call

    def reset_counts(self) -> None:
        for d in (self.cpu, self.wall, self.calls, self.core):
            for k in d:
                d[k] = 0

    def __getattr__(self, name):
        return getattr(self._inner, name)


def _proxy_cost_ns(repeats: int = 20000) -> float:
    """Calling-thread CPU the _Timed proxy itself adds per call (subtracted from 'Python')."""

    class Dummy:
        def f(self):
            return None

    proxy = _Timed(Dummy(), ("f",))
    plain = Dummy()
    best = math.inf
    for _ in range(5):
        c = time.thread_time_ns()
        for _ in range(repeats):
            proxy.f()
        with_proxy = time.thread_time_ns() - c
        c = time.thread_time_ns()
        for _ in range(repeats):
            plain.f()
        best = min(best, (with_proxy - (time.thread_time_ns() - c)) / repeats)
    return max(best, 0.0)


def _make_probe(kind: str, threads: int):
    """(step function, proxy, native method names) for the overhead probe at N = PROBE_N."""
    if kind == "task":
        from a1posture.vector import A1PostureVectorEnv

        env = A1PostureVectorEnv(num_envs=PROBE_N, num_threads=threads, residual=True)
        env.reset(seed=0)
        proxy = _Timed(env._native, ("step", "reset"))
        env._native = proxy
        actions = np.zeros((PROBE_N, 12))
        return (lambda: env.step(actions)), proxy
    import a1posture

    sim = a1posture.Simulator(num_envs=PROBE_N, num_threads=threads, control_dt=common.CONTROL_DT)
    sim.reset(base_height=common.BASE_HEIGHT, joint_pos=common.STAND)
    proxy = _Timed(sim._sim, ("step", "state"))
    sim._sim = proxy
    targets = peers.batched_targets(PROBE_N)
    k = [0]

    def step():
        k[0] += 1
        return sim.step(targets[k[0] % peers.PERIOD_STEPS])

    return step, proxy


def probe_overhead(steps: int, rounds: int) -> dict:
    """Time outside the Rust step at N = PROBE_N, task and W1, 1 and 2 threads, interleaved."""
    import threading

    main_tid = threading.get_native_id()
    configs = [(kind, t) for kind in ("task", "w1") for t in THREADS]
    probes = {cfg: _make_probe(*cfg) for cfg in configs}
    proxy_ns = _proxy_cost_ns()
    samples: dict[tuple[str, int], list[dict]] = {cfg: [] for cfg in configs}
    for _ in range(rounds):
        for cfg in configs:
            step, proxy = probes[cfg]
            t = cfg[1]
            for _ in range(20):  # warm up this env's pool and caches
                step()
            proxy.reset_counts()
            sched0, proc0 = _schedstat(), time.process_time_ns()
            cpu0, wall0 = time.thread_time_ns(), time.perf_counter_ns()
            for _ in range(steps):
                step()
            wall = time.perf_counter_ns() - wall0
            main = time.thread_time_ns() - cpu0
            proc = time.process_time_ns() - proc0
            sched1 = _schedstat()
            wait = sum(sched1[i][1] - sched0[i][1] for i in sched1 if i in sched0)
            # This config's pool helpers (t - 1 of them): the busiest threads other than the
            # caller (the other configs' pools sleep). Idle rayon workers spin before they
            # sleep and that counts as busy, so this bounds the critical path from above.
            others = sorted(
                (sched1[i][0] - sched0[i][0] for i in sched1 if i in sched0 and i != main_tid),
                reverse=True,
            )[: t - 1]
            native_cpu = sum(proxy.cpu.values())
            core = sum(proxy.core.values())
            python = max(main - native_cpu - sum(proxy.calls.values()) * proxy_ns, 0.0)
            # The calling thread steps envs itself (alone with one thread, beside t - 1 pool
            # helpers with more), so its CPU is partly the core's. Its own work outside the
            # core is the Python wrapper plus the binding's wall time outside the core step.
            binding = sum(proxy.wall[k] - proxy.core[k] for k in proxy.wall)
            outside_cpu = python + binding
            caller_core = max(main - outside_cpu, 0.0)
            critical = max([caller_core, *others[: t - 1]])
            per = 1e-3 / steps  # ns totals -> microseconds per batch step
            samples[cfg].append(
                {
                    "wall_us": wall * per,
                    "core_us": core * per,
                    "outside_us": (wall - core) * per,
                    "outside_cpu_us": outside_cpu * per,
                    "python_us": python * per,
                    "binding_us": {
                        k: (v - proxy.core[k]) * per for k, v in proxy.wall.items()
                    },
                    "process_cpu_us": proc * per,
                    "pool_cpu_us": (proc - main) * per,
                    "busiest_pool_thread_us": others[0] * per if others else 0.0,  # the helper, t = 2
                    "critical_path_us": critical * per,
                    "runqueue_wait_us": wait * per,
                }
            )
    result = {"num_envs": PROBE_N, "steps_per_sample": steps, "rounds": rounds, "proxy_ns": proxy_ns}
    for (kind, t), rows in samples.items():
        med = {
            key: float(np.median([r[key] for r in rows]))
            for key in (
                "wall_us",
                "core_us",
                "outside_us",
                "outside_cpu_us",
                "python_us",
                "process_cpu_us",
                "pool_cpu_us",
                "busiest_pool_thread_us",
                "critical_path_us",
                "runqueue_wait_us",
            )
        }
        med["binding_us"] = {
            k: float(np.median([r["binding_us"][k] for r in rows])) for k in rows[0]["binding_us"]
        }
        med["fraction"] = float(np.median([r["outside_us"] / r["wall_us"] for r in rows]))
        # Load-free batch step: the caller's own work, then the step's critical path (the
        # core on the caller with one thread, the busiest pool thread with more).
        med["load_free_wall_us"] = float(
            np.median([r["outside_cpu_us"] + r["critical_path_us"] for r in rows])
        )
        med["fraction_load_free"] = float(
            np.median(
                [r["outside_cpu_us"] / (r["outside_cpu_us"] + r["critical_path_us"]) for r in rows]
            )
        )
        med["samples"] = rows
        result[f"{kind}_{PROBE_N}x{t}"] = med
    return result


def probe_memory(kind: str, first: int, last: int, threads: int = 2) -> dict:
    """VmRSS after `first` and after `last` env steps at N = PROBE_N (batch steps rounded up)."""
    if kind == "task":
        env = TaskVecEnv(PROBE_N, threads)
    else:
        env = peers.OursEnv(PROBE_N, threads, None)
    env.reset()
    checkpoints = sorted({math.ceil(s / PROBE_N) for s in (first, last)} | {
        math.ceil(s / PROBE_N) for s in np.linspace(first, last, 10)
    })
    trace = []
    k, start = 0, time.perf_counter()
    for stop in checkpoints:
        while k < stop:
            env.step(env.targets[k % peers.PERIOD_STEPS])
            k += 1
        trace.append((k * PROBE_N, common.rss_kib()))
    rss = dict(trace)
    a, b = rss[math.ceil(first / PROBE_N) * PROBE_N], rss[math.ceil(last / PROBE_N) * PROBE_N]
    # Freed but retained by the C allocator (glibc arenas) vs still in use: hand free pages back.
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
        trimmed = common.rss_kib()
    except (OSError, AttributeError):
        trimmed = None
    return {
        "kind": kind,
        "num_envs": PROBE_N,
        "threads": threads,
        "first_env_steps": math.ceil(first / PROBE_N) * PROBE_N,
        "last_env_steps": math.ceil(last / PROBE_N) * PROBE_N,
        "rss_first_kib": a,
        "rss_last_kib": b,
        "growth": (b - a) / a,
        "rss_after_malloc_trim_kib": trimmed,
        "malloc_arena_max": os.environ.get("MALLOC_ARENA_MAX"),
        "trace": trace,
        "seconds": time.perf_counter() - start,
    }


def in_child(fn, *args):
    """Run fn(*args) in a fresh spawned interpreter (no state shared with other probes)."""
    with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


# ---------------------------------------------------------------- report


def report(measured: dict[str, peers.Case]) -> None:
    headers = ["workload", "engine", "setup", "procs x thr", "env steps/s", "per CPU-s", "WORKLOAD.md"]
    headers += [f"/ {name}" for _, name in BASELINES]
    rows = []
    for case in measured.values():
        rate = case.result["median"]
        case.result["ratios"] = {
            key: rate / measured[key].result["median"] for key, _ in BASELINES if key in measured
        }
        rows.append(
            [
                WORKLOAD[case.engine],
                {"ours": "a1posture", "task": "a1posture", "gym": "a1posture"}.get(
                    case.engine, case.engine
                ),
                case.setup,
                f"{case.processes} x {case.threads}",
                peers.kilo(rate),
                peers.kilo(case.result["per_cpu_second"]),
                peers.kilo(case.workload_md),
            ]
            + [
                f"{case.result['ratios'][key]:.2f}" if key in case.result["ratios"] else None
                for key, _ in BASELINES
            ]
        )
    print()
    common.print_table(headers, rows)


def paired_ratio(measured: dict[str, peers.Case], num: str, den: str) -> dict | None:
    """num / den per interleaved round (adjacent in time) and of the medians."""
    if num not in measured or den not in measured:
        return None
    a = np.array(measured[num].result["samples"])
    b = np.array(measured[den].result["samples"])
    per_round = a / b
    return {
        "of_medians": measured[num].result["median"] / measured[den].result["median"],
        "median_per_round": float(np.median(per_round)),
        "per_round": per_round.tolist(),
    }


def load_free_scaling(overhead: dict, kind: str) -> tuple[float, float] | None:
    """Speed-up 1 -> 2 threads if every thread had a core of its own, two estimates from CPU
    time: (critical path, balanced). The first takes the 2-thread step as the caller's own
    work plus the busier of its share of the core step and the helper's (pessimistic under
    load: when one thread is preempted the other takes its envs); the second as the
    caller's own work plus half the core CPU."""
    one, two = overhead.get(f"{kind}_{PROBE_N}x1"), overhead.get(f"{kind}_{PROBE_N}x2")
    if not one or not two:
        return None
    single = one["process_cpu_us"]
    core_cpu = two["process_cpu_us"] - two["outside_cpu_us"]
    return (
        single / two["load_free_wall_us"],
        single / (two["outside_cpu_us"] + core_cpu / 2),
    )


def verdict(ok: bool | None) -> str:
    return "—" if ok is None else ("met" if ok else "NOT met")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="duration of one timed run (s)")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved runs per row (median)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="0.5 s x 3 runs, short probes, memory at 10^4 / 10^5 steps (smoke test)",
    )
    parser.add_argument(
        "--only", nargs="+", choices=ENGINES, default=ENGINES, help="engines to measure"
    )
    parser.add_argument("--no-table", action="store_true", help="skip the throughput rows")
    parser.add_argument("--no-overhead", action="store_true", help="skip the overhead probe")
    parser.add_argument("--no-memory", action="store_true", help="skip the memory probe")
    parser.add_argument(
        "--memory-steps",
        type=float,
        nargs=2,
        default=(1e5, 1e6),
        metavar=("FIRST", "LAST"),
        help="env steps at which VmRSS is read (default 1e5 1e6)",
    )
    parser.add_argument(
        "--json", type=Path, default=common.RESULTS_DIR / "throughput.json", help="results file"
    )
    args = parser.parse_args()
    probe_steps, probe_rounds = 300, 5
    if args.quick:
        args.seconds, args.repeats = 0.5, 3
        probe_steps, probe_rounds = 100, 3
        if args.memory_steps == (1e5, 1e6):
            args.memory_steps = (1e4, 1e5)
    mem_first, mem_last = (int(s) for s in args.memory_steps)

    load_before = os.getloadavg()
    print(
        f"a1posture throughput, {args.repeats} x {args.seconds:g} s per row, interleaved; "
        f"load {load_before[0]:.2f} / {load_before[1]:.2f} / {load_before[2]:.2f} "
        f"on {os.cpu_count()} CPUs (shared machine: wall-clock figures are noisy, "
        "compare ratios within this run)"
    )
    skipped: dict[str, str] = {}
    runnable = []
    for case in [] if args.no_table else cases(args):
        if case.engine not in skipped and (reason := unavailable(case.engine)):
            print(f"skipping {case.engine}: {reason}")
            skipped[case.engine] = reason
        if case.engine not in skipped:
            runnable.append(case)
    round_loads = peers.measure(runnable, args.seconds, args.repeats, FACTORIES) if runnable else []
    measured = {case.key: case for case in runnable}
    if measured:
        report(measured)

    ours_ok = "ours" in args.only and "ours" not in skipped
    task_ok = "task" in args.only and "task" not in skipped
    overhead: dict = {}
    if not args.no_overhead and ours_ok and task_ok:
        print(f"\noverhead probe: N = {PROBE_N}, {probe_rounds} x {probe_steps} batch steps per row")
        overhead = in_child(probe_overhead, probe_steps, probe_rounds)
        headers = [
            "batch",
            "threads",
            "wall/step",
            "in the core",
            "outside Rust",
            "of which Python",
            "of which binding",
            "helper CPU/step",
            "busiest helper",
            "load-free step",
            "runq wait/step",
            "fraction",
            "load-free fraction",
        ]
        rows = []
        for kind in ("task", "w1"):
            for t in THREADS:
                o = overhead[f"{kind}_{PROBE_N}x{t}"]
                binding = " + ".join(f"{k} {v:.0f}" for k, v in o["binding_us"].items())
                rows.append(
                    [
                        "A1PostureVectorEnv.step" if kind == "task" else "Simulator step+state",
                        t,
                        f"{o['wall_us']:.0f} us",
                        f"{o['core_us']:.0f} us",
                        f"{o['outside_us']:.0f} us",
                        f"{o['python_us']:.0f} us",
                        f"{binding} us",
                        f"{o['pool_cpu_us']:.0f} us",
                        f"{o['busiest_pool_thread_us']:.0f} us",
                        f"{o['load_free_wall_us']:.0f} us",
                        f"{o['runqueue_wait_us']:.0f} us",
                        f"{100 * o['fraction']:.1f} %",
                        f"{100 * o['fraction_load_free']:.1f} %",
                    ]
                )
        common.print_table(headers, rows)

    memory: list[dict] = []
    if not args.no_memory:
        for kind, ok in (("task", task_ok), ("w1", ours_ok)):
            if not ok:
                continue
            print(f"\nmemory probe ({kind}, N = {PROBE_N}, 2 threads): {mem_last:,} env steps ...")
            m = in_child(probe_memory, kind, mem_first, mem_last)
            memory.append(m)
            print(
                f"  VmRSS {m['rss_first_kib'] / 1024:.1f} MiB after {m['first_env_steps']:,} env steps, "
                f"{m['rss_last_kib'] / 1024:.1f} MiB after {m['last_env_steps']:,}: "
                f"growth {100 * m['growth']:+.2f} % ({m['seconds']:.0f} s)"
            )
            if m["rss_after_malloc_trim_kib"]:
                print(
                    f"  after malloc_trim(0): {m['rss_after_malloc_trim_kib'] / 1024:.1f} MiB "
                    "(the difference is freed memory the C allocator had kept)"
                )

    # ---- targets
    targets: dict[str, dict] = {}
    for key in ("mj2_002", "mj2_005", "pb2"):
        r = paired_ratio(measured, "w1_64x2", key)
        if r:
            r["per_cpu_second"] = (
                measured["w1_64x2"].result["per_cpu_second"] / measured[key].result["per_cpu_second"]
            )
            r["target"] = 1.0
            r["met"] = r["of_medians"] >= 1.0
            targets[f"w1_64x2_vs_{key}"] = r
    # One env on one thread against MuJoCo at its fastest setting within the fidelity
    # tolerances of the rigid reference (elliptic cone, impratio 100, noslip, dt 0.004).
    r = paired_ratio(measured, "w1_1x1", "mj1_e004")
    if r:
        r["target"] = 1.0
        r["met"] = r["of_medians"] >= 1.0
        targets["w1_1x1_vs_mj1_e004"] = r
    for kind in ("w1", "task"):
        r = paired_ratio(measured, f"{kind}_64x2", f"{kind}_64x1")
        if r:
            r["load_free_estimate"] = load_free_scaling(overhead, kind)
            r["target"] = TARGET_SCALING
            r["met"] = r["median_per_round"] >= TARGET_SCALING
            targets[f"scaling_{kind}_64"] = r
    for n, t in ((1, 1), (64, 2)):
        r = paired_ratio(measured, f"task_robust_{n}x{t}", f"task_{n}x{t}")
        if r:
            r["target"] = TARGET_ROBUST
            r["met"] = r["median_per_round"] >= TARGET_ROBUST
            targets[f"robust_{n}x{t}"] = r
    for key in (f"task_{PROBE_N}x2", f"task_{PROBE_N}x1", f"w1_{PROBE_N}x2", f"w1_{PROBE_N}x1"):
        if key in overhead:
            o = overhead[key]
            targets[f"overhead_{key}"] = {
                "fraction": o["fraction"],
                "fraction_load_free": o["fraction_load_free"],
                "target": TARGET_OVERHEAD,
                "met": max(o["fraction"], o["fraction_load_free"]) <= TARGET_OVERHEAD,
            }
    for m in memory:
        targets[f"memory_{m['kind']}"] = {
            "growth": m["growth"],
            "target": TARGET_GROWTH,
            "met": m["growth"] < TARGET_GROWTH,  # a shrink is not growth
            "steps": [m["first_env_steps"], m["last_env_steps"]],
        }

    default_steps = [math.ceil(s / PROBE_N) * PROBE_N for s in (1e5, 1e6)]
    load_after = os.getloadavg()
    print(f"\ntargets (load average before {load_before[0]:.2f}, after {load_after[0]:.2f}):")
    for key, t in targets.items():
        if key == "w1_1x1_vs_mj1_e004":
            print(
                f"  W1 1 env x 1 thread / MuJoCo elliptic, noslip, dt 0.004 (equal fidelity): "
                f"{t['of_medians']:.2f} (per round median {t['median_per_round']:.2f}) >= 1: "
                f"{verdict(t['met'])}"
            )
        elif key.startswith("w1_64x2_vs_"):
            print(
                f"  W1 64 envs x 2 threads / {key[11:]}: {t['of_medians']:.2f} "
                f"(per round median {t['median_per_round']:.2f}; per CPU-second "
                f"{t['per_cpu_second']:.2f}) >= 1: {verdict(t['met'])}"
            )
        elif key.startswith("scaling_"):
            est = t["load_free_estimate"]
            est_text = f", load-free estimate {est[0]:.2f}-{est[1]:.2f}" if est else ""
            print(
                f"  scaling {key[8:]}: 2 thr / 1 thr = {t['median_per_round']:.2f} per round "
                f"({t['of_medians']:.2f} of medians{est_text}) >= {TARGET_SCALING}: {verdict(t['met'])}"
            )
        elif key.startswith("robust_"):
            print(
                f"  task {key[7:]}: robust preset / nominal = {t['median_per_round']:.3f} per round "
                f"({t['of_medians']:.3f} of medians) >= {TARGET_ROBUST}: {verdict(t['met'])}"
            )
        elif key.startswith("overhead_"):
            print(
                f"  outside the Rust step, {key[9:]}: {100 * t['fraction']:.1f} % of wall "
                f"({100 * t['fraction_load_free']:.1f} % load-free) <= 5 %: {verdict(t['met'])}"
            )
        else:
            quick = "" if t["steps"] == default_steps else " (not the target's 10^5 / 10^6)"
            print(
                f"  memory {key[7:]}: growth {100 * t['growth']:+.2f} % "
                f"between {t['steps'][0]:,} and {t['steps'][1]:,} env steps{quick} < 1 %: {verdict(t['met'])}"
            )

    common.write_json(
        args.json,
        {
            "workload": "W1 and A1Posture task",
            "seconds": args.seconds,
            "repeats": args.repeats,
            "quick": args.quick,
            "load_average_before": load_before,
            "load_average_after": load_after,
            "load_average_per_round": round_loads,
            "results": peers.results_json(measured, WORKLOAD),
            "overhead": overhead,
            "memory": memory,
            "targets": targets,
            "skipped": skipped,
        },
    )


if __name__ == "__main__":
    main()
