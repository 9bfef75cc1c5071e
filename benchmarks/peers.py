"""W1 stand-and-squat throughput: a1posture against MuJoCo and PyBullet, side by side.

One env step (WORKLOAD.md, W1): set 12 targets (standing pose + 0.1 sin(2 pi
0.5 t) on the thighs), advance 0.02 s of physics, read the full observation
(base position, quaternion, linear / angular velocity, joint positions and
velocities, foot contacts). Reported: env steps per second, median of
`--repeats` runs of `--seconds` each, every run starting from the W1 start.

Measured in the same invocation:

* MuJoCo, one process, physics dt 0.002 and 0.005 (`mj_step` with nstep);
* MuJoCo, one process, at the settings that reach our fidelity against the rigid
  reference (docs/physics.md): elliptic cone, impratio 100, 20 noslip iterations at
  dt 0.004 (the fastest within every tolerance) and 0.005, and without noslip at
  dt 0.005 (both dt 0.005 rows miss only the drift tolerance), all with the reference's
  stiff solref 0.005 (MuJoCo raises it to 2 dt);
* MuJoCo, two processes, each with its own model, run concurrently;
* `mujoco.rollout` (persistent thread pool), 64 envs, nthread 2, one
  `rollout` call of 10 (or 4) physics steps per env step, states fed back;
* PyBullet, DIRECT, POSITION_CONTROL, dt 0.002, one and two processes;
* a1posture (when importable): `Simulator(num_envs, num_threads)` at
  N = 1 / 1 thread, N = 64 / 1 thread, N = 64 / 2 threads, at the
  simulator's default physics dt unless `--ours-physics-dt` is given.

Every row runs in its own spawned worker processes (one, or two for the
two-process rows), all started up front; each worker builds its env once.
The repeats go round-robin (repeat 1 of every row, then repeat 2, ...), so a
busy spell on the shared machine hits all rows alike rather than a few. In a
run, a row's workers start together behind a barrier; its throughput is all
env steps of all its workers over the wall time from the first start to the
last stop, and the JSON records how much the workers' runs overlapped (1.0 =
fully concurrent). "per CPU-s" divides the same env steps by the CPU time
the workers got (all their threads): it shows efficiency and is much less
sensitive to other load than the wall-clock figure, but cannot show how well
two processes or threads scale. Ratios (wall clock) are against the MuJoCo rows at dt 0.002 and 0.005,
one and two processes, and against the three equal-fidelity MuJoCo rows. The load average before and after is printed and
stored; compare ratios from one run, not absolute figures across runs.

Run:  .venv/bin/python benchmarks/peers.py                 (about 3 s x 3 per row)
      .venv/bin/python benchmarks/peers.py --quick --only mujoco ours
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import common
import numpy as np

WARMUP_STEPS = 10
PERIOD_STEPS = round(1.0 / (common.SQUAT_FREQUENCY * common.CONTROL_DT))  # targets repeat every 2 s
W1_TARGETS = common.w1_targets(common.CONTROL_DT * np.arange(PERIOD_STEPS))


def batched_targets(num_envs: int) -> np.ndarray:
    """W1 targets for one squat period, the same for every env: (PERIOD_STEPS, num_envs, 12)."""
    return np.ascontiguousarray(
        np.broadcast_to(W1_TARGETS[:, None, :], (PERIOD_STEPS, num_envs, 12))
    )


class MujocoEnv:
    """One MuJoCo model stepped with mj_step."""

    def __init__(self, physics_dt: float, **contact):
        """`contact`: build_mujoco_model's contact options (default: WORKLOAD.md's)."""
        import mujoco

        self.mujoco = mujoco
        self.model = common.build_mujoco_model(physics_dt, **contact)
        self.data = mujoco.MjData(self.model)
        self.substeps = round(common.CONTROL_DT / physics_dt)
        self.num_envs = 1
        self.targets = W1_TARGETS

    def reset(self) -> None:
        common.mujoco_reset(self.model, self.data)

    def step(self, targets: np.ndarray) -> dict[str, np.ndarray]:
        self.data.ctrl[:] = targets
        self.mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        return common.mujoco_observation(self.data)

    def close(self) -> None:
        pass


class RolloutEnv:
    """num_envs MuJoCo envs advanced by mujoco.rollout on a persistent thread pool."""

    def __init__(self, physics_dt: float, num_envs: int, nthread: int):
        import mujoco
        from mujoco import rollout

        self.mujoco = mujoco
        self.model = common.build_mujoco_model(physics_dt)
        self.models = [self.model] * num_envs
        self.datas = [mujoco.MjData(self.model) for _ in range(nthread)]
        self.runner = rollout.Rollout(nthread=nthread)
        self.substeps = round(common.CONTROL_DT / physics_dt)
        self.num_envs = num_envs
        self.targets = batched_targets(num_envs)

        self.state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        nstate = mujoco.mj_stateSize(self.model, self.state_spec)
        self.state = np.empty((num_envs, nstate))
        self.control = np.empty((num_envs, self.substeps, self.model.nu))
        self.trajectory = np.empty((num_envs, self.substeps, nstate))
        self.sensordata = np.empty((num_envs, self.substeps, self.model.nsensordata))
        nq, nv = self.model.nq, self.model.nv
        self.qpos = slice(1, 1 + nq)  # FULLPHYSICS layout: time, qpos, qvel, act, ...
        self.qvel = slice(1 + nq, 1 + nq + nv)

    def reset(self) -> None:
        data = self.mujoco.MjData(self.model)
        common.mujoco_reset(self.model, data)
        self.mujoco.mj_getState(self.model, data, self.state[0], self.state_spec)
        self.state[1:] = self.state[0]

    def step(self, targets: np.ndarray) -> dict[str, np.ndarray]:
        self.control[:] = targets[:, None, :]
        self.runner.rollout(
            self.models,
            self.datas,
            self.state,
            self.control,
            control_spec=self.mujoco.mjtState.mjSTATE_CTRL.value,
            skip_checks=True,
            nstep=self.substeps,
            state=self.trajectory,
            sensordata=self.sensordata,
        )
        self.state[:] = self.trajectory[:, -1]
        qpos, qvel = self.state[:, self.qpos], self.state[:, self.qvel]
        return {
            "base_pos": qpos[:, 0:3].copy(),
            "base_quat": qpos[:, 3:7].copy(),
            "base_lin_vel": qvel[:, 0:3].copy(),
            "base_ang_vel": qvel[:, 3:6].copy(),
            "joint_pos": qpos[:, 7:19].copy(),
            "joint_vel": qvel[:, 6:18].copy(),
            "foot_contact": self.sensordata[:, -1, 0:4] > 0.0,
        }

    def close(self) -> None:
        self.runner.close()


class PyBulletEnv(common.PyBulletA1):
    """common.PyBulletA1 with the benchmark's env interface."""

    num_envs = 1
    targets = W1_TARGETS


