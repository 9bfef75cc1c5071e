"""MuJoCo reference trajectories for the fidelity scenarios F1-F3 of WORKLOAD.md.

Runs the project's A1 model (rust/core/assets/a1.urdf, imported as in
`common.build_mujoco_model`: free trunk, implicitfast, position actuators
kp 60 / kv 2 clipped to the torque limits, friction 1.0) under the W1 gains:

* F1  static stand, 5 s from the W1 start (targets = standing pose);
* F2  the W1 squat (thigh targets = stand + 0.1 sin(2 pi 0.5 t)) for 20 s;
* F3  posture steps: targets from the project's own IK,
      `a1posture.kinematics.posture_ik`, for the schedule
      `common.f3_commands()` (roll / pitch / yaw / height steps, 2 s each,
      each an instant jump of the targets). Skipped with a message while
      `a1posture` is not importable.

Two contact settings (`common.MUJOCO_CONTACT`), both written by default:

* "rigid" -> tests/data/mujoco_<scenario>.npz, THE fidelity reference: elliptic
  friction cone, impratio 100, 20 noslip iterations, solref 0.005 on every
  geom, dt 0.0005. It is converged: rerun at dt 0.00025 / solref 0.0025 (the
  check printed below) or at dt 0.0001 / solref 0.001 / 50 noslip iterations
  it moves by <= 0.2 mm height, <= 1.2 mrad pitch, <= 1.9 mrad yaw and
  <= 0.8 mm drift on F1-F3.
* "workload" -> tests/data/mujoco_workload_<scenario>.npz: WORKLOAD.md's setup
  (MuJoCo's defaults: pyramidal cone, impratio 1, no noslip, solref 0.02,
  dt 0.002), kept as a reported variant. It is not a faithful reference: its
  soft contacts creep. A standing A1 pushes its feet outwards (the hip
  abduction torque of the splayed legs); rigid Coulomb feet hold that with
  |Ft|/Fn = 0.20-0.22 (well inside mu = 1) and do not move ("rigid": 0.2 mm
  from t = 0.2 s to 5 s). MuJoCo's default soft friction cannot hold a
  static tangential load: the feet slide outwards 6.7 mm after landing (foot
  |y| 0.1340 m at t = 0.2 s -> 0.1385 at 1 s -> 0.1407 at 5 s, still moving)
  until the load is gone (|Ft|/Fn 0.06 at 1 s, 0.00 at 5 s). The hips sag by
  that creep (FR/RR hip errors -0.027 / -0.040 rad against 0.000 / 0.000),
  which lowers the base 4.4 mm (0.2733 against 0.2777 m) and pitches it
  -7.9 mrad more (-13.7 against -5.8). Against its own stiff,
  creep-free limit ("rigid") it misses WORKLOAD.md's tolerances on F2 (pitch
  11.6 mrad) and F3 (yaw 29.8 mrad, drift 17.8 mm). docs/notes/physics-calibration.md
  has the study.

On F3's +0.2 rad yaw step both settings do saturate friction (max |Ft|/Fn =
1.00 at some foot in every MuJoCo setting tried) and the feet slide 20-33 mm:
that slide is real sliding, not creep. The yaw reached at t = 11 s is
+0.127 rad (workload) and +0.148 rad (rigid).

Each scenario is written as float32 trajectories, compressed. Row k holds the
targets passed to the k-th 50 Hz control step and the state at its end, time
= (k + 1) * 0.02 s; the start state (base at 0.32 m, identity orientation,
standing pose, at rest) precedes row 0. Arrays: time, base_pos (3), base_quat
(w x y z), joint_pos (12), joint_targets (12), foot_pos (4 x 3, foot-sphere
centres in world coordinates), friction_ratio (4: per foot the largest
|tangential| / normal contact force over the step's physics steps, 0 when in
the air; F3 also `commands` and `ik_feasible`), plus metadata: physics_dt,
control_dt, kp, kd, friction, base_height, contact (the setting's name),
cone, impratio, noslip_iterations, solref, mujoco_version, model_sha256.

Replays should feed `joint_targets` (or regenerate them from
`common.w1_targets` / `common.f3_commands` + `posture_ik`; the float32 copy
differs by < 1e-7 rad) to step k and compare the state after it with row k.

Printed summary per setting: F1 settled height (mean of the last second), FR
joint errors, foot sink, foot |y| and the creep of the standing feet from
t = 1 s to 5 s; F2 height band after the first second (the 3 cm drop from the
start height is excluded), max |roll| / |pitch|, and horizontal drift as base
xy displacement from t = 2 s to t = 20 s (equal squat phases, so the squat's
own fore-aft sway cancels; the landing shifts the base a few cm backwards in
the first 2 s, which is not drift); F3 the mean attitude and height over the
second half of each hold and the yaw step's foot slide and friction ratio.
F1 is also rerun at a finer dt (and, for "rigid", a stiffer solref) to show
the reference has converged.

Why F1 settles higher than WORKLOAD.md's 0.2726 m: (1) WORKLOAD.md's figure
comes from the reference URDF imported without fusing its fixed links, so the
foot sphere belongs to a separate 60 g toe body. MuJoCo sizes each contact's
regularisation (its softness) from `body_invweight0` of the body owning the
geom; the light toe body gives R = 0.705 where the folded calf (226 g, same
total mass and inertia) gives R = 0.451. Softer contact -> the feet sink
1.8-2.3 mm instead of 1.1-1.5 mm, and the "workload" base settles at 0.2733 m
instead of 0.2726 m (importing /work/shared/reference/a1.urdf with fusestatic
off reproduces 0.27256 m exactly). (2) The "rigid" setting removes the creep
and most of the sink: 0.2777 m, the height of rigid feet that do not slide.

Run:  .venv/bin/python benchmarks/mujoco_reference.py          (both settings, all scenarios)
      .venv/bin/python benchmarks/mujoco_reference.py --contact workload --only F1 --no-write
"""

