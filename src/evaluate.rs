//! Evaluation orchestration: residual generators on simulated scenarios,
//! thresholds calibrated on fault-free runs, metrics over Monte Carlo runs.
//!
//! For each scenario:
//! 1. **Calibration**: `calibration_runs` runs of the scenario with its
//!    faults and disturbances removed, on noise streams 2³² + i (disjoint
//!    from the evaluation streams 0 … runs − 1), give each generator its
//!    threshold [`Calibration`].
//! 2. **Monte Carlo**: run i (stream i of the scenario's seed) is simulated
//!    once and fed to every generator; each sample's alarms go to a
//!    [`RunAccumulator`]; runs are spread over threads by rayon and merged
//!    as integer counts, so the result is the same whatever the thread
//!    count, and memory does not grow with the number of runs (only run 0's
//!    residual trace is kept, and only when asked).

#![allow(non_snake_case)]

use crate::conditions::{System, UioParams};
use crate::design::system_of;
use crate::error::{ModelError, SimError};
use crate::metrics::{Aggregate, FaultWindow, RunAccumulator, Summary};
use crate::observer::{Ekf, EkfSettings, ResidualGenerator, Uio};
use crate::scenario::{Scenario, samples};
use crate::threshold::{Calibration, Calibrator, Evaluator, ThresholdSettings};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// First noise stream of the calibration runs.
pub const CALIBRATION_STREAM: u64 = 1 << 32;

/// A residual generator to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub enum GeneratorSpec {
    /// An observer of eq. (11).
    Uio {
        /// Name in the results.
        name: String,
        /// Its parameters (checked against the scenario's system).
        params: UioParams,
    },
    /// The EKF baseline with these settings.
    Ekf {
        /// Name in the results.
        name: String,
        /// Settings.
        settings: EkfSettings,
    },
}

impl GeneratorSpec {
    /// Its name.
    pub fn name(&self) -> &str {
        match self {
            GeneratorSpec::Uio { name, .. } | GeneratorSpec::Ekf { name, .. } => name,
        }
    }

    /// A fresh generator for one run; `C` is the plant's output matrix.
    fn build(&self, sc: &Scenario, C: &DMatrix<f64>) -> Box<dyn ResidualGenerator> {
        match self {
            GeneratorSpec::Uio { params, .. } => Box::new(Uio::new(params.clone(), C)),
            GeneratorSpec::Ekf { settings, .. } => Box::new(Ekf::new(
                sc.plant.arm,
                sc.plant.observer_coulomb(),
                sc.plant.dt,
                sc.noise_std.map(|s| s * s),
                *settings,
            )),
        }
    }
}

/// Evaluation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvaluationSettings {
    /// Monte Carlo runs per scenario.
    pub runs: usize,
    /// Override of the scenarios' seeds.
    pub seed: Option<u64>,
    /// Thresholds.
    pub threshold: ThresholdSettings,
    /// Fault-free runs for calibration.
    pub calibration_runs: usize,
    /// Detection horizon after a fault's onset (s).
    pub horizon: f64,
    /// Samples before this time (s) are ignored (observer start-up).
    pub settle: f64,
    /// Keep run 0's residual trace.
    pub keep_trace: bool,
}

impl Default for EvaluationSettings {
    fn default() -> Self {
        Self {
            runs: 100,
            seed: None,
            threshold: ThresholdSettings::default(),
            calibration_runs: 20,
            horizon: 5.0,
            settle: 2.0,
            keep_trace: false,
        }
    }
}

/// Evaluation failures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// Bad settings (the message names the setting).
    #[error("evaluation settings: {0}")]
    Settings(String),
    /// A generator does not fit the scenario.
    #[error("generator `{name}` does not fit scenario `{scenario}`: {message}")]
    Mismatch {
        /// Generator.
        name: String,
        /// Scenario.
        scenario: String,
        /// What is wrong.
        message: String,
    },
    /// Simulation failed.
    #[error("scenario `{scenario}` run {run}: {source}")]
    Simulation {
        /// Scenario.
        scenario: String,
        /// Run index.
        run: u64,
        /// Cause.
        source: SimError,
    },
    /// A residual was not finite.
    #[error(
        "generator `{name}` produced a non-finite residual at t = {time} s (scenario `{scenario}`)"
    )]
    NonFinite {
        /// Generator.
        name: String,
        /// Scenario.
        scenario: String,
        /// Time.
        time: f64,
    },
    /// The model stage failed.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Run 0's residuals, bands and alarms, for plots and CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualTrace {
    /// Time (s).
    pub t: Vec<f64>,
    /// Residuals per sample.
    pub r: Vec<Vec<f64>>,
    /// Lower band per sample.
    pub lo: Vec<Vec<f64>>,
    /// Upper band per sample.
    pub hi: Vec<Vec<f64>>,
    /// Alarms per sample.
    pub alarm: Vec<Vec<bool>>,
}

