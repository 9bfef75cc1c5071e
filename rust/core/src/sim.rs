//! One rapier3d world per robot: flat ground, the A1, PD position control.
//!
//! Units: metres, radians, seconds; world frame z up. By default rapier steps the robot as
//! twelve revolute impulse joints between thirteen rigid bodies; it can also be one rapier
//! multibody, whose motors run in `ForceBased` mode, or be stepped by the project's own
//! reduced-coordinate solver ([`crate::articulated`]; rapier then only holds the bodies).
//! Every model applies the PD law `τ = kp (q* − q) − kd q̇` with the damping implicit,
//! clipped to the URDF effort.
//!
//! The default settings are the fastest the sweep (benchmarks/sim_sweep.py) found within
//! every fidelity tolerance against the converged MuJoCo reference; docs/physics.md has the
//! table, the reasons behind each setting and the profile.

use crate::actuator;
use crate::articulated::{self, Articulated};
use crate::error::{check_finite, check_len, Error, Result};
use crate::kinematics::Leg;
use crate::model::{Geometry, Model};
use crate::spec::{self, float, float_above, int, short, Kind, SettingValue, Settings, Value};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

/// The standing pose ([`kinematics::STANDING_POSE`](crate::kinematics::STANDING_POSE)) for
/// all twelve joints.
pub fn standing_pose() -> [f64; 12] {
    std::array::from_fn(|i| crate::kinematics::STANDING_POSE[i % 3])
}

/// How the twelve joints are simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum JointModel {
    /// Reduced coordinates: one rapier multibody, the joints exact by construction.
    Multibody,
    /// Thirteen free rigid bodies held together by impulse-joint constraints.
    Impulse,
    /// Our own reduced-coordinate solver ([`crate::articulated`]): the mass matrix factored
    /// once per substep with the PD damping folded in, rows only for contacts and limits.
    /// rapier only holds the bodies for queries; it is not stepped.
    Articulated,
    /// One rapier multibody whose motors act in its dynamics (`Multibody::set_implicit_motors`,
    /// a vendored patch): the PD damping folded into the augmented mass, one Cholesky
    /// factorisation per substep, solver rows only for contacts and limits. rapier steps it.
    /// The declared default (`SimConfig`'s `joint_model`).
    #[default]
    MultibodyImplicit,
}

crate::choice_setting!(JointModel {
    JointModel::Multibody => "multibody",
    JointModel::Impulse => "impulse",
    JointModel::Articulated => "articulated",
    JointModel::MultibodyImplicit => "multibody_implicit",
});

impl JointModel {
    /// Parses [`JointModel::name`].
    pub fn parse(name: &str) -> Result<Self> {
        let s = SimConfig::setting("joint_model").expect("declared");
        JointModel::from_value(&Value::Str(name.into()), s)
    }
}

/// A joint turning faster than this many times its motor's velocity limit is beyond the
/// physical bounds ([`Robot::within_physical_bounds`]). The motors brake with their whole
/// effort past the limit, but a leg's weight and its impacts can still back-drive a joint past
/// it: at most 2.4 times (the default, at `kd` 0 under sine targets), 1.6 times (the
/// motor-row multibody) and 1.5 times (articulated) over the corners of the declared ranges
/// (`rust/core/tests/stability.rs`), 1.38 times under limit-to-limit targets at the default
/// gains, on impacts with the foot on the ground (`examples/joint_speeds.rs`).
pub const JOINT_SPEED_BOUND: f64 = 3.0;

/// Height of the trunk origin of a robot standing in `standing_pose` ([`Robot::standing`]), m.
pub const STAND_HEIGHT: f64 = 0.32;

/// A trunk origin higher than this is beyond the physical bounds, m.
pub const MAX_BASE_HEIGHT: f64 = 2.0;

/// Physics steps a control step may take at most, so that one `step` stays bounded in time.
pub const MAX_SUBSTEPS_PER_CONTROL_STEP: usize = 4096;

crate::settings! {
    /// Physics and control settings of a simulator.
    ///
    /// The defaults are the fastest the sweep (benchmarks/sim_sweep.py) found within every
    /// tolerance of the converged MuJoCo reference; docs/physics.md has the table.
    pub struct SimConfig [spec::Group::Physics] {
        nested {}
        /// Physics step: one collision detection and `solver_iterations` solver substeps.
        physics_dt: f64 = 0.02, float_above(0.0, 0.02), "s";
        /// Control step: one env step advances this much time (a whole multiple of physics_dt).
        control_dt: f64 = 0.02, float(0.001, 0.2), "s";
        /// Joint stiffness of the PD position controllers.
        kp: f64 = 60.0, float(0.0, 1000.0), "N·m/rad";
        /// Joint damping of the PD position controllers.
        kd: f64 = 2.0, float(0.0, 100.0), "N·m·s/rad";
        /// Coulomb friction coefficient of ground and robot.
        friction: f64 = 1.0, float(0.0, 10.0), "";
        /// Gravity magnitude, pointing down -z.
        gravity: f64 = 9.81, float(0.0, 100.0), "m/s²";
        /// Solver substeps per physics step (rapier num_solver_iterations; articulated too).
        solver_iterations: usize = 4, int(1, 64), "";
        /// PGS sweeps per solver substep (rapier num_internal_pgs_iterations; articulated too).
        pgs_iterations: usize = 4, int(1, 256), "";
        /// Natural frequency of the ground contacts (rapier's contact softness).
        contact_frequency: f64 = 100.0, float(1.0, 10000.0), "Hz";
        /// Damping ratio of the ground contacts.
        contact_damping_ratio: f64 = 1.0, float_above(0.0, 100.0), "";
        /// Gap within which the narrow phase makes a contact a solver row before it touches
        /// (rapier's prediction distance; the articulated solver uses its own 5 mm).
        contact_prediction: f64 = 0.013, float(0.0, 0.1), "m";
        /// Contacts within `contact_prediction` for every link; off, only the feet get them and
        /// the other links' contacts become solver rows once they touch (the calves' lower ends
        /// sit 12.5–15 mm above the floor when the robot stands, so they would be rows every
        /// step that never act).
        speculative_links: bool = false, Kind::Bool, "";
        /// rapier's per-point Coulomb friction instead of its simplified model.
        coulomb_friction: bool = true, Kind::Bool, "";
        /// Joint model: rapier impulse joints between 13 bodies, one rapier multibody (motor
        /// rows, or motors in its dynamics), or the articulated solver (reduced coordinates
        /// outside rapier).
        joint_model: JointModel = JointModel::MultibodyImplicit, Kind::Choice(JointModel::NAMES), "";
        /// rapier's contact recycling between narrow-phase updates.
        contact_recycling: bool = true, Kind::Bool, "";
        /// PD spring on the measured angle, damping implicit (else rapier's backward-Euler motor;
        /// multibody_implicit and articulated always apply the former).
        explicit_pd_spring: bool = true, Kind::Bool, "";
        /// Torque–speed curve of the motors: the torque in the direction of motion falls
        /// linearly from the effort limit at rest to zero at the model file's velocity limit
        /// (braking keeps the whole effort).
        torque_speed_curve: bool = true, Kind::Bool, "";
        /// Reflected rotor inertia of each joint's motor (MuJoCo's `armature`): the rotor's
        /// inertia times the gear ratio squared, added to the joint's diagonal of the mass
        /// matrix (the multibody and articulated models; impulse joints, whose free bodies
        /// have no joint coordinate to carry it, have none).
        armature: f64 = 0.01, float(0.0, 1.0), "kg·m²";
    }
}

impl SimConfig {
    /// rapier's impulse joints (twelve revolute joints between 13 rigid bodies) at the setting
    /// that holds every fidelity tolerance: 8 substeps of 16 PGS sweeps, 200 Hz contacts,
    /// rapier's 2 cm prediction distance (docs/physics.md).
    pub fn impulse_joints() -> Self {
        SimConfig {
            joint_model: JointModel::Impulse,
            solver_iterations: 8,
            pgs_iterations: 16,
            contact_frequency: 200.0,
            contact_prediction: 0.02,
            ..SimConfig::default()
        }
    }

    /// Physics steps per control step; fails unless the control step is a whole multiple.
    pub fn substeps(&self) -> Result<usize> {
        self.validate()?;
        Ok((self.control_dt / self.physics_dt).round() as usize)
    }

