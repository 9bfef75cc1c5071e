//! The observation, declared segment by segment ([`OBSERVATION`]).

use crate::kinematics::roll_pitch_yaw;
use crate::sim::standing_pose;
use crate::spec::{obs_dim, ObsSegment};
use nalgebra::Vector3;

use super::config::{ActionHead, FilterMode};
use super::env::{base_rotation, wrap_angle, Env};

/// The observation, segment by segment; [`Env::write_observation`] writes them in order.
pub const OBSERVATION: &[ObsSegment<Env>] = &[
    ObsSegment {
        name: "command",
        size: 4,
        unit: "rad, m",
        doc: "command (roll, pitch, yaw, height) after projection",
        noise: "",
        write: |e, out| out.copy_from_slice(&e.current.projected.map(|v| v as f32)),
    },
    ObsSegment {
        name: "gravity_body",
        size: 3,
        unit: "unit vector",
        doc: "gravity direction in the trunk frame",
        noise: "noise_gravity",
        write: |e, out| {
            let g = base_rotation(&e.state).inverse() * Vector3::new(0.0, 0.0, -1.0);
            put(out, g.as_slice());
        },
    },
    ObsSegment {
        name: "yaw_error",
        size: 1,
        unit: "rad",
        doc: "yaw error (measured yaw - commanded), wrapped",
        noise: "noise_yaw_error",
        write: |e, out| {
            let (_, _, yaw) = roll_pitch_yaw(&base_rotation(&e.state).to_rotation_matrix());
            out[0] = wrap_angle(yaw - e.current.projected[2]) as f32;
        },
    },
    ObsSegment {
        name: "angular_velocity_body",
        size: 3,
        unit: "rad/s",
        doc: "trunk angular velocity, trunk frame",
        noise: "noise_angular_velocity",
        write: |e, out| {
            let w = base_rotation(&e.state).inverse() * Vector3::from(e.state.base_angvel);
            put(out, w.as_slice());
        },
    },
    ObsSegment {
        name: "height",
        size: 1,
        unit: "m",
        doc: "trunk height above the ground",
        noise: "noise_height",
        write: |e, out| out[0] = e.state.base_pos[2] as f32,
    },
    ObsSegment {
        name: "joint_pos_rel",
        size: 12,
        unit: "rad",
        doc: "joint angles minus the standing pose",
        noise: "noise_joint_pos",
        write: |e, out| {
            let stand = standing_pose();
            for i in 0..12 {
                out[i] = (e.state.joint_pos[i] - stand[i]) as f32;
            }
        },
    },
    ObsSegment {
        name: "joint_vel",
        size: 12,
        unit: "rad/s",
        doc: "joint velocities",
        noise: "noise_joint_vel",
        write: |e, out| put(out, &e.state.joint_vel),
    },
    ObsSegment {
        name: "prev_action",
        size: 12,
        unit: "",
        doc: "previous applied joint action (clipped to [-1, 1], after the action filter)",
        noise: "",
        write: |e, out| put(out, e.joint_part(&e.prev_action)),
    },
    ObsSegment {
        name: "command_rate",
        size: 4,
        unit: "rad/s, m/s",
        doc: "rate of the tracked command (the command filter's; zero without the filter)",
        noise: "",
        write: |e, out| match e.config.command_filter {
            FilterMode::Limit => put(out, &e.filter.v),
            FilterMode::None => out.fill(0.0),
        },
    },
    ObsSegment {
        name: "prev_posture_action",
        size: 4,
        unit: "",
        doc: "previous applied posture correction of the posture head (zero without it)",
        noise: "",
        write: |e, out| match e.config.action_head {
            ActionHead::Posture => put(out, &e.prev_action[..4]),
            ActionHead::Joint => out.fill(0.0),
        },
    },
];

/// Length of the observation vector.
pub const OBS_DIM: usize = obs_dim(OBSERVATION);

/// Offset of the observation segment `name`.
pub(super) fn obs_offset(name: &str) -> usize {
    let mut o = 0;
    for seg in OBSERVATION {
        if seg.name == name {
            return o;
        }
        o += seg.size;
    }
    panic!("no observation segment {name}")
}

fn put(out: &mut [f32], values: &[f64]) {
    for (o, v) in out.iter_mut().zip(values) {
        *o = *v as f32;
    }
}

