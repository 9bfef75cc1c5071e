"""The A1 in MuJoCo, behind the same sensor record as the robot: a second engine for a policy.

`MujocoWorld` builds the shipped model (`a1posture.model_path()`, the URDF the core embeds)
in MuJoCo with the rigid contacts of the project's fidelity reference and runs one A1:

    from a1posture.mujoco import MujocoWorld

    world = MujocoWorld()
    sensors = world.reset(seed=0)
    for _ in range(500):
        sensors = world.step(targets, kp=60.0, kd=2.0)   # targets (12,) rad, held one control step

`sensors` is a dict of numpy arrays, the record a controller reads on the robot:

| key | shape | what |
|---|---|---|
| `imu_quat` | (4,) | trunk orientation in the world frame, w x y z |
| `gyro` | (3,) | trunk angular velocity, trunk frame, rad/s |
| `accel` | (3,) | specific force (acceleration minus gravity), trunk frame, m/s² |
| `q`, `dq` | (12,) | joint angles (rad) and velocities (rad/s), FR, FL, RR, RL × (hip, thigh, calf) |
| `foot_contact` | (4,) | bool per foot, FR, FL, RR, RL |

`world.truth()` gives what only a simulator knows (base pose and velocity, foot positions,
torques, whether the trunk touches the floor), from which `a1posture.mujoco_evaluation`
computes the metrics the rapier evaluation computes.

The physics (`CONTACT`): implicitfast integration, an elliptic friction cone with impratio
100, 20 noslip iterations and a contact time constant of 5 ms on every geom, at a physics
step of 2.5 ms (`PHYSICS_DT`): the coarsest step tried of this setting that holds every
fidelity tolerance against its converged run at 0.5 ms and against the rapier env
(docs/mujoco.md). The PD controller is MuJoCo's
position actuator on every joint at that physics rate (the spring on the measured angle, the
damping implicit), clipped to the torque limits of the URDF.

`Conditions` holds what an episode changes about the robot and the floor, with the
meaning and values of the rapier env's randomisation settings: friction, payload on the
trunk, link masses, PD gain and torque-limit scales, joint damping and friction, encoder
bias, actuator latency, pushes and sensor noise. `Conditions.from_episode(params, config)`
takes the values a rapier env drew for an episode (`episode_parameters()`), so both engines
run the same robot.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import _native
from ._checks import float_array, require
from ._model import model_path
from .kinematics import nominal_posture, posture_ik
from .spec import ENV_KWARGS

__all__ = [
    "CONTACT",
    "FOOT_OFFSET",
    "FOOT_RADIUS",
    "JOINT_NAMES",
    "LINKS",
    "PHYSICS_DT",
    "SENSOR_KEYS",
    "Conditions",
    "MujocoWorld",
    "build_model",
    "load_mujoco",
]

LEGS = ("FR", "FL", "RR", "RL")
#: The 12 joints in the project's order: FR, FL, RR, RL × (hip, thigh, calf).
JOINT_NAMES = tuple(f"{leg}_{part}_joint" for leg in LEGS for part in ("hip", "upper", "lower"))
#: The 13 links in the order of the env's `link_mass_scale` (trunk first).
LINKS = ("trunk",) + tuple(f"{leg}_{part}" for leg in LEGS for part in ("hip", "upper", "lower"))
FOOT_BODIES = tuple(f"{leg}_lower" for leg in LEGS)
#: Foot sphere radius, m, and its centre in the calf frame.
FOOT_RADIUS = 0.02
FOOT_OFFSET = (0.0, 0.0, -0.2)
#: The keys of a sensor record.
SENSOR_KEYS = ("imu_quat", "gyro", "accel", "q", "dq", "foot_contact")

#: MuJoCo's physics step, s: the coarsest tried that holds every fidelity tolerance, and half
#: the rapier env's solver substep, so a latency of whole substeps is whole steps here too
#: (docs/mujoco.md).
PHYSICS_DT = 0.0025
#: The rigid-contact setting of the fidelity reference (its reference run: dt 0.0005).
CONTACT: dict[str, Any] = {
    "cone": "elliptic",
    "impratio": 100.0,
    "noslip_iterations": 20,
    "solref": (0.005, 1.0),
}

#: Height of the payload's centre above the trunk origin (on the trunk's top face), m, and
#: the side of the solid cube its inertia is taken from: as the rapier env places it.
PAYLOAD_HEIGHT = 0.057
PAYLOAD_SIZE = 0.1


def load_mujoco():
    """The `mujoco` module, or an ImportError naming the extra that brings it."""
    return require("mujoco", "mujoco", "a1posture.mujoco")


def build_model(
    physics_dt: float = PHYSICS_DT,
    friction: float = float(ENV_KWARGS["friction"]),
    gravity: float = float(ENV_KWARGS["gravity"]),
    cone: str = CONTACT["cone"],
    impratio: float = CONTACT["impratio"],
    noslip_iterations: int = CONTACT["noslip_iterations"],
    solref: tuple[float, float] = CONTACT["solref"],
    kp: float = float(ENV_KWARGS["kp"]),
    kd: float = float(ENV_KWARGS["kd"]),
    armature: float = float(ENV_KWARGS["armature"]),
):
    """The A1 as a compiled `mujoco.MjModel`: free-floating trunk, floor, a position actuator
    per joint (kp, kd, clipped to the URDF effort), the motors' reflected rotor inertia
    (`armature`, kg·m², on every joint), foot touch sensors, and a gyro and an accelerometer at
    the trunk origin.

    The URDF import keeps every body (`fusestatic` off: merging bodies would change MuJoCo's
    contact softness) and gives the trunk a free joint; robot geoms collide with the floor
    only. `solref` (time constant s, damping ratio) goes on every geom."""
    mujoco = load_mujoco()
    spec = mujoco.MjSpec.from_file(str(model_path()))
    spec.compiler.fusestatic = False
    spec.option.timestep = float(physics_dt)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -float(gravity)]
    cones = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
    if cone not in cones:
        raise ValueError(f"cone: expected one of {sorted(cones)}, got {cone!r}")
    spec.option.cone = cones[cone]
    spec.option.impratio = float(impratio)
    spec.option.noslip_iterations = int(noslip_iterations)

    trunk = spec.body("trunk")
    trunk.add_freejoint(name="base")
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 2, 1
        geom.friction = [friction, 0.005, 0.0001]
        geom.solref = list(solref)
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0], contype=1, conaffinity=2,
        friction=[friction, 0.005, 0.0001], solref=list(solref),
    )
    imu = trunk.add_site(name="imu", pos=[0.0, 0.0, 0.0], size=[0.01, 0, 0])
    for kind, name in ((mujoco.mjtSensor.mjSENS_GYRO, "gyro"), (mujoco.mjtSensor.mjSENS_ACCELEROMETER, "accel")):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=imu.name)
    for body in FOOT_BODIES:
        site = spec.body(body).add_site(name=f"{body}_foot", pos=list(FOOT_OFFSET), size=[FOOT_RADIUS * 1.25, 0, 0])
        spec.add_sensor(name=f"{body}_touch", type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=site.name)
    for name in JOINT_NAMES:
        spec.joint(name).armature = float(armature)
        actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=kp, kv=kd)
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = list(spec.joint(name).actfrcrange)  # the URDF effort
    return spec.compile()


#: The sensor noise of `Conditions` and the env's noise setting of the same scale: the
#: observed angular velocity, joint angles, joint velocities, gravity direction and yaw error.
NOISE_SETTINGS = {"noise_gyro": "noise_angular_velocity", "noise_q": "noise_joint_pos",
                  "noise_dq": "noise_joint_vel", "noise_tilt": "noise_gravity", "noise_yaw": "noise_yaw_error"}


def _range(name: str, value: Any) -> tuple[float, float]:
    lo, hi = (value, value) if np.isscalar(value) else tuple(value)
    lo, hi = float(lo), float(hi)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        raise ValueError(f"{name}: expected a number or a range (lo, hi) with lo <= hi, got {value!r}")
    return lo, hi


def _per(name: str, value: Any, n: int) -> np.ndarray:
    arr = np.broadcast_to(float_array(name, value), (n,)) if np.ndim(value) == 0 else float_array(name, value, (n,))
    return np.array(arr, dtype=np.float64)


@dataclass
class Conditions:
    """What an episode changes about the robot, the floor and the sensors (the nominal robot
    by default). Units and meanings are those of the rapier env's randomisation settings."""

    #: Friction coefficient of ground and robot.
    friction: float = float(ENV_KWARGS["friction"])
    #: Payload on the trunk, kg, and its centre in the trunk frame, m.
    payload_mass: float = 0.0
    payload_position: tuple[float, float, float] = (0.0, 0.0, PAYLOAD_HEIGHT)
    #: Mass and inertia scale per link (`LINKS` order), PD gain, torque-limit scale, added
    #: damping (N·m·s/rad), Coulomb friction (N·m) and encoder bias (rad, measured minus true)
    #: per joint.
    link_mass_scale: Any = 1.0
    gain_scale: Any = 1.0
    torque_limit_scale: Any = 1.0
    joint_damping: Any = 0.0
    joint_friction: Any = 0.0
    encoder_bias: Any = 0.0
    #: Delay before joint targets act, s (realised in whole physics steps, rounded).
    latency: float = 0.0
    #: Pushes drawn by the world: a horizontal velocity kick of speed in `push_velocity` (m/s)
    #: in a uniform direction, every `push_interval` seconds. (0, 0): none.
    push_velocity: tuple[float, float] = (0.0, 0.0)
    push_interval: tuple[float, float] = (3.0, 6.0)
    #: Sensor noise, uniform in ±scale or Gaussian with σ = scale, drawn every step: gyro
    #: (rad/s), joint angles (rad), joint velocities (rad/s), IMU tilt and IMU yaw (rad, a
    #: small rotation of the measured orientation).
    noise_distribution: str = "uniform"
    noise_gyro: float = 0.0
    noise_q: float = 0.0
    noise_dq: float = 0.0
    noise_tilt: float = 0.0
    noise_yaw: float = 0.0
    #: Extra fields a caller keeps with the conditions (not used by the world).
    extra: dict[str, Any] = field(default_factory=dict)

    def checked(self) -> Conditions:
        """The conditions with every per-joint and per-link value as an array, checked."""
        if self.noise_distribution not in ("uniform", "gaussian"):
            raise ValueError(f"noise_distribution: expected 'uniform' or 'gaussian', got {self.noise_distribution!r}")
        for name in ("friction", "payload_mass", "latency", "noise_gyro", "noise_q", "noise_dq", "noise_tilt",
                     "noise_yaw"):
            v = getattr(self, name)
            if not np.isfinite(v) or (name != "payload_mass" and v < 0):
                raise ValueError(f"{name}: expected a finite number{'' if name == 'payload_mass' else ' >= 0'}, got {v!r}")
        return replace(
            self,
            payload_position=tuple(float_array("payload_position", self.payload_position, (3,))),
            link_mass_scale=_per("link_mass_scale", self.link_mass_scale, len(LINKS)),
            gain_scale=_per("gain_scale", self.gain_scale, 12),
            torque_limit_scale=_per("torque_limit_scale", self.torque_limit_scale, 12),
            joint_damping=_per("joint_damping", self.joint_damping, 12),
            joint_friction=_per("joint_friction", self.joint_friction, 12),
            encoder_bias=_per("encoder_bias", self.encoder_bias, 12),
            push_velocity=_range("push_velocity", self.push_velocity),
            push_interval=_range("push_interval", self.push_interval),
        )

    @classmethod
    def from_episode(cls, params: dict[str, Any], config: dict[str, Any], pushes: bool = True) -> Conditions:
        """The conditions of one rapier episode: `params` its drawn values (one episode's
        `episode_parameters()`), `config` the env's settings (`env.config`), for the noise
        scales and the pushes. `pushes=False` leaves the pushes out (a caller that replays the
        rapier env's own pushes through `MujocoWorld.push`)."""
        if bool(np.asarray(params.get("nominal_episode", False)).reshape(-1)[0]):
            return cls(friction=float(np.asarray(params["friction"]).reshape(-1)[0]))
        one = lambda k: float(np.asarray(params[k]).reshape(-1)[0])
        return cls(
            friction=one("friction"),
            payload_mass=one("payload_mass"),
            payload_position=tuple(np.asarray(params["payload_position"], dtype=float).reshape(3)),
            link_mass_scale=np.asarray(params["link_mass_scale"], dtype=float),
            gain_scale=np.asarray(params["gain_scale"], dtype=float),
            torque_limit_scale=np.asarray(params["torque_limit_scale"], dtype=float),
            joint_damping=np.asarray(params["joint_damping"], dtype=float),
            joint_friction=np.asarray(params["joint_friction"], dtype=float),
            encoder_bias=np.asarray(params["encoder_bias"], dtype=float),
            latency=one("latency"),
            push_velocity=_range("push_velocity", config["push_velocity"]) if pushes else (0.0, 0.0),
            push_interval=_range("push_interval", config["push_interval"]),
            noise_distribution=str(config["noise_distribution"]),
            **{ours: float(config[env]) for ours, env in NOISE_SETTINGS.items()},
        ).checked()


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def _rotvec_quat(v: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.array([1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2]]) / np.sqrt(1.0 + 0.25 * angle**2)
    return np.r_[np.cos(0.5 * angle), np.sin(0.5 * angle) * v / angle]


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """w x y z of the ZYX rotation yaw · pitch · roll."""
    z = _rotvec_quat(np.array([0.0, 0.0, yaw]))
    y = _rotvec_quat(np.array([0.0, pitch, 0.0]))
    x = _rotvec_quat(np.array([roll, 0.0, 0.0]))
    return _quat_mul(_quat_mul(z, y), x)


