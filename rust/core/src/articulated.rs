//! Reduced-coordinate dynamics of the robot on flat ground, solved directly (no rapier).
//!
//! The state is the floating base (pose, origin velocity and angular velocity in the world
//! frame) and the twelve joint angles and rates: 18 velocity coordinates. Each substep of
//! length `h` builds the joint-space mass matrix `M` and the bias forces (gravity, Coriolis,
//! gyroscopic) from the link Jacobians, folds the PD damping in implicitly (`M + h·Kd`, the
//! spring acting on the measured angle, as MuJoCo's implicitfast does), factors that 18 × 18
//! matrix once, and solves the contacts and active joint limits as a small projected
//! Gauss-Seidel problem on their own rows only (Coulomb friction on the circle cone). The
//! joints themselves need no rows: they hold by construction.

use crate::actuator;
use crate::model::{Geometry, Model};
use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Velocity coordinates: base linear (3), base angular (3), joints (12).
const NV: usize = 18;
type VecN = SVector<f64, NV>;
type MatN = SMatrix<f64, NV, NV>;

/// Distance below which a contact point is handed to the solver (speculative contact), m.
const CONTACT_MARGIN: f64 = 0.005;

/// A collision primitive of one link, in the link frame.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Primitive {
    link: usize,
    pose: Isometry3<f64>,
    geometry: Geometry,
}

/// One constraint row: Jacobian, `M̃⁻¹ Jᵀ`, accumulated impulse.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Row {
    j: VecN,
    y: VecN,
    impulse: f64,
}

/// A contact point (three rows: normal, two tangents) or a joint limit (one row).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
enum Block {
    /// Rows `first..first + 3`; the normal velocity must reach `target`; `foot` is the foot
    /// index (FR, FL, RR, RL) or `None` for any other primitive; `trunk` marks the trunk's.
    Contact {
        first: usize,
        target: f64,
        foot: Option<usize>,
        trunk: bool,
        /// The 2 × 2 tangent block of `J M̃⁻¹ Jᵀ`, inverted.
        tangent_inv: [[f64; 2]; 2],
        normal_inv: f64,
    },
    /// Row `row` (its Jacobian signed so that the impulse is ≥ 0); the row's velocity must
    /// reach `target`; `inv` is its inverse effective mass.
    Limit { row: usize, target: f64, inv: f64 },
}

/// The settings the solver needs.
#[derive(Debug, Clone, Copy)]
pub struct Params {
    /// Gravity magnitude, m/s², along −z.
    pub gravity: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Joint stiffness of the PD law per joint, N·m/rad.
    pub kp: [f64; 12],
    /// Joint damping per joint, N·m·s/rad.
    pub kd: [f64; 12],
    /// Motor velocity limit per joint for the torque–speed curve (`None`: none), rad/s.
    pub max_velocity: [Option<f64>; 12],
    /// Reflected rotor inertia of every joint, kg·m², on the joint's diagonal of the mass matrix.
    pub armature: f64,
    /// Substep length, s.
    pub h: f64,
    /// PGS sweeps over the contact and limit rows per substep.
    pub sweeps: usize,
    /// Rate at which a penetration is pushed out, 1/s (from the contact frequency and
    /// damping ratio, as in rapier's soft constraints).
    pub erp_inv_dt: f64,
}

/// The robot in reduced coordinates.
#[derive(Clone, Serialize, Deserialize)]
pub struct Articulated {
    /// Per joint: parent link, child link, origin in the parent frame, axis (child frame).
    joints: [(usize, usize, Vector3<f64>, Vector3<f64>); 12],
    /// Per link: mass, centre of mass (link frame), inertia about it (link frame).
    mass: Vec<f64>,
    com: Vec<Vector3<f64>>,
    inertia: Vec<Matrix3<f64>>,
    /// Per link, the joints from the trunk down to it (at most 3 on the A1).
    chain: Vec<Vec<usize>>,
    primitives: Vec<Primitive>,
    /// Foot index of each primitive that is a foot sphere (the calf's sphere), per primitive.
    foot_of: Vec<Option<usize>>,
    lower: [f64; 12],
    upper: [f64; 12],
    efforts: [f64; 12],