    /// The damping handed to rapier's motors (see [`SimConfig::explicit_pd_spring`]).
    ///
    /// rapier's ForceBased motor is backward Euler in both terms, `kp (q* − q_{n+1}) − kd
    /// q̇_{n+1}` with `q_{n+1} = q_n + h q̇_{n+1}`, i.e. `kd + kp h` of damping. With
    /// `explicit_pd_spring` the law is `kp (q* − q_n) − kd q̇_{n+1}` (MuJoCo's implicitfast,
    /// and a real PD loop acting on the measured state), so rapier is handed `kd − kp h`
    /// (h = physics_dt / solver_iterations, floored at 0).
    pub fn motor_damping(&self) -> f64 {
        self.motor_damping_for(self.kp, self.kd)
    }

    /// [`SimConfig::motor_damping`] for a joint with gains `kp`, `kd`.
    pub fn motor_damping_for(&self, kp: f64, kd: f64) -> f64 {
        if self.joint_model == JointModel::MultibodyImplicit {
            // Its motors are already spring-explicit, damping-implicit.
            kd
        } else if self.explicit_pd_spring {
            (kd - kp * self.solver_substep()).max(0.0)
        } else {
            kd
        }
    }

    /// Each joint's motor velocity limit (the model file's), or `None` without the
    /// torque–speed curve.
    pub fn motor_velocity_limits(&self, model: &Model) -> [Option<f64>; 12] {
        std::array::from_fn(|i| self.torque_speed_curve.then_some(model.joints[i].velocity))
    }

    /// Length of one solver substep, s: `physics_dt / solver_iterations`.
    pub fn solver_substep(&self) -> f64 {
        self.physics_dt / self.solver_iterations.max(1) as f64
    }

    /// Checks every setting against its declared range and the ones that depend on each other.
    pub fn validate(&self) -> Result<()> {
        for s in Self::OWN_SETTINGS {
            let v = self.get(s.name).expect("declared");
            let mut probe = *self;
            probe.set(s.name, &v)?;
        }
        let ratio = self.control_dt / self.physics_dt;
        let n = ratio.round();
        if (ratio - n).abs() > 1e-6 * ratio.max(1.0) || n < 1.0 {
            return Err(Error::OutOfRange {
                name: "control_dt".into(),
                expected: format!("a whole multiple of physics_dt = {}", short(self.physics_dt)),
                got: format!("{} ({} physics steps)", short(self.control_dt), short(ratio)),
            });
        }
        let work = n as usize * self.solver_iterations;
        if work > MAX_SUBSTEPS_PER_CONTROL_STEP {
            return Err(Error::OutOfRange {
                name: "physics_dt".into(),
                expected: format!(
                    "at most {MAX_SUBSTEPS_PER_CONTROL_STEP} solver substeps per control step \
                     ((control_dt / physics_dt) x solver_iterations)"
                ),
                got: format!("{} ({work} substeps)", short(self.physics_dt)),
            });
        }
        Ok(())
    }
}

/// The measured state of one robot, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RobotState {
    /// Trunk origin position, m.
    pub base_pos: [f64; 3],
    /// Trunk orientation quaternion, order (w, x, y, z).
    pub base_quat: [f64; 4],
    /// Trunk centre-of-mass velocity, m/s, world frame.
    pub base_linvel: [f64; 3],
    /// Trunk angular velocity, rad/s, world frame.
    pub base_angvel: [f64; 3],
    /// Joint angles, rad.
    pub joint_pos: [f64; 12],
    /// Joint velocities, rad/s.
    pub joint_vel: [f64; 12],
    /// PD torque at the end of the step, clipped to the effort limits, N·m.
    pub joint_torque: [f64; 12],
    /// Whether each foot sphere (FR, FL, RR, RL) touches the ground.
    pub foot_contact: [bool; 4],
}

impl RobotState {
    /// The first non-finite field, as its name and value, if any.
    pub fn first_non_finite(&self) -> Option<(&'static str, f64)> {
        let fields: [(&'static str, &[f64]); 7] = [
            ("base_pos", &self.base_pos),
            ("base_quat", &self.base_quat),
            ("base_linvel", &self.base_linvel),
            ("base_angvel", &self.base_angvel),
            ("joint_pos", &self.joint_pos),
            ("joint_vel", &self.joint_vel),
            ("joint_torque", &self.joint_torque),
        ];
        fields
            .iter()
            .find_map(|(name, v)| v.iter().find(|x| !x.is_finite()).map(|&x| (*name, x)))
    }
}

/// Trunk heights accepted at construction or reset, m: above the ground, below 10 m.
pub const BASE_HEIGHT_RANGE: (f64, f64) = (0.1, 10.0);
/// How far outside its limits a starting joint angle may be (rounding), rad.
pub const JOINT_POS_TOLERANCE: f64 = 1e-6;
/// Largest horizontal trunk offset from the origin accepted, m (the ground is 100 m wide).
pub const MAX_BASE_OFFSET: f64 = 40.0;

const ROBOT_GROUP: Group = Group::GROUP_1;
/// Margin, rad, inside which a joint limit is handed to the solver (see [`Robot::step`]).
const LIMIT_GUARD: f64 = 0.05;
const GROUND_GROUP: Group = Group::GROUP_2;

fn to_f32(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn iso_to_pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        to_f32(&iso.translation.vector),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

fn pose_to_iso(pose: &Pose) -> Isometry3<f64> {
    let t = pose.translation;
    let r = pose.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}

/// Per-joint actuator parameters of one robot (the nominal ones come from [`SimConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Actuators {
    /// PD stiffness per joint, N·m/rad.
    pub kp: [f64; 12],
    /// PD damping per joint, N·m·s/rad.
    pub kd: [f64; 12],
    /// Coulomb friction torque per joint, N·m (a velocity row capped at this torque).
    pub friction: [f64; 12],
    /// Solver substeps between a target being set and it acting.
    pub delay_substeps: usize,
}

impl Actuators {
    /// Every joint with the config's gains, no friction, no delay.
    pub fn nominal(config: &SimConfig) -> Self {
        Actuators {
            kp: [config.kp; 12],
            kd: [config.kd; 12],
            friction: [0.0; 12],
            delay_substeps: 0,
        }
    }
}

/// Refuses gains, friction, a trunk pose or joint angles a robot cannot be built with.
fn check_build_inputs(
    model: &Model,
    config: &SimConfig,
    base_pos: [f64; 3],
    q: &[f64; 12],
    actuators: &Actuators,
) -> Result<()> {
    for (name, v) in [
        ("kp", &actuators.kp),
        ("kd", &actuators.kd),
        ("joint_friction", &actuators.friction),
    ] {
        if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
            return Err(Error::OutOfRange {
                name: name.into(),
                expected: "finite non-negative values for every joint".into(),
                got: crate::model::short(*x),
            });
        }
    }
    check_joint_friction(
        config.joint_model,
        actuators.friction.iter().fold(0.0, |a: f64, b| a.max(*b)),
    )?;
    check_finite("base_pos", &base_pos)?;
    check_finite("joint_pos", q)?;
    let (lo, hi) = BASE_HEIGHT_RANGE;
    if !(lo..=hi).contains(&base_pos[2]) {
        return Err(Error::OutOfRange {
            name: "base_height".into(),
            expected: format!("a trunk height in [{lo}, {hi}] m"),
            got: crate::model::short(base_pos[2]),
        });
    }
    if base_pos[0].abs().max(base_pos[1].abs()) > MAX_BASE_OFFSET {
        return Err(Error::OutOfRange {
            name: "base_pos".into(),
            expected: format!("|x|, |y| <= {MAX_BASE_OFFSET} m"),
            got: format!(
                "({}, {})",
                crate::model::short(base_pos[0]),
                crate::model::short(base_pos[1])
            ),
        });
    }
    // Joint angles outside the range would start the robot inside a limit (and a
    // multibody far outside it diverges): refuse them rather than guess.
    for (i, j) in model.joints.iter().enumerate() {
        if !(j.lower - JOINT_POS_TOLERANCE..=j.upper + JOINT_POS_TOLERANCE).contains(&q[i]) {
            return Err(Error::OutOfRange {
                name: format!("joint_pos[{i}] ({})", j.name),
                expected: format!(
                    "an angle within the joint limits [{}, {}] rad",
                    crate::model::short(j.lower),
                    crate::model::short(j.upper)
                ),
                got: crate::model::short(q[i]),
            });
        }
    }
    Ok(())
}

