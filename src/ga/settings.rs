//! GA settings with defaults and validation.

use crate::limits::{MAX_GA_EVALUATIONS, MAX_GA_GENERATIONS, MAX_GA_POPULATION};
use serde::{Deserialize, Serialize};

/// Crossover operator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum Crossover {
    /// Simulated binary crossover with distribution index `eta`.
    Sbx {
        /// Larger η keeps children closer to their parents.
        eta: f64,
    },
    /// Blend crossover: each gene uniform on the parents' interval widened by α on both sides.
    Blx {
        /// Widening α.
        alpha: f64,
    },
}

/// Settings of the genetic algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaSettings {
    /// Members per generation.
    pub population: usize,
    /// Generation budget (after the initial population).
    pub generations: usize,
    /// Stop when the best cost has not improved for this many generations.
    pub stall_generations: usize,
    /// Stop when the best cost is at or below this.
    pub target_fitness: Option<f64>,
    /// Tournament size.
    pub tournament: usize,
    /// Crossover operator.
    pub crossover: Crossover,
    /// Probability that a child is a crossover of two parents (else a copy of one).
    pub crossover_rate: f64,
    /// Per-gene mutation probability.
    pub mutation_rate: f64,
    /// Standard deviation of a Gaussian mutation.
    pub mutation_sigma: f64,
    /// Best members copied unchanged into the next generation.
    pub elitism: usize,
    /// Standard deviation of the random initial members around their centre.
    pub init_sigma: f64,
}

impl Default for GaSettings {
    fn default() -> Self {
        Self {
            population: 32,
            generations: 60,
            stall_generations: 20,
            target_fitness: None,
            tournament: 3,
            crossover: Crossover::Sbx { eta: 15.0 },
            crossover_rate: 0.9,
            mutation_rate: 0.15,
            mutation_sigma: 0.05,
            elitism: 2,
            init_sigma: 0.2,
        }
    }
}

impl GaSettings {
    /// Check every field; the message names it.
    pub fn validate(&self) -> Result<(), String> {
        let f = |name: &str, v: f64, ok: bool, want: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(format!("ga.{name} must be {want}, got {v}"))
            }
        };
        if self.population < 2 {
            return Err(format!(
                "ga.population must be at least 2, got {}",
                self.population
            ));
        }
        if self.population > MAX_GA_POPULATION {
            return Err(format!(
                "ga.population must be at most {MAX_GA_POPULATION}, got {}",
                self.population
            ));
        }
        if self.generations > MAX_GA_GENERATIONS {
            return Err(format!(
                "ga.generations must be at most {MAX_GA_GENERATIONS}, got {}",
                self.generations
            ));
        }
        let evaluations = self.population as u64 * (self.generations as u64 + 1);
        if evaluations > MAX_GA_EVALUATIONS {
            return Err(format!(
                "ga.population × (ga.generations + 1) = {evaluations} fitness evaluations; at most {MAX_GA_EVALUATIONS} are allowed"
            ));
        }
        if self.tournament == 0 || self.tournament > self.population {
            return Err(format!(
                "ga.tournament must be between 1 and the population ({}), got {}",
                self.population, self.tournament
            ));
        }
        if self.elitism >= self.population {
            return Err(format!(
                "ga.elitism must be smaller than the population ({}), got {}",
                self.population, self.elitism
            ));
        }
        if self.stall_generations == 0 {
            return Err("ga.stall_generations must be at least 1".into());
        }
        f(
            "crossover_rate",
            self.crossover_rate,
            (0.0..=1.0).contains(&self.crossover_rate),
            "in [0, 1]",
        )?;
        f(
            "mutation_rate",
            self.mutation_rate,
            (0.0..=1.0).contains(&self.mutation_rate),
            "in [0, 1]",
        )?;
        f(
            "mutation_sigma",
            self.mutation_sigma,
            self.mutation_sigma >= 0.0,
            "non-negative",
        )?;
        f(
            "init_sigma",
            self.init_sigma,
            self.init_sigma >= 0.0,
            "non-negative",
        )?;
        match self.crossover {
            Crossover::Sbx { eta } => f("crossover.eta", eta, eta >= 0.0, "non-negative")?,
            Crossover::Blx { alpha } => f("crossover.alpha", alpha, alpha >= 0.0, "non-negative")?,
        }
        if let Some(t) = self.target_fitness {
            f("target_fitness", t, true, "finite")?;
        }
        Ok(())
    }
}