    /// Base (trunk origin) pose, velocity of the origin and angular velocity, world frame.
    pub base: Isometry3<f64>,
    base_vel: Vector3<f64>,
    base_angvel: Vector3<f64>,
    /// Joint angles and rates.
    pub q: [f64; 12],
    pub qd: [f64; 12],

    // Per-substep workspace (allocated once).
    rot: Vec<UnitQuaternion<f64>>,
    origin: Vec<Vector3<f64>>,
    angvel: Vec<Vector3<f64>>,
    lin_bias: Vec<Vector3<f64>>,
    ang_bias: Vec<Vector3<f64>>,
    rows: Vec<Row>,
    blocks: Vec<Block>,
    /// Normal and tangential impulse per foot summed over the current physics step, N·s.
    foot_impulse: [[f64; 2]; 4],
    foot_touch: [bool; 4],
    trunk_touch: bool,
}

impl Articulated {
    /// The robot at rest with its trunk at `base` and joints at `q`.
    pub fn new(model: &Model, base: Isometry3<f64>, q: &[f64; 12]) -> Self {
        let joints = std::array::from_fn(|i| {
            let j = &model.joints[i];
            (j.parent, j.child, j.origin, j.axis.normalize())
        });
        let n = model.links.len();
        let mut chain = vec![Vec::new(); n];
        for (i, j) in model.joints.iter().enumerate() {
            let mut c = chain[j.parent].clone();
            c.push(i);
            chain[j.child] = c;
        }
        let mut primitives = Vec::new();
        let mut foot_of = Vec::new();
        let calves: Vec<usize> = (0..4).map(|leg| model.joints[3 * leg + 2].child).collect();
        for (index, link) in model.links.iter().enumerate() {
            for col in &link.collisions {
                primitives.push(Primitive {
                    link: index,
                    pose: Isometry3::from_parts(
                        Translation3::from(col.xyz),
                        UnitQuaternion::from_rotation_matrix(&col.rotation),
                    ),
                    geometry: col.geometry,
                });
                let foot = matches!(col.geometry, Geometry::Sphere { .. })
                    .then(|| calves.iter().position(|&c| c == index))
                    .flatten();
                foot_of.push(foot);
            }
        }
        let efforts = model.efforts();
        Self {
            joints,
            mass: model.links.iter().map(|l| l.inertial.mass).collect(),
            com: model.links.iter().map(|l| l.inertial.com).collect(),
            inertia: model.links.iter().map(|l| l.inertial.inertia).collect(),
            chain,
            primitives,
            foot_of,
            lower: std::array::from_fn(|i| model.joints[i].lower),
            upper: std::array::from_fn(|i| model.joints[i].upper),
            efforts,
            base,
            base_vel: Vector3::zeros(),
            base_angvel: Vector3::zeros(),
            q: *q,
            qd: [0.0; 12],
            rot: vec![UnitQuaternion::identity(); n],
            origin: vec![Vector3::zeros(); n],
            angvel: vec![Vector3::zeros(); n],
            lin_bias: vec![Vector3::zeros(); n],
            ang_bias: vec![Vector3::zeros(); n],
            rows: Vec::with_capacity(64),
            blocks: Vec::with_capacity(32),
            foot_impulse: [[0.0; 2]; 4],
            foot_touch: [false; 4],
            trunk_touch: false,
        }
    }

    /// World pose of each link (the trunk first), from the current coordinates.
    pub fn link_poses(&self) -> Vec<Isometry3<f64>> {
        let mut poses = vec![self.base; self.mass.len()];
        for (i, &(parent, child, origin, axis)) in self.joints.iter().enumerate() {
            let rot = UnitQuaternion::from_scaled_axis(axis * self.q[i]);
            poses[child] = poses[parent] * Translation3::from(origin) * rot;
        }
        poses
    }

    /// Adds `dv` (world frame) to the velocity of the whole robot.
    pub fn kick(&mut self, dv: Vector3<f64>) {
        self.base_vel += dv;
    }

