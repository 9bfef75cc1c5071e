//! The trunk height estimate: leg kinematics and the IMU's attitude, feet on the floor.

use crate::kinematics::{Kinematics, Leg};
use nalgebra::UnitQuaternion;

/// Height of the trunk origin above a flat floor: for each foot on the ground,
/// `foot_radius - (R · (hip + fk(q))).z`, R the IMU's attitude; averaged over the feet in
/// contact (all four when `contact` is `None` or no foot is in contact).
///
/// A foot off the ground reads low; without contact sensing the estimate is only as good
/// as the assumption that all four feet stand on the floor.
pub fn estimate_height(
    kin: &Kinematics,
    attitude: &UnitQuaternion<f64>,
    q: &[f64; 12],
    contact: Option<[bool; 4]>,
) -> f64 {
    let g = &kin.geometry;
    let stance = match contact {
        Some(c) if c.iter().any(|&x| x) => c,
        _ => [true; 4],
    };
    let (mut sum, mut n) = (0.0, 0.0);
    for (i, leg) in Leg::ALL.iter().enumerate() {
        if stance[i] {
            let foot = g.hip_positions[i] + kin.leg_fk(*leg, [q[3 * i], q[3 * i + 1], q[3 * i + 2]]);
            sum += g.foot_radius - (attitude * foot).z;
            n += 1.0;
        }
    }
    sum / n
}
