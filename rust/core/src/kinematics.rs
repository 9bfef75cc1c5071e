//! Leg and whole-trunk posture kinematics for the Unitree A1.
//!
//! Conventions: body frame x forward, y left, z up; metres and radians. Legs
//! are ordered FR, FL, RR, RL; each leg has a hip (abduction, about x), a
//! thigh (about y) and a calf (about y) joint; 12-joint vectors are
//! leg-major (`FR_hip, FR_thigh, FR_calf, FL_hip, ...`).
//!
//! A [`Posture`] moves the trunk rigidly (orientation
//! [`rotation`]`(roll, pitch, yaw)`, centre at `(0, 0, height)` above the
//! ground plane z = 0) while the feet stay where they stand in the nominal
//! stance ([`Kinematics::nominal_feet`]); joint angles follow from the
//! closed-form leg inverse kinematics [`Kinematics::leg_ik`].
//!
//! Feasibility is kinematic (every leg reaches its foot within joint limits)
//! and, when a [`MassModel`] is attached with [`Kinematics::with_stability`],
//! also static: the whole-robot centre of mass must project into the support
//! polygon of the four feet with a margin.
#![warn(missing_docs)]

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Standing joint pose `(hip, thigh, calf)` used by the project on every leg.
///
/// Also what [`Kinematics::leg_ik`] answers (clamped into the joint limits)
/// for a non-finite target.
pub const STANDING_POSE: [f64; 3] = [0.0, 0.83, -1.66];

/// Slack on the cosine-form limit tests of `leg_reach` (knee cosine, and
/// `cos(q - mid)` for hip and thigh; about 1e-12 rad at the limits): IK
/// round-off at a limit must not flip a reachable target to unreachable.
const COS_TOL: f64 = 1e-12;
/// Slack (m²) on `y² + z² - d²` before the target counts as inside the
/// abduction circle.
const H2_TOL: f64 = 1e-12;
/// Targets farther than this (m, max-norm) are shrunk along their direction
/// first so that squaring cannot overflow; they are unreachable anyway.
const FAR: f64 = 1e6;
/// Number of scan intervals across a search window in [`Kinematics::feasible_range`].
const SCAN_STEPS: usize = 64;
/// Bracket width at which range bisection stops.
const RANGE_TOL: f64 = 1e-6;
/// Bracket width (segment fraction or axis units) at which [`Kinematics::project`] stops bisecting.
const PROJECT_TOL: f64 = 1e-9;
/// Fraction of the measured single-axis range kept in the command box.
const BOX_KEEP: f64 = 0.9;
/// Nominal leg extension as a fraction of `thigh + calf` (0.26 m on the A1,
/// i.e. a trunk height of 0.28 m with the 0.02 m foot radius).
const NOMINAL_EXTENSION: f64 = 0.65;

/// Default static stability margin (m) for [`Kinematics::with_stability`].
///
/// A guard, not a binding constraint on the A1: every kinematically feasible
/// posture of the command box keeps its centre of mass at least 0.124 m inside
/// the support polygon (0.131 m at nominal), so 0.05 m changes no command; it
/// rejects postures of a modified model whose centre of mass comes within
/// 5 cm of a support edge. See docs/kinematics.md, "Static stability".
pub const DEFAULT_STABILITY_MARGIN: f64 = 0.05;

/// One of the four legs, in the project's order FR, FL, RR, RL.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Leg {
    /// Front right (index 0).
    FR,
    /// Front left (index 1).
    FL,
    /// Rear right (index 2).
    RR,
    /// Rear left (index 3).
    RL,
}

impl Leg {
    /// All legs in index order; iterate this to stay consistent with 12-joint vectors.
    pub const ALL: [Leg; 4] = [Leg::FR, Leg::FL, Leg::RR, Leg::RL];

    /// Index 0..4 of this leg; joint `j` of the leg is element `3 * index + j` of a 12-vector.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Leg with the given index, or `None` if `i >= 4`.
    pub fn from_index(i: usize) -> Option<Leg> {
        Leg::ALL.get(i).copied()
    }

    /// True for right legs (FR, RR), whose abduction offset points to -y.
    pub fn is_right(self) -> bool {
        matches!(self, Leg::FR | Leg::RR)
    }
}

/// Leg geometry and joint limits shared by all four legs.
///
/// Only the hip positions differ per leg; the abduction offset is mirrored
/// (negative y for right legs). Calf limits must lie within `[-π, 0]`: only
/// the knee-backwards IK branch is solved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LegGeometry {
    /// Hip (abduction) joint positions in the trunk frame, indexed by [`Leg::index`].
    pub hip_positions: [Vector3<f64>; 4],
    /// Magnitude (m) of the hip-to-thigh-joint offset along the hip link's y axis.
    pub abad_offset: f64,
    /// Thigh length (m), thigh joint to knee.
    pub thigh: f64,
    /// Calf length (m), knee to foot centre.
    pub calf: f64,
    /// Foot sphere radius (m); foot centres stand this high above the ground.
    pub foot_radius: f64,
    /// Lower joint limits `(hip, thigh, calf)` in radians.
    pub lower: [f64; 3],
    /// Upper joint limits `(hip, thigh, calf)` in radians.
    pub upper: [f64; 3],
}

impl LegGeometry {
    /// The Unitree A1 values from its URDF.
    // The thigh limit is the URDF's literal (≈ -π/3, not exactly); kept so a
    // geometry parsed from the URDF compares equal.
    #[allow(clippy::approx_constant)]
    pub fn a1() -> Self {
        LegGeometry {
            hip_positions: [
                Vector3::new(0.183, -0.047, 0.0),
                Vector3::new(0.183, 0.047, 0.0),
                Vector3::new(-0.183, -0.047, 0.0),
                Vector3::new(-0.183, 0.047, 0.0),
            ],
            abad_offset: 0.08505,
            thigh: 0.2,
            calf: 0.2,
            foot_radius: 0.02,
            lower: [-0.802851455917, -1.0471975512, -2.69653369433],
            upper: [0.802851455917, 4.18879020479, -0.916297857297],
        }
    }

    /// Abduction offset with its sign for `leg`: `-abad_offset` on right legs, `+abad_offset` on left.
    pub fn signed_abad_offset(&self, leg: Leg) -> f64 {
        if leg.is_right() {
            -self.abad_offset
        } else {
            self.abad_offset
        }
    }

    /// Joint angles clamped into `[lower, upper]` (NaN entries stay NaN).
    pub fn clamp_joints(&self, q: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|j| q[j].clamp(self.lower[j], self.upper[j]))
    }

    /// True if every angle lies within `[lower, upper]` exactly (NaN is outside).
    pub fn within_limits(&self, q: [f64; 3]) -> bool {
        (0..3).all(|j| q[j] >= self.lower[j] && q[j] <= self.upper[j])
    }

    /// Largest distance (rad) by which any angle lies outside its limits; 0 if within.
    fn limit_violation(&self, q: [f64; 3]) -> f64 {
        (0..3).fold(0.0, |acc: f64, j| {
            acc.max(self.lower[j] - q[j]).max(q[j] - self.upper[j])
        })
    }
}

/// Trunk posture: orientation (ZYX Euler, see [`rotation`]) and centre height above the ground.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Posture {
    /// Rotation about the body x axis (rad), applied first.
    pub roll: f64,
    /// Rotation about the y axis (rad), applied second.
    pub pitch: f64,
    /// Rotation about the z axis (rad), applied last.
    pub yaw: f64,
    /// Height (m) of the trunk centre above the ground plane z = 0.
    pub height: f64,
}

impl Posture {
    /// Posture from its four values.
    pub fn new(roll: f64, pitch: f64, yaw: f64, height: f64) -> Self {
        Posture {
            roll,
            pitch,
            yaw,
            height,
        }
    }

    /// `[roll, pitch, yaw, height]`, indexable by [`PostureAxis::index`].
    pub fn to_array(self) -> [f64; 4] {
        [self.roll, self.pitch, self.yaw, self.height]
    }

    /// Inverse of [`Posture::to_array`].
    pub fn from_array(a: [f64; 4]) -> Self {
        Posture::new(a[0], a[1], a[2], a[3])
    }

    /// Value on one axis.
    pub fn get(&self, axis: PostureAxis) -> f64 {
        self.to_array()[axis.index()]
    }

    /// Copy of this posture with one axis replaced.
    pub fn with(self, axis: PostureAxis, value: f64) -> Self {
        let mut a = self.to_array();
        a[axis.index()] = value;
        Posture::from_array(a)
    }

    /// True if all four values are finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    /// Trunk orientation `rotation(roll, pitch, yaw)`.
    pub fn rotation(&self) -> Rotation3<f64> {
        rotation(self.roll, self.pitch, self.yaw)
    }
}

/// One coordinate of a [`Posture`], in array order roll, pitch, yaw, height.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PostureAxis {
    /// Index 0.
    Roll,
    /// Index 1.
    Pitch,
    /// Index 2.
    Yaw,
    /// Index 3.
    Height,
}

impl PostureAxis {
    /// All axes in index order.
    pub const ALL: [PostureAxis; 4] = [
        PostureAxis::Roll,
        PostureAxis::Pitch,
        PostureAxis::Yaw,
        PostureAxis::Height,
    ];

    /// Axis with the given index, or `None` if `i >= 4`.
    pub fn from_index(i: usize) -> Option<PostureAxis> {
        PostureAxis::ALL.get(i).copied()
    }

