//! Where an episode's commands come from: the random generator ([`RandomCommands`]), a
//! fixed schedule, or a live command. The controller projects and filters them
//! ([`crate::controller::command`]).

use crate::kinematics::{Kinematics, Posture, PostureAxis};
use crate::spec::Range;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

use super::config::StartMode;

/// The random command generator: holds of 1–3 s joined by steps, sweeps and fast drags.
///
/// An episode opens with a 0.5–1.5 s hold at the nominal posture. Half of the targets move
/// one axis (one slider of the report's demo), the other half move all four at once; every
/// target is feasible. Sweeps follow a cosine ramp over 0.5–2 s, fast drags over 0.15–0.4 s.
/// Commands are produced a segment at a time, so an episode of any length costs the same
/// memory.
#[derive(Clone, Serialize, Deserialize)]
pub struct RandomCommands {
    rng: ChaCha8Rng,
    dt: f64,
    /// Hold of each target, s.
    hold: Range,
    current: [f64; 4],
    pub(super) queue: VecDeque<[f64; 4]>,
}

impl RandomCommands {
    /// A generator for control step `dt`, starting at the nominal posture, holding each
    /// target 1–3 s.
    pub fn new(kin: &Kinematics, rng: ChaCha8Rng, dt: f64) -> Self {
        Self::with_options(kin, rng, dt, StartMode::Nominal, Range { lo: 1.0, hi: 3.0 })
    }

    /// A generator for control step `dt` that starts as `start` says and holds each target
    /// for a duration drawn from `hold` seconds.
    pub fn with_options(
        kin: &Kinematics,
        mut rng: ChaCha8Rng,
        dt: f64,
        start: StartMode,
        hold: Range,
    ) -> Self {
        let current = match start {
            StartMode::Nominal => kin.nominal_posture().to_array(),
            StartMode::Random => sample_target(kin, &mut rng).to_array(),
        };
        let mut g = Self {
            rng,
            dt,
            hold,
            current,
            queue: VecDeque::new(),
        };
        let hold = g.draw_steps(0.5..1.5);
        g.queue.extend(std::iter::repeat_n(g.current, hold));
        g
    }

    /// Draws a duration in `range` seconds, in control steps (at least one).
    fn draw_steps(&mut self, range: std::ops::Range<f64>) -> usize {
        let seconds = self.rng.random_range(range);
        ((seconds / self.dt).round() as usize).max(1)
    }

    /// The next control step's command.
    pub fn next(&mut self, kin: &Kinematics) -> [f64; 4] {
        if self.queue.is_empty() {
            self.push_segment(kin);
        }
        self.queue.pop_front().expect("a segment has at least one step")
    }

    fn push_segment(&mut self, kin: &Kinematics) {
        let target = sample_target(kin, &mut self.rng).to_array();
        let kind: f64 = self.rng.random();
        let ramp = if kind < 0.35 {
            0
        } else if kind < 0.85 {
            self.draw_steps(0.5..2.0)
        } else {
            self.draw_steps(0.15..0.4)
        };
        let a = self.current;
        for k in 1..=ramp {
            let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / ramp as f64).cos();
            self.queue
                .push_back(std::array::from_fn(|i| a[i] + s * (target[i] - a[i])));
        }
        let hold = if self.hold.is_fixed() {
            ((self.hold.lo / self.dt).round() as usize).max(1)
        } else {
            self.draw_steps(self.hold.lo..self.hold.hi)
        };
        self.queue.extend(std::iter::repeat_n(target, hold));
        self.current = target;
    }
}

/// The first `steps` commands of a [`RandomCommands`] generator.
pub fn random_schedule(kin: &Kinematics, rng: ChaCha8Rng, steps: usize, dt: f64) -> Vec<[f64; 4]> {
    let mut g = RandomCommands::new(kin, rng, dt);
    (0..steps).map(|_| g.next(kin)).collect()
}

pub(super) fn sample_target(kin: &Kinematics, rng: &mut ChaCha8Rng) -> Posture {
    let nominal = kin.nominal_posture();
    let (lo, hi) = (kin.limits.lower.to_array(), kin.limits.upper.to_array());
    if rng.random_bool(0.5) {
        let axis = rng.random_range(0..4);
        let range = kin
            .feasible_range(PostureAxis::from_index(axis).expect("axis < 4"), &nominal)
            .unwrap_or((lo[axis], hi[axis]));
        let mut p = nominal.to_array();
        p[axis] = rng.random_range(range.0..=range.1);
        Posture::from_array(p)
    } else {
        let p: [f64; 4] = std::array::from_fn(|i| rng.random_range(lo[i]..=hi[i]));
        kin.project(&Posture::from_array(p)).0
    }
}

/// Where this episode's commands come from.
#[derive(Clone, Serialize, Deserialize)]
pub(super) enum Source {
    /// One row per control step; the episode truncates after the last.
    Schedule(Vec<[f64; 4]>),
    Random(Box<RandomCommands>),
    /// Held until changed.
    Live([f64; 4]),
}

/// The command of control step `t` from `source`.
pub(super) fn next_command(source: &mut Source, kin: &Kinematics, t: usize) -> [f64; 4] {
    match source {
        Source::Schedule(rows) => rows[t.min(rows.len() - 1)],
        Source::Random(g) => g.next(kin),
        Source::Live(c) => *c,
    }
}
