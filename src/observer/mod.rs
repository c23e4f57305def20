//! Observers at run time: the residual-generator trait, the UIO of eq. (11)
//! and the EKF baseline, the generalized momentum observer and its
//! state-dependent bound. The observer *file* format, which records how a
//! design was obtained (GA history, QP statuses), lives in
//! [`crate::design`], so that the runtime never depends on the solvers.

pub mod bound;
mod compensation;
mod config;
mod ekf;
mod generator;
mod momentum;
mod uio;

pub use bound::{BoundFit, StateBound};
pub use compensation::{Compensation, NonlinearStep};
pub use config::{CompensationRecord, GeneratorConfig, GeneratorRecord};
pub(crate) use ekf::TwoLinkEkfConstants;
pub use ekf::{Ekf, TwoLinkEkf};
pub use generator::{Measurement, ResidualGenerator};
pub(crate) use momentum::MomentumConstants;
pub use momentum::{Momentum, MomentumSettings, RlsSettings, TWO_LINK_PARAMETERS, two_link_theta};
pub use uio::Uio;
pub(crate) use uio::start_map;