    /// Index 0..4 of this axis in [`Posture::to_array`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Axis-aligned box of postures that commands are drawn from (per-axis `[lower, upper]`).
///
/// [`Kinematics::new`] measures it: for each axis alone, the feasible range
/// at the nominal posture is found (search windows ±1.5 rad for angles,
/// `[foot_radius, foot_radius + thigh + calf]` for height), then 90 % of it
/// is kept around the nominal value (a leg at the very edge of its range is
/// at a joint limit or fully stretched, a poor command) and the ends are
/// rounded inwards to 0.01. For the A1 (nominal height 0.28 m) the measured
/// single-axis ranges are roll ±0.748 (two hips reach the abduction limit),
/// pitch ±0.563 (the two far calves reach full stretch), yaw ±0.981 rad (a
/// diagonal pair of calves at full stretch) and height [0.108, 0.379] m (all
/// calves fully folded / stretched), giving the box roll ±0.67,
/// pitch ±0.50, yaw ±0.88 rad, height [0.13, 0.36] m.
///
/// Every single-axis command in the box is feasible; combinations need not
/// be (about 30 % of uniform box samples are feasible, most failures at low
/// height with large angles), which is what [`Kinematics::project`] handles.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PostureBox {
    /// Lower corner.
    pub lower: Posture,
    /// Upper corner.
    pub upper: Posture,
}

impl PostureBox {
    /// `(lower, upper)` on one axis.
    pub fn range(&self, axis: PostureAxis) -> (f64, f64) {
        (self.lower.get(axis), self.upper.get(axis))
    }

    /// True if every value lies within the box (NaN is outside).
    pub fn contains(&self, p: &Posture) -> bool {
        PostureAxis::ALL.iter().all(|&a| {
            let (lo, hi) = self.range(a);
            p.get(a) >= lo && p.get(a) <= hi
        })
    }

    /// Posture clamped into the box per axis (NaN entries stay NaN).
    pub fn clamp(&self, p: &Posture) -> Posture {
        let (lo, hi) = (self.lower.to_array(), self.upper.to_array());
        let v = p.to_array();
        Posture::from_array(std::array::from_fn(|i| v[i].clamp(lo[i], hi[i])))
    }
}

/// Trunk rotation `Rz(yaw) * Ry(pitch) * Rx(roll)` (body to world).
pub fn rotation(roll: f64, pitch: f64, yaw: f64) -> Rotation3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    // Written out rather than composed: it is on the hot path of feasible_range.
    Rotation3::from_matrix_unchecked(Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    ))
}

/// `(roll, pitch, yaw)` with `rotation(roll, pitch, yaw) == r` (ZYX Euler).
///
/// Pitch is in `[-π/2, π/2]`, roll and yaw in `[-π, π]`. At or near gimbal
/// lock (pitch ±π/2) roll is arbitrary and yaw is solved given that roll, so
/// the rotation is still reproduced; the result is never NaN for a finite
/// rotation matrix.
pub fn roll_pitch_yaw(r: &Rotation3<f64>) -> (f64, f64, f64) {
    let m = r.matrix();
    let roll = m[(2, 1)].atan2(m[(2, 2)]);
    let pitch = (-m[(2, 0)]).atan2(m[(0, 0)].hypot(m[(1, 0)]));
    // Yaw from R * Rx(roll)^T's second column, which stays well conditioned at gimbal lock.
    let (sr, cr) = roll.sin_cos();
    let yaw = (sr * m[(0, 2)] - cr * m[(0, 1)]).atan2(cr * m[(1, 1)] - sr * m[(1, 2)]);
    (roll, pitch, yaw)
}

/// Wrap `a` into `[center - π, center + π]`, so clamping to limits centred on
/// `center` goes to the circularly nearest limit.
fn wrap(a: f64, center: f64) -> f64 {
    a - TAU * ((a - center) / TAU).round()
}

/// Joint limits restated for [`Kinematics::leg_reach`]: (cos, sin) of each
/// range's middle, cosine of its half width, knee cosine range.
#[derive(Clone, Copy, Debug)]
struct ReachLimits {
    hip_mid: (f64, f64),
    hip_cos_half: f64,
    thigh_mid: (f64, f64),
    thigh_cos_half: f64,
    knee_cos: (f64, f64),
}

/// Mass and centre of mass of one link.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkMass {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link's own frame (after its joint's rotation), m.
    pub com: Vector3<f64>,
}

/// Link masses and joint origins of the robot, for its whole-body centre of mass.
///
/// The chain is the URDF's: trunk → hip (rotates about x) → thigh (about y) →
/// calf (about y), each link frame at its joint, `child = parent *
/// Translation(origin) * Rotation(axis * q)` as in the simulator. The joint
/// axes are those [`LegGeometry`] assumes; `Model::mass_model` (model.rs) reads the rest
/// from the model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MassModel {
    /// The trunk link (frame at the trunk centre).
    pub trunk: LinkMass,
    /// Hip, thigh and calf link of each leg, indexed by [`Leg::index`].
    pub legs: [[LinkMass; 3]; 4],
    /// Origins (m) of each leg's hip joint in the trunk frame, thigh joint in
    /// the hip link frame and calf joint in the thigh link frame.
    pub joint_origins: [[Vector3<f64>; 3]; 4],
}

impl MassModel {
    /// Total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.trunk.mass + self.legs.iter().flatten().map(|l| l.mass).sum::<f64>()
    }

    /// Mass-weighted sum `Σ m·c` (kg·m) of one leg's links in the trunk frame,
    /// from (cos, sin) of its hip, thigh and calf angles.
    fn leg_moment(&self, i: usize, cs: &[(f64, f64); 3]) -> Vector3<f64> {
        let [hip, thigh, calf] = &self.legs[i];
        let [o_hip, o_thigh, o_calf] = &self.joint_origins[i];
        let ((c0, s0), (c1, s1), (c2, s2)) = (cs[0], cs[1], cs[2]);
        let rx = |v: Vector3<f64>| Vector3::new(v.x, c0 * v.y - s0 * v.z, s0 * v.y + c0 * v.z);
        let ry = |c: f64, s: f64, v: Vector3<f64>| Vector3::new(c * v.x + s * v.z, v.y, c * v.z - s * v.x);
        // Innermost first: calf in the thigh frame, thigh + calf in the hip frame, then the hip link.
        let in_thigh = thigh.com * thigh.mass + (o_calf + ry(c2, s2, calf.com)) * calf.mass;
        let in_hip = hip.com * hip.mass + o_thigh * (thigh.mass + calf.mass) + ry(c1, s1, in_thigh);
        o_hip * (hip.mass + thigh.mass + calf.mass) + rx(in_hip)
    }

    /// Knee (calf joint) of leg `i` in the trunk frame, m, from (cos, sin) of its hip and
    /// thigh angles.
    fn knee(&self, i: usize, cs: &[(f64, f64); 3]) -> Vector3<f64> {
        let [o_hip, o_thigh, o_calf] = &self.joint_origins[i];
        let ((c0, s0), (c1, s1)) = (cs[0], cs[1]);
        let rx = |v: Vector3<f64>| Vector3::new(v.x, c0 * v.y - s0 * v.z, s0 * v.y + c0 * v.z);
        let ry = |v: Vector3<f64>| Vector3::new(c1 * v.x + s1 * v.z, v.y, c1 * v.z - s1 * v.x);
        o_hip + rx(o_thigh + ry(*o_calf))
    }

    /// Whole-robot centre of mass in the trunk frame, m, from (cos, sin) of all 12 joint angles.
    fn body_com(&self, cs: &[[(f64, f64); 3]; 4]) -> Vector3<f64> {
        let mut sum = self.trunk.com * self.trunk.mass;
        for (i, leg) in cs.iter().enumerate() {
            sum += self.leg_moment(i, leg);
        }
        sum / self.total_mass()
    }

    /// Whole-robot centre of mass in the world, m, for the trunk at
    /// `posture` (centre at `(0, 0, height)`) and joint angles `q` (12, leg-major).
    pub fn com_world(&self, posture: &Posture, q: &[f64; 12]) -> Vector3<f64> {
        let cs: [[(f64, f64); 3]; 4] = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let (s, c) = q[3 * i + j].sin_cos();
                (c, s)
            })
        });
        posture.rotation() * self.body_com(&cs) + Vector3::new(0.0, 0.0, posture.height)
    }
}

/// Radius of a knee for [`Kinematics::ground_clearance`]: half the thigh's 0.034 m thickness
/// plus a little, m.
pub const KNEE_RADIUS: f64 = 0.02;

/// Static stability requirement: mass model, support polygon and the margin asked for.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Stability {
    masses: MassModel,
    /// Required margin, m (`-inf`: the mass model is attached but does not constrain).
    margin: f64,
    /// Required height of the trunk's and the knees' lowest points above the ground, m
    /// (`-inf`: none).
    clearance: f64,
    /// Half extents of the trunk's collision box, m.
    trunk_half_extents: Vector3<f64>,
    /// Edges of the support polygon (convex hull of the nominal feet, ground
    /// plane): a point on the edge and the inward unit normal.
    edges: Vec<(Vector2<f64>, Vector2<f64>)>,
}

impl Stability {
    fn new(masses: MassModel, margin: f64, feet: &[Vector3<f64>; 4]) -> Self {
        let mut pts: Vec<Vector2<f64>> = feet.iter().map(|f| f.xy()).collect();
        pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        // Andrew's monotone chain, counter-clockwise, collinear points dropped.
        let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
            (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
        };
        let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * pts.len());
        for reverse in [false, true] {
            let start = hull.len();
            for k in 0..pts.len() {
                let p = pts[if reverse { pts.len() - 1 - k } else { k }];
                while hull.len() >= start + 2
                    && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], &p) <= 0.0
                {
                    hull.pop();
                }
                hull.push(p);
            }
            // Each sweep's last point starts the other one.
            hull.pop();
        }
        let edges = if hull.len() < 3 {
            Vec::new()
        } else {
            (0..hull.len())
                .map(|i| {
                    let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
                    let d = (b - a).normalize();
                    (a, Vector2::new(-d.y, d.x))
                })
                .collect()
        };
        Stability {
            masses,
            margin,
            clearance: f64::NEG_INFINITY,
            // Set with the clearance by `with_ground_clearance`; unused until then.
            trunk_half_extents: Vector3::zeros(),
            edges,
        }
    }

    /// Smallest signed distance (m) of the ground point `c` to the support
    /// polygon's edge lines: the distance to the boundary inside, negative
    /// outside; `-inf` for a degenerate polygon or a non-finite point.
    fn margin_of(&self, c: Vector2<f64>) -> f64 {
        if self.edges.is_empty() || !(c.x.is_finite() && c.y.is_finite()) {
            return f64::NEG_INFINITY;
        }
        self.edges
            .iter()
            .fold(f64::INFINITY, |m, (p, n)| m.min(n.dot(&(c - p))))
    }
}

