//! The crate's error type: one variant per pipeline stage, each naming what
//! was wrong and where, so that the binary can print it and exit non-zero.

// The model stage owns its error type; `Error` only aggregates it.
use crate::model::ModelError;

/// The top-level error of the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file, or its content.
    #[error(transparent)]
    File(#[from] crate::files::FileError),
    /// Model stage.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Simulation stage.
    #[error(transparent)]
    Simulation(#[from] crate::scenario::SimError),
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
            Error::File(_) => 2,
            Error::Design(crate::design::DesignError::Structure(_))
            | Error::Design(crate::design::DesignError::Settings(_))
            | Error::Design(crate::design::DesignError::Analytic(_))
            | Error::Design(crate::design::DesignError::Kinematic(_))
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

impl From<crate::design::JobError> for Error {
    fn from(e: crate::design::JobError) -> Self {
        match e {
            crate::design::JobError::File(e) => Error::File(e),
            crate::design::JobError::Design(e) => Error::Design(e),
            crate::design::JobError::Conditions(e) => Error::Conditions(e),
        }
    }
}

impl From<crate::scenario::CsvRunError> for Error {
    fn from(e: crate::scenario::CsvRunError) -> Self {
        match e {
            crate::scenario::CsvRunError::Simulation(e) => Error::Simulation(e),
            crate::scenario::CsvRunError::File(e) => Error::File(e),
        }
    }
}

/// Result alias with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
