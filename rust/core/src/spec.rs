//! The declared env spec: every setting, observation segment, info field and reward term.
//!
//! Each setting is declared once, with its type, default, valid range, unit, group and a
//! one-line doc, in a [`settings!`] block beside the struct that holds it (`SimConfig` in
//! `sim.rs`, `RenderConfig` in `render.rs`, `TaskConfig` in `task/config.rs`). The bindings
//! parse and emit configs through [`Setting`] and [`Settings::get`]/[`Settings::set`]; Python
//! builds its keyword arguments, defaults and docstring tables from `task::all_settings`. The
//! observation ([`ObsSegment`]), the info record ([`InfoField`]) and the reward
//! ([`RewardTerm`]) are declared the same way in `task/`. This module is a leaf: it imports
//! nothing of the crate but the error type.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// What a setting is about; Python groups the docs and the Simulator's arguments by it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// The rapier world, the PD controllers and the control rate.
    Physics,
    /// Episodes, commands, actions and termination.
    Task,
    /// Reward weights and kernel widths.
    Reward,
    /// The software renderer's camera and frame size.
    Render,
    /// Per-episode randomisation of the robot and floor, latency, observation noise, pushes.
    Randomization,
}

impl Group {
    /// The name used in Python.
    pub fn name(&self) -> &'static str {
        match self {
            Group::Physics => "physics",
            Group::Task => "task",
            Group::Reward => "reward",
            Group::Render => "render",
            Group::Randomization => "randomization",
        }
    }
}

/// The type of a setting and the values it accepts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// A finite float in `min..=max` (`min` itself excluded when `min_exclusive`).
    Float { min: f64, max: f64, min_exclusive: bool },
    /// An integer in `min..=max`.
    Int { min: i64, max: i64 },
    /// `true` or `false`.
    Bool,
    /// One of the names.
    Choice(&'static [&'static str]),
    /// A range `(lo, hi)` of finite floats with `min <= lo <= hi <= max`, drawn from uniformly
    /// once per episode; a single number `x` means `(x, x)`.
    Range { min: f64, max: f64 },
}

/// A float in `min..=max`.
pub const fn float(min: f64, max: f64) -> Kind {
    Kind::Float {
        min,
        max,
        min_exclusive: false,
    }
}

/// A float in `(min, max]`.
pub const fn float_above(min: f64, max: f64) -> Kind {
    Kind::Float {
        min,
        max,
        min_exclusive: true,
    }
}

/// A range `(lo, hi)` within `[min, max]`.
pub const fn range(min: f64, max: f64) -> Kind {
    Kind::Range { min, max }
}

/// An integer in `min..=max`.
pub const fn int(min: i64, max: i64) -> Kind {
    Kind::Int { min, max }
}

impl Kind {
    /// The accepted values in words, for error messages and docs.
    pub fn expected(&self) -> String {
        match *self {
            Kind::Float {
                min,
                max,
                min_exclusive,
            } => {
                let open = if min_exclusive { "(" } else { "[" };
                format!("a finite number in {open}{}, {}]", short(min), short(max))
            }
            Kind::Int { min, max } => format!("an integer in [{min}, {max}]"),
            Kind::Bool => "a bool".into(),
            Kind::Choice(names) => {
                let quoted: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
                format!("one of {}", quoted.join(", "))
            }
            Kind::Range { min, max } => format!(
                "a number or a range (lo, hi) with {} <= lo <= hi <= {}",
                short(min),
                short(max)
            ),
        }
    }
}

/// A float printed short: at most 6 significant digits, so huge or tiny inputs stay readable.
pub fn short(v: f64) -> String {
    if v.is_finite() && v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-4) {
        format!("{v:.3e}")
    } else {
        let s = format!("{v:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s.is_empty() || s == "-" {
            "0".into()
        } else {
            s.into()
        }
    }
}

