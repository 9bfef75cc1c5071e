//! TEMPORARY stub until the kinematics module lands.
use nalgebra::Vector3;
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Leg { FR, FL, RR, RL }
impl Leg {
    pub const ALL: [Leg; 4] = [Leg::FR, Leg::FL, Leg::RR, Leg::RL];
    pub fn index(self) -> usize { self as usize }
    pub fn is_right(self) -> bool { matches!(self, Leg::FR | Leg::RR) }
}
#[derive(Debug, Clone, PartialEq)]
pub struct LegGeometry { pub hip_positions: [Vector3<f64>; 4], pub abad_offset: f64, pub thigh: f64, pub calf: f64, pub foot_radius: f64, pub lower: [f64; 3], pub upper: [f64; 3] }
impl LegGeometry {
    pub fn a1() -> Self {
        Self { hip_positions: [Vector3::new(0.183, -0.047, 0.0), Vector3::new(0.183, 0.047, 0.0), Vector3::new(-0.183, -0.047, 0.0), Vector3::new(-0.183, 0.047, 0.0)],
        abad_offset: 0.08505, thigh: 0.2, calf: 0.2, foot_radius: 0.02, lower: [-0.802851455917, -1.0471975512, -2.69653369433], upper: [0.802851455917, 4.18879020479, -0.916297857297] }
    }
}