from __future__ import annotations

import argparse
from pathlib import Path

import common
import mujoco
import numpy as np

SETTLE = 1.0  # seconds after the 3 cm drop from the start height excluded from bands
SQUAT_PERIOD = 1.0 / common.SQUAT_FREQUENCY  # drift is measured between equal squat phases


def simulate(model: mujoco.MjModel, targets: np.ndarray) -> dict[str, np.ndarray]:
    """Run the W1 start through one control step per row of targets (steps, 12)."""
    data = mujoco.MjData(model)
    common.mujoco_reset(model, data)
    substeps = round(common.CONTROL_DT / model.opt.timestep)
    feet = [model.body(name).id for name in common.FOOT_BODIES]
    offset = np.array(common.FOOT_OFFSET)
    steps = len(targets)
    out = {
        "time": common.CONTROL_DT * np.arange(1, steps + 1),
        "base_pos": np.empty((steps, 3)),
        "base_quat": np.empty((steps, 4)),
        "joint_pos": np.empty((steps, 12)),
        "joint_targets": np.asarray(targets, dtype=np.float64),
        "foot_pos": np.empty((steps, 4, 3)),
        "friction_ratio": np.zeros((steps, 4)),
    }
    floor = model.geom("floor").id
    force = np.zeros(6)
    for k, target in enumerate(targets):
        data.ctrl[:] = target
        for _ in range(substeps):
            common.mujoco_motor_step(model, data)  # the motors' torque-speed curve
            for i in range(data.ncon):
                contact = data.contact[i]
                other = contact.geom2 if contact.geom1 == floor else contact.geom1
                body = model.geom_bodyid[other]
                if body in feet:
                    mujoco.mj_contactForce(model, data, i, force)  # contact frame, normal first
                    if force[0] > 1e-9:
                        j = feet.index(body)
                        ratio = np.hypot(force[1], force[2]) / force[0]
                        out["friction_ratio"][k, j] = max(out["friction_ratio"][k, j], ratio)
        out["base_pos"][k] = data.qpos[0:3]
        out["base_quat"][k] = data.qpos[3:7]
        out["joint_pos"][k] = data.qpos[7:19]
        out["foot_pos"][k] = data.xpos[feet] + data.xmat[feet].reshape(-1, 3, 3) @ offset
    return out


