"""Shared definitions for the peer benchmarks and the MuJoCo reference trajectories.

Everything that `peers.py`, `mujoco_reference.py` and the project's fidelity
tests must agree on lives here (see /work/shared/WORKLOAD.md):

* the W1 stand-and-squat constants (gains, start state, thigh sine) and the
  joint order FR, FL, RR, RL x (hip, upper/thigh, lower/calf);
* the F3 posture-step schedule, one (roll, pitch, yaw, height) command per
  50 Hz control step, so any simulator can replay exactly what MuJoCo ran;
* the MuJoCo model built from the project's URDF (`build_mujoco_model`) and
  the PyBullet world (`PyBulletA1`);
* a median-of-repeats timing helper, a table printer and a JSON writer.

Model notes (MuJoCo URDF import of rust/core/assets/a1.urdf):

* The URDF has no floating joint, so as imported the trunk is static and the
  importer's default `fusestatic="true"` merges it, box geom and all, into
  the world body (13 bodies, 12 dofs, a robot bolted to the origin). We give
  the trunk a free joint and turn `fusestatic` off so no body is ever merged
  (merging changes MuJoCo's contact softness, see mujoco_reference.py).
  Masses and full inertia tensors arrive intact (MuJoCo stores them
  diagonalised, principal axes in `body_iquat`); no meshes, so
  `discardvisual` does not matter; no joint damping or friction loss (the
  URDF has none); armature only where asked (the fidelity references take the
  physics default's, the throughput peer WORKLOAD.md's none).
* The importer already sets each joint's `actuatorfrcrange` from the URDF
  effort (20/55/55 N m); the position actuators carry the same
  `forcerange`, so the PD torque is clipped at exactly the URDF limit.
* Joint limits from the URDF are active (`limited`), as on the real robot.
* All robot geoms get contype 2 / conaffinity 1 and the floor contype 1 /
  conaffinity 2: robot-vs-floor contacts only, no self-collisions (the rapier
  side collides robot against ground only). Sliding friction 1.0 everywhere
  (MuJoCo takes the max of the pair), condim 3, pyramidal cone, default
  solref 0.02 / solimp.
* A touch sensor on a site around each foot sphere gives the foot contacts
  (sensordata > 0), which also travel through `mujoco.rollout`.

PyBullet (throughput peer only): loadURDF with URDF_USE_INERTIA_FROM_FILE
(otherwise Bullet recomputes inertias from the collision shapes), self
collision off (the default), friction 1.0 on plane and links, dt 0.002.
POSITION_CONTROL is a velocity constraint, not a spring. Per physics step
the solver drives joint j to the velocity
    v_new = v + Kp_pb * (q_target - q) / dt - Kd_pb * v
with an impulse capped at maxForce * dt (btMultiBodyJointMotor). With
effective joint inertia I_j (the inverse of the diagonal of the inverse mass
matrix) that impulse is
    I_j * (Kp_pb * e / dt - Kd_pb * v) = (kp * e - kd * v) * dt
exactly when Kp_pb = kp * dt^2 / I_j and Kd_pb = kd * dt / I_j. I_j is
evaluated once at the standing pose of the free-floating robot (MuJoCo's
M^-1, the same masses and inertias): Kp_pb = 0.018-0.051, Kd_pb = 0.30-0.84.
The mapping holds only for a leg in the air; once a foot carries the body
the constraint sees a far larger inertia and the motor acts much stiffer
than 60 N m/rad (F1 in PyBullet: base 0.290 m, calf error +0.0003 rad, vs
MuJoCo's 0.273 m and -0.067 rad). maxForce = the torque limits.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
MODEL_PATH = REPO / "rust" / "core" / "assets" / "a1.urdf"
DATA_DIR = REPO / "tests" / "data"
RESULTS_DIR = REPO / "benchmarks" / "results"

LEGS = ("FR", "FL", "RR", "RL")
JOINT_NAMES = tuple(f"{leg}_{part}_joint" for leg in LEGS for part in ("hip", "upper", "lower"))
FOOT_BODIES = tuple(f"{leg}_lower" for leg in LEGS)
TORQUE_LIMITS = np.tile([20.0, 55.0, 55.0], 4)
FOOT_RADIUS = 0.02
FOOT_OFFSET = (0.0, 0.0, -0.2)  # foot sphere centre in the calf (lower) frame

# W1 stand-and-squat.
KP = 60.0
KD = 2.0
FRICTION = 1.0
GRAVITY = 9.81
CONTROL_DT = 0.02
BASE_HEIGHT = 0.32
STAND = np.tile([0.0, 0.83, -1.66], 4)
THIGH = np.array([1, 4, 7, 10])
SQUAT_AMPLITUDE = 0.1
SQUAT_FREQUENCY = 0.5

# F3 posture steps: (roll, pitch, yaw, height) held for F3_HOLD seconds each. Each hold
# starts with an instant jump of the IK targets straight from the previous hold.
NOMINAL_HEIGHT = 0.28
F3_HOLD = 2.0
F3_SEGMENTS = (
    (0.0, 0.0, 0.0, NOMINAL_HEIGHT),
    (0.2, 0.0, 0.0, NOMINAL_HEIGHT),
    (-0.2, 0.0, 0.0, NOMINAL_HEIGHT),
    (0.0, 0.2, 0.0, NOMINAL_HEIGHT),
    (0.0, -0.2, 0.0, NOMINAL_HEIGHT),
    (0.0, 0.0, 0.2, NOMINAL_HEIGHT),
    (0.0, 0.0, -0.2, NOMINAL_HEIGHT),
    (0.0, 0.0, 0.0, NOMINAL_HEIGHT + 0.03),
    (0.0, 0.0, 0.0, NOMINAL_HEIGHT - 0.03),
    (0.1, -0.1, 0.1, NOMINAL_HEIGHT - 0.02),
    (0.0, 0.0, 0.0, NOMINAL_HEIGHT),
)


def w1_targets(t: float | np.ndarray) -> np.ndarray:
    """W1 joint targets (..., 12) for the control step starting at time t."""
    t = np.asarray(t, dtype=np.float64)
    q = np.broadcast_to(STAND, t.shape + (12,)).copy()
    q[..., THIGH] += SQUAT_AMPLITUDE * np.sin(2.0 * np.pi * SQUAT_FREQUENCY * t)[..., None]
    return q


def f3_commands() -> np.ndarray:
    """F3 schedule: (steps, 4) array of (roll, pitch, yaw, height), one row per 50 Hz step."""
    per_segment = round(F3_HOLD / CONTROL_DT)
    return np.repeat(np.array(F3_SEGMENTS, dtype=np.float64), per_segment, axis=0)


def quat_to_rpy(quat_wxyz: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (ZYX Euler, rad) of (..., 4) quaternions in w x y z order."""
    w, x, y, z = np.moveaxis(np.asarray(quat_wxyz, dtype=np.float64), -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def model_sha256() -> str:
    return hashlib.sha256(MODEL_PATH.read_bytes()).hexdigest()


# ---------------------------------------------------------------- MuJoCo


# MuJoCo contact settings. "workload" is WORKLOAD.md's setup (MuJoCo defaults: pyramidal
# cone, impratio 1, no noslip pass, solref 0.02) and what peers.py times. "rigid" is the
# fidelity reference (mujoco_reference.py): an elliptic cone with impratio 100 and a noslip
# pass remove the soft-contact creep (feet sliding under a tangential load well inside the
# friction cone), and a 5 ms contact time constant at dt 0.0005 makes the contact ~16x
# stiffer (foot sink 0.1 mm instead of 1-2 mm). docs/notes/physics-calibration.md has the study.
MUJOCO_CONTACT: dict[str, dict[str, object]] = {
    "workload": {
        "timestep": 0.002,
        "cone": "pyramidal",
        "impratio": 1.0,
        "noslip_iterations": 0,
        "solref": (0.02, 1.0),
    },
    "rigid": {
        "timestep": 0.0005,
        "cone": "elliptic",
        "impratio": 100.0,
        "noslip_iterations": 20,
        "solref": (0.005, 1.0),
    },
}


def build_mujoco_model(
    timestep: float = 0.002,
    cone: str = "pyramidal",
    impratio: float = 1.0,
    noslip_iterations: int = 0,
    solref: tuple[float, float] = (0.02, 1.0),
    armature: float = 0.0,
):
    """The A1 in MuJoCo: free-floating trunk, floor, PD position actuators, foot touch sensors,
    `armature` (the motors' rotor inertia, kg·m²) on every joint.

    The defaults are WORKLOAD.md's setup (MuJoCo's own defaults); `MUJOCO_CONTACT` names
    the variants. `solref` (time constant s, damping ratio) goes on every geom.
    """
    import mujoco

    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    spec.compiler.fusestatic = False
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -GRAVITY]
    spec.option.cone = {
        "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
        "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC,
    }[cone]
    spec.option.impratio = impratio
    spec.option.noslip_iterations = noslip_iterations

    spec.body("trunk").add_freejoint(name="base")
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 2, 1
        geom.friction = [FRICTION, 0.005, 0.0001]
        geom.solref = list(solref)
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 1.0],
        contype=1,
        conaffinity=2,
        friction=[FRICTION, 0.005, 0.0001],
        solref=list(solref),
    )
    for body in FOOT_BODIES:
        site = spec.body(body).add_site(
            name=f"{body}_foot", pos=list(FOOT_OFFSET), size=[FOOT_RADIUS * 1.25, 0, 0]
        )
        spec.add_sensor(
            name=f"{body}_touch",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=site.name,
        )
    for name, limit in zip(JOINT_NAMES, TORQUE_LIMITS):
        spec.joint(name).armature = armature
        actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=KP, kv=KD)
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-limit, limit]
    return spec.compile()


