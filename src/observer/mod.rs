//! Observers: the observer file format (eq. 11 parameters plus how they were
//! obtained). Residual generators and the EKF baseline build on it.

mod file;

pub use file::{DesignRecord, FitnessRecord, ObserverFile, StageRecord};