impl ResidualTrace {
    /// Write as CSV: t, r1.., lo1.., hi1.., alarm1.. (atomically).
    pub fn write_csv(&self, path: &std::path::Path) -> crate::Result<()> {
        let c = self.r.first().map_or(0, Vec::len);
        crate::files::write_atomic(path, |w| {
            let mut head = vec!["t".to_string()];
            for p in ["r", "lo", "hi", "alarm"] {
                head.extend((1..=c).map(|i| format!("{p}{i}")));
            }
            writeln!(w, "{}", head.join(","))?;
            for k in 0..self.t.len() {
                write!(w, "{}", self.t[k])?;
                for v in self.r[k].iter().chain(&self.lo[k]).chain(&self.hi[k]) {
                    write!(w, ",{v}")?;
                }
                for a in &self.alarm[k] {
                    write!(w, ",{}", u8::from(*a))?;
                }
                writeln!(w)?;
            }
            Ok(())
        })
    }
}

/// The result for one (generator, scenario) pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// Generator name.
    pub generator: String,
    /// Scenario name.
    pub scenario: String,
    /// Metrics.
    pub summary: Summary,
    /// The raw counts (for further merging).
    pub aggregate: Aggregate,
    /// The calibration used.
    pub calibration: Calibration,
    /// Run 0's trace, when kept.
    pub trace: Option<ResidualTrace>,
}

/// The scenario's name: its file stem.
pub fn scenario_name(sc: &Scenario) -> String {
    sc.path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into())
}

fn fault_windows(sc: &Scenario) -> Vec<FaultWindow> {
    let n = sc.n_samples();
    let dt = sc.plant.dt;
    let to_k = |t: f64| ((t / dt) - 1e-9).ceil().max(0.0) as usize;
    sc.faults
        .iter()
        .map(|f| FaultWindow {
            residual: f.sensor,
            onset: to_k(f.start).min(n),
            end: if f.end.is_finite() {
                to_k(f.end).min(n)
            } else {
                n
            },
        })
        .collect()
}

/// Feed one run to every generator; `per_sample(k, t, faults_active,
/// disturbed, generator, r)`. Returns each generator's restart count.
fn run_generators(
    sc: &Scenario,
    run: u64,
    gens: &[GeneratorSpec],
    C: &DMatrix<f64>,
    mut per_sample: impl FnMut(usize, f64, &[bool], bool, usize, &[f64]) -> Result<(), EvalError>,
) -> Result<Vec<u64>, EvalError> {
    let name = scenario_name(sc);
    let mut built: Vec<_> = gens.iter().map(|g| g.build(sc, C)).collect();
    let mut r: Vec<Vec<f64>> = built.iter().map(|g| vec![0.0; g.n_residuals()]).collect();
    let mut active = vec![false; sc.faults.len()];
    for (k, s) in samples(sc, run).enumerate() {
        let s = s.map_err(|source| EvalError::Simulation {
            scenario: name.clone(),
            run,
            source,
        })?;
        for (a, f) in active.iter_mut().zip(&sc.faults) {
            *a = f.active(s.t);
        }
        let disturbed = sc.disturbances.iter().any(|d| d.active(s.t));
        for (g, (generator, rg)) in built.iter_mut().zip(r.iter_mut()).enumerate() {
            generator.step(&s.y, &s.u, rg);
            if rg.iter().any(|v| !v.is_finite()) {
                return Err(EvalError::NonFinite {
                    name: gens[g].name().to_string(),
                    scenario: name.clone(),
                    time: s.t,
                });
            }
            per_sample(k, s.t, &active, disturbed, g, rg)?;
        }
    }
    Ok(built.iter().map(|g| g.restarts()).collect())
}