/// A setting's value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Float(f64),
    Int(i64),
    Bool(bool),
    Str(String),
    Range(f64, f64),
}

impl Value {
    /// The value as settings print it: floats short, strings quoted.
    pub fn describe(&self) -> String {
        match self {
            Value::Range(lo, hi) => format!("({}, {})", short(*lo), short(*hi)),
            Value::Float(v) => short(*v),
            Value::Int(v) => v.to_string(),
            Value::Bool(v) => v.to_string(),
            Value::Str(s) => format!("{s:?}"),
        }
    }
}

/// One declared setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setting {
    /// The keyword argument's name.
    pub name: &'static str,
    /// What it is about.
    pub group: Group,
    /// Its type and range.
    pub kind: Kind,
    /// Its unit ("" for none).
    pub unit: &'static str,
    /// One line of doc.
    pub doc: &'static str,
    /// The default in words when it depends on other settings (else the declared default).
    pub default_note: &'static str,
}

impl Setting {
    /// The error for a value outside this setting's range or of the wrong type.
    pub fn reject(&self, got: &Value) -> Error {
        Error::OutOfRange {
            name: self.name.into(),
            expected: self.kind.expected(),
            got: got.describe(),
        }
    }
}

/// A type a setting can have.
pub trait SettingValue: Sized {
    /// The value as a [`Value`].
    fn to_value(&self) -> Value;
    /// Checks `v` against `setting`'s kind and range.
    fn from_value(v: &Value, setting: &Setting) -> Result<Self>;
}

impl SettingValue for f64 {
    fn to_value(&self) -> Value {
        Value::Float(*self)
    }
    fn from_value(v: &Value, s: &Setting) -> Result<Self> {
        let x = match v {
            Value::Float(x) => *x,
            Value::Int(i) => *i as f64,
            _ => return Err(s.reject(v)),
        };
        match s.kind {
            Kind::Float {
                min,
                max,
                min_exclusive,
            } => {
                let above = if min_exclusive { x > min } else { x >= min };
                if x.is_finite() && above && x <= max {
                    Ok(x)
                } else {
                    Err(s.reject(v))
                }
            }
            _ => Err(s.reject(v)),
        }
    }
}

impl SettingValue for usize {
    fn to_value(&self) -> Value {
        Value::Int(*self as i64)
    }
    fn from_value(v: &Value, s: &Setting) -> Result<Self> {
        match (v, s.kind) {
            (Value::Int(i), Kind::Int { min, max }) if (min..=max).contains(i) && *i >= 0 => Ok(*i as usize),
            _ => Err(s.reject(v)),
        }
    }
}

impl SettingValue for bool {
    fn to_value(&self) -> Value {
        Value::Bool(*self)
    }
    fn from_value(v: &Value, s: &Setting) -> Result<Self> {
        match v {
            Value::Bool(b) => Ok(*b),
            _ => Err(s.reject(v)),
        }
    }
}

/// A range setting's value: drawn uniformly from `[lo, hi]` once per episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
}

impl Range {
    /// The range holding only `v` (not randomised).
    pub const fn fixed(v: f64) -> Self {
        Range { lo: v, hi: v }
    }