/// Kinematic model: leg geometry, the stance the feet keep, and the command box.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Kinematics {
    /// Leg geometry and joint limits.
    pub geometry: LegGeometry,
    /// World positions of the foot centres (on the ground, z = foot radius),
    /// each under its thigh joint in the nominal stance; indexed by [`Leg::index`].
    pub nominal_feet: [Vector3<f64>; 4],
    /// Box that posture commands are drawn from; see [`PostureBox`] for how it is chosen.
    pub limits: PostureBox,
    /// Static stability check, if attached ([`Kinematics::with_stability`]).
    stability: Option<Stability>,
}

impl Kinematics {
    /// Model for `geometry`, with nominal feet and the command box derived from it.
    ///
    /// The box is measured (a few hundred feasibility checks, ~0.05 ms in
    /// release). If the nominal posture is infeasible for this geometry, an
    /// axis whose range cannot be measured collapses to the nominal value.
    /// `nominal_feet` and `limits` are not recomputed if `geometry` is
    /// changed afterwards: build a new model instead.
    pub fn new(geometry: LegGeometry) -> Self {
        let nominal_feet = std::array::from_fn(|i| {
            let leg = Leg::ALL[i];
            let hip = geometry.hip_positions[i];
            Vector3::new(
                hip.x,
                hip.y + geometry.signed_abad_offset(leg),
                geometry.foot_radius,
            )
        });
        let mut k = Kinematics {
            geometry,
            nominal_feet,
            limits: PostureBox {
                lower: Posture::new(0.0, 0.0, 0.0, 0.0),
                upper: Posture::new(0.0, 0.0, 0.0, 0.0),
            },
            stability: None,
        };
        k.limits = k.measure_box();
        k
    }

    /// This model with static stability added to feasibility: a posture is
    /// feasible only if, in addition, the whole-robot centre of mass (trunk
    /// plus legs at the [`Kinematics::posture_ik`] angles, from `masses`)
    /// projects into the support polygon of [`Kinematics::nominal_feet`] at
    /// least `margin` (m) from every edge ([`Kinematics::stability_margin`]
    /// ≥ `margin`).
    ///
    /// [`Kinematics::is_feasible`], [`Kinematics::feasible_range`] and
    /// [`Kinematics::project`] then all answer for the stable set, and the
    /// command box is measured again on it (on the A1, margins below about
    /// 0.12 m never bind, so the box is unchanged). `margin = -inf` attaches the mass model for
    /// [`Kinematics::stability_margin`] only and leaves feasibility purely
    /// kinematic. A margin at or above the nominal posture's own margin
    /// makes the nominal posture infeasible, and [`Kinematics::project`]
    /// then falls back to it unchecked.
    ///
    /// # Panics
    /// If `margin` is NaN.
    pub fn with_stability(mut self, masses: MassModel, margin: f64) -> Self {
        assert!(!margin.is_nan(), "stability margin is NaN");
        self.stability = Some(Stability::new(masses, margin, &self.nominal_feet));
        self.limits = self.measure_box();
        self
    }

    /// This model (with a stability check attached) also requiring the trunk box, of
    /// `trunk_half_extents` (m) about the trunk origin, and the knees to stay `clearance` (m)
    /// above the ground: a trunk or a knee on the ground takes the load off a foot, and the
    /// robot topples.
    ///
    /// # Panics
    /// Without a stability check attached, or if `clearance` is NaN.
    pub fn with_ground_clearance(mut self, clearance: f64, trunk_half_extents: Vector3<f64>) -> Self {
        assert!(!clearance.is_nan(), "ground clearance is NaN");
        let s = self.stability.as_mut().expect("with_stability first");
        s.clearance = clearance;
        s.trunk_half_extents = trunk_half_extents;
        self.limits = self.measure_box();
        self
    }

    /// The mass model and required margin (m), if a stability check is attached.
    pub fn stability(&self) -> Option<(&MassModel, f64)> {
        self.stability.as_ref().map(|s| (&s.masses, s.margin))
    }

    /// Whole-robot centre of mass in the world (m) for `posture`, legs at the
    /// [`Kinematics::posture_ik`] angles; `None` without a mass model or for a
    /// non-finite posture.
    pub fn centre_of_mass(&self, posture: &Posture) -> Option<Vector3<f64>> {
        let s = self.stability.as_ref()?;
        if !posture.is_finite() {
            return None;
        }
        Some(s.masses.com_world(posture, &self.posture_ik(posture).0))
    }

    /// Static stability margin of `posture`, m: signed distance of the
    /// whole-robot centre of mass ([`Kinematics::centre_of_mass`]), projected
    /// onto the ground, to the nearest edge of the support polygon of the four
    /// [`Kinematics::nominal_feet`] (positive inside, negative outside by the
    /// largest edge-line violation).
    ///
    /// `None` without a mass model ([`Kinematics::with_stability`]) or for a
    /// non-finite posture. For a kinematically infeasible posture the legs are
    /// at their projected IK angles, so the value is only indicative. About
    /// 1 µs (one posture IK).
    pub fn stability_margin(&self, posture: &Posture) -> Option<f64> {
        let c = self.centre_of_mass(posture)?;
        Some(self.stability.as_ref()?.margin_of(c.xy()))
    }

    /// Model for the A1 ([`LegGeometry::a1`]).
    pub fn a1() -> Self {
        Kinematics::new(LegGeometry::a1())
    }

    /// Nominal posture: level trunk (roll = pitch = yaw = 0) at height
    /// `foot_radius + 0.65 * (thigh + calf)`, i.e. 0.28 m on the A1.
    ///
    /// There the legs stand vertically with joints `(0, ≈0.863, ≈-1.726)`,
    /// close to [`STANDING_POSE`] (whose own height would be 0.29 m); it is
    /// well inside the feasible set and is the anchor of [`Kinematics::project`].
    pub fn nominal_posture(&self) -> Posture {
        let g = &self.geometry;
        Posture::new(
            0.0,
            0.0,
            0.0,
            g.foot_radius + NOMINAL_EXTENSION * (g.thigh + g.calf),
        )
    }

    /// Foot centre relative to `leg`'s hip joint, axes parallel to the body frame, for joints `q = (hip, thigh, calf)`.
    pub fn leg_fk(&self, leg: Leg, q: [f64; 3]) -> Vector3<f64> {
        let g = &self.geometry;
        let d = g.signed_abad_offset(leg);
        let (s0, c0) = q[0].sin_cos();
        let (s1, c1) = q[1].sin_cos();
        let (s12, c12) = (q[1] + q[2]).sin_cos();
        // Foot in the hip link frame: lateral offset d plus the sagittal thigh-calf chain.
        let x = -g.thigh * s1 - g.calf * s12;
        let zp = -g.thigh * c1 - g.calf * c12;
        Vector3::new(x, c0 * d - s0 * zp, s0 * d + c0 * zp)
    }

    /// Closed-form IK for one leg: joints `(hip, thigh, calf)` putting the foot
    /// centre at `p` (relative to the hip joint, body-frame axes), and whether
    /// `p` is reachable within the joint limits.
    ///
    /// The knee-backwards solution (calf ≤ 0) is returned; between the two
    /// abduction branches (foot below or above the thigh joint) the one
    /// within limits wins, the foot-below one on a tie. The angles are always
    /// finite and within limits: an unreachable target (inside the abduction
    /// circle, nearer or farther than the calf limits allow, or needing a hip
    /// or thigh angle past its limit) gets its leg length clamped into range
    /// along the same direction and the angles clamped into limits, and is
    /// flagged `false`. A non-finite target gives the standing pose and `false`.
    pub fn leg_ik(&self, leg: Leg, p: Vector3<f64>) -> ([f64; 3], bool) {
        self.leg_ik_with(&self.reach_limits(), leg, p)
    }

    /// [`Kinematics::leg_ik`] with the limit constants precomputed.
    fn leg_ik_with(&self, lim: &ReachLimits, leg: Leg, p: Vector3<f64>) -> ([f64; 3], bool) {
        let g = &self.geometry;
        let standing = || (g.clamp_joints(STANDING_POSE), false);
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return standing();
        }
        let scale = p.amax();
        let p = if scale > FAR { p * (FAR / scale) } else { p };
        // The flag is the trig-free test, so it agrees exactly with is_feasible.
        let reach = self.leg_reach(lim, leg, &p);
        let (l1, l2) = (g.thigh, g.calf);
        let d = g.signed_abad_offset(leg);