/// Check the settings and that every generator fits the scenario's system,
/// which is returned.
fn validate(
    sc: &Scenario,
    gens: &[GeneratorSpec],
    s: &EvaluationSettings,
) -> Result<System, EvalError> {
    let bad = |m: String| Err(EvalError::Settings(m));
    if s.runs == 0 {
        return bad("runs must be at least 1".into());
    }
    if s.calibration_runs == 0 {
        return bad("calibration_runs must be at least 1".into());
    }
    if !(s.horizon.is_finite() && s.horizon > 0.0) {
        return bad(format!("horizon must be positive, got {}", s.horizon));
    }
    if !(s.settle.is_finite() && s.settle >= 0.0 && s.settle < sc.duration) {
        return bad(format!(
            "settle must be in [0, duration = {} s), got {}",
            sc.duration, s.settle
        ));
    }
    s.threshold
        .validate(sc.n_samples())
        .map_err(|m| EvalError::Settings(format!("threshold: {m}")))?;
    let sys = system_of(&sc.plant)?;
    for g in gens {
        if let GeneratorSpec::Uio { name, params } = g {
            params.validate(&sys).map_err(|e| EvalError::Mismatch {
                name: name.clone(),
                scenario: scenario_name(sc),
                message: e.to_string(),
            })?;
        }
    }
    Ok(sys)
}

/// Calibrate every generator on fault-free runs of `sc`.
pub fn calibrate(
    sc: &Scenario,
    gens: &[GeneratorSpec],
    s: &EvaluationSettings,
) -> Result<Vec<Calibration>, EvalError> {
    let sys = validate(sc, gens, s)?;
    calibrate_with(sc, gens, s, &sys.C)
}

fn calibrate_with(
    sc: &Scenario,
    gens: &[GeneratorSpec],
    s: &EvaluationSettings,
    C: &DMatrix<f64>,
) -> Result<Vec<Calibration>, EvalError> {
    let mut clean = sc.clone();
    clean.faults.clear();
    clean.disturbances.clear();
    let n = clean.n_samples();
    let settle = (s.settle / sc.plant.dt).round() as usize;
    // Traces are computed in parallel and added in run order (bit-identical).
    let traces: Vec<Vec<Vec<Vec<f64>>>> = (0..s.calibration_runs as u64)
        .into_par_iter()
        .map(|i| {
            let mut per_gen: Vec<Vec<Vec<f64>>> =
                gens.iter().map(|_| Vec::with_capacity(n)).collect();
            run_generators(
                &clean,
                CALIBRATION_STREAM + i,
                gens,
                C,
                |_, _, _, _, g, r| {
                    per_gen[g].push(r.to_vec());
                    Ok(())
                },
            )?;
            Ok(per_gen)
        })
        .collect::<Result<_, EvalError>>()?;
    let mut cals: Vec<Calibrator> = gens
        .iter()
        .zip(traces.first().into_iter().flatten())
        .map(|(_, t)| Calibrator::new(s.threshold, t.first().map_or(0, Vec::len), n, settle))
        .collect();
    for run in &traces {
        for (c, t) in cals.iter_mut().zip(run) {
            c.add_run(t);
        }
    }
    Ok(cals.into_iter().map(Calibrator::finish).collect())
}

fn seeded(scenario: &Scenario, s: &EvaluationSettings) -> Scenario {
    let mut sc = scenario.clone();
    if let Some(seed) = s.seed {
        sc.seed = seed;
    }
    sc
}

/// Evaluate `gens` on `sc`: calibrate, then run the Monte Carlo; `on_run`
/// is called as each run finishes.
pub fn evaluate_scenario(
    scenario: &Scenario,
    gens: &[GeneratorSpec],
    s: &EvaluationSettings,
    on_run: &(dyn Fn() + Sync),
) -> Result<Vec<PairResult>, EvalError> {
    let sc = seeded(scenario, s);
    let sys = validate(&sc, gens, s)?;
    let cals = calibrate_with(&sc, gens, s, &sys.C)?;
    monte_carlo(&sc, gens, s, &sys.C, cals, on_run)
}

