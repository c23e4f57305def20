//! Scenarios and the closed-loop simulation of the true robot.
//!
//! A [`Scenario`] says which plant runs for how long, with what sensor noise,
//! faults and disturbances; [`ClosedLoop`] produces its samples one at a time
//! (so that Monte Carlo evaluation can stream them), and [`simulate`] collects
//! a whole run into a [`Trace`].

mod linear;
mod simulate;
mod spec;
mod values;

pub use linear::LinearLoop;
pub use simulate::{
    ClosedLoop, CsvRunError, Pid, Sample, Sensors, Trace, TrackingError, csv_header, disturbances,
    simulate, simulate_to_csv,
};
pub use spec::{
    DEFAULT_SUBSTEPS, Disturbance, DisturbanceSpec, Edges, Entry, Fault, FaultSpec, Profile,
    Scenario, ScenarioFile, Shape, Truth,
};
pub use values::{CAPACITY, Values};

/// Failures of the closed-loop simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The state left the finite numbers: the run stops here.
    #[error("simulation diverged at t = {} s: state {state:?} is not finite", crate::fields::show_time(*.time))]
    NonFinite {
        /// Simulation time of the first non-finite state.
        time: f64,
        /// The state at that time.
        state: Vec<f64>,
    },
}

/// The samples of run `run` of a scenario, whatever plays the robot.
pub fn samples(
    scenario: &Scenario,
    run: u64,
) -> Box<dyn Iterator<Item = Result<Sample, SimError>> + Send + '_> {
    match LinearLoop::new(scenario, run) {
        Some(l) => Box::new(l),
        // Not a linear truth: the scenario's validation made sure the plant
        // is a robot with a controller.
        None => Box::new(ClosedLoop::new(scenario, run)),
    }
}