class OursEnv:
    """a1posture.Simulator with num_envs envs on num_threads threads."""

    def __init__(self, num_envs: int, num_threads: int, physics_dt: float | None, **settings):
        """`settings`: further Simulator keyword arguments (default: the simulator's own)."""
        import a1posture

        self.sim = a1posture.Simulator(
            num_envs=num_envs,
            num_threads=num_threads,
            physics_dt=physics_dt,  # None: the simulator's default
            control_dt=common.CONTROL_DT,
            kp=common.KP,
            kd=common.KD,
            friction=common.FRICTION,
            **settings,
        )
        self.num_envs = num_envs
        self.targets = batched_targets(num_envs)

    def reset(self) -> None:
        self.sim.reset(base_height=common.BASE_HEIGHT, joint_pos=common.STAND)

    def step(self, targets: np.ndarray) -> dict[str, np.ndarray]:
        self.sim.step(targets)
        return self.sim.state()

    def close(self) -> None:
        pass


ENVS = {"mujoco": MujocoEnv, "rollout": RolloutEnv, "pybullet": PyBulletEnv, "ours": OursEnv}


def time_w1(env, seconds: float) -> tuple[int, float, float, float]:
    """Reset, warm up, then step W1 for `seconds`.

    Returns (env steps, wall start, wall stop, CPU seconds of this process, all threads).
    """
    env.reset()
    for k in range(WARMUP_STEPS):
        env.step(env.targets[k % PERIOD_STEPS])
    k = WARMUP_STEPS
    cpu = time.process_time()
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        env.step(env.targets[k % PERIOD_STEPS])
        k += 1
        now = time.perf_counter()
        if now >= deadline:
            return (k - WARMUP_STEPS) * env.num_envs, start, now, time.process_time() - cpu