/// An empty rapier world with the config's gravity, time step, solver and contact settings.
fn new_world(config: &SimConfig) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -config.gravity as f32);
    let p = &mut world.integration_parameters;
    p.dt = config.physics_dt as f32;
    p.num_solver_iterations = config.solver_iterations;
    p.num_internal_pgs_iterations = config.pgs_iterations;
    p.static_contact_softness = SpringCoefficients::new(
        config.contact_frequency as f32,
        config.contact_damping_ratio as f32,
    );
    p.friction_model = if config.coulomb_friction {
        FrictionModel::Coulomb
    } else {
        FrictionModel::Simplified
    };
    p.contact_recycling = config.contact_recycling;
    // rapier's length unit is 1 m here, so this is the distance itself.
    p.normalized_prediction_distance = config.contact_prediction as f32;
    // The robot never moves fast enough to tunnel through a 1 m thick floor.
    p.max_ccd_substeps = 0;
    world
}

/// Colliders in `member` that touch only colliders in `filter`.
fn collision_groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// Inserts the ground and returns its collider.
fn insert_ground(world: &mut PhysicsWorld, config: &SimConfig) -> ColliderHandle {
    let ground_body = world.bodies.insert(RigidBodyBuilder::fixed());
    // A 1 m thick slab rather than a halfspace: the same contacts, and 0.6 % fewer
    // instructions per W1 step (docs/physics.md).
    world.colliders.insert_with_parent(
        ColliderBuilder::cuboid(50.0, 50.0, 0.5)
            .translation(Vector::new(0.0, 0.0, -0.5))
            .friction(config.friction as f32)
            .collision_groups(collision_groups(GROUND_GROUP, ROBOT_GROUP)),
        ground_body,
        &mut world.bodies,
    )
}

/// Link poses by forward kinematics of the URDF tree from the trunk at `root_pose`, so the
/// bodies start where the multibody coordinates put them.
fn link_poses(model: &Model, root_pose: &Isometry3<f64>, q: &[f64; 12]) -> Vec<Isometry3<f64>> {
    let mut poses = vec![*root_pose; model.links.len()];
    for (i, j) in model.joints.iter().enumerate() {
        let rot = UnitQuaternion::from_scaled_axis(j.axis * q[i]);
        poses[j.child] = poses[j.parent] * Translation3::from(j.origin) * rot;
    }
    poses
}

/// The links' rigid bodies and the colliders the robot reads back.
struct LinkBodies {
    links: Vec<RigidBodyHandle>,
    /// Foot sphere of each leg (FR, FL, RR, RL).
    feet: [ColliderHandle; 4],
    trunk_colliders: Vec<ColliderHandle>,
}

/// The rapier collider builder of one URDF collision shape and its rotation in the link frame.
fn collider_shape(geometry: &Geometry) -> (ColliderBuilder, UnitQuaternion<f64>) {
    // rapier's cylinder runs along y, URDF's along z.
    match *geometry {
        Geometry::Box { size } => (
            ColliderBuilder::cuboid(size.x as f32 / 2.0, size.y as f32 / 2.0, size.z as f32 / 2.0),
            UnitQuaternion::identity(),
        ),
        Geometry::Cylinder { radius, length } => (
            ColliderBuilder::cylinder(length as f32 / 2.0, radius as f32),
            UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
        ),
        Geometry::Sphere { radius } => (ColliderBuilder::ball(radius as f32), UnitQuaternion::identity()),
    }
}

/// Inserts one dynamic body per link at `poses`, with the model's inertials and collision shapes.
fn insert_links(
    world: &mut PhysicsWorld,
    model: &Model,
    config: &SimConfig,
    poses: &[Isometry3<f64>],
) -> Result<LinkBodies> {
    let mut links = Vec::with_capacity(model.links.len());
    // Foot sphere of each link, if any (the model has one on each calf and no other).
    let mut link_feet = vec![None; model.links.len()];
    let mut trunk_colliders = Vec::new();
    for (index, (link, pose)) in model.links.iter().zip(poses).enumerate() {
        let inertia = link.inertial.inertia.map(|v| v as f32);
        let mprops = MassProperties::with_inertia_matrix(
            to_f32(&link.inertial.com),
            link.inertial.mass as f32,
            Matrix::from_cols_array(&[
                inertia[(0, 0)],
                inertia[(1, 0)],
                inertia[(2, 0)],
                inertia[(0, 1)],
                inertia[(1, 1)],
                inertia[(2, 1)],
                inertia[(0, 2)],
                inertia[(1, 2)],
                inertia[(2, 2)],
            ]),
        );
        let body = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(iso_to_pose(pose))
                .additional_mass_properties(mprops)
                // Awake always: W1 and the task never rest long, and sleeping saved nothing
                // measurable (docs/physics.md).
                .can_sleep(false)
                // rapier leaves ω × Iω out of free rigid bodies by default; the impulse
                // model's links need it (a multibody computes its own).
                .gyroscopic_forces_enabled(config.joint_model == JointModel::Impulse),
        );
        for col in &link.collisions {
            let (builder, shape_rot) = collider_shape(&col.geometry);
            let local = Isometry3::from_parts(
                Translation3::from(col.xyz),
                UnitQuaternion::from_rotation_matrix(&col.rotation) * shape_rot,
            );
            let handle = world.colliders.insert_with_parent(
                builder
                    .position(iso_to_pose(&local))
                    .density(0.0)
                    .friction(config.friction as f32)
                    .collision_groups(collision_groups(ROBOT_GROUP, GROUND_GROUP)),
                body,
                &mut world.bodies,
            );
            if matches!(col.geometry, Geometry::Sphere { .. }) {
                link_feet[index] = Some(handle);
            } else if !config.speculative_links {
                world.colliders[handle].set_active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS);
            }
            if index == 0 {
                trunk_colliders.push(handle);
            }
        }
        links.push(body);
    }
    let mut feet = [ColliderHandle::invalid(); 4];
    for (k, foot) in feet.iter_mut().enumerate() {
        let calf = &model.joints[3 * k + 2];
        *foot = link_feet[calf.child].ok_or_else(|| {
            Error::Model(format!(
                "link {}: expected a foot sphere, got none",
                model.links[calf.child].name
            ))
        })?;
    }
    Ok(LinkBodies {
        links,
        feet,
        trunk_colliders,
    })
}

/// Inserts the twelve joints of the config's joint model, their PD motors holding `q`.
fn insert_joints(
    world: &mut PhysicsWorld,
    model: &Model,
    config: &SimConfig,
    links: &[RigidBodyHandle],
    root_pose: Isometry3<f64>,
    q: &[f64; 12],
    actuators: &Actuators,
) -> Result<Joints> {
    let efforts = model.efforts();
    let max_velocity = config.motor_velocity_limits(model);
    let builders = model.joints.iter().enumerate().map(|(i, j)| {
        let mut joint: GenericJoint = RevoluteJointBuilder::new(to_f32(&j.axis).normalize())
            .local_anchor1(to_f32(&j.origin))
            .local_anchor2(Vector::ZERO)
            .limits([j.lower as f32, j.upper as f32])
            .motor_model(MotorModel::ForceBased)
            .motor_position(
                q[i] as f32,
                actuators.kp[i] as f32,
                config.motor_damping_for(actuators.kp[i], actuators.kd[i]) as f32,
            )
            .motor_max_force(efforts[i] as f32)
            .build()
            .into();
        // The torque-speed curve: in the multibody's dynamics, or on the motor rows (rebuilt
        // every substep from the joint's rate).
        joint.set_motor_max_velocity(JointAxis::AngX, max_velocity[i].map_or(0.0, |v| v as f32));
        joint
    });
    Ok(match config.joint_model {
        JointModel::Multibody | JointModel::MultibodyImplicit => {
            let mut handles = Vec::with_capacity(12);
            for (j, joint) in model.joints.iter().zip(builders) {
                let handle = world
                    .multibody_joints
                    .insert(links[j.parent], links[j.child], joint, true)
                    .ok_or_else(|| Error::Model(format!("joint {} closes a loop", j.name)))?;
                handles.push(handle);
            }
            let handles: [MultibodyJointHandle; 12] = handles.try_into().expect("12 joints");
            // rapier gives every free angular dof of a multibody a default damping of
            // 0.1 N·m·s/rad: the trunk's three rotations (a drag against the world frame
            // that no real robot has) and each revolute joint (5 % on top of kd). The
            // only joint damping wanted is the PD's kd, so all of it goes.
            let (mb, _) = world.multibody_joints.get_mut(handles[0]).expect("joint exists");
            mb.damping_mut().fill(0.0);
            let dofs: Vec<usize> = handles
                .iter()
                .map(|&h| {
                    let (mb, link_id) = world.multibody_joints.get(h).expect("joint exists");
                    mb.link(link_id).expect("link exists").assembly_id()
                })
                .collect();
            let (mb, _) = world.multibody_joints.get_mut(handles[0]).expect("joint exists");
            for dof in dofs {
                mb.armature_mut()[dof] = config.armature as f32;
            }
            let implicit = config.joint_model == JointModel::MultibodyImplicit;
            mb.set_implicit_motors(implicit);
            Joints::Multibody(handles)
        }
        JointModel::Impulse => {
            // The bodies already sit where forward kinematics puts them.
            let handles: Vec<_> = model
                .joints
                .iter()
                .zip(builders)
                .map(|(j, joint)| {
                    world
                        .impulse_joints
                        .insert(links[j.parent], links[j.child], joint, true)
                })
                .collect();
            Joints::Impulse(handles.try_into().expect("12 joints"))
        }
        JointModel::Articulated => Joints::Articulated(Box::new(Articulated::new(model, root_pose, q))),
    })
}