def default_armature() -> float:
    """The physics default's rotor inertia (a1posture's `armature` setting), kg·m²."""
    from a1posture.spec import ENV_KWARGS

    return float(ENV_KWARGS["armature"])


def mujoco_motor_step(model, data) -> None:
    """One `mj_step` with the actuators' force range set from the joint rates by the
    physics default's torque–speed curve (`a1posture.mujoco.torque_bounds`)."""
    import mujoco
    from a1posture import _native
    from a1posture.mujoco import torque_bounds

    lo, hi = torque_bounds(TORQUE_LIMITS, np.asarray(_native.JOINT_VELOCITY_LIMITS), data.qvel[6:18])
    model.actuator_forcerange[:, 0], model.actuator_forcerange[:, 1] = lo, hi
    mujoco.mj_step(model, data)


def mujoco_reset(model, data) -> None:
    """W1 start: base at BASE_HEIGHT, identity orientation, standing pose, zero velocity."""
    import mujoco

    mujoco.mj_resetData(model, data)
    data.qpos[2] = BASE_HEIGHT
    data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    data.qpos[7:] = STAND
    data.ctrl[:] = STAND
    mujoco.mj_forward(model, data)


def mujoco_observation(data) -> dict[str, np.ndarray]:
    """Full W1 observation from MuJoCo data (copies, like a simulator's state())."""
    qpos, qvel = data.qpos, data.qvel
    return {
        "base_pos": qpos[0:3].copy(),
        "base_quat": qpos[3:7].copy(),  # w x y z
        "base_lin_vel": qvel[0:3].copy(),  # world frame
        "base_ang_vel": qvel[3:6].copy(),  # body frame
        "joint_pos": qpos[7:19].copy(),
        "joint_vel": qvel[6:18].copy(),
        "foot_contact": data.sensordata[0:4] > 0.0,
    }