def _worker(engine, kwargs: dict, seconds: float, barrier, go, results) -> None:
    """Build one env, then run time_w1 each time the parent says go (None = stop).

    `engine` is a key of ENVS or an env class (picklable: defined at module level).
    """
    try:
        env = (ENVS[engine] if isinstance(engine, str) else engine)(**kwargs)
        results.put(("ready", None))
        while go.get():
            barrier.wait(timeout=600)
            results.put(("done", time_w1(env, seconds)))
        env.close()
    except Exception:  # noqa: BLE001 - whatever fails must reach the parent, not hang it
        barrier.abort()
        results.put(("error", traceback.format_exc()))


class Workers:
    """`processes` spawned workers running the same env; one call of run_once = one synchronised run."""

    def __init__(self, engine, kwargs: dict, processes: int, seconds: float):
        ctx = mp.get_context(
            "spawn"
        )  # clean interpreters: no inherited engine state or thread pools
        self.timeout = 120 + 10 * seconds
        self.results = ctx.Queue()
        self.go = [ctx.Queue() for _ in range(processes)]
        barrier = ctx.Barrier(processes)
        self.procs = [
            ctx.Process(
                target=_worker,
                args=(engine, kwargs, seconds, barrier, go, self.results),
                daemon=True,
            )
            for go in self.go
        ]
        self.overlaps: list[float] = []
        self.cpu_rates: list[float] = []
        for proc in self.procs:
            proc.start()
        self._collect()

    def _collect(self) -> list:
        replies = [self.results.get(timeout=self.timeout) for _ in self.procs]
        errors = [payload for kind, payload in replies if kind == "error"]
        if errors:
            self.close()
            raise RuntimeError(errors[0])
        return [payload for _, payload in replies]

    def run_once(self) -> float:
        """Aggregate env steps/s of all workers over the span from first start to last stop."""
        for go in self.go:
            go.put(True)
        runs = self._collect()
        first_start, last_stop = min(r[1] for r in runs), max(r[2] for r in runs)
        steps = sum(r[0] for r in runs)
        self.overlaps.append(
            (min(r[2] for r in runs) - max(r[1] for r in runs)) / (last_stop - first_start)
        )
        self.cpu_rates.append(steps / sum(r[3] for r in runs))
        return steps / (last_stop - first_start)

    def close(self) -> None:
        for go in self.go:
            go.put(None)
        for proc in self.procs:
            proc.join(timeout=30)


@dataclass
class Case:
    key: str
    engine: str
    setup: str
    kwargs: dict
    processes: int = 1
    threads: int = 1
    workload_md: float | None = None  # the peer figure quoted in WORKLOAD.md
    result: dict = field(default_factory=dict)


def equal_fidelity(physics_dt: float, noslip: bool = True) -> dict:
    """MuJoCo kwargs for the rigid reference's contact model at a coarser dt."""
    rigid = common.MUJOCO_CONTACT["rigid"]
    return {
        "physics_dt": physics_dt,
        "cone": rigid["cone"],
        "impratio": rigid["impratio"],
        "noslip_iterations": rigid["noslip_iterations"] if noslip else 0,
        "solref": rigid["solref"],
    }


