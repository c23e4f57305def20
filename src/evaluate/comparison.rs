//! Detectors compared on scenarios, as `uio-fdi evaluate` does it: every
//! chosen generator under every test, calibrated on each scenario's
//! fault-free runs (or once, on one calibration scenario), beside detectors
//! calibrated before, all evaluated on the scenarios' Monte Carlo runs.
//!
//! ```
//! use uio_fdi::detection::{TestKind, TestSettings};
//! use uio_fdi::evaluate::{Comparison, GeneratorChoice};
//! use uio_fdi::scenario::Scenario;
//! use std::path::Path;
//!
//! let root = Path::new(env!("CARGO_MANIFEST_DIR"));
//! let sc = Scenario::load(&root.join("designs/scenarios/paper.yaml"))?;
//! let mut c = Comparison::new(vec![sc], GeneratorChoice::default().ekf());
//! c.tests = vec![TestSettings::of(TestKind::Cusum)];
//! c.settings.runs = 2;
//! c.settings.calibration.false_alarm_rates = vec![60.0];
//! c.settings.calibration.hours = Some(0.1);
//! c.settings.calibration.stats_runs = 3;
//! c.settings.calibration.signature_runs = 1;
//! let units = c.prepare()?;
//! let results = c.run(&units, &|| {}, &mut |_, _| Ok::<(), uio_fdi::evaluate::EvalError>(()))?;
//! assert_eq!(results[0].detector, "ekf/cusum");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::{
    Calibrated, DetectorPlan, DetectorResult, EvalError, EvaluationSettings, GeneratorChoice,
    GeneratorError, calibrate, calibration_runs, check_dt, check_inputs, evaluate, plans_for,
    scenario_name,
};
use crate::detection::{IsolationSettings, TestKind, TestSettings};
use crate::observer::GeneratorConfig;
use crate::scenario::Scenario;

/// What went wrong preparing or running a comparison.
#[derive(Debug, thiserror::Error)]
pub enum ComparisonError {
    /// A generator could not be built for a scenario.
    #[error(transparent)]
    Generator(#[from] GeneratorError),
    /// The settings, a plan or a run failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
}

/// Detectors to compare on scenarios. Fields start at the library's
/// defaults: every test, default isolation and settings.
///
/// ```no_run
/// use std::path::Path;
/// use uio_fdi::detection::{TestKind, TestSettings};
/// use uio_fdi::evaluate::{Comparison, EvalError, GeneratorChoice};
/// let sc = uio_fdi::scenario::Scenario::load(Path::new("designs/scenarios/paper.yaml"))?;
/// let gens = GeneratorChoice::default()
///     .observer_file(Path::new("designs/observers/hybrid.observer.yaml"))?
///     .ekf();
/// let mut c = Comparison::new(vec![sc], gens);
/// c.tests = vec![TestSettings::of(TestKind::Glr)];
/// c.settings.runs = 20;
/// let units = c.prepare()?; // every input checked before any run
/// let results = c.run::<EvalError>(&units, &|| {}, &mut |_, _| Ok(()))?;
/// for r in &results {
///     println!("{} on {}: {:.2} false alarms per hour", r.detector, r.scenario,
///              r.summary.false_alarms_per_hour);
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The scenarios evaluated.
    pub scenarios: Vec<Scenario>,
    /// Calibrate every generator on this scenario instead of each scenario's own.
    pub calibrate_on: Option<Scenario>,
    /// The generators, each tested by every test.
    pub generators: GeneratorChoice,
    /// The tests.
    pub tests: Vec<TestSettings>,
    /// Isolation of the calibrated detectors.
    pub isolation: IsolationSettings,
    /// Detectors calibrated before, evaluated as they are.
    pub detectors: Vec<Calibrated>,
    /// Runs, horizon, calibration.
    pub settings: EvaluationSettings,
}

/// What [`Comparison::run`] calls with each scenario's results.
pub type OnResults<'a, E> = dyn FnMut(&Scenario, &[DetectorResult]) -> Result<(), E> + 'a;