def effective_joint_inertia() -> np.ndarray:
    """I_j = 1 / (M^-1)_jj of the free-floating robot at the standing pose (12,)."""
    import mujoco

    model = build_mujoco_model()
    data = mujoco.MjData(model)
    mujoco_reset(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    return 1.0 / np.diag(np.linalg.inv(mass))[6:]


# ---------------------------------------------------------------- PyBullet


class PyBulletA1:
    """The A1 in PyBullet (DIRECT): plane, free base, POSITION_CONTROL mimicking kp 60 / kd 2."""

    def __init__(self, physics_dt: float = 0.002):
        import pybullet
        import pybullet_data

        self.p = pybullet
        self.client = pybullet.connect(pybullet.DIRECT)
        self.physics_dt = physics_dt
        self.substeps = round(CONTROL_DT / physics_dt)
        kw = {"physicsClientId": self.client}
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), **kw)
        pybullet.setGravity(0.0, 0.0, -GRAVITY, **kw)
        pybullet.setTimeStep(physics_dt, **kw)
        self.plane = pybullet.loadURDF("plane.urdf", **kw)
        self.robot = pybullet.loadURDF(
            str(MODEL_PATH),
            [0.0, 0.0, BASE_HEIGHT],
            useFixedBase=False,
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
            **kw,
        )
        infos = [
            pybullet.getJointInfo(self.robot, j, **kw)
            for j in range(pybullet.getNumJoints(self.robot, **kw))
        ]
        joint_index = {info[1].decode(): info[0] for info in infos}
        link_index = {
            info[12].decode(): info[0] for info in infos
        }  # a joint's child link shares its index
        self.joints = [joint_index[name] for name in JOINT_NAMES]
        self.feet = [link_index[name] for name in FOOT_BODIES]
        pybullet.changeDynamics(self.plane, -1, lateralFriction=FRICTION, **kw)
        for link in [-1] + self.joints:
            pybullet.changeDynamics(self.robot, link, lateralFriction=FRICTION, **kw)
        inertia = effective_joint_inertia()
        self.position_gains = list(KP * physics_dt**2 / inertia)
        self.velocity_gains = list(KD * physics_dt / inertia)
        self.forces = list(TORQUE_LIMITS)
        self.reset()

    def reset(self) -> None:
        p, kw = self.p, {"physicsClientId": self.client}
        p.resetBasePositionAndOrientation(
            self.robot, [0.0, 0.0, BASE_HEIGHT], [0.0, 0.0, 0.0, 1.0], **kw
        )
        p.resetBaseVelocity(self.robot, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], **kw)
        for j, q in zip(self.joints, STAND):
            p.resetJointState(self.robot, j, q, 0.0, **kw)

    def step(self, targets: np.ndarray) -> dict[str, np.ndarray]:
        """Set 12 targets, advance one control step, return the full observation."""
        p, kw = self.p, {"physicsClientId": self.client}
        p.setJointMotorControlArray(
            self.robot,
            self.joints,
            p.POSITION_CONTROL,
            targetPositions=list(targets),
            forces=self.forces,
            positionGains=self.position_gains,
            velocityGains=self.velocity_gains,
            **kw,
        )
        for _ in range(self.substeps):
            p.stepSimulation(**kw)
        pos, quat = p.getBasePositionAndOrientation(self.robot, **kw)
        lin, ang = p.getBaseVelocity(self.robot, **kw)
        states = p.getJointStates(self.robot, self.joints, **kw)
        touching = {c[3] for c in p.getContactPoints(self.robot, self.plane, **kw)}
        return {
            "base_pos": np.array(pos),
            "base_quat": np.array((quat[3], quat[0], quat[1], quat[2])),  # w x y z
            "base_lin_vel": np.array(lin),
            "base_ang_vel": np.array(ang),  # world frame
            "joint_pos": np.array([s[0] for s in states]),
            "joint_vel": np.array([s[1] for s in states]),
            "foot_contact": np.array([f in touching for f in self.feet]),
        }

    def close(self) -> None:
        self.p.disconnect(self.client)