def cases(args: argparse.Namespace) -> list[Case]:
    n, nthread, ours_dt = args.rollout_envs, args.nthread, args.ours_physics_dt
    ours = f"dt {ours_dt:g}" if ours_dt else "default dt"
    extra = [
        Case(
            f"ours_1x1_{i}",
            "ours",
            f"{ours}, {json.dumps(settings, separators=(',', ':'))}, 1 env",
            {"num_envs": 1, "num_threads": 1, "physics_dt": ours_dt, **settings},
        )
        for i, settings in enumerate(getattr(args, "ours_also", []))
    ] + [
        Case(
            f"ours_64x2_{i}",
            "ours",
            f"{ours}, {json.dumps(settings, separators=(',', ':'))}, 64 envs",
            {"num_envs": 64, "num_threads": 2, "physics_dt": ours_dt, **settings},
            threads=2,
        )
        for i, settings in enumerate(getattr(args, "ours_also", []))
    ]
    all_cases = [
        Case("mj1_002", "mujoco", "dt 0.002", {"physics_dt": 0.002}, workload_md=7.5e3),
        Case("mj1_005", "mujoco", "dt 0.005", {"physics_dt": 0.005}, workload_md=16.5e3),
        Case("mj1_e004", "mujoco", "elliptic, noslip, dt 0.004", equal_fidelity(0.004)),
        Case("mj1_e005", "mujoco", "elliptic, noslip, dt 0.005", equal_fidelity(0.005)),
        Case(
            "mj1_e005n", "mujoco", "elliptic, no noslip, dt 0.005", equal_fidelity(0.005, False)
        ),
        Case(
            "mj2_002", "mujoco", "dt 0.002", {"physics_dt": 0.002}, processes=2, workload_md=13.5e3
        ),
        Case("mj2_005", "mujoco", "dt 0.005", {"physics_dt": 0.005}, processes=2, workload_md=34e3),
        Case(
            "rollout_002",
            "rollout",
            f"dt 0.002, {n} envs",
            {"physics_dt": 0.002, "num_envs": n, "nthread": nthread},
            threads=nthread,
            workload_md=13.5e3,
        ),
        Case(
            "rollout_005",
            "rollout",
            f"dt 0.005, {n} envs",
            {"physics_dt": 0.005, "num_envs": n, "nthread": nthread},
            threads=nthread,
        ),
        Case("pb1", "pybullet", "dt 0.002", {"physics_dt": 0.002}, workload_md=0.86e3),
        Case("pb2", "pybullet", "dt 0.002", {"physics_dt": 0.002}, processes=2, workload_md=1.65e3),
        Case(
            "ours_1x1",
            "ours",
            f"{ours}, 1 env",
            {"num_envs": 1, "num_threads": 1, "physics_dt": ours_dt},
        ),
        Case(
            "ours_64x1",
            "ours",
            f"{ours}, 64 envs",
            {"num_envs": 64, "num_threads": 1, "physics_dt": ours_dt},
        ),
        Case(
            "ours_64x2",
            "ours",
            f"{ours}, 64 envs",
            {"num_envs": 64, "num_threads": 2, "physics_dt": ours_dt},
            threads=2,
        ),
        *extra,
    ]
    return [c for c in all_cases if c.engine in args.only]


def unavailable(engine: str) -> str | None:
    """Why an engine cannot run here, or None."""
    try:
        if engine == "ours":
            import a1posture

            a1posture.Simulator  # noqa: B018 - the attribute is what the benchmark needs
        elif engine == "rollout":
            from mujoco import rollout

            rollout.Rollout  # noqa: B018
        elif engine == "mujoco":
            import mujoco
        elif engine == "pybullet":
            import mujoco  # noqa: F401 - the PD gain mapping uses MuJoCo's mass matrix
            import pybullet  # noqa: F401
    except (ImportError, AttributeError) as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def measure(
    runnable: list[Case], seconds: float, repeats: int, factories: dict | None = None
) -> list[tuple[float, float, float]]:
    """Time all cases round-robin: repeat r of every case runs before repeat r + 1 of any.

    Interleaving spreads slow phases of a shared machine over all rows instead of a few.
    `factories` maps a case's engine to its env class (default: ENVS). Returns the load
    average at the start of each round.
    """
    factories = ENVS if factories is None else factories
    pools = []
    loads: list[tuple[float, float, float]] = []
    try:
        for case in runnable:
            pools.append(Workers(factories[case.engine], case.kwargs, case.processes, seconds))
        rounds = iter(range(1, repeats + 1))

        def one_round() -> np.ndarray:
            loads.append(os.getloadavg())
            print(f"round {next(rounds)}/{repeats} (load {loads[-1][0]:.2f}):")
            rates = []
            for case, pool in zip(runnable, pools):
                rates.append(pool.run_once())
                print(f"  {label(case)}: {rates[-1]:,.0f} env steps/s")
            return np.array(rates)

        medians, samples = common.median_of(one_round, repeats)
    finally:
        for pool in pools:
            pool.close()
    for i, (case, pool) in enumerate(zip(runnable, pools)):
        case.result = {
            "median": float(medians[i]),
            "samples": samples[:, i].tolist(),
            "per_cpu_second": float(np.median(pool.cpu_rates)),
            "min_overlap": min(pool.overlaps),
        }
    return loads