def torque_bounds(effort: np.ndarray, max_velocity: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The torque range (lo, hi) of motors of torque limits `effort` turning at `v` with the
    velocity limits `max_velocity`: the core's torque–speed curve (in the direction of motion
    the torque falls linearly to zero at the limit, then on to full braking over
    `OVERSPEED_BAND` of it; against the motion the whole effort)."""
    band = _native.OVERSPEED_BAND
    x = np.abs(v) / max_velocity
    forward = np.where(x <= 1.0, effort * (1.0 - x), -effort * np.minimum((x - 1.0) / band, 1.0))
    hi = np.where(v > 0.0, forward, effort)
    lo = np.where(v < 0.0, -forward, -effort)
    return lo, hi


class MujocoWorld:
    """One A1 on a flat floor in MuJoCo, stepped one control period at a time.

    `reset(seed, conditions, posture)` places the robot as the rapier env does at an
    episode's start (trunk at the posture's height and orientation, joints at its IK angles,
    at rest) and returns the first sensor record; `step(joint_targets, kp, kd)` holds the
    targets for `control_dt` seconds of physics (`control_dt / physics_dt` MuJoCo steps, the
    PD controller acting at every one, its torque within the motors' torque–speed curve
    unless `torque_speed_curve=False`) and returns the record after it. `push(velocity)`
    kicks the whole robot before the next step. Errors on bad input are ValueError or
    TypeError naming the argument."""

    def __init__(self, physics_dt: float = PHYSICS_DT, control_dt: float = float(ENV_KWARGS["control_dt"]),
                 armature: float = float(ENV_KWARGS["armature"]),
                 torque_speed_curve: bool = bool(ENV_KWARGS["torque_speed_curve"]), **contact: Any):
        self._mujoco = load_mujoco()
        if not (np.isfinite(physics_dt) and physics_dt > 0):
            raise ValueError(f"physics_dt: expected a positive number of seconds, got {physics_dt!r}")
        substeps = control_dt / physics_dt
        if not np.isfinite(substeps) or substeps < 1 or abs(substeps - round(substeps)) > 1e-9:
            raise ValueError(f"control_dt: expected a whole multiple of physics_dt {physics_dt:g} s, got {control_dt!r}")
        unknown = sorted(set(contact) - set(CONTACT))
        if unknown:
            raise TypeError(f"MujocoWorld: unexpected contact settings {unknown}; expected some of {sorted(CONTACT)}")
        self.physics_dt = float(physics_dt)
        self.control_dt = float(control_dt)
        self.substeps = int(round(substeps))
        if not (np.isfinite(armature) and armature >= 0):
            raise ValueError(f"armature: expected a rotor inertia >= 0 kg·m², got {armature!r}")
        self.contact = {**CONTACT, **contact}
        self.torque_speed_curve = bool(torque_speed_curve)
        self.velocity_limits = np.asarray(_native.JOINT_VELOCITY_LIMITS, dtype=np.float64)
        self.model = build_model(physics_dt=self.physics_dt, armature=float(armature), **self.contact)
        self.data = self._mujoco.MjData(self.model)
        m = self.model
        self._joint_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
        self._joint_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in JOINT_NAMES])
        self._joint_ids = np.array([m.joint(n).id for n in JOINT_NAMES])
        self._links = np.array([m.body(n).id for n in LINKS])
        self._feet = np.array([m.body(n).id for n in FOOT_BODIES])
        self._trunk = m.body("trunk").id
        self._floor = m.geom("floor").id
        self._trunk_geoms = set(np.flatnonzero(m.geom_bodyid == self._trunk).tolist())
        adr = lambda name: (m.sensor_adr[m.sensor(name).id], m.sensor_dim[m.sensor(name).id])
        self._gyro, self._accel = adr("gyro"), adr("accel")
        self._touch = np.array([m.sensor_adr[m.sensor(f"{b}_touch").id] for b in FOOT_BODIES])
        self._nominal = {k: getattr(m, k).copy() for k in (
            "body_mass", "body_inertia", "body_ipos", "body_iquat", "geom_friction", "actuator_forcerange",
            "jnt_actfrcrange", "dof_frictionloss")}
        self.lower = m.jnt_range[self._joint_ids, 0].copy()
        self.upper = m.jnt_range[self._joint_ids, 1].copy()
        self.torque_limits = self._nominal["actuator_forcerange"][:, 1].copy()
        self.conditions = Conditions().checked()
        self._rng = np.random.default_rng(0)
        self._queue: deque = deque()
        self._step_index = 0
        self._next_push: int | None = None
        self._control_steps = 0
        self._pending_push = np.zeros(3)
        self.reset(0)

    # ----------------------------------------------------------------- episode
    def reset(self, seed: int | None = 0, conditions: Conditions | None = None,
              posture: Any = None, joint_pos: Any = None) -> dict[str, np.ndarray]:
        """Starts an episode: the robot of `conditions` (default nominal) at rest, the trunk
        at `posture` (roll, pitch, yaw, height; default the nominal posture) with the joints at
        its IK angles (or at `joint_pos`), the noise and pushes drawn from `seed`. Returns
        the first sensor record."""
        if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"seed: expected a non-negative integer or None, got {seed!r}")
        if conditions is not None and not isinstance(conditions, Conditions):
            raise TypeError(f"conditions: expected a Conditions, got {type(conditions).__name__}")
        c = (conditions or Conditions()).checked()
        p = nominal_posture() if posture is None else float_array("posture", posture, (4,))
        if joint_pos is None:
            q, ok = posture_ik(*p)
            if not bool(np.asarray(ok)):
                raise ValueError(f"posture: expected a posture the IK reaches, got {p.tolist()}")
            q = np.asarray(q, dtype=np.float64).reshape(12)
        else:
            q = float_array("joint_pos", joint_pos, (12,))
        self.conditions = c
        self._rng = np.random.default_rng(seed)
        self._apply(c)
        mujoco, d = self._mujoco, self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[0:3] = (0.0, 0.0, p[3])
        d.qpos[3:7] = quat_from_rpy(*p[:3])
        d.qpos[self._joint_qpos] = q
        d.ctrl[:] = q - c.encoder_bias
        mujoco.mj_forward(self.model, d)
        self._latency_steps = int(round(c.latency / self.physics_dt))
        self._queue = deque()
        self._step_index = 0
        self._control_steps = 0
        self._pending_push = np.zeros(3)
        self._next_push = None
        self._schedule_push()
        self._feet_before = self._foot_positions()
        self._torque = np.zeros(12)
        return self.sensors()

    def _apply(self, c: Conditions) -> None:
        """The model's masses, friction, torque limits and joint friction for `c`."""
        m, nom = self.model, self._nominal
        for k, v in nom.items():
            getattr(m, k)[:] = v
        m.geom_friction[:, 0] = c.friction
        for link, s in zip(self._links, c.link_mass_scale):
            m.body_mass[link] *= s
            m.body_inertia[link] *= s
        if c.payload_mass != 0.0:
            b = self._trunk
            m1, m2 = float(m.body_mass[b]), c.payload_mass
            total = m1 + m2
            c1, c2 = m.body_ipos[b].copy(), np.asarray(c.payload_position)
            com = (c1 * m1 + c2 * m2) / total
            rot = np.empty(9)
            self._mujoco.mju_quat2Mat(rot, m.body_iquat[b])
            rot = rot.reshape(3, 3)
            inertia = rot @ np.diag(m.body_inertia[b]) @ rot.T
            shift = lambda mass, dv: mass * (np.eye(3) * (dv @ dv) - np.outer(dv, dv))
            cube = np.eye(3) * (m2 * PAYLOAD_SIZE**2 / 6.0)
            inertia = inertia + shift(m1, c1 - com) + cube + shift(m2, c2 - com)
            values, vectors = np.linalg.eigh(inertia)
            if np.linalg.det(vectors) < 0:
                vectors[:, 0] = -vectors[:, 0]
            quat = np.empty(4)
            self._mujoco.mju_mat2Quat(quat, vectors.reshape(-1))
            if total <= 0 or values.min() <= 0:
                raise ValueError(f"payload_mass: {m2} kg leaves the trunk with mass {total} kg; expected a positive mass")
            m.body_mass[b], m.body_ipos[b], m.body_inertia[b], m.body_iquat[b] = total, com, values, quat
        limits = self.torque_limits * c.torque_limit_scale
        self._efforts = limits
        m.actuator_forcerange[:] = np.stack([-limits, limits], axis=1)
        m.jnt_actfrcrange[self._joint_ids] = np.stack([-limits, limits], axis=1)
        m.dof_frictionloss[self._joint_dof] = c.joint_friction
        self._mujoco.mj_setConst(m, self.data)

    def _schedule_push(self) -> None:
        c = self.conditions
        if c.push_velocity[1] > 0.0:
            seconds = c.push_interval[0] + self._rng.random() * (c.push_interval[1] - c.push_interval[0])
            self._next_push = self._control_steps + max(1, int(round(seconds / self.control_dt)))

    def push(self, velocity: Any) -> None:
        """Adds `velocity` (3,), m/s, world frame, to every body of the robot at the start
        of the next step (a push)."""
        self._pending_push = self._pending_push + float_array("velocity", velocity, (3,))

    # ----------------------------------------------------------------- stepping
    def step(self, joint_targets: Any, kp: Any = float(ENV_KWARGS["kp"]),
             kd: Any = float(ENV_KWARGS["kd"])) -> dict[str, np.ndarray]:
        """Holds `joint_targets` (12,) rad for one control step under PD gains `kp`
        (N·m/rad) and `kd` (N·m·s/rad), each a number or (12,); returns the sensor record
        after it. The episode's gain scale, added damping, torque limits, encoder bias and
        latency act as in the rapier env: the PD acts on the measured angle, the targets
        after the latency."""
        targets = float_array("joint_targets", joint_targets, (12,))
        kp = _per("kp", kp, 12)
        kd = _per("kd", kd, 12)
        if (kp < 0).any() or (kd < 0).any():
            raise ValueError(f"kp, kd: expected gains >= 0, got kp {kp.tolist()} and kd {kd.tolist()}")
        c, m, d, mujoco = self.conditions, self.model, self.data, self._mujoco
        gain = kp * c.gain_scale
        damping = kd * c.gain_scale + c.joint_damping
        m.actuator_gainprm[:, 0] = gain
        m.actuator_biasprm[:, 1] = -gain
        m.actuator_biasprm[:, 2] = -damping
        if self._next_push is not None and self._control_steps == self._next_push:
            lo, hi = c.push_velocity
            speed = lo + self._rng.random() * (hi - lo)
            heading = 2.0 * np.pi * self._rng.random()
            self._pending_push = self._pending_push + speed * np.array([np.cos(heading), np.sin(heading), 0.0])
            self._schedule_push()
        # The state's position and velocity stages are computed (`mj_forward` after the last
        # step, for the sensors) unless a push has changed the velocity since.
        forwarded = True
        if self._pending_push.any():
            d.qvel[0:3] += self._pending_push
            self._pending_push = np.zeros(3)
            forwarded = False
        # The PD acts on the measured angle q + bias: the targets shifted by -bias.
        self._queue.append((self._step_index + self._latency_steps, targets - c.encoder_bias))
        torque = np.zeros(12)
        for j in range(self.substeps):
            while self._queue and self._queue[0][0] <= self._step_index:
                d.ctrl[:] = self._queue.popleft()[1]
            if self.torque_speed_curve:
                lo, hi = torque_bounds(self._efforts, self.velocity_limits, d.qvel[self._joint_dof])
                m.actuator_forcerange[:, 0] = lo
                m.actuator_forcerange[:, 1] = hi
            if j == 0 and forwarded:
                mujoco.mj_step2(m, d)  # the actuation onwards; positions and velocities are done
            else:
                mujoco.mj_step(m, d)
            self._step_index += 1
            torque += d.actuator_force
        self._torque = torque / self.substeps
        # The sensors (and contacts) of the state reached, not of the one before the last step.
        mujoco.mj_forward(m, d)
        self._control_steps += 1
        return self.sensors()

    # ----------------------------------------------------------------- readings
    def _noise(self, scale: float, n: int) -> np.ndarray:
        if scale == 0.0:
            return np.zeros(n)
        if self.conditions.noise_distribution == "gaussian":
            return scale * self._rng.standard_normal(n)
        return scale * self._rng.uniform(-1.0, 1.0, n)

    def sensors(self) -> dict[str, np.ndarray]:
        """The sensor record now (a new draw of the sensor noise)."""
        c, d = self.conditions, self.data
        quat = d.qpos[3:7].copy()
        if c.noise_tilt > 0.0 or c.noise_yaw > 0.0:
            tilt = self._noise(c.noise_tilt, 2)
            error = np.r_[tilt, self._noise(c.noise_yaw, 1)]
            quat = _quat_mul(quat, _rotvec_quat(error))
            quat /= np.linalg.norm(quat)
        g0, gn = self._gyro
        a0, an = self._accel
        return {
            "imu_quat": quat,
            "gyro": d.sensordata[g0:g0 + gn].copy() + self._noise(c.noise_gyro, 3),
            "accel": d.sensordata[a0:a0 + an].copy(),
            "q": d.qpos[self._joint_qpos].copy() + c.encoder_bias + self._noise(c.noise_q, 12),
            "dq": d.qvel[self._joint_dof].copy() + self._noise(c.noise_dq, 12),
            "foot_contact": d.sensordata[self._touch] > 0.0,
        }

    def _foot_positions(self) -> np.ndarray:
        d = self.data
        rot = d.xmat[self._feet].reshape(-1, 3, 3)
        return d.xpos[self._feet] + rot @ np.asarray(FOOT_OFFSET)

    def trunk_contact(self) -> bool:
        """The trunk's collision geometry touches the floor."""
        d = self.data
        for i in range(d.ncon):
            g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
            other = g2 if g1 == self._floor else g1 if g2 == self._floor else None
            if other in self._trunk_geoms and d.contact.dist[i] <= 0.0:
                return True
        return False

    def truth(self) -> dict[str, Any]:
        """What only the simulator knows, after the last step: `base_pos` (3,) m,
        `base_quat` (4,) w x y z, `base_lin_vel` (3,) m/s world frame, `base_ang_vel` (3,)
        rad/s trunk frame, `joint_pos`, `joint_vel` (12,) true, `joint_torque` (12,) N·m
        (the mean over the control step), `foot_pos` (4, 3) foot-sphere centres, `foot_contact`
        (4,), `trunk_contact` (bool)."""
        d = self.data
        return {
            "base_pos": d.qpos[0:3].copy(),
            "base_quat": d.qpos[3:7].copy(),
            "base_lin_vel": d.qvel[0:3].copy(),
            "base_ang_vel": d.qvel[3:6].copy(),
            "joint_pos": d.qpos[self._joint_qpos].copy(),
            "joint_vel": d.qvel[self._joint_dof].copy(),
            "joint_torque": self._torque.copy(),
            "foot_pos": self._foot_positions(),
            "foot_contact": d.sensordata[self._touch] > 0.0,
            "trunk_contact": self.trunk_contact(),
        }

    def foot_slip(self) -> np.ndarray:
        """Horizontal travel (4,), m, of each foot touching the floor since the last call (as
        the rapier env's `info["foot_slip"]`: zero for a foot in the air)."""
        now = self._foot_positions()
        contact = self.data.sensordata[self._touch] > 0.0
        slip = np.where(contact, np.linalg.norm(now[:, :2] - self._feet_before[:, :2], axis=1), 0.0)
        self._feet_before = now
        return slip
