//! Snapshots of an env: its whole state, world and task, restored bit for bit.
//!
//! [`Env::snapshot`] copies the env whole: the rapier world (bodies, colliders, joints,
//! islands, broad and narrow phase with their contact manifolds and the impulses the solver
//! warm-starts from), the robot's actuator delay line and clocks, and the task (generators,
//! command source and filter, step counter, previous action, feet, noise, push schedule,
//! episode values). [`Env::restore`] puts such a copy back; the env then steps on exactly as
//! it did after the snapshot was taken. A snapshot of an env with other settings or another
//! model is refused.
//!
//! [`EnvSnapshot::to_bytes`] serialises a snapshot (postcard over serde; floats are stored as
//! their bits) for pickling and files, and [`EnvSnapshot::from_bytes`] reads it back in the
//! same version of the core: the bytes open with a header naming the format, the version and
//! a fingerprint of the settings and the observation, and anything else is refused.
//!
//! rapier's pipelines are left out of both copies: they hold only per-step workspace (rapier's
//! own serialisation skips them as well), and the tests below check that a restored env,
//! with fresh pipelines, steps bit for bit as the original does under every joint model.

use crate::error::{Error, Result};
use crate::spec::Settings;
use crate::task::{Env, TaskConfig, OBSERVATION};

/// Opening bytes of a serialised snapshot.
const MAGIC: &[u8; 8] = b"A1PSTATE";
/// Version of the byte layout around the serialised env.
const FORMAT: u32 = 1;

/// A copy of an env's whole state (see the module docs).
#[derive(Clone)]
pub struct EnvSnapshot {
    env: Env,
}

impl EnvSnapshot {
    /// The settings of the env the snapshot was taken from.
    pub fn config(&self) -> &TaskConfig {
        self.env.config()
    }

    /// The env as it was when the snapshot was taken.
    pub fn env(&self) -> &Env {
        &self.env
    }

    /// The snapshot as bytes: header, then the env (postcard).
    pub fn to_bytes(&self) -> Vec<u8> {
        postcard::to_extend(&self.env, header()).expect("an env serialises")
    }

    /// Reads [`EnvSnapshot::to_bytes`] back; bytes of another format, version or layout of
    /// the env are refused.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let head = header();
        if !bytes.starts_with(MAGIC) {
            return Err(invalid(
                "bytes that open with an a1posture state header",
                "other bytes",
            ));
        }
        if !bytes.starts_with(&head) {
            return Err(invalid(
                &format!(
                    "a state of a1posture {} with this build's settings and observation",
                    env!("CARGO_PKG_VERSION")
                ),
                "a state written by another version or build",
            ));
        }
        let (env, rest): (Env, &[u8]) = postcard::take_from_bytes(&bytes[head.len()..])
            .map_err(|e| invalid("a complete env state", &format!("bytes that do not decode ({e})")))?;
        if !rest.is_empty() {
            return Err(invalid(
                "a complete env state",
                &format!("{} trailing bytes", rest.len()),
            ));
        }
        Ok(Self { env })
    }
}

impl Env {
    /// A copy of the whole state, to [`Env::restore`] later (see [`crate::snapshot`]).
    pub fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot { env: self.clone() }
    }

    /// Puts the state of `snapshot` back: from here on the env steps exactly as the one the
    /// snapshot was taken from did. A snapshot of an env with other settings or another model
    /// is refused, and nothing changes.
    pub fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<()> {
        check_compatible(self, &snapshot.env)?;
        self.clone_from(&snapshot.env);
        Ok(())
    }
}

/// Refuses a snapshot `theirs` of an env with other settings or another model than `ours`.
fn check_compatible(ours: &Env, theirs: &Env) -> Result<()> {
    let (a, b) = (ours.config(), theirs.config());
    if a != b {
        let differ: Vec<String> = TaskConfig::settings()
            .iter()
            .filter_map(|s| {
                let (mine, other) = (a.get(s.name)?, b.get(s.name)?);
                (mine != other).then(|| {
                    format!(
                        "{} = {} (this env: {})",
                        s.name,
                        other.describe(),
                        mine.describe()
                    )
                })
            })
            .collect();
        return Err(invalid(
            "a state of an env with the same settings",
            &format!("one taken with {}", differ.join(", ")),
        ));
    }
    if ours.model() != theirs.model() {
        return Err(invalid(
            "a state of an env with the same robot model",
            &format!(
                "one of model {:?} that differs from this env's",
                theirs.model().name
            ),
        ));
    }
    Ok(())
}

