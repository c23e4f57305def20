//! Scenarios and the closed-loop simulation of the true robot.
//!
//! A [`Scenario`] says which plant runs for how long, with what sensor noise,
//! faults and disturbances; [`ClosedLoop`] produces its samples one at a time
//! (so that Monte Carlo evaluation can stream them), and [`simulate`] collects
//! a whole run into a [`Trace`].

mod family;
mod file;
mod linear;
mod members;
mod simulate;
mod values;

pub use family::{
    ChangeSpec, DisturbanceRange, FAMILY_SALT, FamilySpec, MAX_PAYLOAD_KG, Payload, PayloadRange,
    Range, ScaleRanges, TruthScale,
};
pub use file::{
    DEFAULT_SUBSTEPS, Disturbance, DisturbanceSpec, Edges, Entry, Fault, FaultSpec, Profile,
    Scenario, ScenarioFile, Shape, Truth,
};
pub use linear::LinearLoop;
pub use simulate::{
    ClosedLoop, CsvRunError, Pid, Sample, Sensors, Trace, TrackingError, csv_header, disturbances,
    simulate, simulate_to_csv,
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
    match Run::of(member, run) {
        Run::Linear(l) => Box::new(l),
        Run::Closed(c) => Box::new(c),
    }
}

/// One run of a scenario's member, whatever plays the robot, sample by
/// sample into a caller's [`Sample`] ([`Run::next_into`]).
// One per run, on the stack; the large variant is the common one (a robot
// in closed loop), so boxing it would only add an indirection per sample.
#[allow(clippy::large_enum_variant)]
pub enum Run<'a> {
    /// A robot in closed loop.
    Closed(ClosedLoop<'a>),
    /// A linear truth.
    Linear(LinearLoop<'a>),
}

impl<'a> Run<'a> {
    /// Run `run` (its noise stream) of a member already drawn.
    pub fn of(member: std::borrow::Cow<'a, Scenario>, run: u64) -> Self {
        if member.linear.is_some() {
            return Run::Linear(LinearLoop::of_member(member, run));
        }
        // Not a linear truth: the scenario's validation made sure the
        // plant is a robot with a controller.
        Run::Closed(ClosedLoop::of_member(member, run))
    }

    /// The next sample into `out`; `None` at the end of the run.
    pub fn next_into(&mut self, out: &mut Sample) -> Option<Result<(), SimError>> {
        match self {
            Run::Closed(c) => c.next_into(out),
            Run::Linear(l) => l.next().map(|r| r.map(|s| *out = s)),
        }
    }
}