/// Joint friction: a second, otherwise free joint on the same axis whose velocity row
/// holds the joint still up to the friction torque.
fn insert_joint_friction(
    world: &mut PhysicsWorld,
    model: &Model,
    links: &[RigidBodyHandle],
    friction: &[f64; 12],
) {
    for (i, j) in model.joints.iter().enumerate() {
        if friction[i] > 0.0 {
            let axis = to_f32(&j.axis).normalize();
            let joint = GenericJointBuilder::new(JointAxesMask::empty())
                .local_axis1(axis)
                .local_axis2(axis)
                .local_anchor1(to_f32(&j.origin))
                .local_anchor2(Vector::ZERO)
                .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                .motor_velocity(JointAxis::AngX, 0.0, JOINT_FRICTION_DAMPING)
                .motor_max_force(JointAxis::AngX, friction[i] as f32);
            world
                .impulse_joints
                .insert(links[j.parent], links[j.child], joint, true);
        }
    }
}

/// The contact hook of the colliders that get no speculative contacts
/// (`SimConfig::speculative_links` off: every link but the feet): a contact point is a solver
/// row only once it touches.
struct TouchingOnly;

impl PhysicsHooks for TouchingOnly {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        if let Some(manifold) = context.rigid_mut() {
            manifold.solver_contacts.retain(|c| c.dist <= 0.0);
        }
    }
}

/// Moment of inertia of joint `i`'s child link about the joint axis, kg·m².
fn child_inertia_about_axis(model: &Model, i: usize) -> f64 {
    let j = &model.joints[i];
    let link = &model.links[j.child].inertial;
    let c = link.com;
    let about_origin =
        link.inertia + link.mass * (nalgebra::Matrix3::identity() * c.norm_squared() - c * c.transpose());
    (j.axis.transpose() * about_origin * j.axis)[0]
}

/// Refuses joint friction (largest torque `max_friction`, N·m) with the articulated model,
/// whose solver has no joint friction rows.
pub fn check_joint_friction(joint_model: JointModel, max_friction: f64) -> Result<()> {
    if joint_model == JointModel::Articulated && max_friction > 0.0 {
        return Err(Error::OutOfRange {
            name: "joint_friction".into(),
            expected: "0 with joint_model=\"articulated\" (its solver has no joint friction rows)".into(),
            got: crate::model::short(max_friction),
        });
    }
    Ok(())
}

/// Damping of the velocity row that models a joint's Coulomb friction: stiff enough to hold
/// the joint still below the friction torque, N·m·s/rad.
const JOINT_FRICTION_DAMPING: f32 = 1000.0;

/// The joint handles of either joint model.
#[derive(Clone, Serialize, Deserialize)]
enum Joints {
    Multibody([MultibodyJointHandle; 12]),
    Impulse([ImpulseJointHandle; 12]),
    Articulated(Box<Articulated>),
}

/// A robot's rapier world: everything that carries over from one step to the next.
///
/// A clone or a deserialised copy gets fresh pipelines: rapier keeps only per-step workspace
/// in them (its own serialisation skips them too), and a robot restored this way steps on
/// bit for bit as the original does (`rust/core/src/snapshot.rs` tests it for every joint
/// model).
#[derive(Serialize, Deserialize)]
#[serde(transparent)]
struct World(PhysicsWorld);

impl Clone for World {
    fn clone(&self) -> Self {
        let w = &self.0;
        World(PhysicsWorld {
            gravity: w.gravity,
            integration_parameters: w.integration_parameters,
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: w.islands.clone(),
            broad_phase: w.broad_phase.clone(),
            narrow_phase: w.narrow_phase.clone(),
            bodies: w.bodies.clone(),
            colliders: w.colliders.clone(),
            impulse_joints: w.impulse_joints.clone(),
            multibody_joints: w.multibody_joints.clone(),
            soft_bodies: w.soft_bodies.clone(),
            ccd_solver: w.ccd_solver.clone(),
        })
    }
}

impl std::ops::Deref for World {
    type Target = PhysicsWorld;
    fn deref(&self) -> &PhysicsWorld {
        &self.0
    }
}

impl std::ops::DerefMut for World {
    fn deref_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.0
    }
}

/// One robot on flat ground in its own rapier world.
///
/// Cloning and serialising copy the whole state (see [`World`]): the copy steps on bit for
/// bit as the original does.
#[derive(Clone, Serialize, Deserialize)]
pub struct Robot {
    world: World,
    links: Vec<RigidBodyHandle>,
    joints: Joints,
    /// Parent and child link of each joint, and its axis (the same in both link frames).
    joint_links: [(usize, usize, Vector); 12],
    /// Joint angles and velocities after the last step (or construction).
    q: [f64; 12],
    qd: [f64; 12],
    feet: [ColliderHandle; 4],
    trunk_colliders: Vec<ColliderHandle>,
    ground: ColliderHandle,
    efforts: [f64; 12],
    lower: [f64; 12],
    upper: [f64; 12],
    /// The targets acting now (the commanded ones after the actuator delay).
    targets: [f64; 12],
    actuators: Actuators,
    /// Commanded targets not yet acting: (solver substep at which they act, targets).
    pending: std::collections::VecDeque<(u64, [f64; 12])>,
    /// Solver substeps simulated since construction.
    clock: u64,
    /// Moment of inertia of each joint's child link about the joint axis, kg·m².
    axis_inertia: [f64; 12],
    config: SimConfig,
    substeps: usize,
    model: Model,
    time: f64,
}

impl Robot {
    /// Builds a robot at rest in the standing pose, trunk level with its origin at
    /// `STAND_HEIGHT` above the floor (the W1 start; the task's reset moves it from there).
    pub fn standing(model: &Model, config: &SimConfig) -> Result<Self> {
        Robot::new(
            model,
            config,
            [0.0, 0.0, STAND_HEIGHT],
            UnitQuaternion::identity(),
            &standing_pose(),
        )
    }

    /// Builds a robot at rest: trunk at `base_pos` with orientation `base_rot`, joints at `q`.
    pub fn new(
        model: &Model,
        config: &SimConfig,
        base_pos: [f64; 3],
        base_rot: UnitQuaternion<f64>,
        q: &[f64; 12],
    ) -> Result<Self> {
        Self::with_actuators(model, config, base_pos, base_rot, q, &Actuators::nominal(config))
    }

    /// [`Robot::new`] with per-joint gains, joint friction and an actuator delay.
    pub fn with_actuators(
        model: &Model,
        config: &SimConfig,
        base_pos: [f64; 3],
        base_rot: UnitQuaternion<f64>,
        q: &[f64; 12],
        actuators: &Actuators,
    ) -> Result<Self> {
        let substeps = config.substeps()?;
        check_build_inputs(model, config, base_pos, q, actuators)?;
        let mut world = new_world(config);
        let ground = insert_ground(&mut world, config);
        let root_pose = Isometry3::from_parts(Translation3::from(Vector3::from(base_pos)), base_rot);
        let bodies = insert_links(&mut world, model, config, &link_poses(model, &root_pose, q))?;
        let joints = insert_joints(&mut world, model, config, &bodies.links, root_pose, q, actuators)?;
        if !matches!(joints, Joints::Articulated(_)) {
            insert_joint_friction(&mut world, model, &bodies.links, &actuators.friction);
        }
        let mut robot = Robot {
            world: World(world),
            links: bodies.links,
            joints,
            joint_links: std::array::from_fn(|i| {
                let j = &model.joints[i];
                (j.parent, j.child, to_f32(&j.axis).normalize())
            }),
            q: *q,
            qd: [0.0; 12],
            feet: bodies.feet,
            trunk_colliders: bodies.trunk_colliders,
            ground,
            efforts: model.efforts(),
            lower: std::array::from_fn(|i| model.joints[i].lower),
            upper: std::array::from_fn(|i| model.joints[i].upper),
            targets: *q,
            actuators: *actuators,
            pending: std::collections::VecDeque::new(),
            clock: 0,
            axis_inertia: std::array::from_fn(|i| child_inertia_about_axis(model, i)),
            config: *config,
            substeps,
            model: model.clone(),
            time: 0.0,
        };
        if let Joints::Multibody(handles) = &robot.joints {
            let handles = *handles;
            robot.set_joint_coordinates(&handles, q);
        }
        robot.update_joint_state();
        Ok(robot)
    }

