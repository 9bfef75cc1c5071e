//! The sensor record: what the controller reads from the robot each control step.

use serde::{Deserialize, Serialize};

/// One control step's readings of the robot's onboard sensors.
///
/// Joint arrays are in the project's joint order: legs FR, FL, RR, RL, each hip, thigh, calf.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorRecord {
    /// Trunk orientation in the world frame, unit quaternion (w, x, y, z) (the IMU's attitude).
    pub imu_quat: [f64; 4],
    /// Trunk angular velocity, trunk frame, rad/s (the IMU's gyroscope).
    pub gyro: [f64; 3],
    /// Specific force (acceleration minus gravity), trunk frame, m/s² (the IMU's
    /// accelerometer); `None` without one.
    pub accel: Option<[f64; 3]>,
    /// Joint angles, rad (the encoders).
    pub q: [f64; 12],
    /// Joint velocities, rad/s.
    pub dq: [f64; 12],
    /// Foot contact (FR, FL, RR, RL), from foot switches or force sensors; `None` without them.
    pub foot_contact: Option<[bool; 4]>,
}

impl Default for SensorRecord {
    fn default() -> Self {
        SensorRecord {
            imu_quat: [1.0, 0.0, 0.0, 0.0],
            gyro: [0.0; 3],
            accel: None,
            q: crate::controller::standing_pose(),
            dq: [0.0; 12],
            foot_contact: None,
        }
    }
}

/// One declared sensor of the record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSpec {
    /// The key of the record (in Python, the dict key).
    pub name: &'static str,
    /// Number of values.
    pub size: usize,
    /// Unit.
    pub unit: &'static str,
    /// Frame of the values ("" for joint space or none).
    pub frame: &'static str,
    /// The record needs it (else it is optional).
    pub required: bool,
    /// One line of doc.
    pub doc: &'static str,
}

/// The sensor record, declared: read once per control step (`control_dt`).
pub const SENSORS: &[SensorSpec] = &[
    SensorSpec {
        name: "imu_quat",
        size: 4,
        unit: "unit quaternion (w, x, y, z)",
        frame: "trunk orientation in the world frame",
        required: true,
        doc: "IMU attitude",
    },
    SensorSpec {
        name: "gyro",
        size: 3,
        unit: "rad/s",
        frame: "trunk",
        required: true,
        doc: "IMU angular velocity",
    },
    SensorSpec {
        name: "accel",
        size: 3,
        unit: "m/s²",
        frame: "trunk",
        required: false,
        doc: "IMU specific force (acceleration minus gravity: +9.81 up at rest)",
    },
    SensorSpec {
        name: "q",
        size: 12,
        unit: "rad",
        frame: "",
        required: true,
        doc: "joint angles, FR, FL, RR, RL × (hip, thigh, calf)",
    },
    SensorSpec {
        name: "dq",
        size: 12,
        unit: "rad/s",
        frame: "",
        required: true,
        doc: "joint velocities, same order",
    },
    SensorSpec {
        name: "foot_contact",
        size: 4,
        unit: "bool",
        frame: "",
        required: false,
        doc: "foot touches the ground, FR, FL, RR, RL",
    },
];