    /// `lo + u (hi - lo)` for `u` in [0, 1): exactly `lo` when the range is one value, so a
    /// fixed range reproduces its value bit for bit whatever `u` is.
    pub fn at(&self, u: f64) -> f64 {
        if self.lo == self.hi {
            self.lo
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }

    /// The range holds one value.
    pub fn is_fixed(&self) -> bool {
        self.lo == self.hi
    }
}

impl SettingValue for Range {
    fn to_value(&self) -> Value {
        Value::Range(self.lo, self.hi)
    }
    fn from_value(v: &Value, s: &Setting) -> Result<Self> {
        let (lo, hi) = match v {
            Value::Range(lo, hi) => (*lo, *hi),
            Value::Float(x) => (*x, *x),
            Value::Int(i) => (*i as f64, *i as f64),
            _ => return Err(s.reject(v)),
        };
        match s.kind {
            Kind::Range { min, max }
                if lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max =>
            {
                Ok(Range { lo, hi })
            }
            _ => Err(s.reject(v)),
        }
    }
}

/// Implements [`SettingValue`] for a fieldless enum named by strings.
#[macro_export]
macro_rules! choice_setting {
    ($ty:ty { $($variant:path => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// The names, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($name),+];
            /// The name used in configs and keyword arguments.
            pub fn name(&self) -> &'static str {
                match self { $($variant => $name),+ }
            }
        }
        impl $crate::spec::SettingValue for $ty {
            fn to_value(&self) -> $crate::spec::Value {
                $crate::spec::Value::Str(self.name().to_string())
            }
            fn from_value(v: &$crate::spec::Value, s: &$crate::spec::Setting) -> $crate::Result<Self> {
                match v {
                    $($crate::spec::Value::Str(n) if n == $name => Ok($variant),)+
                    _ => Err(s.reject(v)),
                }
            }
        }
    };
}

/// A struct of settings: get and set by name, and the declarations.
pub trait Settings {
    /// The declarations, nested structs' first.
    fn settings() -> Vec<&'static Setting>;
    /// The value of setting `name`, if this struct has it.
    fn get(&self, name: &str) -> Option<Value>;
    /// Sets `name` to `v` after checking its range; `Ok(false)` if this struct has no `name`.
    fn set(&mut self, name: &str, v: &Value) -> Result<bool>;

    /// Looks `name` up among [`Settings::settings`].
    fn setting(name: &str) -> Option<&'static Setting> {
        Self::settings().into_iter().find(|s| s.name == name)
    }
}