        // h: distance of the foot from the thigh joint's x axis within the leg plane.
        let h_target = (p.y * p.y + p.z * p.z - d * d).max(0.0).sqrt();
        let (mut x, mut h) = (p.x, h_target);
        let c2_raw = (x * x + h * h - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        let mut q2 = -c2_raw.clamp(-1.0, 1.0).acos();
        if reach.is_none() && !(q2 >= g.lower[2] && q2 <= g.upper[2]) {
            q2 = q2.clamp(g.lower[2], g.upper[2]);
            // Leg length the clamped knee gives; keep the target's direction in the leg plane.
            let rc = (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * q2.cos()).max(0.0).sqrt();
            let r = x.hypot(h);
            if r > 0.0 {
                x = x / r * rc;
                h = h / r * rc;
            } else {
                x = 0.0;
                h = rc;
            }
        }
        let (s2, c2) = q2.sin_cos();
        let knee = (l2 * s2).atan2(l1 + l2 * c2);
        let azimuth = p.z.atan2(p.y);
        let hip_center = 0.5 * (g.lower[0] + g.upper[0]);
        let thigh_center = 0.5 * (g.lower[1] + g.upper[1]);
        // The hip angle uses the target's own h so that the leg plane contains
        // the target and a clamped leg length only slides the foot along the
        // ray from the thigh joint. Sign +1 is the foot-below-thigh branch.
        let solve = |sign: f64| {
            [
                wrap(azimuth - (-sign * h_target).atan2(d), hip_center),
                wrap((-x).atan2(sign * h) - knee, thigh_center),
                q2,
            ]
        };
        let q = match reach {
            Some(sign) => solve(sign),
            None => {
                let (below, above) = (solve(1.0), solve(-1.0));
                if g.limit_violation(above) < g.limit_violation(below) {
                    above
                } else {
                    below
                }
            }
        };
        // Clamping only trims round-off when reachable; otherwise it is the projection.
        let q = g.clamp_joints(q);
        if q.iter().all(|v| v.is_finite()) {
            (q, reach.is_some())
        } else {
            standing()
        }
    }

    /// Joint limits restated for the trig-free reachability test.
    fn reach_limits(&self) -> ReachLimits {
        let (lo, hi) = (self.geometry.lower, self.geometry.upper);
        let mid = |j: usize| {
            let (s, c) = (0.5 * (lo[j] + hi[j])).sin_cos();
            (c, s)
        };
        let cos_half = |j: usize| {
            let w = 0.5 * (hi[j] - lo[j]);
            // A range of a full turn or more never binds; -2 < any cosine.
            if w >= PI {
                -2.0
            } else {
                w.cos()
            }
        };
        ReachLimits {
            hip_mid: mid(0),
            hip_cos_half: cos_half(0),
            thigh_mid: mid(1),
            thigh_cos_half: cos_half(1),
            knee_cos: (lo[2].max(-PI).cos(), hi[2].min(0.0).cos()),
        }
    }

    /// Abduction branch (+1: foot below the thigh joint, -1: above) on which
    /// `p` is reachable within the joint limits, or `None`.
    ///
    /// Angles are never formed: a limit `|q - mid| <= half` is tested as
    /// `cos(q - mid) >= cos(half)` on unnormalised (cos, sin) pairs, which
    /// keeps the scans of `feasible_range` free of trig calls.
    fn leg_reach(&self, lim: &ReachLimits, leg: Leg, p: &Vector3<f64>) -> Option<f64> {
        self.leg_reach_trig(lim, leg, p).map(|(sign, _)| sign)
    }

