//! The crate's error type: one variant per pipeline stage, each naming what
//! was wrong and where, so that the binary can print it and exit non-zero.

use std::path::PathBuf;

/// A problem in an input file's content: the dotted field path and a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct SpecError {
    /// Dotted path of the offending field, e.g. `structure.Bd` or `faults[2].sensor`.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl SpecError {
    /// A new error for `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

// The model stage owns its error type; `Error` only aggregates it.
use crate::model::ModelError;

/// A sample time for messages: k·Δt computed in floating point prints as
/// 2.1599999999999997; rounded to the nanosecond it reads 2.16.
pub fn show_time(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

/// Failures of the closed-loop simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The state left the finite numbers: the run stops here.
    #[error("simulation diverged at t = {} s: state {state:?} is not finite", show_time(*.time))]
    NonFinite {
        /// Simulation time of the first non-finite state.
        time: f64,
        /// The state at that time.
        state: [f64; 4],
    },
}

/// The top-level error of the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read.
    #[error("cannot read `{}`: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("cannot write `{}`: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file is not valid YAML for its schema (message carries line and column).
    #[error("`{}`: {source}", path.display())]
    Yaml {
        /// The file.
        path: PathBuf,
        /// The parser's error, with its location.
        source: serde_yaml::Error,
    },
    /// A file parsed but its content is invalid.
    #[error("`{}`: {source}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: SpecError,
    },
    /// Model stage.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Simulation stage.
    #[error(transparent)]
    Simulation(#[from] SimError),
    /// Design stage.
    #[error(transparent)]
    Design(#[from] crate::design::DesignError),
    /// Conditions could not be evaluated.
    #[error(transparent)]
    Conditions(#[from] crate::conditions::ConditionsError),
    /// Analysis failed numerically.
    #[error(transparent)]
    Linalg(#[from] crate::linalg::LinalgError),
    /// Evaluation stage.
    #[error(transparent)]
    Evaluation(#[from] crate::evaluate::EvalError),
    /// Some figures of a report failed; nothing was written.
    #[error("{} figure(s) failed, so the report was not written: {}", .0.len(), .0.iter().map(|(f, e)| format!("{f}: {e}")).collect::<Vec<_>>().join("; "))]
    Report(Vec<(String, String)>),
}

impl Error {
    /// The process exit code for this error: 2 for bad input (a file,
    /// field or flag, or an output path that cannot be written), 1 for a
    /// computation that failed on valid input.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Read { .. }
            | Error::Write { .. }
            | Error::Yaml { .. }
            | Error::Invalid { .. } => 2,
            Error::Design(crate::design::DesignError::Structure(_))
            | Error::Design(crate::design::DesignError::Settings(_))
            | Error::Design(crate::design::DesignError::Analytic(_))
            | Error::Evaluation(crate::evaluate::EvalError::Settings(_))
            | Error::Evaluation(crate::evaluate::EvalError::Mismatch { .. })
            | Error::Evaluation(crate::evaluate::EvalError::Unstable { .. }) => 2,
            Error::Model(_)
            | Error::Simulation(_)
            | Error::Design(_)
            | Error::Conditions(_)
            | Error::Linalg(_)
            | Error::Evaluation(_)
            | Error::Report(_) => 1,
        }
    }
}

/// Result alias with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