# ---------------------------------------------------------------- reporting


def median_of(fn: Callable[[], np.ndarray], repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """Call fn (returning a rate, or an array of rates) `repeats` times.

    Returns (element-wise median, all samples stacked along axis 0).
    """
    samples = np.array([fn() for _ in range(repeats)], dtype=np.float64)
    return np.median(samples, axis=0), samples


def print_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
    """Print rows as an aligned Markdown table; floats get 4 significant digits."""

    def cell(value: object) -> str:
        if isinstance(value, float):
            return f"{value:.4g}"
        return "—" if value is None else str(value)

    text = [[cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in text)) for i, h in enumerate(headers)]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(headers, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for row in text:
        print("| " + " | ".join(c.ljust(w) for c, w in zip(row, widths)) + " |")


def machine_info() -> dict[str, object]:
    """Time, platform, CPU count and the versions of the engines that are installed."""
    info: dict[str, object] = {
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "numpy": np.__version__,
        "model_sha256": model_sha256(),
    }
    try:
        import mujoco

        info["mujoco"] = mujoco.__version__
    except ImportError:
        pass
    try:
        import pybullet

        info["pybullet_api"] = pybullet.getAPIVersion()
    except ImportError:
        pass
    return info


def rss_kib() -> int:
    """Resident set size of this process now, KiB (VmRSS of /proc/self/status, Linux)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def write_json(path: Path, payload: dict[str, object]) -> None:
    """Write payload plus machine/version metadata as indented JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"machine": machine_info(), **payload}, indent=2) + "\n")
    print(f"wrote {path}")
