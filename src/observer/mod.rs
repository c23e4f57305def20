//! Observers: the observer file format (eq. 11 parameters plus how they were
//! obtained), the residual-generator trait, the UIO of eq. (11) and the EKF
//! baseline, the generalized momentum observer and its state-dependent bound.

pub mod bound;
mod compensation;
mod ekf;
mod file;
mod generator;
mod momentum;
mod spec;
mod uio;

pub use bound::{BoundFit, StateBound};
pub use compensation::{Compensation, NonlinearStep};
pub use ekf::{Ekf, TwoLinkEkf};
pub use file::{DesignRecord, FitnessRecord, ObserverFile, PlantRecord, StageRecord};
pub use generator::{Measurement, ResidualGenerator};
pub use momentum::{Momentum, MomentumSettings, RlsSettings, TWO_LINK_PARAMETERS, two_link_theta};
pub use spec::{GeneratorRecord, GeneratorSpec};
pub use uio::Uio;