    /// Moves the multibody coordinates to `q` (from zero, as built) and refreshes link poses.
    fn set_joint_coordinates(&mut self, joints: &[MultibodyJointHandle; 12], q: &[f64; 12]) {
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(joints[0])
            .expect("joint exists");
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (i, &h) in joints.iter().enumerate() {
            let (mb, link_id) = self.world.multibody_joints.get(h).expect("joint exists");
            let link = mb.link(link_id).expect("link exists");
            disp[link.assembly_id()] = q[i] as f32 - link.joint().coords()[3];
        }
        let world = &mut self.world.0;
        let (mb, _) = world.multibody_joints.get_mut(joints[0]).expect("joint exists");
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }

    /// Reads the joint angles and velocities out of the world into the cache.
    fn update_joint_state(&mut self) {
        match &self.joints {
            Joints::Multibody(handles) => {
                for (i, &h) in handles.iter().enumerate() {
                    let (mb, link_id) = self.world.multibody_joints.get(h).expect("joint exists");
                    let link = mb.link(link_id).expect("link exists");
                    self.q[i] = link.joint().coords()[3] as f64;
                    self.qd[i] = mb.joint_velocity(link)[0] as f64;
                }
            }
            Joints::Articulated(a) => {
                self.q = a.q;
                self.qd = a.qd;
            }
            Joints::Impulse(_) => {
                use std::f64::consts::{PI, TAU};
                for (i, &(parent, child, axis)) in self.joint_links.iter().enumerate() {
                    let p = &self.world.bodies[self.links[parent]];
                    let c = &self.world.bodies[self.links[child]];
                    let rel = p.rotation().inverse() * *c.rotation();
                    let s = rel.x * axis.x + rel.y * axis.y + rel.z * axis.z;
                    let angle = 2.0 * (s as f64).atan2(rel.w as f64);
                    // A relative rotation fixes the angle up to whole turns: take the one within
                    // half a turn of the middle of the joint's range (which spans less than a
                    // turn), continuous over the whole range. rapier's limit and motor rows
                    // measure it the same way (vendor/README.md).
                    let centre = 0.5 * (self.lower[i] + self.upper[i]);
                    self.q[i] = centre + (angle - centre + PI).rem_euclid(TAU) - PI;
                    let world_axis = *p.rotation() * axis;
                    self.qd[i] = world_axis.dot(c.angvel() - p.angvel()) as f64;
                }
            }
        }
    }

    /// The settings this robot was built with.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Simulated time since construction, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Sets the joint position targets, clipped to each joint's range `[lower, upper]`,
    /// and advances one control step.
    ///
    /// With an actuator delay of `d` solver substeps the targets act `d` substeps after this
    /// call: a physics step in which targets change is split at that substep into two rapier
    /// steps of the same substep length, one with the old targets and one with the new.
    pub fn step(&mut self, targets: &[f64; 12]) -> Result<()> {
        check_finite("joint_targets", targets)?;
        let targets: [f64; 12] = std::array::from_fn(|i| targets[i].clamp(self.lower[i], self.upper[i]));
        let iters = self.config.solver_iterations as u64;
        if self.actuators.delay_substeps == 0 {
            self.targets = targets;
            let near: [bool; 12] = std::array::from_fn(|i| self.limit_within_reach(i, &targets));
            for _ in 0..self.substeps {
                self.physics_step(&near, iters as usize);
            }
            self.clock += iters * self.substeps as u64;
        } else {
            let due = self.clock + self.actuators.delay_substeps as u64;
            self.pending.push_back((due, targets));
            // A limit is handed over if either the acting or the coming targets could reach it.
            let near: [bool; 12] = std::array::from_fn(|i| {
                self.limit_within_reach(i, &self.targets) || self.limit_within_reach(i, &targets)
            });
            for _ in 0..self.substeps {
                let end = self.clock + iters;
                while self.clock < end {
                    while let Some(&(at, t)) = self.pending.front() {
                        if at > self.clock {
                            break;
                        }
                        self.targets = t;
                        self.pending.pop_front();
                    }
                    let next = self.pending.front().map_or(end, |&(at, _)| at.min(end));
                    self.physics_step(&near, (next - self.clock) as usize);
                    self.clock = next;
                }
            }
        }
        self.update_joint_state();
        self.time += self.config.control_dt;
        Ok(())
    }

    /// One rapier step (or articulated step) of `iters` solver substeps with the acting
    /// targets; `near` says which joint limits the solver gets.
    fn physics_step(&mut self, near: &[bool; 12], iters: usize) {
        let targets = self.targets;
        let full = iters == self.config.solver_iterations;
        let motor = |i: usize| {
            let a = &self.actuators;
            (
                a.kp[i] as f32,
                self.config.motor_damping_for(a.kp[i], a.kd[i]) as f32,
            )
        };
        let gains: [(f32, f32); 12] = std::array::from_fn(motor);
        match &self.joints {
            Joints::Multibody(handles) => {
                for (i, &h) in handles.iter().enumerate() {
                    let (mb, link_id) = self.world.multibody_joints.get_mut(h).expect("joint exists");
                    let data = &mut mb.link_mut(link_id).expect("link exists").joint.data;
                    data.set_motor_position(JointAxis::AngX, targets[i] as f32, gains[i].0, gains[i].1);
                    // rapier solves a full multibody system for every limit constraint, active
                    // or not, so a limit is only handed to the solver when the joint could reach
                    // it within this control step.
                    data.limit_axes.set(JointAxesMask::ANG_X, near[i]);
                }
            }
            Joints::Impulse(handles) => {
                for (i, &h) in handles.iter().enumerate() {
                    let joint = self.world.impulse_joints.get_mut(h, false).expect("joint exists");
                    let data = &mut joint.data;
                    data.set_motor_position(JointAxis::AngX, targets[i] as f32, gains[i].0, gains[i].1);
                    // The same guard: an inactive limit is still a constraint row in every
                    // PGS sweep.
                    joint.data.limit_axes.set(JointAxesMask::ANG_X, near[i]);
                }
            }
            Joints::Articulated(_) => {}
        }
        if let Joints::Articulated(a) = &mut self.joints {
            let c = &self.config;
            let h = c.solver_substep();
            let omega = std::f64::consts::TAU * c.contact_frequency;
            let params = articulated::Params {
                gravity: c.gravity,
                friction: c.friction,
                kp: self.actuators.kp,
                kd: self.actuators.kd,
                max_velocity: c.motor_velocity_limits(&self.model),
                armature: c.armature,
                h,
                sweeps: c.pgs_iterations,
                erp_inv_dt: omega / (h * omega + 2.0 * c.contact_damping_ratio),
            };
            a.step(&params, iters, &targets);
        } else if full {
            self.world.step_with_events(&TouchingOnly, &());
        } else {
            let p = &mut self.world.integration_parameters;
            p.dt = (self.config.solver_substep() * iters as f64) as f32;
            p.num_solver_iterations = iters;
            self.world.step_with_events(&TouchingOnly, &());
            let p = &mut self.world.integration_parameters;
            p.dt = self.config.physics_dt as f32;
            p.num_solver_iterations = self.config.solver_iterations;
        }
    }

    /// Adds `dv` (m/s, world frame) to the velocity of every link: the whole robot is kicked,
    /// its joint rates unchanged.
    pub fn push(&mut self, dv: [f64; 3]) {
        let d = Vector::new(dv[0] as f32, dv[1] as f32, dv[2] as f32);
        match &mut self.joints {
            Joints::Articulated(a) => a.kick(Vector3::from(dv)),
            Joints::Impulse(_) => {
                for &h in &self.links {
                    let body = &mut self.world.bodies[h];
                    let v = body.linvel() + d;
                    body.set_linvel(v, true);
                }
            }
            Joints::Multibody(handles) => {
                // The root's free joint: its first three velocity coordinates are the trunk's
                // linear velocity.
                let world = &mut self.world.0;
                let (mb, _) = world.multibody_joints.get_mut(handles[0]).expect("joint exists");
                let mut v = mb.generalized_velocity_mut();
                for k in 0..3 {
                    v[k] += d[k];
                }
                mb.forward_kinematics(&world.bodies, true);
                mb.update_rigid_bodies(&mut world.bodies, true);
            }
        }
    }