/// The Monte Carlo runs of [`evaluate_scenario`] with calibrations made
/// earlier (one per generator, e.g. another run's, with another t_β); the
/// thresholds come from the calibrations, `s.threshold` is not used.
pub fn evaluate_with_calibration(
    scenario: &Scenario,
    gens: &[GeneratorSpec],
    s: &EvaluationSettings,
    cals: Vec<Calibration>,
    on_run: &(dyn Fn() + Sync),
) -> Result<Vec<PairResult>, EvalError> {
    if cals.len() != gens.len() {
        return Err(EvalError::Settings(format!(
            "{} calibrations for {} generators",
            cals.len(),
            gens.len()
        )));
    }
    let sc = seeded(scenario, s);
    let sys = validate(&sc, gens, s)?;
    monte_carlo(&sc, gens, s, &sys.C, cals, on_run)
}

fn monte_carlo(
    sc: &Scenario,
    gens: &[GeneratorSpec],
    s: &EvaluationSettings,
    C: &DMatrix<f64>,
    cals: Vec<Calibration>,
    on_run: &(dyn Fn() + Sync),
) -> Result<Vec<PairResult>, EvalError> {
    let dt = sc.plant.dt;
    let windows = fault_windows(sc);
    let settle = (s.settle / dt).round() as usize;
    let horizon = (s.horizon / dt).round() as usize;
    let one_run =
        |run: u64, keep: bool| -> Result<(Vec<Aggregate>, Vec<Option<ResidualTrace>>), EvalError> {
            let mut evals: Vec<Evaluator> = cals.iter().map(Evaluator::new).collect();
            let mut accs: Vec<RunAccumulator> = cals
                .iter()
                .map(|c| RunAccumulator::new(c.fixed.centre.len(), &windows, settle, horizon))
                .collect();
            let mut bands: Vec<(Vec<f64>, Vec<f64>)> = cals
                .iter()
                .map(|c| {
                    (
                        vec![0.0; c.fixed.centre.len()],
                        vec![0.0; c.fixed.centre.len()],
                    )
                })
                .collect();
            let mut traces: Vec<Option<ResidualTrace>> = gens
                .iter()
                .map(|_| {
                    keep.then(|| ResidualTrace {
                        t: vec![],
                        r: vec![],
                        lo: vec![],
                        hi: vec![],
                        alarm: vec![],
                    })
                })
                .collect();
            let restarts = run_generators(sc, run, gens, C, |k, t, active, disturbed, g, r| {
                let (lo, hi) = &mut bands[g];
                evals[g].step(k, r, lo, hi);
                let alarms = evals[g].alarms();
                accs[g].observe(k, active, disturbed, alarms);
                if let Some(tr) = traces[g].as_mut() {
                    tr.t.push(t);
                    tr.r.push(r.to_vec());
                    tr.lo.push(lo.clone());
                    tr.hi.push(hi.clone());
                    tr.alarm.push(alarms.to_vec());
                }
                Ok(())
            })?;
            on_run();
            Ok((
                accs.into_iter()
                    .zip(restarts)
                    .map(|(a, r)| Aggregate {
                        restarts: r,
                        ..a.finish()
                    })
                    .collect(),
                traces,
            ))
        };
    let (first, traces) = one_run(0, s.keep_trace)?;
    let rest = (1..s.runs as u64)
        .into_par_iter()
        .map(|run| one_run(run, false).map(|(a, _)| a))
        .try_reduce(Vec::new, |a, b| {
            Ok(if a.is_empty() {
                b
            } else {
                a.into_iter().zip(b).map(|(x, y)| x.merge(y)).collect()
            })
        })?;
    let totals: Vec<Aggregate> = if rest.is_empty() {
        first
    } else {
        first
            .into_iter()
            .zip(rest)
            .map(|(x, y)| x.merge(y))
            .collect()
    };
    let name = scenario_name(sc);
    Ok(gens
        .iter()
        .zip(totals)
        .zip(cals)
        .zip(traces)
        .map(|(((g, agg), cal), trace)| PairResult {
            generator: g.name().to_string(),
            scenario: name.clone(),
            summary: agg.summary(dt),
            aggregate: agg,
            calibration: cal,
            trace,
        })
        .collect())
}
