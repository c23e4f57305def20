//! Scenarios and the closed-loop simulation of the true robot.
//!
//! A [`Scenario`] says which plant runs for how long, with what sensor noise,
//! faults and disturbances; [`ClosedLoop`] produces its samples one at a time
//! (so that Monte Carlo evaluation can stream them), and [`simulate`] collects
//! a whole run into a [`Trace`].

mod simulate;
mod spec;

pub use simulate::{ClosedLoop, Sample, Trace, rk4_step, simulate};
pub use spec::{
    DEFAULT_SUBSTEPS, Disturbance, DisturbanceSpec, Entry, Fault, FaultSpec, Profile, Scenario,
    ScenarioFile, Shape,
};