    /// The per-joint actuator parameters.
    pub fn actuators(&self) -> &Actuators {
        &self.actuators
    }

    /// Whether joint `i` could reach one of its limits within the coming control step, so
    /// that the limit must be handed to the solver.
    ///
    /// rapier solves every limit constraint of a multibody as a full multibody system, active
    /// or not, and an impulse joint's inactive limit is still a row in every PGS sweep, so a
    /// limit is only handed over near it. Near enough is what the joint can travel in a
    /// control step `h`: `|q̇| h + a h² / 2` plus a margin, with `a` the largest acceleration
    /// the PD motor can give it, `min(effort, kp |q* − q| + kd |q̇|) / I`, and `I` the child
    /// link's own moment of inertia about the joint axis (a lower bound of what the joint
    /// moves). Without the acceleration term a joint starting from rest far from its limit
    /// could reach it at speed within the step with no limit row, and overshoot it by up to
    /// 0.74 rad under bang-bang targets (benchmarks/limit_overshoot.py, docs/robustness.md).
    fn limit_within_reach(&self, i: usize, targets: &[f64; 12]) -> bool {
        let (q, qd, h) = (self.q[i], self.qd[i], self.config.control_dt);
        let pd = self.actuators.kp[i] * (targets[i] - q).abs() + self.actuators.kd[i] * qd.abs();
        let accel = pd.min(self.efforts[i]) / self.axis_inertia[i];
        let reach = qd.abs() * h + 0.5 * accel * h * h + LIMIT_GUARD;
        q - self.lower[i] < reach || self.upper[i] - q < reach
    }

    /// Joint angles and velocities.
    pub fn joint_state(&self) -> ([f64; 12], [f64; 12]) {
        (self.q, self.qd)
    }

    /// Per foot (FR, FL, RR, RL): the normal and the tangential (friction) contact force
    /// against the ground over the last physics step, N. A diagnostic: their ratio is the
    /// friction the foot needed.
    pub fn foot_contact_forces(&self) -> [[f64; 2]; 4] {
        if let Joints::Articulated(a) = &self.joints {
            return a.foot_forces(self.config.physics_dt);
        }
        let inv_dt = 1.0 / self.config.physics_dt;
        std::array::from_fn(|k| {
            let mut out = [0.0; 2];
            let pair = self.world.narrow_phase.contact_pair(self.ground, self.feet[k]);
            if let Some(rigid) = pair.and_then(|p| p.rigid()) {
                for m in rigid.solver_manifolds() {
                    for pt in &m.points {
                        out[0] += pt.data.impulse as f64 * inv_dt;
                        out[1] += pt.data.tangent_impulse.norm() as f64 * inv_dt;
                    }
                }
            }
            out
        })
    }

    /// Writes the measured state into `out`.
    pub fn write_state(&self, out: &mut RobotState) {
        if let Joints::Articulated(a) = &self.joints {
            let t = a.base.translation.vector;
            let r = a.base.rotation;
            let (v, w) = a.base_velocity();
            out.base_pos = [t.x, t.y, t.z];
            out.base_quat = [r.w, r.i, r.j, r.k];
            out.base_linvel = [v.x, v.y, v.z];
            out.base_angvel = [w.x, w.y, w.z];
            out.foot_contact = a.foot_contact();
            self.write_joint_state(out);
            return;
        }
        let trunk = &self.world.bodies[self.links[0]];
        let t = trunk.translation();
        let r = trunk.rotation();
        let v = trunk.linvel();
        let w = trunk.angvel();
        out.base_pos = [t.x as f64, t.y as f64, t.z as f64];
        out.base_quat = [r.w as f64, r.x as f64, r.y as f64, r.z as f64];
        out.base_linvel = [v.x as f64, v.y as f64, v.z as f64];
        out.base_angvel = [w.x as f64, w.y as f64, w.z as f64];
        self.write_joint_state(out);
        for (k, &foot) in self.feet.iter().enumerate() {
            out.foot_contact[k] = self
                .world
                .narrow_phase
                .contact_pair(self.ground, foot)
                .is_some_and(|p| p.has_any_active_contact());
        }
    }

    /// Joint angles, rates (within [`JOINT_SPEED_BOUND`] times each motor's velocity limit)
    /// and PD torques (within the torque–speed bounds) into `out`.
    fn write_joint_state(&self, out: &mut RobotState) {
        let (q, qd) = (self.q, self.qd);
        let limits = self.config.motor_velocity_limits(&self.model);
        out.joint_pos = q;
        for i in 0..12 {
            let bound = JOINT_SPEED_BOUND * self.model.joints[i].velocity;
            out.joint_vel[i] = qd[i].clamp(-bound, bound);
            let a = &self.actuators;
            let tau = a.kp[i] * (self.targets[i] - q[i]) - a.kd[i] * qd[i];
            let (lo, hi) = actuator::torque_bounds(self.efforts[i], limits[i], qd[i]);
            out.joint_torque[i] = tau.clamp(lo, hi);
        }
    }

    /// Whether the robot is within the physical bounds: every joint at most
    /// [`JOINT_SPEED_BOUND`] times its motor's velocity limit, the trunk origin at most
    /// [`MAX_BASE_HEIGHT`] up. The state reports joint rates clipped to that bound.
    pub fn within_physical_bounds(&self) -> bool {
        let height = self.base_height();
        (0..12).all(|i| self.qd[i].abs() <= JOINT_SPEED_BOUND * self.model.joints[i].velocity)
            && height <= MAX_BASE_HEIGHT
    }

    /// Height of the trunk origin, m.
    fn base_height(&self) -> f64 {
        match &self.joints {
            Joints::Articulated(a) => a.base.translation.vector.z,
            _ => self.world.bodies[self.links[0]].translation().z as f64,
        }
    }

    /// Whether any collision primitive of the trunk touches the ground.
    pub fn trunk_touches_ground(&self) -> bool {
        if let Joints::Articulated(a) = &self.joints {
            return a.trunk_contact();
        }
        self.trunk_colliders.iter().any(|&c| {
            self.world
                .narrow_phase
                .contact_pair(self.ground, c)
                .is_some_and(|p| p.has_any_active_contact())
        })
    }

    /// The measured state.
    pub fn state(&self) -> RobotState {
        let mut s = RobotState::default();
        self.write_state(&mut s);
        s
    }

    /// World pose of every link (model order, the trunk first).
    pub fn link_poses(&self) -> Vec<Isometry3<f64>> {
        if let Joints::Articulated(a) = &self.joints {
            return a.link_poses();
        }
        self.links
            .iter()
            .map(|&h| pose_to_iso(self.world.bodies[h].position()))
            .collect()
    }

    /// Sets each foot collider's friction coefficient (FR, FL, RR, RL); a foot's contact with
    /// the ground takes the smaller of the foot's and the ground's. The articulated solver has
    /// one coefficient for every contact and refuses it.
    pub fn set_foot_friction(&mut self, friction: [f64; 4]) -> Result<()> {
        if self.config.joint_model == JointModel::Articulated {
            return Err(Error::OutOfRange {
                name: "foot_friction_scale".into(),
                expected: "1 with joint_model=\"articulated\" (its contacts share one friction coefficient)"
                    .into(),
                got: format!("{friction:?} (friction per foot)"),
            });
        }
        for (&foot, f) in self.feet.iter().zip(friction) {
            let collider = &mut self.world.colliders[foot];
            collider.set_friction(f as f32);
            collider.set_friction_combine_rule(CoefficientCombineRule::Min);
        }
        Ok(())
    }

    /// World positions of the four foot-sphere centres (FR, FL, RR, RL).
    pub fn foot_positions(&self) -> [Vector3<f64>; 4] {
        let poses = self.link_poses();
        std::array::from_fn(|k| {
            let leg = Leg::ALL[k];
            let calf = &self.model.joints[3 * leg.index() + 2];
            poses[calf.child] * nalgebra::Point3::from(self.model.foot_offset(leg))
        })
        .map(|p| p.coords)
    }