    /// Velocity of the trunk's centre of mass and its angular velocity, world frame.
    pub fn base_velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        let r = self.base.rotation * self.com[0];
        (self.base_vel + self.base_angvel.cross(&r), self.base_angvel)
    }

    /// Per foot, normal and tangential contact force over the last physics step, N
    /// (impulses over `physics_dt`).
    pub fn foot_forces(&self, physics_dt: f64) -> [[f64; 2]; 4] {
        self.foot_impulse.map(|f| [f[0] / physics_dt, f[1] / physics_dt])
    }

    /// Whether each foot (FR, FL, RR, RL) pushed on the ground in the last substep.
    pub fn foot_contact(&self) -> [bool; 4] {
        self.foot_touch
    }

    /// Whether a trunk primitive pushed on the ground in the last substep.
    pub fn trunk_contact(&self) -> bool {
        self.trunk_touch
    }

    /// Advances one physics step of `substeps` substeps towards the PD targets.
    pub fn step(&mut self, p: &Params, substeps: usize, targets: &[f64; 12]) {
        self.foot_impulse = [[0.0; 2]; 4];
        for _ in 0..substeps {
            self.substep(p, targets);
        }
    }

    fn substep(&mut self, p: &Params, targets: &[f64; 12]) {
        let h = p.h;
        let n = self.mass.len();
        // Kinematics: link rotations, origins, angular velocities and the velocity-product
        // (bias) accelerations of link origins and rotations.
        let (lin_bias, ang_bias) = (&mut self.lin_bias, &mut self.ang_bias);
        lin_bias[0] = Vector3::zeros();
        ang_bias[0] = Vector3::zeros();
        self.rot[0] = self.base.rotation;
        self.origin[0] = self.base.translation.vector;
        self.angvel[0] = self.base_angvel;
        let mut axes = [Vector3::zeros(); 12];
        for (i, &(parent, child, origin, axis)) in self.joints.iter().enumerate() {
            let rp = self.rot[parent];
            let d = rp * origin;
            let a = rp * axis;
            axes[i] = a;
            let wp = self.angvel[parent];
            self.rot[child] = rp * UnitQuaternion::from_scaled_axis(axis * self.q[i]);
            self.origin[child] = self.origin[parent] + d;
            self.angvel[child] = wp + a * self.qd[i];
            ang_bias[child] = ang_bias[parent] + wp.cross(&(a * self.qd[i]));
            lin_bias[child] = lin_bias[parent] + ang_bias[parent].cross(&d) + wp.cross(&wp.cross(&d));
        }

        // Mass matrix and bias forces from each link's centre-of-mass Jacobian, over the
        // columns that move it (the base's six and its chain's joints).
        let mut m = MatN::zeros();
        let mut bias = VecN::zeros();
        let gravity = Vector3::new(0.0, 0.0, -p.gravity);
        for link in 0..n {
            let rot = self.rot[link].to_rotation_matrix();
            let c = self.origin[link] + rot * self.com[link];
            let inertia = rot.matrix() * self.inertia[link] * rot.matrix().transpose();
            let mass = self.mass[link];
            let w = self.angvel[link];
            let r = c - self.origin[link];
            let acc = self.lin_bias[link] + self.ang_bias[link].cross(&r) + w.cross(&w.cross(&r));
            let force = mass * (acc - gravity);
            let torque = inertia * self.ang_bias[link] + w.cross(&(inertia * w));
            // Columns: index into the 18 velocities, linear and angular Jacobian column.
            let mut cols = [(0usize, Vector3::zeros(), Vector3::zeros()); 9];
            let rb = c - self.base.translation.vector;
            for k in 0..3 {
                let e = Vector3::ith(k, 1.0);
                cols[k] = (k, e, Vector3::zeros());
                cols[3 + k] = (3 + k, e.cross(&rb), e);
            }
            let chain = &self.chain[link];
            for (slot, &jn) in chain.iter().enumerate() {
                let child = self.joints[jn].1;
                let a = axes[jn];
                cols[6 + slot] = (6 + jn, a.cross(&(c - self.origin[child])), a);
            }
            let cols = &cols[..6 + chain.len()];
            for (ia, &(ra, la, aa)) in cols.iter().enumerate() {
                let ia_inertia = inertia * aa;
                bias[ra] += la.dot(&force) + aa.dot(&torque);
                for &(rb, lb, ab) in &cols[..=ia] {
                    let v = mass * la.dot(&lb) + ia_inertia.dot(&ab);
                    m[(ra, rb)] += v;
                    if ra != rb {
                        m[(rb, ra)] += v;
                    }
                }
            }
        }

        // PD torques (crate::actuator): spring on the measured angle, damping implicit and at
        // least kp h, a torque past the torque-speed bound that bound.
        let mut nu = VecN::zeros();
        for k in 0..3 {
            nu[k] = self.base_vel[k];
            nu[3 + k] = self.base_angvel[k];
        }
        let mut force = -bias;
        for i in 0..12 {
            nu[6 + i] = self.qd[i];
            let (tau, diagonal) = actuator::implicit_pd(
                p.kp[i],
                p.kd[i],
                targets[i],
                self.q[i],
                self.qd[i],
                h,
                self.efforts[i],
                p.max_velocity[i],
            );
            force[6 + i] += tau;
            m[(6 + i, 6 + i)] += p.armature + diagonal;
        }
        let Some(chol) = m.cholesky() else {
            // Not reachable for a physical model (M is positive definite); keep the state.
            return;
        };
        let mut dv = force * h;
        chol.solve_mut(&mut dv);
        let mut nu_free = nu + dv;

        // Contact and limit rows.
        self.build_rows(p, &chol, &axes);
        self.solve_rows(p, &mut nu_free);

        // Integrate positions with the new velocities (semi-implicit Euler).
        self.base_vel = Vector3::new(nu_free[0], nu_free[1], nu_free[2]);
        self.base_angvel = Vector3::new(nu_free[3], nu_free[4], nu_free[5]);
        self.base.translation.vector += self.base_vel * h;
        self.base.rotation = UnitQuaternion::from_scaled_axis(self.base_angvel * h) * self.base.rotation;
        self.base.rotation.renormalize_fast();
        for i in 0..12 {
            self.qd[i] = nu_free[6 + i];
            self.q[i] += self.qd[i] * h;
        }
    }

    /// The velocity Jacobian row of a world point on `link` along `dir`.
    fn point_row(
        &self,
        link: usize,
        point: &Vector3<f64>,
        dir: &Vector3<f64>,
        axes: &[Vector3<f64>; 12],
    ) -> VecN {
        let mut j = VecN::zeros();
        let rb = point - self.base.translation.vector;
        let ang = rb.cross(dir);
        for k in 0..3 {
            j[k] = dir[k];
            j[3 + k] = ang[k];
        }
        for &jn in &self.chain[link] {
            let child = self.joints[jn].1;
            j[6 + jn] = axes[jn].cross(&(point - self.origin[child])).dot(dir);
        }
        j
    }

    fn push_row(&mut self, chol: &nalgebra::Cholesky<f64, nalgebra::Const<NV>>, j: VecN) -> f64 {
        let y = chol.solve(&j);
        let diag = j.dot(&y);
        self.rows.push(Row { j, y, impulse: 0.0 });
        diag
    }

    fn build_rows(
        &mut self,
        p: &Params,
        chol: &nalgebra::Cholesky<f64, nalgebra::Const<NV>>,
        axes: &[Vector3<f64>; 12],
    ) {
        self.rows.clear();
        self.blocks.clear();
        let z = Vector3::z();
        let (tx, ty) = (Vector3::x(), Vector3::y());
        let mut points = [(Vector3::zeros(), 0.0); 8];
        for pi in 0..self.primitives.len() {
            let prim = self.primitives[pi];
            let pose = Isometry3::from_parts(Translation3::from(self.origin[prim.link]), self.rot[prim.link])
                * prim.pose;
            let count = lowest_points(&pose, &prim.geometry, &mut points);
            for &(point, dist) in &points[..count] {
                if dist > CONTACT_MARGIN {
                    continue;
                }
                // Push out a penetration at the contact's rate; close a gap in one substep.
                let target = if dist < 0.0 {
                    -dist * p.erp_inv_dt
                } else {
                    -dist / p.h
                };
                let first = self.rows.len();
                let dn = self.push_row(chol, self.point_row(prim.link, &point, &z, axes));
                self.push_row(chol, self.point_row(prim.link, &point, &tx, axes));
                self.push_row(chol, self.point_row(prim.link, &point, &ty, axes));
                let (r1, r2) = (&self.rows[first + 1], &self.rows[first + 2]);
                let (a, b, d) = (r1.j.dot(&r1.y), r1.j.dot(&r2.y), r2.j.dot(&r2.y));
                let det = a * d - b * b;
                self.blocks.push(Block::Contact {
                    first,
                    target,
                    foot: self.foot_of[pi],
                    trunk: prim.link == 0,
                    tangent_inv: [[d / det, -b / det], [-b / det, a / det]],
                    normal_inv: 1.0 / dn,
                });
            }
        }
        for i in 0..12 {
            let (q, qd) = (self.q[i], self.qd[i]);
            for (gap, sign) in [(q - self.lower[i], 1.0), (self.upper[i] - q, -1.0)] {
                if gap - (qd * sign).min(0.0).abs() * p.h > CONTACT_MARGIN {
                    continue;
                }
                let mut j = VecN::zeros();
                j[6 + i] = sign;
                let row = self.rows.len();
                let diag = self.push_row(chol, j);
                let target = if gap < 0.0 {
                    -gap * p.erp_inv_dt
                } else {
                    -gap / p.h
                };
                self.blocks.push(Block::Limit {
                    row,
                    target,
                    inv: 1.0 / diag,
                });
            }
        }
    }

    fn solve_rows(&mut self, p: &Params, nu: &mut VecN) {
        self.foot_touch = [false; 4];
        self.trunk_touch = false;
        if self.blocks.is_empty() {
            return;
        }
        let rows = &mut self.rows;
        for _ in 0..p.sweeps {
            for block in &self.blocks {
                match *block {
                    Block::Contact {
                        first,
                        target,
                        tangent_inv,
                        normal_inv,
                        ..
                    } => {
                        let un = rows[first].j.dot(nu);
                        let old = rows[first].impulse;
                        let new = (old + (target - un) * normal_inv).max(0.0);
                        apply(&mut rows[first], nu, new - old);
                        let limit = p.friction * new;
                        let u = [rows[first + 1].j.dot(nu), rows[first + 2].j.dot(nu)];
                        let old = [rows[first + 1].impulse, rows[first + 2].impulse];
                        let mut t = [
                            old[0] - tangent_inv[0][0] * u[0] - tangent_inv[0][1] * u[1],
                            old[1] - tangent_inv[1][0] * u[0] - tangent_inv[1][1] * u[1],
                        ];
                        let norm = (t[0] * t[0] + t[1] * t[1]).sqrt();
                        if norm > limit {
                            let s = if norm > 0.0 { limit / norm } else { 0.0 };
                            t = [t[0] * s, t[1] * s];
                        }
                        apply(&mut rows[first + 1], nu, t[0] - old[0]);
                        apply(&mut rows[first + 2], nu, t[1] - old[1]);
                    }
                    Block::Limit { row, target, inv } => {
                        let u = rows[row].j.dot(nu);
                        let old = rows[row].impulse;
                        let new = (old + (target - u) * inv).max(0.0);
                        apply(&mut rows[row], nu, new - old);
                    }
                }
            }
        }
        for block in &self.blocks {
            if let Block::Contact {
                first, foot, trunk, ..
            } = *block
            {
                let normal = rows[first].impulse;
                if normal > 0.0 {
                    if let Some(k) = foot {
                        self.foot_touch[k] = true;
                        let t = (rows[first + 1].impulse.powi(2) + rows[first + 2].impulse.powi(2)).sqrt();
                        self.foot_impulse[k][0] += normal;
                        self.foot_impulse[k][1] += t;
                    }
                    self.trunk_touch |= trunk;
                }
            }
        }
    }
}