fn invalid(expected: &str, got: &str) -> Error {
    Error::OutOfRange {
        name: "state".into(),
        expected: expected.into(),
        got: got.into(),
    }
}

/// [`MAGIC`], [`FORMAT`], the crate version and [`layout_fingerprint`].
fn header() -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    out.extend(FORMAT.to_le_bytes());
    let version = env!("CARGO_PKG_VERSION").as_bytes();
    out.push(version.len() as u8);
    out.extend(version);
    out.extend(layout_fingerprint().to_le_bytes());
    out
}

/// FNV-1a over the declared settings and observation segments: bytes from a build whose
/// env has other fields for them do not decode into this one.
fn layout_fingerprint() -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes.iter().chain(&[0xff]) {
            h = (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for s in TaskConfig::settings() {
        eat(s.name.as_bytes());
        eat(format!("{:?}", s.kind).as_bytes());
    }
    for seg in OBSERVATION {
        eat(seg.name.as_bytes());
        eat(&seg.size.to_le_bytes());
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;
    use crate::spec::{Read, Value};
    use crate::task::{StepInfo, INFO, OBS_DIM};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn env_with(pairs: &[(&str, Value)]) -> Env {
        let pairs: Vec<_> = pairs.iter().map(|(n, v)| (n.to_string(), v.clone())).collect();
        Env::new(&Model::a1(), TaskConfig::from_pairs(&pairs).unwrap()).unwrap()
    }

    /// Everything a step shows, as bits: observation, reward, flags, every info field, the
    /// robot's state, link poses and joint state.
    fn step_bits(env: &mut Env, action: &[f64; 12], out: &mut Vec<u64>) {
        let mut info = StepInfo::default();
        let r = env.step(action, &mut info).unwrap();
        let mut obs = [0.0f32; OBS_DIM];
        env.write_observation(&mut obs);
        out.extend(obs.iter().map(|v| u64::from(v.to_bits())));
        out.extend([r.reward.to_bits(), r.terminated as u64, r.truncated as u64]);
        out.extend(info.reward_terms.iter().map(|v| v.to_bits()));
        for field in INFO {
            match field.read {
                Read::Float(f) => out.extend(f(&info).iter().map(|v| v.to_bits())),
                Read::Bool(f) => out.extend(f(&info).iter().map(|v| *v as u64)),
            }
        }
        let s = env.state();
        for v in [
            &s.base_pos[..],
            &s.base_quat,
            &s.base_linvel,
            &s.base_angvel,
            &s.joint_pos,
            &s.joint_vel,
        ] {
            out.extend(v.iter().map(|x| x.to_bits()));
        }
        for p in env.robot().link_poses() {
            out.extend(
                p.translation
                    .vector
                    .iter()
                    .chain(p.rotation.coords.iter())
                    .map(|x| x.to_bits()),
            );
        }
        if r.terminated || r.truncated {
            // The next episode draws from the env's own generator.
            env.reset(None, None).unwrap();
        }
    }

    /// `steps` steps of actions drawn from `seed`, as bits.
    fn branch(env: &mut Env, seed: u64, steps: usize) -> Vec<u64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for _ in 0..steps {
            let a: [f64; 12] = std::array::from_fn(|_| rng.random_range(-0.6..0.6));
            step_bits(env, &a, &mut out);
        }
        out
    }

    /// Steps `before`, snapshots, runs a branch of `after` steps, restores and runs it again:
    /// the two must agree bit for bit, from the clone and from the bytes (restored into a
    /// fresh env too).
    fn check_replay(pairs: &[(&str, Value)], before: usize, after: usize) {
        let mut env = env_with(pairs);
        env.reset(Some(11), None).unwrap();
        branch(&mut env, 1, before);
        let snap = env.snapshot();
        let first = branch(&mut env, 2, after);
        let other = branch(&mut env, 3, after);
        assert_ne!(first, other, "the branches differ");
        env.restore(&snap).unwrap();
        assert_eq!(branch(&mut env, 2, after), first, "restored from the clone");
        let bytes = snap.to_bytes();
        let mut fresh = env_with(pairs);
        fresh.restore(&EnvSnapshot::from_bytes(&bytes).unwrap()).unwrap();
        assert_eq!(
            branch(&mut fresh, 2, after),
            first,
            "restored from the bytes into another env"
        );
        // A snapshot's bytes do not depend on how it was made.
        assert_eq!(EnvSnapshot::from_bytes(&bytes).unwrap().to_bytes(), bytes);
    }

    #[test]
    fn a_branch_replays_bit_for_bit_from_a_snapshot() {
        check_replay(&[], 40, 80);
        // Right after a reset, before the first contacts exist.
        check_replay(&[], 0, 40);
    }

    #[test]
    fn a_branch_replays_with_randomisation_latency_pushes_and_residual_actions() {
        check_replay(
            &[
                ("randomize", Value::Str("robust".into())),
                ("residual", Value::Bool(true)),
                ("push_interval", Value::Range(0.1, 0.3)),
                ("max_episode_steps", Value::Int(70)),
            ],
            30,
            120,
        );
    }

    #[test]
    fn a_branch_replays_under_every_joint_model() {
        for &model in crate::sim::JointModel::NAMES {
            check_replay(
                &[
                    ("joint_model", Value::Str(model.into())),
                    ("residual", Value::Bool(true)),
                ],
                20,
                60,
            );
        }
    }

    #[test]
    fn a_branch_replays_with_live_commands_and_an_unfiltered_source() {
        let pairs = [
            ("commands", Value::Str("live".into())),
            ("command_filter", Value::Str("none".into())),
            ("residual", Value::Bool(true)),
        ];
        let mut env = env_with(&pairs);
        env.set_command([0.1, -0.1, 0.05, 0.26]).unwrap();
        branch(&mut env, 1, 25);
        let snap = env.snapshot();
        let run = |env: &mut Env| {
            env.set_command([-0.15, 0.1, 0.0, 0.24]).unwrap();
            branch(env, 2, 40)
        };
        let first = run(&mut env);
        env.restore(&snap).unwrap();
        assert_eq!(env.command(), snap.env().command());
        assert_eq!(run(&mut env), first);
    }

    #[test]
    fn a_snapshot_of_an_env_with_other_settings_is_refused() {
        let mut env = env_with(&[]);
        let before = branch(&mut env.clone(), 5, 3);
        let other = env_with(&[("kp", Value::Float(40.0)), ("residual", Value::Bool(true))]);
        let err = env.restore(&other.snapshot()).unwrap_err().to_string();
        assert!(err.contains("kp = 40 (this env: 60)"), "{err}");
        assert!(err.contains("residual = true (this env: false)"), "{err}");
        assert_eq!(branch(&mut env, 5, 3), before, "a refused state changes nothing");
        let mut model = Model::a1();
        model.links[0].inertial.mass += 1.0;
        let heavy = Env::new(&model, TaskConfig::default()).unwrap();
        let err = env.restore(&heavy.snapshot()).unwrap_err().to_string();
        assert!(err.contains("robot model"), "{err}");
    }

    #[test]
    fn bytes_of_another_format_or_truncated_bytes_are_refused() {
        let bytes = env_with(&[]).snapshot().to_bytes();
        let err = |b: &[u8]| EnvSnapshot::from_bytes(b).err().expect("refused").to_string();
        assert!(err(b"not a state").contains("header"));
        let mut other = bytes.clone();
        other[8] ^= 1;
        assert!(err(&other).contains("another version"));
        assert!(err(&bytes[..bytes.len() - 10]).contains("decode"));
        let mut long = bytes.clone();
        long.push(0);
        assert!(err(&long).contains("trailing"));
    }
}