    /// The model this robot was built from.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The robot's collision primitives in the world, coloured for the renderer: orange
    /// trunk and hips, dark grey thighs and calves, black feet.
    pub fn render_primitives(&self, out: &mut Vec<crate::render::Primitive>) {
        use crate::render::{Primitive, Shape};
        out.clear();
        let poses = self.link_poses();
        for (index, (link, pose)) in self.model.links.iter().zip(&poses).enumerate() {
            for col in &link.collisions {
                let local = Isometry3::from_parts(
                    Translation3::from(col.xyz),
                    UnitQuaternion::from_rotation_matrix(&col.rotation),
                );
                let world = (pose * local).cast::<f32>();
                let (shape, color) = match col.geometry {
                    Geometry::Box { size } => (
                        Shape::Box {
                            half_extents: (size / 2.0).cast::<f32>(),
                        },
                        if index == 0 { [235, 110, 25] } else { [55, 58, 64] },
                    ),
                    Geometry::Cylinder { radius, length } => (
                        Shape::Cylinder {
                            radius: radius as f32,
                            half_height: length as f32 / 2.0,
                        },
                        [225, 100, 20],
                    ),
                    Geometry::Sphere { radius } => (
                        Shape::Sphere {
                            radius: radius as f32,
                        },
                        [25, 25, 28],
                    ),
                };
                out.push(Primitive {
                    shape,
                    pose: world,
                    color,
                });
            }
        }
    }
}