/// One scenario's part of a comparison, checked before any run.
#[derive(Debug, Clone)]
pub struct Unit {
    scenario: usize,
    generators: Vec<GeneratorConfig>,
    plans: Vec<DetectorPlan>,
}

impl Comparison {
    /// `generators` under every test on `scenarios`.
    pub fn new(scenarios: Vec<Scenario>, generators: GeneratorChoice) -> Self {
        Self {
            scenarios,
            calibrate_on: None,
            generators,
            tests: TestKind::ALL.iter().map(|&k| TestSettings::of(k)).collect(),
            isolation: IsolationSettings::default(),
            detectors: Vec::new(),
            settings: EvaluationSettings::default(),
        }
    }

    /// The scenario unit `u` calibrates on.
    fn calibration_scenario(&self, u: &Unit) -> &Scenario {
        self.calibrate_on
            .as_ref()
            .unwrap_or(&self.scenarios[u.scenario])
    }

    /// Build every scenario's generators and plans and check them, with
    /// the settings and the detectors, before any run.
    pub fn prepare(&self) -> Result<Vec<Unit>, ComparisonError> {
        if self.generators.is_empty() && self.detectors.is_empty() {
            return Err(EvalError::Settings(
                "nothing to evaluate: choose generators or give calibrated detectors".into(),
            )
            .into());
        }
        let mut units = Vec::new();
        for (i, sc) in self.scenarios.iter().enumerate() {
            let on = self.calibrate_on.as_ref().unwrap_or(sc);
            let generators =
                self.generators
                    .build_for(&on.plant, &on.noise_variances(), Some(&sc.path))?;
            if self.calibrate_on.is_some() && !self.generators.observers.is_empty() {
                // The observers must fit the evaluated scenario too.
                let observers = GeneratorChoice {
                    ekf: None,
                    momentum: None,
                    ..self.generators.clone()
                };
                observers.build_for(&sc.plant, &sc.noise_variances(), Some(&sc.path))?;
            }
            let plans = plans_for(&generators, &self.tests, self.isolation);
            check_inputs(on, &generators, &plans, &self.settings)?;
            check_inputs(sc, &generators, &[], &self.settings)?;
            for d in &self.detectors {
                check_dt(d, sc.plant.dt, &scenario_name(sc))?;
            }
            units.push(Unit {
                scenario: i,
                generators,
                plans,
            });
        }
        Ok(units)
    }

    /// The runs [`run`](Self::run) simulates: calibration and evaluation.
    pub fn total_runs(&self, units: &[Unit]) -> usize {
        units
            .iter()
            .map(|u| {
                let cal = if u.generators.is_empty() || u.plans.is_empty() {
                    0
                } else {
                    calibration_runs(self.calibration_scenario(u), &u.generators, &self.settings)
                };
                cal + self.settings.runs
            })
            .sum()
    }

    /// Calibrate and evaluate every unit; `progress` is called per run,
    /// `each(scenario, results)` as each scenario's results are in (to write
    /// them as they come; its error type is the caller's). Returns every
    /// result, scenario by scenario.
    pub fn run<E: From<EvalError>>(
        &self,
        units: &[Unit],
        progress: &(dyn Fn() + Sync),
        each: &mut OnResults<'_, E>,
    ) -> Result<Vec<DetectorResult>, E> {
        // Calibrated once when every scenario is calibrated on the same one.
        let mut shared: Option<Vec<Calibrated>> = None;
        let mut results = Vec::new();
        for u in units {
            let sc = &self.scenarios[u.scenario];
            let mut cal = match (&shared, u.generators.is_empty()) {
                (_, true) => vec![],
                (Some(c), false) => c.clone(),
                (None, false) => {
                    let on = self.calibration_scenario(u);
                    let s = &self.settings;
                    let c = calibrate(on, &u.generators, &u.plans, s, &|_, _| progress())?;
                    if self.calibrate_on.is_some() {
                        shared = Some(c.clone());
                    }
                    c
                }
            };
            cal.extend(self.detectors.iter().cloned());
            let res = evaluate(sc, &cal, &self.settings, progress)?;
            each(sc, &res)?;
            results.extend(res);
        }
        Ok(results)
    }
}