    /// [`Kinematics::leg_reach`] that also returns (cos, sin) of the hip,
    /// thigh and calf angles of the solution (those of [`Kinematics::leg_ik`]),
    /// still without trig calls.
    fn leg_reach_trig(
        &self,
        lim: &ReachLimits,
        leg: Leg,
        p: &Vector3<f64>,
    ) -> Option<(f64, [(f64, f64); 3])> {
        let g = &self.geometry;
        let (x, y, z) = (p.x, p.y, p.z);
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return None;
        }
        let (l1, l2) = (g.thigh, g.calf);
        let d = g.signed_abad_offset(leg);
        let rho2 = y * y + z * z;
        let h2 = rho2 - d * d;
        if h2 < -H2_TOL {
            return None;
        }
        let h = h2.max(0.0).sqrt();
        let r2 = x * x + h * h;
        let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        // Written so that NaN (overflow, degenerate geometry) is unreachable.
        if !(c2 >= lim.knee_cos.0 - COS_TOL && c2 <= lim.knee_cos.1 + COS_TOL) {
            return None;
        }
        let c2 = c2.clamp(-1.0, 1.0);
        let s2 = -(1.0 - c2 * c2).max(0.0).sqrt();
        let (a, b) = (l1 + l2 * c2, l2 * s2);
        for sign in [1.0, -1.0] {
            let hh = sign * h;
            // (cos q0, sin q0) * rho²: rotation taking (d, -hh) onto (y, z).
            let (c0, s0) = (d * y - hh * z, d * z + hh * y);
            let hip_ok = c0 * lim.hip_mid.0 + s0 * lim.hip_mid.1 >= (lim.hip_cos_half - COS_TOL) * rho2;
            // (cos q1, sin q1) * r²: direction (hh, -x) turned back by the knee's (a, b).
            let (c1, s1) = (hh * a - x * b, -x * a - hh * b);
            let thigh_ok = c1 * lim.thigh_mid.0 + s1 * lim.thigh_mid.1 >= (lim.thigh_cos_half - COS_TOL) * r2;
            if hip_ok && thigh_ok {
                return Some((sign, [(c0 / rho2, s0 / rho2), (c1 / r2, s1 / r2), (c2, s2)]));
            }
        }
        None
    }

    /// [`Kinematics::is_feasible`] with the limit constants precomputed.
    fn feasible_with(&self, lim: &ReachLimits, posture: &Posture) -> bool {
        match &self.stability {
            None => {
                let targets = self.foot_targets(posture);
                // Early exit: most scan points that fail, fail on the first leg or two.
                Leg::ALL
                    .iter()
                    .all(|&leg| self.leg_reach(lim, leg, &targets[leg.index()]).is_some())
            }
            // NaN (a degenerate solution) compares false: infeasible.
            Some(s) => self.margin_with(lim, s, posture).is_some_and(|m| m >= s.margin),
        }
    }

    /// Lowest point of the trunk box and the knees above the ground, m (the knees as
    /// spheres of [`KNEE_RADIUS`] at the calf joints), for a posture every leg reaches.
    fn clearance_with(&self, s: &Stability, posture: &Posture, cs: &[[(f64, f64); 3]; 4]) -> f64 {
        let r = posture.rotation();
        let h = s.trunk_half_extents;
        // The lowest corner of a box rotated by r: centre z minus Σ |r_zk| h_k.
        let row = r.matrix().row(2);
        let trunk = posture.height - (row[0].abs() * h.x + row[1].abs() * h.y + row[2].abs() * h.z);
        let knees = (0..4)
            .map(|i| posture.height + (r * s.masses.knee(i, &cs[i])).z - KNEE_RADIUS)
            .fold(f64::INFINITY, f64::min);
        trunk.min(knees)
    }

    /// Lowest point of the trunk box and the knees above the ground (m) for `posture`, legs
    /// at the IK angles; `None` without an attached mass model or if a leg cannot reach.
    pub fn ground_clearance(&self, posture: &Posture) -> Option<f64> {
        let s = self.stability.as_ref()?;
        let lim = self.reach_limits();
        let cs = self.leg_solutions(&lim, posture)?;
        Some(self.clearance_with(s, posture, &cs))
    }

    /// (cos, sin) of every joint angle of the trig-free leg solutions for `posture`.
    fn leg_solutions(&self, lim: &ReachLimits, posture: &Posture) -> Option<[[(f64, f64); 3]; 4]> {
        let r = posture.rotation();
        let centre = Vector3::new(0.0, 0.0, posture.height);
        let mut cs = [[(0.0, 0.0); 3]; 4];
        for leg in Leg::ALL {
            let i = leg.index();
            let target =
                r.inverse_transform_vector(&(self.nominal_feet[i] - centre)) - self.geometry.hip_positions[i];
            cs[i] = self.leg_reach_trig(lim, leg, &target)?.1;
        }
        Some(cs)
    }

    /// Stability margin of a kinematically feasible posture, from the
    /// trig-free leg solutions (equal to [`Kinematics::stability_margin`] up
    /// to round-off); `None` if some leg cannot reach.
    ///
    /// A posture whose trunk or knees come closer to the ground than the required clearance
    /// ([`Kinematics::with_ground_clearance`]) counts as unstable too: `-inf`.
    fn margin_with(&self, lim: &ReachLimits, s: &Stability, posture: &Posture) -> Option<f64> {
        let cs = self.leg_solutions(lim, posture)?;
        if s.clearance > f64::NEG_INFINITY && self.clearance_with(s, posture, &cs) < s.clearance {
            return Some(f64::NEG_INFINITY);
        }
        Some(s.margin_of((posture.rotation() * s.masses.body_com(&cs)).xy()))
    }

    /// Foot centres relative to each hip joint (body-frame axes) when the
    /// trunk takes `posture` and the feet stay at [`Kinematics::nominal_feet`].
    ///
    /// `foot = Rᵀ (foot_world - (0, 0, height)) - hip_position`, one rigid
    /// transform for any combination of the four axes.
    pub fn foot_targets(&self, posture: &Posture) -> [Vector3<f64>; 4] {
        let r = posture.rotation();
        let centre = Vector3::new(0.0, 0.0, posture.height);
        std::array::from_fn(|i| {
            r.inverse_transform_vector(&(self.nominal_feet[i] - centre)) - self.geometry.hip_positions[i]
        })
    }

    /// World positions of the foot centres for trunk `posture` and 12 joint
    /// angles `q` (leg-major); inverse of [`Kinematics::posture_ik`].
    pub fn feet_world(&self, posture: &Posture, q: &[f64; 12]) -> [Vector3<f64>; 4] {
        let r = posture.rotation();
        let centre = Vector3::new(0.0, 0.0, posture.height);
        std::array::from_fn(|i| {
            let leg = Leg::ALL[i];
            let local = self.leg_fk(leg, [q[3 * i], q[3 * i + 1], q[3 * i + 2]]);
            r * (self.geometry.hip_positions[i] + local) + centre
        })
    }

    /// Joint angles (12, leg-major) for `posture`, and whether every leg reaches its target within limits.
    ///
    /// When infeasible the angles are still finite and within limits (each
    /// leg projected as in [`Kinematics::leg_ik`]).
    pub fn posture_ik(&self, posture: &Posture) -> ([f64; 12], bool) {
        let targets = self.foot_targets(posture);
        let lim = self.reach_limits();
        let mut q = [0.0; 12];
        let mut ok = true;
        for leg in Leg::ALL {
            let i = leg.index();
            let (ql, okl) = self.leg_ik_with(&lim, leg, targets[i]);
            q[3 * i..3 * i + 3].copy_from_slice(&ql);
            ok &= okl;
        }
        (q, ok)
    }

    /// True if every leg can reach its foot target for `posture` within joint
    /// limits and, with a stability check attached
    /// ([`Kinematics::with_stability`]), the stability margin is at least the
    /// required one.
    ///
    /// Membership of [`Kinematics::limits`] is not required.
    pub fn is_feasible(&self, posture: &Posture) -> bool {
        self.feasible_with(&self.reach_limits(), posture)
    }

    /// Feasible interval of `axis` with the other three values held at `posture`'s, within the box range of that axis.
    ///
    /// Returns the contiguous interval containing `posture`'s own value
    /// (clamped into the box range) if that is feasible, otherwise the
    /// feasible interval nearest to it; `None` if no value is feasible or
    /// `posture` is not finite. Found by a 64-step scan of the box range plus
    /// bisection of each end to 1e-6, so the ends are feasible and lie within
    /// 1e-6 of the boundary; feasible or infeasible pieces narrower than a
    /// scan step (1/64 of the range) can be missed. Cost: at most ~100
    /// trig-free posture feasibility checks; on the A1 in release about
    /// 7-12 µs on average and under 20 µs at the 99th percentile.
    pub fn feasible_range(&self, axis: PostureAxis, posture: &Posture) -> Option<(f64, f64)> {
        let (lo, hi) = self.limits.range(axis);
        self.interval(axis, posture, lo, hi)
    }

    /// [`Kinematics::feasible_range`] over an arbitrary window `[lo, hi]`.
    fn interval(&self, axis: PostureAxis, base: &Posture, lo: f64, hi: f64) -> Option<(f64, f64)> {
        if !base.is_finite() || !lo.is_finite() || !hi.is_finite() || lo > hi {
            return None;
        }
        let lim = self.reach_limits();
        let feasible = |t: f64| self.feasible_with(&lim, &base.with(axis, t));
        let v = base.get(axis).clamp(lo, hi);
        if lo == hi {
            return feasible(lo).then_some((lo, lo));
        }
        let n = SCAN_STEPS as isize;
        let step = (hi - lo) / SCAN_STEPS as f64;
        // Last grid point is hi exactly so that box edges are hit.
        let grid = |i: isize| if i >= n { hi } else { lo + i as f64 * step };
        let bisect = |mut good: f64, mut bad: f64| {
            while (bad - good).abs() > RANGE_TOL {
                let mid = 0.5 * (good + bad);
                if feasible(mid) {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            good
        };
        // Walk grid points from index i in direction dir while feasible; bisect at the first failure.
        let expand = |mut good: f64, mut i: isize, dir: isize| loop {
            if !(0..=n).contains(&i) {
                return good;
            }
            let t = grid(i);
            if feasible(t) {
                good = t;
                i += dir;
            } else {
                return bisect(good, t);
            }
        };
        // k: grid index at or just below v.
        let mut k = (((v - lo) / step).floor() as isize).clamp(0, n);
        if grid(k) > v {
            k -= 1;
        }
        if feasible(v) {
            let below = if k >= 0 && grid(k) < v { k } else { k - 1 };
            let above = k + 1;
            return Some((expand(v, below, -1), expand(v, above, 1)));
        }
        // v infeasible: visit grid points in order of distance from v; the first feasible one is nearest.
        let (mut il, mut ir) = (k, k + 1);
        loop {
            let left_ok = il >= 0;
            let right_ok = ir <= n;
            if !left_ok && !right_ok {
                return None;
            }
            let take_left = left_ok && (!right_ok || v - grid(il) <= grid(ir) - v);
            if take_left {
                let t = grid(il);
                if feasible(t) {
                    // Everything from t's right neighbour (or v) up to v was infeasible.
                    let bad = if il == k { v } else { grid(il + 1) };
                    return Some((expand(t, il - 1, -1), bisect(t, bad)));
                }
                il -= 1;
            } else {
                let t = grid(ir);
                if feasible(t) {
                    let bad = if ir == k + 1 { v } else { grid(ir - 1) };
                    return Some((bisect(t, bad), expand(t, ir + 1, 1)));
                }
                ir += 1;
            }
        }
    }

    /// A feasible posture in the box near `posture`, and whether it differs from `posture`.
    ///
    /// A feasible posture inside the box is returned unchanged with `false`.
    /// Otherwise the request is clamped into the box; if still infeasible,
    /// the largest feasible fraction of the segment from the nominal posture
    /// towards it is found by bisection, then each axis in turn (up to three
    /// passes) is pushed from there towards its requested value as far as
    /// stays feasible. The result is always finite, in the box and feasible
    /// (given a feasible nominal posture inside the box, as on the A1).
    /// A non-finite request gives the nominal posture and `true`.
    /// Cost: one feasibility check if nothing changes; when it has to search,
    /// up to a few hundred (tens of µs in release).
    pub fn project(&self, posture: &Posture) -> (Posture, bool) {
        let nominal = self.nominal_posture();
        let lim = self.reach_limits();
        let feasible = |p: &Posture| self.feasible_with(&lim, p);
        if !posture.is_finite() {
            return (nominal, true);
        }
        if self.limits.contains(posture) && feasible(posture) {
            return (*posture, false);
        }
        let target = self.limits.clamp(posture);
        if feasible(&target) {
            return (target, true);
        }
        let start = self.limits.clamp(&nominal);
        if !feasible(&start) {
            // Only for a geometry whose nominal posture is outside the box or infeasible.
            return (nominal, true);
        }
        let (s, t) = (start.to_array(), target.to_array());
        let lerp = |f: f64| Posture::from_array(std::array::from_fn(|i| s[i] + f * (t[i] - s[i])));
        let (mut good, mut bad) = (0.0, 1.0);
        while bad - good > PROJECT_TOL {
            let mid = 0.5 * (good + bad);
            if feasible(&lerp(mid)) {
                good = mid;
            } else {
                bad = mid;
            }
        }
        let mut q = lerp(good);
        for _ in 0..3 {
            let mut moved = false;
            for axis in PostureAxis::ALL {
                let (from, to) = (q.get(axis), target.get(axis));
                if (to - from).abs() <= PROJECT_TOL {
                    continue;
                }
                let reached = if feasible(&q.with(axis, to)) {
                    to
                } else {
                    let (mut good, mut bad) = (from, to);
                    while (bad - good).abs() > PROJECT_TOL {
                        let mid = 0.5 * (good + bad);
                        if feasible(&q.with(axis, mid)) {
                            good = mid;
                        } else {
                            bad = mid;
                        }
                    }
                    good
                };
                if (reached - from).abs() > PROJECT_TOL {
                    q = q.with(axis, reached);
                    moved = true;
                }
            }
            if !moved {
                break;
            }
        }
        (q, true)
    }

    /// Command box: single-axis feasible ranges at nominal, shrunk and rounded (see [`PostureBox`]).
    fn measure_box(&self) -> PostureBox {
        let g = &self.geometry;
        let nominal = self.nominal_posture();
        let mut lower = nominal;
        let mut upper = nominal;
        for axis in PostureAxis::ALL {
            let (lo, hi) = match axis {
                PostureAxis::Height => (g.foot_radius, g.foot_radius + g.thigh + g.calf),
                _ => (-1.5, 1.5),
            };
            let n = nominal.get(axis);
            if let Some((a, b)) = self.interval(axis, &nominal, lo, hi) {
                let a = ((n + BOX_KEEP * (a - n)) * 100.0).ceil() / 100.0;
                let b = ((n + BOX_KEEP * (b - n)) * 100.0).floor() / 100.0;
                // Rounding must not push the box past the nominal value.
                lower = lower.with(axis, a.min(n));
                upper = upper.with(axis, b.max(n));
            }
        }
        PostureBox { lower, upper }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;
    use std::sync::OnceLock;

    fn kin() -> &'static Kinematics {
        static K: OnceLock<Kinematics> = OnceLock::new();
        K.get_or_init(Kinematics::a1)
    }

    /// Margin required by [`stable_kin`], m: between the smallest margin of a
    /// kinematically feasible box posture (~0.124) and the nominal one
    /// (~0.131), so that stability binds often.
    const TEST_MARGIN: f64 = 0.128;

    /// The A1 with the mass model attached but no stability requirement.
    fn mass_kin() -> &'static Kinematics {
        static K: OnceLock<Kinematics> = OnceLock::new();
        K.get_or_init(|| {
            Kinematics::a1().with_stability(crate::model::Model::a1().mass_model(), f64::NEG_INFINITY)
        })
    }

    /// The A1 requiring a stability margin of [`TEST_MARGIN`].
    fn stable_kin() -> &'static Kinematics {
        static K: OnceLock<Kinematics> = OnceLock::new();
        K.get_or_init(|| Kinematics::a1().with_stability(crate::model::Model::a1().mass_model(), TEST_MARGIN))
    }

    /// The A1 requiring a stability margin of 0.
    fn zero_margin_kin() -> &'static Kinematics {
        static K: OnceLock<Kinematics> = OnceLock::new();
        K.get_or_init(|| Kinematics::a1().with_stability(crate::model::Model::a1().mass_model(), 0.0))
    }

    /// Whole-robot CoM computed as the simulator places its bodies: link poses
    /// from the model's joint origins and axes, each link's CoM transformed by its pose.
    fn direct_com(model: &crate::model::Model, p: &Posture, q: &[f64; 12]) -> Vector3<f64> {
        use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
        let root = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, p.height),
            UnitQuaternion::from_rotation_matrix(&p.rotation()),
        );
        let mut poses = vec![root; model.links.len()];
        for (i, j) in model.joints.iter().enumerate() {
            let rot = UnitQuaternion::from_scaled_axis(j.axis * q[i]);
            poses[j.child] = poses[j.parent] * Translation3::from(j.origin) * rot;
        }
        let mut sum = Vector3::zeros();
        for (link, pose) in model.links.iter().zip(&poses) {
            sum += (pose * Point3::from(link.inertial.com)).coords * link.inertial.mass;
        }
        sum / model.mass()
    }

    /// True if some joint angle of the posture IK differs by more than 0.01 rad
    /// between two nearby postures (an abduction branch switch).
    fn ik_jumps(k: &Kinematics, a: &Posture, b: &Posture) -> bool {
        let (qa, qb) = (k.posture_ik(a).0, k.posture_ik(b).0);
        qa.iter().zip(&qb).any(|(x, y)| (x - y).abs() > 0.01)
    }

    /// Stability margin by the trig-free path that feasibility uses.
    fn fast_margin(k: &Kinematics, p: &Posture) -> Option<f64> {
        k.margin_with(&k.reach_limits(), k.stability.as_ref()?, p)
    }

    fn leg_strategy() -> impl Strategy<Value = Leg> {
        (0usize..4).prop_map(|i| Leg::ALL[i])
    }

    /// An angle within [lo, hi], hitting the limits themselves now and then.
    fn joint(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
        prop_oneof![8 => lo..=hi, 1 => Just(lo), 1 => Just(hi)]
    }

    fn joints() -> impl Strategy<Value = [f64; 3]> {
        let g = LegGeometry::a1();
        (
            joint(g.lower[0], g.upper[0]),
            joint(g.lower[1], g.upper[1]),
            joint(g.lower[2], g.upper[2]),
        )
            .prop_map(|(a, b, c)| [a, b, c])
    }

    /// Absurd and ordinary numbers alike.
    fn wild() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<f64>(),
            -1.0..1.0f64,
            -1e3..1e3f64,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(0.0),
            Just(-0.0),
            Just(1e-300),
            Just(-1e300),
            Just(f64::MAX),
            Just(f64::MIN),
            Just(f64::MIN_POSITIVE),
            Just(5e-324),
        ]
    }

    fn in_box() -> impl Strategy<Value = Posture> {
        let b = kin().limits;
        (
            b.lower.roll..=b.upper.roll,
            b.lower.pitch..=b.upper.pitch,
            b.lower.yaw..=b.upper.yaw,
            b.lower.height..=b.upper.height,
        )
            .prop_map(|(r, p, y, h)| Posture::new(r, p, y, h))
    }

    /// Random box posture pulled towards nominal until feasible.
    fn feasible_posture() -> impl Strategy<Value = Posture> {
        in_box().prop_map(|raw| {
            let k = kin();
            let n = k.nominal_posture().to_array();
            let mut p = raw.to_array();
            for _ in 0..60 {
                if k.is_feasible(&Posture::from_array(p)) {
                    break;
                }
                p = std::array::from_fn(|i| 0.5 * (p[i] + n[i]));
            }
            Posture::from_array(p)
        })
    }

    fn axis_strategy() -> impl Strategy<Value = PostureAxis> {
        (0usize..4).prop_map(|i| PostureAxis::ALL[i])
    }

    fn all_within_limits(g: &LegGeometry, q: &[f64; 12]) -> bool {
        (0..4).all(|i| g.within_limits([q[3 * i], q[3 * i + 1], q[3 * i + 2]]))
    }

    /// FK written as the URDF chain with nalgebra rotations, independent of `leg_fk`.
    fn urdf_fk(g: &LegGeometry, leg: Leg, q: [f64; 3]) -> Vector3<f64> {
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), q[0]);
        let ry1 = Rotation3::from_axis_angle(&Vector3::y_axis(), q[1]);
        let ry2 = Rotation3::from_axis_angle(&Vector3::y_axis(), q[2]);
        let d = g.signed_abad_offset(leg);
        rx * (Vector3::new(0.0, d, 0.0)
            + ry1 * (Vector3::new(0.0, 0.0, -g.thigh) + ry2 * Vector3::new(0.0, 0.0, -g.calf)))
    }

    proptest! {
        #[test]
        fn fk_matches_urdf_chain(leg in leg_strategy(), q in joints()) {
            let k = kin();
            prop_assert!((k.leg_fk(leg, q) - urdf_fk(&k.geometry, leg, q)).norm() < 1e-14);
        }

        #[test]
        fn fk_ik_is_identity_on_reachable_targets(leg in leg_strategy(), q in joints()) {
            let k = kin();
            let p = k.leg_fk(leg, q);
            let (qi, ok) = k.leg_ik(leg, p);
            prop_assert!(ok, "target {p:?} from {q:?} judged unreachable, ik {qi:?}");
            prop_assert!(k.geometry.within_limits(qi));
            let err = (k.leg_fk(leg, qi) - p).norm();
            prop_assert!(err < 1e-9, "err {err:e} for q {q:?} -> {qi:?}");
        }

        #[test]
        fn ik_recovers_generic_angles(
            leg in leg_strategy(),
            q0 in -0.75..0.75f64,
            q1 in -0.95..2.3f64,
            q2 in -2.6..-1.0f64,
        ) {
            let k = kin();
            let g = &k.geometry;
            // Generic: foot clearly below the thigh joint (the preferred branch);
            // the q1 range keeps that the common case, the rest is skipped
            // rather than rejected so that large case counts do not abort.
            let zp = -g.thigh * q1.cos() - g.calf * (q1 + q2).cos();
            if zp >= -0.02 {
                return Ok(());
            }
            let (qi, ok) = k.leg_ik(leg, k.leg_fk(leg, [q0, q1, q2]));
            prop_assert!(ok);
            for (a, b) in qi.iter().zip([q0, q1, q2]) {
                prop_assert!((a - b).abs() < 1e-8, "{qi:?} vs {:?}", [q0, q1, q2]);
            }
        }

        #[test]
        fn posture_ik_keeps_feet_on_nominal(p in feasible_posture()) {
            let k = kin();
            let (q, ok) = k.posture_ik(&p);
            prop_assert!(ok);
            prop_assert!(all_within_limits(&k.geometry, &q));
            for (w, n) in k.feet_world(&p, &q).iter().zip(&k.nominal_feet) {
                prop_assert!((w - n).norm() < 1e-9, "{p:?}: {w:?} vs {n:?}");
            }
        }

        #[test]
        fn leg_ik_is_total(leg in leg_strategy(), x in wild(), y in wild(), z in wild()) {
            let k = kin();
            let (q, ok) = k.leg_ik(leg, Vector3::new(x, y, z));
            prop_assert!(q.iter().all(|v| v.is_finite()));
            prop_assert!(k.geometry.within_limits(q), "{q:?}");
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                prop_assert!(!ok);
                prop_assert_eq!(q, STANDING_POSE);
            }
        }

        #[test]
        fn posture_ik_and_project_are_total(r in wild(), p in wild(), y in wild(), h in wild()) {
            let k = kin();
            let pst = Posture::new(r, p, y, h);
            let (q, ok) = k.posture_ik(&pst);
            prop_assert!(all_within_limits(&k.geometry, &q), "{q:?}");
            if !pst.is_finite() {
                prop_assert!(!ok);
            }
            let (pr, changed) = k.project(&pst);
            prop_assert!(pr.is_finite());
            prop_assert!(k.limits.contains(&pr));
            prop_assert!(k.is_feasible(&pr), "{pst:?} -> {pr:?}");
            prop_assert_eq!(changed, pr != pst);
            let (qp, okp) = k.posture_ik(&pr);
            prop_assert!(okp && all_within_limits(&k.geometry, &qp));
        }

        #[test]
        fn roll_pitch_yaw_inverts_rotation(
            r in -3.1..3.1f64,
            p in -1.56..1.56f64,
            y in -3.1..3.1f64,
        ) {
            let (r2, p2, y2) = roll_pitch_yaw(&rotation(r, p, y));
            prop_assert!((r2 - r).abs() < 1e-9 && (p2 - p).abs() < 1e-9 && (y2 - y).abs() < 1e-9,
                "{:?} vs {:?}", (r2, p2, y2), (r, p, y));
        }

        #[test]
        fn roll_pitch_yaw_reproduces_rotation_near_gimbal_lock(
            r in -PI..PI,
            dp in prop_oneof![Just(0.0), -1e-6..1e-6f64, -1e-12..1e-12f64],
            sign in prop_oneof![Just(1.0), Just(-1.0)],
            y in -PI..PI,
        ) {
            let rot = rotation(r, sign * (0.5 * PI + dp), y);
            let (r2, p2, y2) = roll_pitch_yaw(&rot);
            prop_assert!(r2.is_finite() && p2.is_finite() && y2.is_finite());
            prop_assert!(p2.abs() <= 0.5 * PI + 1e-15);
            let diff = (rotation(r2, p2, y2).matrix() - rot.matrix()).amax();
            prop_assert!(diff < 1e-12, "diff {diff:e}");
        }

        #[test]
        fn feasible_range_ends_are_tight(p in prop_oneof![feasible_posture(), in_box()], axis in axis_strategy()) {
            let k = kin();
            let (lo, hi) = k.limits.range(axis);
            let v = p.get(axis);
            let own = k.is_feasible(&p);
            match k.feasible_range(axis, &p) {
                None => prop_assert!(!own),
                Some((a, b)) => {
                    prop_assert!(lo <= a && a <= b && b <= hi);
                    prop_assert!(k.is_feasible(&p.with(axis, a)));
                    prop_assert!(k.is_feasible(&p.with(axis, b)));
                    prop_assert!(k.is_feasible(&p.with(axis, 0.5 * (a + b))));
                    if own {
                        prop_assert!(a <= v && v <= b);
                    } else {
                        prop_assert!(v < a || v > b);
                    }
                    if a - 1e-4 >= lo {
                        prop_assert!(!k.is_feasible(&p.with(axis, a - 1e-4)), "{p:?} {axis:?} a={a}");
                    }
                    if b + 1e-4 <= hi {
                        prop_assert!(!k.is_feasible(&p.with(axis, b + 1e-4)), "{p:?} {axis:?} b={b}");
                    }
                }
            }
        }

        #[test]
        fn project_returns_feasible_and_keeps_feasible(p in prop_oneof![feasible_posture(), in_box()]) {
            let k = kin();
            let own = k.is_feasible(&p);
            let (pr, changed) = k.project(&p);
            prop_assert!(k.is_feasible(&pr));
            prop_assert!(k.limits.contains(&pr));
            prop_assert_eq!(changed, !own);
            if own {
                prop_assert_eq!(pr, p);
            }
        }
    }

    #[test]
    fn standing_pose_foot_is_0_27_below_thigh_joint() {
        let k = kin();
        for leg in Leg::ALL {
            let f = k.leg_fk(leg, STANDING_POSE);
            assert!(f.x.abs() < 1e-12, "{f:?}");
            assert!((f.y - k.geometry.signed_abad_offset(leg)).abs() < 1e-12);
            assert!((f.z + 0.27).abs() < 1e-3, "{f:?}");
            let (q, ok) = k.leg_ik(leg, f);
            assert!(ok);
            for (a, b) in q.iter().zip(STANDING_POSE) {
                assert!((a - b).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn nominal_posture_is_feasible_and_near_standing() {
        let k = kin();
        let n = k.nominal_posture();
        assert_eq!((n.roll, n.pitch, n.yaw), (0.0, 0.0, 0.0));
        assert!((n.height - 0.28).abs() < 1e-12);
        assert!(k.limits.contains(&n));
        let (q, ok) = k.posture_ik(&n);
        assert!(ok);
        for (i, v) in q.iter().enumerate() {
            assert!((v - STANDING_POSE[i % 3]).abs() < 0.07, "{q:?}");
        }
        assert_eq!(k.project(&n), (n, false));
    }

    #[test]
    fn nominal_feet_stand_under_thigh_joints() {
        let k = kin();
        let expected = [
            (0.183, -0.13205),
            (0.183, 0.13205),
            (-0.183, -0.13205),
            (-0.183, 0.13205),
        ];
        for (f, (x, y)) in k.nominal_feet.iter().zip(expected) {
            assert!((f - Vector3::new(x, y, 0.02)).norm() < 1e-12, "{f:?}");
        }
    }

    #[test]
    fn a1_posture_box_regression() {
        let b = kin().limits;
        let want = PostureBox {
            lower: Posture::new(-0.67, -0.50, -0.88, 0.13),
            upper: Posture::new(0.67, 0.50, 0.88, 0.36),
        };
        for axis in PostureAxis::ALL {
            let (a, b) = b.range(axis);
            let (wa, wb) = want.range(axis);
            assert!(
                (a - wa).abs() < 1e-9 && (b - wb).abs() < 1e-9,
                "{axis:?}: {a}, {b}"
            );
        }
    }

    #[test]
    fn every_single_axis_box_command_is_feasible() {
        let k = kin();
        let n = k.nominal_posture();
        for axis in PostureAxis::ALL {
            let (lo, hi) = k.limits.range(axis);
            for i in 0..=100 {
                let t = lo + (hi - lo) * i as f64 / 100.0;
                assert!(k.is_feasible(&n.with(axis, t)), "{axis:?} = {t}");
            }
            assert_eq!(k.feasible_range(axis, &n), Some((lo, hi)));
        }
    }

    #[test]
    fn rotation_is_zyx_composition() {
        for &(r, p, y) in &[(0.3, -0.2, 1.1), (-2.0, 1.2, -0.4), (0.0, 0.0, 0.0)] {
            let composed = Rotation3::from_axis_angle(&Vector3::z_axis(), y)
                * Rotation3::from_axis_angle(&Vector3::y_axis(), p)
                * Rotation3::from_axis_angle(&Vector3::x_axis(), r);
            assert!((rotation(r, p, y).matrix() - composed.matrix()).amax() < 1e-14);
        }
    }

    #[test]
    fn roll_pitch_yaw_exact_gimbal_lock() {
        for sign in [1.0, -1.0] {
            let rot = rotation(0.7, sign * 0.5 * PI, -0.3);
            let (r, p, y) = roll_pitch_yaw(&rot);
            assert!(r.is_finite() && p.is_finite() && y.is_finite());
            assert!((rotation(r, p, y).matrix() - rot.matrix()).amax() < 1e-12);
        }
        assert_eq!(roll_pitch_yaw(&Rotation3::identity()), (0.0, 0.0, 0.0));
    }

    #[test]
    fn leg_ik_projects_unreachable_targets() {
        let k = kin();
        let g = &k.geometry;
        let rmax = (2.0 * g.thigh * g.calf * g.upper[2].cos() + g.thigh.powi(2) + g.calf.powi(2)).sqrt();
        let rmin = (2.0 * g.thigh * g.calf * g.lower[2].cos() + g.thigh.powi(2) + g.calf.powi(2)).sqrt();
        for leg in Leg::ALL {
            let d = g.signed_abad_offset(leg);
            // Straight down, too far: the foot ends at full (limit) extension on the same line.
            let (q, ok) = k.leg_ik(leg, Vector3::new(0.0, d, -1.0));
            assert!(!ok);
            assert!((k.leg_fk(leg, q) - Vector3::new(0.0, d, -rmax)).norm() < 1e-12);
            // Straight down, too close.
            let (q, ok) = k.leg_ik(leg, Vector3::new(0.0, d, -0.01));
            assert!(!ok);
            assert!((k.leg_fk(leg, q) - Vector3::new(0.0, d, -rmin)).norm() < 1e-12);
            // Origin, inside the abduction circle, far across to the other side, up and in front.
            for p in [
                Vector3::zeros(),
                Vector3::new(0.1, 0.3 * d, -0.02),
                Vector3::new(0.0, -3.0 * d, -0.2),
                Vector3::new(0.2, d, 0.2),
            ] {
                let (q, ok) = k.leg_ik(leg, p);
                assert!(!ok, "{leg:?} {p:?} -> {q:?}");
                assert!(g.within_limits(q));
            }
            // A reachable target at full extension is still reachable.
            let p = k.leg_fk(leg, [0.2, 0.4, g.upper[2]]);
            assert!(k.leg_ik(leg, p).1);
        }
    }

    #[test]
    fn feasible_range_none_and_nearest() {
        let k = kin();
        let n = k.nominal_posture();
        // Trunk far too low: nothing on any rotation axis helps.
        let low = n.with(PostureAxis::Height, 0.05);
        for axis in [PostureAxis::Roll, PostureAxis::Pitch, PostureAxis::Yaw] {
            assert_eq!(k.feasible_range(axis, &low), None);
        }
        // But along height itself the box range is returned.
        let (a, b) = k.feasible_range(PostureAxis::Height, &low).unwrap();
        let (lo, hi) = k.limits.range(PostureAxis::Height);
        assert!(a == lo && b == hi);
        assert_eq!(
            k.feasible_range(PostureAxis::Roll, &n.with(PostureAxis::Yaw, f64::NAN)),
            None
        );
        // Own value infeasible (big roll and pitch at the lowest height): nearest interval is returned.
        let p = Posture::new(0.5, 0.5, 0.0, 0.13);
        assert!(!k.is_feasible(&p));
        let (a, b) = k.feasible_range(PostureAxis::Pitch, &p).unwrap();
        assert!(b < 0.5, "{a} {b}");
        assert!(!k.is_feasible(&p.with(PostureAxis::Pitch, b + 1e-4)));
    }

    #[test]
    fn project_clamps_out_of_box_and_non_finite() {
        let k = kin();
        let n = k.nominal_posture();
        assert_eq!(k.project(&Posture::new(f64::NAN, 0.0, 0.0, 0.28)), (n, true));
        let (p, changed) = k.project(&n.with(PostureAxis::Yaw, 3.0));
        assert!(changed && k.is_feasible(&p));
        assert!((p.yaw - k.limits.upper.yaw).abs() < 1e-12, "{p:?}");
        // Infeasible combination: each axis gets as far as it can towards the request.
        let req = Posture::new(0.5, 0.5, 0.5, 0.36);
        let (p, changed) = k.project(&req);
        assert!(changed && k.is_feasible(&p));
        for axis in PostureAxis::ALL {
            let moved = p.get(axis) - n.get(axis);
            assert!(moved * (req.get(axis) - n.get(axis)) >= 0.0, "{p:?}");
        }
    }

    #[test]
    fn helpers_round_trip() {
        for (i, leg) in Leg::ALL.iter().enumerate() {
            assert_eq!(leg.index(), i);
            assert_eq!(Leg::from_index(i), Some(*leg));
        }
        assert_eq!(Leg::from_index(4), None);
        assert!(Leg::FR.is_right() && Leg::RR.is_right());
        assert!(!Leg::FL.is_right() && !Leg::RL.is_right());
        for (i, axis) in PostureAxis::ALL.iter().enumerate() {
            assert_eq!(axis.index(), i);
            assert_eq!(PostureAxis::from_index(i), Some(*axis));
        }
        assert_eq!(PostureAxis::from_index(4), None);
        let p = Posture::new(0.1, 0.2, 0.3, 0.4);
        assert_eq!(p.to_array(), [0.1, 0.2, 0.3, 0.4]);
        assert_eq!(Posture::from_array(p.to_array()), p);
        assert_eq!(p.get(PostureAxis::Yaw), 0.3);
        assert_eq!(p.with(PostureAxis::Height, 0.5).height, 0.5);
    }

    proptest! {
        #[test]
        fn com_matches_simulator_link_poses(p in prop_oneof![feasible_posture(), in_box()]) {
            let model = crate::model::Model::a1();
            let k = mass_kin();
            let q = k.posture_ik(&p).0;
            let direct = direct_com(&model, &p, &q);
            let com = k.centre_of_mass(&p).unwrap();
            prop_assert!((com - direct).norm() < 1e-12, "{p:?}: {com:?} vs {direct:?}");
            // The trig-free margin of the feasibility test agrees with the reported one.
            if let Some(m) = fast_margin(k, &p) {
                prop_assert!(k.is_feasible(&p));
                let reported = k.stability_margin(&p).unwrap();
                prop_assert!((m - reported).abs() < 1e-9, "{p:?}: {m} vs {reported}");
            } else {
                prop_assert!(!k.is_feasible(&p));
            }
        }

        #[test]
        fn projected_postures_keep_the_stability_margin(p in prop_oneof![feasible_posture(), in_box(), wild_posture()]) {
            let k = stable_kin();
            let (pr, changed) = k.project(&p);
            prop_assert!(k.is_feasible(&pr) && k.limits.contains(&pr), "{p:?} -> {pr:?}");
            prop_assert_eq!(changed, !(k.limits.contains(&p) && k.is_feasible(&p)));
            let m = k.stability_margin(&pr).unwrap();
            prop_assert!(m >= TEST_MARGIN - 1e-9, "{p:?} -> {pr:?}: margin {m}");
            prop_assert!(kin().is_feasible(&pr));
        }

        #[test]
        fn stable_feasible_range_ends_are_stability_or_reach_boundaries(
            p in prop_oneof![feasible_posture(), in_box()],
            axis in axis_strategy(),
        ) {
            let k = stable_kin();
            let (lo, hi) = k.limits.range(axis);
            let own = k.is_feasible(&p);
            match k.feasible_range(axis, &p) {
                None => prop_assert!(!own),
                Some((a, b)) => {
                    for (end, outside) in [(a, a - 1e-4), (b, b + 1e-4)] {
                        let at = p.with(axis, end);
                        prop_assert!(k.is_feasible(&at));
                        prop_assert!(k.stability_margin(&at).unwrap() >= TEST_MARGIN - 1e-9);
                        if !(lo..=hi).contains(&outside) {
                            continue;
                        }
                        let past = p.with(axis, outside);
                        prop_assert!(!k.is_feasible(&past), "{p:?} {axis:?} end {end}");
                        if kin().is_feasible(&past) {
                            // Stability binds: the margin crosses the requirement at the end.
                            let m_at = k.stability_margin(&at).unwrap();
                            let m_past = k.stability_margin(&past).unwrap();
                            prop_assert!(m_past < TEST_MARGIN + 1e-9, "{p:?} {axis:?}: {m_past}");
                            // Continuous there, unless a leg's IK changes branch across the end.
                            prop_assert!(
                                m_at - TEST_MARGIN < 1e-4 || ik_jumps(k, &at, &past),
                                "{p:?} {axis:?}: {m_at}"
                            );
                        }
                    }
                }
            }
        }

        #[test]
        fn zero_margin_differs_from_none_only_where_com_is_outside(p in prop_oneof![feasible_posture(), in_box()]) {
            let m = mass_kin().stability_margin(&p).unwrap();
            // Round-off between the two margin computations can flip a point on the edge.
            if m.abs() > 1e-9 {
                prop_assert_eq!(zero_margin_kin().is_feasible(&p), kin().is_feasible(&p) && m > 0.0);
            }
            prop_assert_eq!(mass_kin().is_feasible(&p), kin().is_feasible(&p));
        }
    }

    fn wild_posture() -> impl Strategy<Value = Posture> {
        (wild(), wild(), wild(), wild()).prop_map(|(r, p, y, h)| Posture::new(r, p, y, h))
    }

    #[test]
    fn mass_model_reads_the_model_file() {
        let model = crate::model::Model::a1();
        let m = model.mass_model();
        assert!((m.total_mass() - model.mass()).abs() < 1e-12);
        assert_eq!(m.trunk.mass, model.links[0].inertial.mass);
        assert_eq!(m.joint_origins[1][0], LegGeometry::a1().hip_positions[1]);
        for (i, j) in model.joints.iter().enumerate() {
            let axis = [Vector3::x(), Vector3::y(), Vector3::y()][i % 3];
            assert!((j.axis - axis).norm() < 1e-12, "{}: {:?}", j.name, j.axis);
        }
    }

    #[test]
    fn nominal_posture_is_stable_with_a_plausible_margin() {
        let k = mass_kin();
        let n = k.nominal_posture();
        let com = k.centre_of_mass(&n).unwrap();
        let m = k.stability_margin(&n).unwrap();
        println!("nominal CoM {com:?}, margin {m:.4} m");
        // Feet 0.264 m apart sideways: the margin is at most 0.132 m, a little
        // less since the CoM sits slightly off the centre line.
        assert!(m > 0.12 && m < 0.1321, "{m}");
        assert!(com.x.abs() < 0.02 && com.y.abs() < 0.01, "{com:?}");
        assert!(com.z > 0.2 && com.z < n.height, "{com:?}");
        let s = stable_kin();
        assert_eq!(s.project(&n), (n, false));
        assert_eq!(k.stability_margin(&Posture::new(f64::NAN, 0.0, 0.0, 0.28)), None);
        assert_eq!(kin().stability_margin(&n), None);
    }

    #[test]
    fn mass_model_without_requirement_keeps_kinematic_behaviour() {
        assert_eq!(mass_kin().limits, kin().limits);
        assert!(kin().stability().is_none());
        assert_eq!(stable_kin().stability().unwrap().1, TEST_MARGIN);
        // Single-axis ranges at nominal never bind on stability on the A1, even with
        // a margin close to the nominal one: same box.
        assert_eq!(stable_kin().limits, kin().limits);
        assert_eq!(
            Kinematics::a1()
                .with_stability(crate::model::Model::a1().mass_model(), DEFAULT_STABILITY_MARGIN)
                .limits,
            kin().limits
        );
    }

    #[test]
    fn support_polygon_margin_is_the_distance_to_the_nearest_edge() {
        let k = mass_kin();
        let s = k.stability.as_ref().unwrap();
        assert_eq!(s.edges.len(), 4);
        let (hx, hy) = (0.183, 0.13205);
        for (c, want) in [
            ((0.0, 0.0), hy),
            ((0.1, 0.05), hy - 0.05),
            ((0.17, 0.0), hx - 0.17),
            ((0.2, 0.0), hx - 0.2),
            ((0.0, -0.2), hy - 0.2),
        ] {
            let m = s.margin_of(Vector2::new(c.0, c.1));
            assert!((m - want).abs() < 1e-12, "{c:?}: {m} vs {want}");
        }
        assert_eq!(s.margin_of(Vector2::new(f64::NAN, 0.0)), f64::NEG_INFINITY);
    }

    #[test]
    fn stability_binds_with_a_margin_near_the_nominal_one() {
        let (k, s) = (kin(), stable_kin());
        let (lo, hi) = (k.limits.lower.to_array(), k.limits.upper.to_array());
        let (mut kinematic, mut unstable, mut binding_ends) = (0, 0, 0);
        let steps = 6;
        for i in 0..(steps + 1usize).pow(4) {
            let p = Posture::from_array(std::array::from_fn(|a| {
                let j = (i / (steps + 1).pow(a as u32)) % (steps + 1);
                lo[a] + (hi[a] - lo[a]) * j as f64 / steps as f64
            }));
            if !k.is_feasible(&p) {
                continue;
            }
            kinematic += 1;
            if s.is_feasible(&p) {
                continue;
            }
            unstable += 1;
            assert!(mass_kin().stability_margin(&p).unwrap() < TEST_MARGIN);
            for axis in PostureAxis::ALL {
                let Some((a, b)) = s.feasible_range(axis, &p) else {
                    continue;
                };
                for (end, past) in [(a, a - 1e-4), (b, b + 1e-4)] {
                    let past = p.with(axis, past);
                    if s.limits.contains(&past) && k.is_feasible(&past) && !s.is_feasible(&past) {
                        binding_ends += 1;
                        let at = p.with(axis, end);
                        let m = s.stability_margin(&at).unwrap();
                        assert!(
                            (m - TEST_MARGIN).abs() < 1e-4 || ik_jumps(s, &at, &past),
                            "{p:?} {axis:?} {end}: {m}"
                        );
                    }
                }
            }
        }
        println!("{kinematic} kinematically feasible grid postures, {unstable} below the margin, {binding_ends} range ends set by stability");
        assert!(unstable > 0 && binding_ends > 0);
    }

    #[test]
    fn an_impossible_margin_leaves_only_the_nominal_fallback() {
        let k = Kinematics::a1().with_stability(crate::model::Model::a1().mass_model(), 0.5);
        let n = k.nominal_posture();
        assert!(!k.is_feasible(&n));
        let (p, changed) = k.project(&Posture::new(0.2, 0.1, 0.0, 0.25));
        assert!(changed);
        assert_eq!(p, n);
        assert_eq!(k.feasible_range(PostureAxis::Roll, &n), None);
    }
}