/// Checks a (12,) slice and copies it into an array.
pub fn joint_array(name: &str, values: &[f64]) -> Result<[f64; 12]> {
    check_len(name, values, 12)?;
    check_finite(name, values)?;
    Ok(values.try_into().expect("length checked"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w1_robot() -> Robot {
        Robot::standing(&Model::a1(), &SimConfig::default()).unwrap()
    }

    #[test]
    fn joint_model_default_is_the_declared_default() {
        assert_eq!(JointModel::default(), SimConfig::default().joint_model);
        assert_eq!(JointModel::default(), JointModel::MultibodyImplicit);
    }

    #[test]
    fn built_robot_reports_the_initial_joint_angles() {
        let robot = w1_robot();
        let (q, qd) = robot.joint_state();
        for i in 0..12 {
            assert!((q[i] - standing_pose()[i]).abs() < 1e-6, "{i}: {}", q[i]);
            assert_eq!(qd[i], 0.0);
        }
        assert!((robot.state().base_pos[2] - 0.32).abs() < 1e-6);
    }

    #[test]
    fn static_stand_settles_near_the_mujoco_height() {
        let mut robot = w1_robot();
        let stand = standing_pose();
        for _ in 0..250 {
            robot.step(&stand).unwrap();
        }
        let s = robot.state();
        assert!(s.foot_contact.iter().all(|&c| c), "{:?}", s.foot_contact);
        // MuJoCo settles at 0.2777 m with rigid, creep-free contacts (tests/data/mujoco_f1.npz)
        // and at 0.2726 m with WORKLOAD.md's soft ones; the kinematic height is 0.29.
        assert!((s.base_pos[2] - 0.2726).abs() < 0.01, "height {}", s.base_pos[2]);
        assert!(
            s.base_pos[..2].iter().all(|v| v.abs() < 0.02),
            "drift {:?}",
            s.base_pos
        );
    }

    fn impulse() -> SimConfig {
        SimConfig::impulse_joints()
    }

    fn robot_with(config: &SimConfig) -> Robot {
        Robot::standing(&Model::a1(), config).unwrap()
    }

    #[test]
    fn both_joint_models_start_at_the_given_angles_and_stand_alike() {
        let stand = standing_pose();
        let mut heights = Vec::new();
        for joint_model in [
            JointModel::Impulse,
            JointModel::Multibody,
            JointModel::Articulated,
            JointModel::MultibodyImplicit,
        ] {
            let mut robot = robot_with(&SimConfig {
                joint_model,
                ..impulse()
            });
            let (q, _) = robot.joint_state();
            assert!(
                q.iter().zip(&stand).all(|(a, b)| (a - b).abs() < 1e-5),
                "{joint_model:?} {q:?}"
            );
            for _ in 0..150 {
                robot.step(&stand).unwrap();
            }
            let s = robot.state();
            // The PD sag of a loaded calf (MuJoCo: -0.070 rad front, -0.084 rear).
            assert!(
                (s.joint_pos[2] - stand[2] + 0.070).abs() < 0.01,
                "{joint_model:?} {:?}",
                s.joint_pos
            );
            heights.push(s.base_pos[2]);
        }
        assert!((heights[0] - heights[1]).abs() < 0.002, "{heights:?}");
        assert!((heights[0] - heights[2]).abs() < 0.002, "{heights:?}");
        assert!((heights[0] - heights[3]).abs() < 0.002, "{heights:?}");
    }

    /// The multibody with its motors in the dynamics at its fast setting (4 substeps of 5 ms,
    /// 8 sweeps), and the articulated solver at the same.
    fn implicit(joint_model: JointModel) -> SimConfig {
        SimConfig {
            joint_model,
            solver_iterations: 4,
            pgs_iterations: 8,
            ..SimConfig::default()
        }
    }

    #[test]
    fn implicit_multibody_stands_sags_and_loads_its_feet_like_impulse_and_articulated() {
        let stand = standing_pose();
        let weight = Model::a1().links.iter().map(|l| l.inertial.mass).sum::<f64>() * 9.81;
        let settle = |config: &SimConfig| {
            let mut robot = robot_with(config);
            for _ in 0..150 {
                robot.step(&stand).unwrap();
            }
            (robot.state(), robot.foot_contact_forces())
        };
        let (s, forces) = settle(&implicit(JointModel::MultibodyImplicit));
        assert!(s.foot_contact.iter().all(|&c| c), "{:?}", s.foot_contact);
        let normal: f64 = forces.iter().map(|f| f[0]).sum();
        assert!((normal - weight).abs() < 0.05 * weight, "{normal} vs {weight}");
        // The splayed legs push the feet outwards; static friction holds it (MuJoCo's rigid
        // reference: |Ft|/Fn = 0.20-0.22).
        assert!(
            forces.iter().all(|f| f[1] > 0.1 * f[0] && f[1] < 0.4 * f[0]),
            "{forces:?}"
        );
        for other in [impulse(), implicit(JointModel::Articulated)] {
            let (o, other_forces) = settle(&other);
            let m = other.joint_model;
            assert!(
                (s.base_pos[2] - o.base_pos[2]).abs() < 0.002,
                "{m:?}: {s:?} vs {o:?}"
            );
            for i in 0..12 {
                // The PD sag of every joint (MuJoCo's front calf: -0.070 rad).
                assert!(
                    (s.joint_pos[i] - o.joint_pos[i]).abs() < 0.005,
                    "{m:?} joint {i}: {:?} vs {:?}",
                    s.joint_pos,
                    o.joint_pos
                );
            }
            for k in 0..4 {
                assert!(
                    (forces[k][0] - other_forces[k][0]).abs() < 0.05 * weight / 4.0,
                    "{m:?} foot {k}: {forces:?} vs {other_forces:?}"
                );
            }
        }
    }

    #[test]
    fn implicit_multibody_pd_follows_the_articulated_trajectory_in_free_flight() {
        // No gravity and no contact: only the PD law and the tree's dynamics act, which the
        // two discretise alike (spring on the measured angle, damping implicit, velocity
        // products explicit, semi-implicit Euler). A 0.6 rad jump saturates the hips' 20 N·m.
        let config = |joint_model| SimConfig {
            gravity: 0.0,
            ..implicit(joint_model)
        };
        let start = |joint_model| {
            Robot::new(
                &Model::a1(),
                &config(joint_model),
                [0.0, 0.0, 1.0],
                UnitQuaternion::identity(),
                &standing_pose(),
            )
            .unwrap()
        };
        let mut mb = start(JointModel::MultibodyImplicit);
        let mut art = start(JointModel::Articulated);
        let mut targets = standing_pose();
        for leg in 0..4 {
            targets[3 * leg] += if leg % 2 == 0 { 0.6 } else { -0.3 };
            targets[3 * leg + 1] -= 0.4;
            targets[3 * leg + 2] += 0.3;
        }
        let (mut worst_q, mut worst_base, mut worst_rot) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..25 {
            mb.step(&targets).unwrap();
            art.step(&targets).unwrap();
            let (a, b) = (mb.state(), art.state());
            for i in 0..12 {
                worst_q = worst_q.max((a.joint_pos[i] - b.joint_pos[i]).abs());
            }
            for k in 0..3 {
                worst_base = worst_base.max((a.base_pos[k] - b.base_pos[k]).abs());
            }
            let quat = |q: [f64; 4]| {
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
            };
            let (qa, qb) = (quat(a.base_quat), quat(b.base_quat));
            worst_rot = worst_rot.max(qa.angle_to(&qb));
        }
        let (q, _) = mb.joint_state();
        println!(
            "multibody_implicit vs articulated: joints {worst_q:.1e} rad, attitude {worst_rot:.1e} rad, \
             base {worst_base:.1e} m"
        );
        assert!((q[1] - targets[1]).abs() < 0.05, "the joints moved: {q:?}");
        // The joints and the attitude agree to f32 rounding (measured 0.4 µrad, 0.3 µrad). The
        // base position does not (1.1 mm): this jump moves the centre of mass of either model
        // by 1-2 mm (semi-implicit Euler does not conserve it exactly), by different amounts,
        // and the base translation is all that depends on it.
        assert!(worst_q < 1e-5, "joints {worst_q} rad");
        assert!(worst_rot < 1e-5, "attitude {worst_rot} rad");
        assert!(worst_base < 2e-3, "base {worst_base} m");
    }

    #[test]
    fn standing_feet_carry_the_weight_inside_the_friction_cone() {
        for config in [impulse(), SimConfig::default()] {
            let joint_model = config.joint_model;
            let mut robot = robot_with(&config);
            for _ in 0..100 {
                robot.step(&standing_pose()).unwrap();
            }
            assert!(robot.state().foot_contact.iter().all(|&c| c), "{joint_model:?}");
            assert!(!robot.trunk_touches_ground(), "{joint_model:?}");
            let forces = robot.foot_contact_forces();
            let weight = Model::a1().links.iter().map(|l| l.inertial.mass).sum::<f64>() * 9.81;
            let normal: f64 = forces.iter().map(|f| f[0]).sum();
            assert!(
                (normal - weight).abs() < 0.05 * weight,
                "{joint_model:?}: {normal} vs {weight}"
            );
            // The splayed legs push the feet outwards; static friction holds it (MuJoCo's
            // rigid reference: |Ft|/Fn = 0.20-0.22).
            assert!(
                forces.iter().all(|f| f[1] > 0.1 * f[0] && f[1] < 0.4 * f[0]),
                "{joint_model:?}: {forces:?}"
            );
        }
    }

    #[test]
    fn joint_model_names_and_pd_discretisation() {
        for m in [
            JointModel::Multibody,
            JointModel::Impulse,
            JointModel::Articulated,
        ] {
            assert_eq!(JointModel::parse(m.name()).unwrap(), m);
        }
        assert!(JointModel::parse("featherstone").is_err());
        let c = SimConfig {
            physics_dt: 0.02,
            ..impulse()
        };
        assert!((c.motor_damping() - (2.0 - 60.0 * 0.0025)).abs() < 1e-12);
        assert_eq!(SimConfig::default().motor_damping(), 2.0);
        let coarse = SimConfig {
            solver_iterations: 1,
            ..c
        };
        assert!((coarse.motor_damping() - 0.8).abs() < 1e-12);
        let floor = SimConfig { kp: 200.0, ..coarse };
        assert_eq!(floor.motor_damping(), 0.0);
        let off = SimConfig {
            explicit_pd_spring: false,
            ..c
        };
        assert_eq!(off.motor_damping(), 2.0);
    }

    #[test]
    fn multibody_has_no_hidden_damping() {
        let robot = robot_with(&SimConfig {
            joint_model: JointModel::Multibody,
            ..SimConfig::default()
        });
        let Joints::Multibody(handles) = &robot.joints else {
            panic!("multibody")
        };
        let (mb, _) = robot.world.multibody_joints.get(handles[0]).unwrap();
        assert_eq!(mb.damping().len(), 18);
        assert!(
            mb.damping().iter().all(|&d| d == 0.0),
            "{:?}",
            mb.damping().as_slice()
        );
    }

    #[test]
    fn bad_settings_and_targets_are_errors() {
        let bad = SimConfig {
            control_dt: 0.025,
            ..SimConfig::default()
        };
        assert!(matches!(bad.substeps(), Err(Error::OutOfRange { .. })));
        let nan = SimConfig {
            kp: f64::NAN,
            ..SimConfig::default()
        };
        assert!(nan.validate().is_err());
        let mut robot = w1_robot();
        let mut t = standing_pose();
        t[4] = f64::INFINITY;
        assert!(matches!(robot.step(&t), Err(Error::NonFinite { index: 4, .. })));
    }

    /// The FR thigh driven to `target` from the standing pose, the robot floating without
    /// gravity so only the joint moves: the joint angle after `steps` control steps.
    fn thigh_angle_after(joint_model: JointModel, targets: &[f64], steps: usize) -> Vec<f64> {
        let mut robot = Robot::new(
            &Model::a1(),
            &SimConfig {
                joint_model,
                gravity: 0.0,
                ..SimConfig::impulse_joints()
            },
            [0.0, 0.0, 1.0],
            UnitQuaternion::identity(),
            &standing_pose(),
        )
        .unwrap();
        targets
            .iter()
            .map(|&t| {
                let mut q = standing_pose();
                q[1] = t;
                for _ in 0..steps {
                    robot.step(&q).unwrap();
                }
                robot.state().joint_pos[1]
            })
            .collect()
    }

    #[test]
    fn impulse_thigh_angle_is_continuous_past_pi_and_matches_multibody() {
        // The thigh range [-1.047, 4.189] reaches past π: 3.6 and 4.0 rad must read as such
        // and be reached from the standing pose, not wrapped to -2.68 or driven to the
        // lower limit the short way round.
        let targets = [3.6, 4.0, 0.83, 4.0, -1.0];
        let impulse = thigh_angle_after(JointModel::Impulse, &targets, 100);
        let multibody = thigh_angle_after(JointModel::Multibody, &targets, 100);
        for ((t, a), b) in targets.iter().zip(&impulse).zip(&multibody) {
            assert!((a - t).abs() < 0.02, "impulse {a} for target {t}: {impulse:?}");
            assert!((a - b).abs() < 0.02, "impulse {a} vs multibody {b}");
        }
    }

    #[test]
    fn impulse_torque_near_the_upper_thigh_limit_is_not_saturated_by_a_wrapped_angle() {
        let mut robot = robot_with(&SimConfig {
            gravity: 0.0,
            ..impulse()
        });
        let mut q = standing_pose();
        q[1] = 3.6;
        for _ in 0..100 {
            robot.step(&q).unwrap();
        }
        let s = robot.state();
        assert!((s.joint_pos[1] - 3.6).abs() < 0.02, "{}", s.joint_pos[1]);
        assert!(s.joint_torque[1].abs() < 5.0, "torque {}", s.joint_torque[1]);
    }

    #[test]
    fn targets_outside_the_joint_range_are_clipped_to_it() {
        for joint_model in [JointModel::Impulse, JointModel::Multibody] {
            let reached = thigh_angle_after(joint_model, &[10.0, -10.0], 100);
            let m = Model::a1();
            let (lo, hi) = (m.joints[1].lower, m.joints[1].upper);
            assert!((reached[0] - hi).abs() < 0.03, "{joint_model:?} {reached:?}");
            assert!((reached[1] - lo).abs() < 0.03, "{joint_model:?} {reached:?}");
        }
    }

    /// Largest excursion past a joint limit while every target jumps between the joint's
    /// limits every `hold` control steps for `steps` steps, from the W1 start.
    fn bang_bang_overshoot(joint_model: JointModel, hold: usize, steps: usize) -> f64 {
        let m = Model::a1();
        let mut robot = robot_with(&SimConfig {
            joint_model,
            ..impulse()
        });
        let mut worst: f64 = 0.0;
        for k in 0..steps {
            let targets: [f64; 12] = std::array::from_fn(|i| {
                if (k / hold).is_multiple_of(2) {
                    m.joints[i].upper
                } else {
                    m.joints[i].lower
                }
            });
            robot.step(&targets).unwrap();
            let (q, _) = robot.joint_state();
            for (i, j) in m.joints.iter().enumerate() {
                worst = worst.max(q[i] - j.upper).max(j.lower - q[i]);
            }
        }
        worst
    }

    #[test]
    fn limit_guard_hands_limits_over_before_an_accelerating_joint_reaches_them() {
        // MuJoCo's rigid reference overshoots 0.60-0.67 rad here (benchmarks/limit_overshoot.py);
        // the multibody model overshot 0.74 rad when the guard ignored acceleration. The
        // impulse model's speculative limit rows (vendor/README.md) act only on a limit the
        // guard hands over: 0.014 rad with both, 0.43 with upstream's limit rows.
        let multibody = bang_bang_overshoot(JointModel::Multibody, 10, 500);
        assert!(multibody < 0.3, "multibody overshoot {multibody}");
        let impulse = bang_bang_overshoot(JointModel::Impulse, 10, 500);
        assert!(impulse < 0.1, "impulse overshoot {impulse}");
    }
}
