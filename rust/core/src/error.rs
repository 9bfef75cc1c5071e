//! The one error type of the core, mapped onto Python exceptions by the bindings.

use thiserror::Error;

/// Everything the core can refuse, each saying what was expected and what arrived.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// The model file is not a URDF the loader understands.
    #[error("model file: {0}")]
    Model(String),
    /// An array had the wrong length or shape.
    #[error("{name}: expected shape {expected}, got {got}")]
    Shape {
        name: String,
        expected: String,
        got: String,
    },
    /// A value was NaN or infinite where a finite number is required.
    #[error("{name}: expected finite values, got {value} at index {index}")]
    NonFinite { name: String, index: usize, value: f64 },
    /// A setting name that no declaration has.
    #[error("unexpected setting {name:?}; allowed: {}", allowed.join(", "))]
    UnknownSetting { name: String, allowed: Vec<String> },
    /// A setting was outside the range the simulator accepts.
    #[error("{name}: expected {expected}, got {got}")]
    OutOfRange {
        name: String,
        expected: String,
        got: String,
    },
    /// The physics produced a non-finite state (a diverged simulation); the robot must be
    /// reset.
    #[error("physics: {0}")]
    Physics(String),
}

/// Result with the core's error.
pub type Result<T> = std::result::Result<T, Error>;

/// Fails with [`Error::NonFinite`] on the first NaN or infinity in `values`.
pub fn check_finite(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Error::NonFinite {
            name: name.to_string(),
            index,
            value: values[index],
        }),
    }
}

/// Fails with [`Error::Shape`] unless `values` has `expected` elements.
pub fn check_len(name: &str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(Error::Shape {
            name: name.to_string(),
            expected: format!("({expected},)"),
            got: format!("({},)", values.len()),
        })
    }
}
