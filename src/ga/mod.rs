//! A real-coded genetic algorithm: tournament selection, SBX or BLX-α
//! crossover, Gaussian mutation, elitism; stops on a generation budget, a
//! stall or a target cost.
//!
//! The problem is a [`CostFunction`]; the population's state is kept per
//! generation and the result carries the best member, its cost, the
//! [`History`] of best and mean costs and the [`Termination`] reason.
//!
//! Determinism: the random numbers of member i in generation g come from
//! ChaCha8 seeded with the run's seed on stream (g << 32) | i, and members
//! are ranked with ties broken by index, so one seed gives the same result
//! whatever the number of threads evaluating the population.

mod operators;
mod runner;
mod settings;

pub use operators::{blx_alpha, gaussian_mutation, sbx, tournament};
pub use runner::run;
pub use settings::{Crossover, GaSettings};

use serde::{Deserialize, Serialize};

/// The evaluation of one member.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// The cost to minimise (may be +∞ for a member that could not be evaluated).
    pub value: f64,
    /// Whether the member may be returned (for observers: ρ(F) < 1).
    pub admissible: bool,
}

/// A problem for the GA.
pub trait CostFunction: Sync {
    /// Number of genes.
    fn dim(&self) -> usize;
    /// Evaluate one genome.
    fn cost(&self, genes: &[f64]) -> Cost;
}

/// Why the GA stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The generation budget was used up.
    Generations,
    /// The best cost did not improve for `stall_generations` generations.
    Stall,
    /// The best cost reached `target_fitness`.
    Target,
}

/// Best and mean cost of the population per generation (generation 0 is the
/// initial population). The mean is over admissible members with a finite
/// cost (an unstable F's penalty would swamp it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct History {
    /// Best admissible cost per generation.
    pub best: Vec<f64>,
    /// Mean cost of the admissible members per generation.
    pub mean: Vec<f64>,
}

/// The result of a GA run.
#[derive(Debug, Clone, PartialEq)]
pub struct GaResult {
    /// Genes of the best admissible member.
    pub best: Vec<f64>,
    /// Its cost.
    pub best_cost: f64,
    /// Cost history.
    pub history: History,
    /// Number of cost evaluations.
    pub evaluations: usize,
    /// Why it stopped.
    pub termination: Termination,
}

/// GA failures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GaError {
    /// Invalid settings (the message names the field).
    #[error("{0}")]
    Settings(String),
    /// No member of the final population is admissible.
    #[error("no admissible member (every candidate had spectral radius ≥ 1 or failed to evaluate)")]
    NoAdmissible,
    /// A seed member has the wrong number of genes.
    #[error("seed member {index} has {got} genes, the problem has {want}")]
    SeedLength {
        /// Which seed.
        index: usize,
        /// Its length.
        got: usize,
        /// The problem's dimension.
        want: usize,
    },
}
