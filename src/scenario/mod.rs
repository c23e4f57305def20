//! Scenarios and the closed-loop simulation of the true robot.
//!
//! A [`Scenario`] says which plant runs for how long, with what sensor noise,
//! faults and disturbances; [`ClosedLoop`] produces its samples one at a time
//! (so that Monte Carlo evaluation can stream them), and [`simulate`] collects
//! a whole run into a [`Trace`].

mod family;
mod linear;
mod simulate;
mod spec;
mod values;

pub use family::{
    ChangeSpec, DisturbanceRange, FAMILY_SALT, FamilySpec, MAX_PAYLOAD_KG, Payload, PayloadRange,
    Range, ScaleRanges,
};
pub use linear::LinearLoop;
pub use simulate::{
    ClosedLoop, CsvRunError, Pid, Sample, Sensors, Trace, TrackingError, csv_header, disturbances,
    simulate, simulate_to_csv,
};
pub use spec::{
    DEFAULT_SUBSTEPS, Disturbance, DisturbanceSpec, Edges, Entry, Fault, FaultSpec, Profile,
    Scenario, ScenarioFile, Shape, Truth, TruthScale,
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

/// The samples of run `run` of a scenario, whatever plays the robot: its
/// family's member for that run ([`Scenario::member`]).
pub fn samples(
    scenario: &Scenario,
    run: u64,
) -> Box<dyn Iterator<Item = Result<Sample, SimError>> + Send + '_> {
    samples_of(scenario.member(run), run)
}

/// The samples of a member already drawn (see [`Scenario::member`]) on
/// noise stream `run`.
pub fn samples_of(
    member: std::borrow::Cow<'_, Scenario>,
    run: u64,
) -> Box<dyn Iterator<Item = Result<Sample, SimError>> + Send + '_> {
    if member.linear.is_some() {
        return Box::new(LinearLoop::of_member(member, run));
    }
    // Not a linear truth: the scenario's validation made sure the plant
    // is a robot with a controller.
    Box::new(ClosedLoop::of_member(member, run))
}
