//! The policy's observation, declared segment by segment ([`OBSERVATION`]), each computed
//! from the sensor record and the controller's own state only.

use crate::spec::{obs_dim, ObsSegment};
use nalgebra::Vector3;

use super::config::{ActionHead, FilterMode};
use super::{attitude, standing_pose, wrap_angle, Controller};

/// The observation, segment by segment; [`Controller::write_observation`] writes them in
/// order. `sensors` names the readings of the [`SensorRecord`](super::SensorRecord) a segment
/// is computed from ("" for the controller's own state).
pub const OBSERVATION: &[ObsSegment<Controller>] = &[
    ObsSegment {
        name: "command",
        size: 4,
        unit: "rad, m",
        doc: "command (roll, pitch, yaw, height) after projection",
        noise: "",
        sensors: "",
        write: |c, out| put(out, &c.current.projected),
    },
    ObsSegment {
        name: "gravity_body",
        size: 3,
        unit: "unit vector",
        doc: "gravity direction in the trunk frame",
        noise: "noise_gravity",
        sensors: "imu_quat",
        write: |c, out| {
            let g = attitude(&c.sensors.imu_quat).inverse() * Vector3::new(0.0, 0.0, -1.0);
            put(out, g.as_slice());
        },
    },
    ObsSegment {
        name: "yaw_error",
        size: 1,
        unit: "rad",
        doc: "yaw error (measured yaw - commanded), wrapped",
        noise: "noise_yaw_error",
        sensors: "imu_quat",
        write: |c, out| out[0] = wrap_angle(c.yaw() - c.current.projected[2]) as f32,
    },
    ObsSegment {
        name: "angular_velocity_body",
        size: 3,
        unit: "rad/s",
        doc: "trunk angular velocity, trunk frame",
        noise: "noise_angular_velocity",
        sensors: "gyro",
        write: |c, out| put(out, &c.sensors.gyro),
    },
    ObsSegment {
        name: "height",
        size: 1,
        unit: "m",
        doc: "trunk height estimated from the leg kinematics and the IMU attitude, feet on the floor",
        noise: "",
        sensors: "imu_quat, q, foot_contact",
        write: |c, out| out[0] = c.height as f32,
    },
    ObsSegment {
        name: "joint_pos_rel",
        size: 12,
        unit: "rad",
        doc: "joint angles minus the standing pose",
        noise: "noise_joint_pos",
        sensors: "q",
        write: |c, out| {
            let stand = standing_pose();
            for i in 0..12 {
                out[i] = (c.sensors.q[i] - stand[i]) as f32;
            }
        },
    },
    ObsSegment {
        name: "joint_vel",
        size: 12,
        unit: "rad/s",
        doc: "joint velocities",
        noise: "noise_joint_vel",
        sensors: "dq",
        write: |c, out| put(out, &c.sensors.dq),
    },
    ObsSegment {
        name: "prev_action",
        size: 12,
        unit: "",
        doc: "previous applied joint action (clipped to [-1, 1], after the action filter)",
        noise: "",
        sensors: "",
        write: |c, out| put(out, c.joint_part(&c.prev_action)),
    },
    ObsSegment {
        name: "command_rate",
        size: 4,
        unit: "rad/s, m/s",
        doc: "rate of the tracked command (the command filter's; zero without the filter)",
        noise: "",
        sensors: "",
        write: |c, out| match c.config.command_filter {
            FilterMode::Limit => put(out, &c.filter.v),
            FilterMode::None => out.fill(0.0),
        },
    },
    ObsSegment {
        name: "prev_posture_action",
        size: 4,
        unit: "",
        doc: "previous applied posture correction of the posture head (zero without it)",
        noise: "",
        sensors: "",
        write: |c, out| match c.config.action_head {
            ActionHead::Posture => put(out, &c.prev_action[..4]),
            ActionHead::Joint => out.fill(0.0),
        },
    },
];

/// Length of the observation vector.
pub const OBS_DIM: usize = obs_dim(OBSERVATION);

/// Offset of the observation segment `name`.
pub fn obs_offset(name: &str) -> usize {
    let mut o = 0;
    for seg in OBSERVATION {
        if seg.name == name {
            return o;
        }
        o += seg.size;
    }
    panic!("no observation segment {name}")
}

pub(crate) fn put(out: &mut [f32], values: &[f64]) {
    for (o, v) in out.iter_mut().zip(values) {
        *o = *v as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::SENSORS;

    /// Each segment of the policy's observation and what it is computed from: onboard
    /// sensors, or the controller's own state (the command and the actions it sent).
    #[test]
    fn every_policy_segment_is_computed_from_onboard_sensors_or_controller_state() {
        let expected: &[(&str, &str)] = &[
            ("command", ""),
            ("gravity_body", "imu_quat"),
            ("yaw_error", "imu_quat"),
            ("angular_velocity_body", "gyro"),
            ("height", "imu_quat, q, foot_contact"),
            ("joint_pos_rel", "q"),
            ("joint_vel", "dq"),
            ("prev_action", ""),
            ("command_rate", ""),
            ("prev_posture_action", ""),
        ];
        let got: Vec<(&str, &str)> = OBSERVATION.iter().map(|s| (s.name, s.sensors)).collect();
        assert_eq!(got, expected);
        let names: Vec<&str> = SENSORS.iter().map(|s| s.name).collect();
        for seg in OBSERVATION {
            for s in seg.sensors.split(", ").filter(|s| !s.is_empty()) {
                assert!(names.contains(&s), "{}: {s} is not a declared sensor", seg.name);
            }
        }
    }
}