/// Declares a struct of settings: its fields, their defaults, and one [`Setting`] each.
///
/// ```ignore
/// settings! {
///     /// Doc of the struct.
///     pub struct Foo [Group::Task] {
///         nested { sim: SimConfig }
///         /// Doc of the setting.
///         bar: f64 = 1.0, float(0.0, 2.0), "m";
///     }
/// }
/// ```
#[macro_export]
macro_rules! settings {
    (
        $(#[$meta:meta])*
        pub struct $name:ident [$group:expr] {
            nested { $($(#[$nmeta:meta])* $nested:ident : $nty:ty),* $(,)? }
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty = $default:expr, $kind:expr, $unit:literal $(, note $note:literal)?;
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, ::serde::Serialize, ::serde::Deserialize)]
        pub struct $name {
            $($(#[$nmeta])* pub $nested: $nty,)*
            $($(#[doc = $doc])+ pub $field: $ty,)*
        }

        impl Default for $name {
            fn default() -> Self {
                Self {
                    $($nested: <$nty>::default(),)*
                    $($field: $default,)*
                }
            }
        }

        impl $name {
            /// The settings declared on this struct itself (nested structs excluded).
            pub const OWN_SETTINGS: &'static [$crate::spec::Setting] = &[
                $($crate::spec::Setting {
                    name: stringify!($field),
                    group: $group,
                    kind: $kind,
                    unit: $unit,
                    doc: concat!($($doc),+),
                    default_note: concat!("" $(, $note)?),
                },)*
            ];
        }

        impl $crate::spec::Settings for $name {
            fn settings() -> Vec<&'static $crate::spec::Setting> {
                #[allow(unused_mut)]
                let mut out: Vec<&'static $crate::spec::Setting> = Vec::new();
                $(out.extend(<$nty as $crate::spec::Settings>::settings());)*
                out.extend(Self::OWN_SETTINGS.iter());
                out
            }

            fn get(&self, name: &str) -> Option<$crate::spec::Value> {
                $(if let Some(v) = $crate::spec::Settings::get(&self.$nested, name) {
                    return Some(v);
                })*
                match name {
                    $(stringify!($field) => Some($crate::spec::SettingValue::to_value(&self.$field)),)*
                    _ => None,
                }
            }

            fn set(&mut self, name: &str, v: &$crate::spec::Value) -> $crate::Result<bool> {
                $(if $crate::spec::Settings::set(&mut self.$nested, name, v)? {
                    return Ok(true);
                })*
                match name {
                    $(stringify!($field) => {
                        let s = Self::OWN_SETTINGS
                            .iter()
                            .find(|s| s.name == name)
                            .expect("declared");
                        self.$field = $crate::spec::SettingValue::from_value(v, s)?;
                        Ok(true)
                    })*
                    _ => Ok(false),
                }
            }
        }
    };
}

/// Applies `(name, value)` pairs to `config`; an unknown name is [`Error::UnknownSetting`].
pub fn apply<S: Settings>(config: &mut S, pairs: &[(String, Value)]) -> Result<()> {
    for (name, v) in pairs {
        if !config.set(name, v)? {
            return Err(Error::UnknownSetting {
                name: name.clone(),
                allowed: S::settings().iter().map(|s| s.name.to_string()).collect(),
            });
        }
    }
    Ok(())
}

/// One named segment of the observation vector.
#[derive(Debug, Clone, Copy)]
pub struct ObsSegment<C> {
    /// Name, as in `observation_structure`.
    pub name: &'static str,
    /// Number of floats.
    pub size: usize,
    /// Unit of its values.
    pub unit: &'static str,
    /// One line of doc.
    pub doc: &'static str,
    /// The setting holding its noise scale ("" for a segment without noise).
    pub noise: &'static str,
    /// What it is computed from: the sensors of the record, comma-separated ("" for the
    /// controller's own state, or for a privileged segment the simulator's truth).
    pub sensors: &'static str,
    /// Writes exactly `size` floats, noise-free.
    pub write: fn(&C, &mut [f32]),
}

/// Total size of a list of observation segments.
pub const fn obs_dim<C>(segments: &[ObsSegment<C>]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < segments.len() {
        n += segments[i].size;
        i += 1;
    }
    n
}

/// The element type of an info field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    Float64,
    Bool,
}

impl Dtype {
    /// numpy's name.
    pub fn name(&self) -> &'static str {
        match self {
            Dtype::Float64 => "float64",
            Dtype::Bool => "bool",
        }
    }
}

/// How an info field is read from a step's record.
#[derive(Clone, Copy)]
pub enum Read<I> {
    Float(fn(&I) -> &[f64]),
    Bool(fn(&I) -> &[bool]),
}

/// One key of the per-step info dict.
#[derive(Clone, Copy)]
pub struct InfoField<I> {
    /// The key.
    pub name: &'static str,
    /// Values per env: 1 for a scalar.
    pub size: usize,
    /// Unit.
    pub unit: &'static str,
    /// One line of doc.
    pub doc: &'static str,
    /// Where its values are.
    pub read: Read<I>,
}

impl<I> InfoField<I> {
    /// The element type.
    pub fn dtype(&self) -> Dtype {
        match self.read {
            Read::Float(_) => Dtype::Float64,
            Read::Bool(_) => Dtype::Bool,
        }
    }
}

/// One named reward term; the reward is the sum of weight × term.
#[derive(Clone, Copy)]
pub struct RewardTerm<T> {
    /// Reported as `info["reward_<name>"]`.
    pub name: &'static str,
    /// The setting holding its weight.
    pub weight: &'static str,
    /// The formula in words.
    pub doc: &'static str,
    /// The unweighted term.
    pub compute: fn(&T) -> f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_numbers_stay_short() {
        assert_eq!(short(1e300), "1.000e300");
        assert_eq!(short(0.25), "0.25");
        assert_eq!(short(60.0), "60");
        assert_eq!(short(5e-324), "4.941e-324");
    }
}