fn apply(row: &mut Row, nu: &mut VecN, delta: f64) {
    if delta != 0.0 {
        row.impulse += delta;
        nu.axpy(delta, &row.y, 1.0);
    }
}

/// The points of a primitive (at world `pose`) nearest the ground plane z = 0, with their
/// heights: the lowest point of a sphere, the corners of a box, the lowest rim point of each
/// end of a cylinder. Returns how many were written.
fn lowest_points(pose: &Isometry3<f64>, geometry: &Geometry, out: &mut [(Vector3<f64>, f64); 8]) -> usize {
    let c = pose.translation.vector;
    match *geometry {
        Geometry::Sphere { radius } => {
            let p = c - Vector3::z() * radius;
            out[0] = (p, p.z);
            1
        }
        Geometry::Box { size } => {
            let half = size / 2.0;
            for (k, o) in out.iter_mut().enumerate() {
                let local = Vector3::new(
                    if k & 1 == 0 { -half.x } else { half.x },
                    if k & 2 == 0 { -half.y } else { half.y },
                    if k & 4 == 0 { -half.z } else { half.z },
                );
                let p = c + pose.rotation * local;
                *o = (p, p.z);
            }
            8
        }
        Geometry::Cylinder { radius, length } => {
            let axis = pose.rotation * Vector3::z();
            // The rim point furthest down: along −z projected off the axis.
            let down = -Vector3::z() + axis * axis.z;
            let rim = if down.norm() > 1e-9 {
                down.normalize() * radius
            } else {
                Vector3::zeros()
            };
            for (k, s) in [-0.5, 0.5].into_iter().enumerate() {
                let p = c + axis * (s * length) + rim;
                out[k] = (p, p.z);
            }
            2
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::standing_pose;

    fn params(gravity: f64) -> Params {
        Params {
            gravity,
            friction: 1.0,
            kp: [60.0; 12],
            kd: [2.0; 12],
            max_velocity: [None; 12],
            armature: 0.0,
            h: 0.0025,
            sweeps: 16,
            erp_inv_dt: 200.0,
        }
    }

    fn centre_of_mass(a: &Articulated) -> Vector3<f64> {
        let poses = a.link_poses();
        let total: f64 = a.mass.iter().sum();
        poses
            .iter()
            .zip(&a.com)
            .zip(&a.mass)
            .map(|((p, c), m)| (p * nalgebra::Point3::from(*c)).coords * *m)
            .sum::<Vector3<f64>>()
            / total
    }

    #[test]
    fn free_flight_keeps_the_centre_of_mass_still_and_falls_at_g() {
        let model = Model::a1();
        let base = Isometry3::translation(0.0, 0.0, 5.0);
        let mut targets = standing_pose();
        targets[0] += 0.3;
        targets[4] -= 0.5;
        targets[8] += 0.4;
        // No gravity: internal PD torques only, so the centre of mass stays put (to the
        // position integration's O(h²) per step; a mass matrix missing the base-leg coupling
        // moves it by millimetres).
        let mut a = Articulated::new(&model, base, &standing_pose());
        let c0 = centre_of_mass(&a);
        for _ in 0..100 {
            a.step(&params(0.0), 1, &targets);
        }
        assert!(
            (centre_of_mass(&a) - c0).norm() < 1e-4,
            "{}",
            centre_of_mass(&a) - c0
        );
        assert!((a.q[4] - targets[4]).abs() < 0.05, "the joints moved: {:?}", a.q);
        // Gravity: the centre of mass falls freely, whatever the joints do.
        let mut a = Articulated::new(&model, base, &standing_pose());
        let steps = 200;
        for _ in 0..steps {
            a.step(&params(9.81), 1, &targets);
        }
        let t = steps as f64 * 0.0025;
        let drop = c0.z - centre_of_mass(&a).z;
        // Semi-implicit Euler: g t² / 2 plus g h t / 2.
        let expected = 9.81 * t * (t + 0.0025) / 2.0;
        assert!((drop - expected).abs() < 1e-4, "{drop} vs {expected}");
    }
}