def label(case: Case) -> str:
    return f"{case.engine} {case.setup}, {case.processes} proc x {case.threads} thr"


def kilo(rate: float | None) -> str | None:
    return None if rate is None else f"{rate / 1e3:.3g}k"


BASELINES = (
    ("mj1_002", "MJ 1p .002"),
    ("mj1_005", "MJ 1p .005"),
    ("mj2_002", "MJ 2p .002"),
    ("mj2_005", "MJ 2p .005"),
    ("mj1_e004", "MJ 1p ell .004"),
    ("mj1_e005", "MJ 1p ell .005"),
    ("mj1_e005n", "MJ 1p ell-ns .005"),
)


def results_json(measured: dict, workload: dict[str, str] | None = None) -> dict[str, dict]:
    """The measured cases as JSON rows: what each ran (and, given `workload`, which
    workload each engine's row is) and its result."""
    return {
        key: {
            **({"workload": workload[c.engine]} if workload else {}),
            "engine": c.engine,
            "setup": c.setup,
            "processes": c.processes,
            "threads": c.threads,
            "kwargs": c.kwargs,
            "workload_md": c.workload_md,
            **c.result,
        }
        for key, c in measured.items()
    }


def report(measured: dict[str, Case]) -> None:
    """Print the table and store each case's ratios to the MuJoCo baselines."""
    headers = ["engine", "setup", "procs x threads", "env steps/s", "per CPU-s", "WORKLOAD.md"]
    headers += [f"/ {n}" for _, n in BASELINES]
    rows = []
    for case in measured.values():
        rate = case.result["median"]
        ratios = {
            key: rate / measured[key].result["median"] for key, _ in BASELINES if key in measured
        }
        case.result["ratios"] = ratios
        rows.append(
            [
                case.engine,
                case.setup,
                f"{case.processes} x {case.threads}",
                kilo(rate),
                kilo(case.result["per_cpu_second"]),
                kilo(case.workload_md),
            ]
            + [f"{ratios[key]:.2f}" if key in ratios else None for key, _ in BASELINES]
        )
    print()
    common.print_table(headers, rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="duration of one timed run (s)")
    parser.add_argument(
        "--repeats", type=int, default=3, help="timed runs per measurement; the median is reported"
    )
    parser.add_argument(
        "--quick", action="store_true", help="0.5 s runs (smoke test; numbers are noisier)"
    )
    parser.add_argument(
        "--only", nargs="+", choices=tuple(ENVS), default=tuple(ENVS), help="engines to measure"
    )
    parser.add_argument(
        "--rollout-envs", type=int, default=64, help="batch size for mujoco.rollout"
    )
    parser.add_argument("--nthread", type=int, default=2, help="threads for mujoco.rollout")
    parser.add_argument(
        "--ours-physics-dt",
        type=float,
        default=None,
        help="physics dt for a1posture.Simulator (default: its own)",
    )
    parser.add_argument(
        "--ours-also",
        type=json.loads,
        nargs="*",
        default=[],
        metavar="JSON",
        help='more rows of a1posture.Simulator with these settings (1 env on 1 thread and 64 envs on 2 threads), e.g. \'{"joint_model": "articulated"}\'',
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=common.RESULTS_DIR / "peers.json",
        help="where to write results",
    )
    args = parser.parse_args()
    if args.quick:
        args.seconds = 0.5

    load_before = os.getloadavg()
    print(
        f"W1 throughput, {args.repeats} x {args.seconds:g} s per row, load {load_before[0]:.2f} on {os.cpu_count()} CPUs"
    )
    skipped: dict[str, str] = {}
    runnable = []
    for case in cases(args):
        if case.engine not in skipped and (reason := unavailable(case.engine)):
            print(f"skipping {case.engine}: {reason}")
            skipped[case.engine] = reason
        if case.engine not in skipped:
            runnable.append(case)
    measure(runnable, args.seconds, args.repeats)
    measured = {case.key: case for case in runnable}
    report(measured)
    common.write_json(
        args.json,
        {
            "workload": "W1",
            "seconds": args.seconds,
            "repeats": args.repeats,
            "load_average_before": load_before,
            "load_average_after": os.getloadavg(),
            "results": results_json(measured),
            "skipped": skipped,
        },
    )


if __name__ == "__main__":
    main()