def scenario_targets(name: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Joint targets (steps, 12) for a scenario and any extra arrays to store with it."""
    if name == "F1":
        return np.tile(common.STAND, (round(5.0 / common.CONTROL_DT), 1)), {}
    if name == "F2":
        steps = round(20.0 / common.CONTROL_DT)
        return common.w1_targets(common.CONTROL_DT * np.arange(steps)), {}
    from a1posture.kinematics import posture_ik

    commands = common.f3_commands()
    q, feasible = posture_ik(*commands.T)
    q, feasible = np.asarray(q, dtype=np.float64), np.asarray(feasible, dtype=bool)
    if q.shape != (len(commands), 12) or feasible.shape != (len(commands),):
        raise SystemExit(
            f"posture_ik returned q {q.shape} and feasible {feasible.shape}; "
            f"expected ({len(commands)}, 12) and ({len(commands)},)"
        )
    if not feasible.all():
        bad = sorted({tuple(c) for c in commands[~feasible]})
        raise SystemExit(
            f"F3 schedule has IK-infeasible commands (roll, pitch, yaw, height): {bad}"
        )
    return q, {"commands": commands, "ik_feasible": feasible}


def save(path: Path, traj: dict[str, np.ndarray], extra: dict[str, np.ndarray], contact: str) -> None:
    arrays = {k: v.astype(np.float32) for k, v in traj.items()}
    arrays.update(extra)
    setting = common.MUJOCO_CONTACT[contact]
    np.savez_compressed(
        path,
        **arrays,
        physics_dt=setting["timestep"],
        contact=np.str_(contact),
        cone=np.str_(setting["cone"]),
        impratio=setting["impratio"],
        noslip_iterations=setting["noslip_iterations"],
        solref=np.array(setting["solref"]),
        control_dt=common.CONTROL_DT,
        kp=common.KP,
        kd=common.KD,
        friction=common.FRICTION,
        base_height=common.BASE_HEIGHT,
        start_joint_pos=common.STAND,
        mujoco_version=np.str_(mujoco.__version__),
        model_sha256=np.str_(common.model_sha256()),
    )
    print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KB)")


def span(values: np.ndarray, fmt: str) -> str:
    return f"{values.min():{fmt}}-{values.max():{fmt}}"


def summarize(name: str, traj: dict[str, np.ndarray]) -> list[list[object]]:
    """Rows (quantity, value, WORKLOAD.md figure) for the summary table."""
    t, pos, rpy = traj["time"], traj["base_pos"], common.quat_to_rpy(traj["base_quat"])
    late = t >= SETTLE
    end_xy = " ".join(f"{1e3 * v:+.1f}" for v in pos[-1, :2])
    rows: list[list[object]] = []
    if name == "F1":
        err = traj["joint_pos"][-1, :3] - traj["joint_targets"][-1, :3]
        k1 = np.searchsorted(t, 0.2 - 1e-9)
        creep = np.linalg.norm(traj["foot_pos"][-1, :, :2] - traj["foot_pos"][k1, :, :2], axis=1)
        sink = common.FOOT_RADIUS - traj["foot_pos"][-1, :, 2]
        rows += [
            [
                "F1 settled base height (m, last 1 s)",
                f"{pos[t > t[-1] - 1.0, 2].mean():.4f}",
                "0.2726",
            ],
            [
                "F1 FR joint error hip/thigh/calf (rad)",
                " ".join(f"{e:+.4f}" for e in err),
                "-0.027 -0.012 -0.067",
            ],
            ["F1 foot sink (mm)", span(1e3 * sink, ".2f"), "1.8-2.3"],
            ["F1 foot |y| (m)", span(np.abs(traj["foot_pos"][-1, :, 1]), ".4f"), "0.139-0.142"],
            [
                "F1 foot creep t = 0.2 -> 5 s (mm, max over feet)",
                f"{1e3 * creep.max():.2f}",
                "",
            ],
            ["F1 base pitch, last 1 s (mrad)", f"{1e3 * rpy[t > t[-1] - 1.0, 1].mean():+.1f}", ""],
            [
                "F1 |Ft|/Fn per foot at the end",
                " ".join(f"{v:.2f}" for v in traj["friction_ratio"][-1]),
                "",
            ],
        ]
    if name == "F2":
        tilt = np.abs(rpy[:, :2]).max(axis=0)
        drift = np.linalg.norm(pos[-1, :2] - pos[np.searchsorted(t, SQUAT_PERIOD - 1e-9), :2])
        rows += [
            [
                f"F2 base height band (m, t >= {SETTLE:g} s)",
                span(pos[late, 2], ".4f"),
                "0.265-0.275",
            ],
            ["F2 max |roll|, |pitch| (rad)", f"{tilt[0]:.4f} {tilt[1]:.4f}", "< 0.05"],
            ["F2 base xy at the end (mm, from the start)", end_xy, ""],
            [
                f"F2 horizontal drift (mm, t = {SQUAT_PERIOD:g} s -> end)",
                f"{1e3 * drift:.2f}",
                "<= 4",
            ],
        ]
    if name == "F3":
        hold = round(common.F3_HOLD / common.CONTROL_DT)
        commands = common.f3_commands()
        for start in range(0, len(t), hold):
            tail = slice(start + hold // 2, start + hold)  # second half of each hold
            cmd = commands[start]
            got = np.r_[rpy[tail].mean(axis=0), pos[tail, 2].mean()]
            rows.append(
                [
                    "F3 cmd r/p/y/h " + " ".join(f"{c:+.2f}" for c in cmd),
                    "got " + " ".join(f"{g:+.3f}" for g in got),
                    "",
                ]
            )
        k = round(10.0 / common.CONTROL_DT)  # the +0.2 rad yaw step starts at t = 10 s
        slide = np.linalg.norm(traj["foot_pos"][k + 49, :, :2] - traj["foot_pos"][k - 1, :, :2], axis=1)
        rows += [
            ["F3 yaw step: yaw at t = 11 s (rad, commanded +0.2)", f"{rpy[k + 49, 2]:+.3f}", ""],
            ["F3 yaw step: foot slide in 1 s (mm)", " ".join(f"{1e3 * v:.1f}" for v in slide), ""],
            [
                "F3 yaw step: max |Ft|/Fn per foot, first 0.5 s",
                " ".join(f"{v:.2f}" for v in traj["friction_ratio"][k : k + 25].max(axis=0)),
                "mu = 1",
            ],
            ["F3 base xy at the end (mm, from the start)", end_xy, ""],
        ]
    return rows


def dt_check(coarse: dict[str, np.ndarray], contact: str) -> list[list[object]]:
    """Rerun F1 at a quarter of the setting's dt (and, for "rigid", a quarter of its solref)."""
    setting = dict(common.MUJOCO_CONTACT[contact])
    setting["timestep"] /= 4.0
    if contact == "rigid":
        setting["solref"] = (setting["solref"][0] / 4.0, setting["solref"][1])
    fine = simulate(common.build_mujoco_model(**setting, armature=common.default_armature()), coarse["joint_targets"])
    dz = np.abs(fine["base_pos"][:, 2] - coarse["base_pos"][:, 2])
    dxy = np.linalg.norm(fine["base_pos"][:, :2] - coarse["base_pos"][:, :2], axis=1)
    what = f"F1 dt {setting['timestep']:g} solref {setting['solref'][0]:g}:"
    return [
        [f"{what} settled height diff (mm)", f"{1e3 * dz[-1]:.3f}", "~0.1"],
        [
            f"{what} max height diff (mm, t >= {SETTLE:g} s)",
            f"{1e3 * dz[coarse['time'] >= SETTLE].max():.3f}",
            "",
        ],
        [f"{what} final xy diff (mm)", f"{1e3 * dxy[-1]:.3f}", ""],
    ]


OUTPUT_PREFIX = {"rigid": "mujoco", "workload": "mujoco_workload"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    scenarios = ("F1", "F2", "F3")
    parser.add_argument(
        "--only", nargs="+", choices=scenarios, default=scenarios, help="scenarios to run"
    )
    parser.add_argument(
        "--contact",
        nargs="+",
        choices=tuple(common.MUJOCO_CONTACT),
        default=tuple(common.MUJOCO_CONTACT),
        help="contact settings to run (common.MUJOCO_CONTACT)",
    )
    parser.add_argument(
        "--out-dir", type=Path, default=common.DATA_DIR, help="where the .npz files go"
    )
    parser.add_argument("--no-write", action="store_true", help="print the summary only")
    parser.add_argument("--no-dt-check", action="store_true", help="skip the F1 convergence rerun")
    args = parser.parse_args()

    for contact in args.contact:
        setting = common.MUJOCO_CONTACT[contact]
        model = common.build_mujoco_model(**setting, armature=common.default_armature())
        rows: list[list[object]] = []
        for name in args.only:
            try:
                targets, extra = scenario_targets(name)
            except ImportError as exc:
                print(
                    f"skipping {name}: a1posture.kinematics.posture_ik is not importable ({exc}); "
                    "build a1posture first"
                )
                continue
            traj = simulate(model, targets)
            rows += summarize(name, traj)
            if name == "F1" and not args.no_dt_check:
                rows += dt_check(traj, contact)
            if not args.no_write:
                args.out_dir.mkdir(parents=True, exist_ok=True)
                path = args.out_dir / f"{OUTPUT_PREFIX[contact]}_{name.lower()}.npz"
                save(path, traj, extra, contact)
        settings = ", ".join(f"{k} {v}" for k, v in setting.items())
        print(
            f"\nMuJoCo {mujoco.__version__} reference '{contact}' ({settings}), "
            f"control dt {common.CONTROL_DT:g} s"
        )
        common.print_table(["quantity", "MuJoCo (this run)", "WORKLOAD.md"], rows)


if __name__ == "__main__":
    main()
