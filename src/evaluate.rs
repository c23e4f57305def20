//! Evaluation orchestration: residual generators on simulated scenarios,
//! thresholds calibrated on fault-free runs, metrics over Monte Carlo runs.
//!
//! For each scenario:
//! 1. **Calibration**: `calibration_runs` runs of the scenario with its
//!    faults and disturbances removed, on noise streams 2³² + i (disjoint
//!    from the evaluation streams 0 … runs − 1), give each generator its
//!    threshold [`Calibration`]. Each run is streamed through a
//!    [`crate::threshold::RunCalibrator`] (no trace is stored) and the runs
//!    are added in run order.
//! 2. **Monte Carlo**: run i (stream i of the scenario's seed) is simulated
//!    once and fed to every generator; each sample's alarms go to a
//!    [`RunAccumulator`]; runs are spread over threads by rayon and merged
//!    as integer counts, so the result is the same whatever the thread
//!    count, and memory does not grow with the number of runs (only run 0's
//!    residual trace is kept, and only when asked).

#![allow(non_snake_case)]

use crate::conditions::{System, UioParams, eigenvalues, spectral_radius};
use crate::design::system_of;
use crate::error::{ModelError, SimError};
use crate::limits::{
    MAX_ADAPTIVE_SAMPLES, MAX_CALIBRATION_RUNS, MAX_EVALUATION_STEPS, MAX_RUNS, MAX_TRACE_SAMPLES,
};
use crate::metrics::{Aggregate, FaultWindow, RunAccumulator, Summary};
use crate::observer::{Ekf, EkfSettings, Measurement, ResidualGenerator, Uio};
use crate::scenario::{Scenario, samples};
use crate::threshold::{Calibration, Calibrator, Evaluator, ThresholdKind, ThresholdSettings};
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

    /// What kind of generator it is, in one line (tables say which residual
    /// the EKF reports).
    pub fn kind(&self) -> String {
        match self {
            GeneratorSpec::Uio { .. } => "UIO".into(),
            GeneratorSpec::Ekf { settings, .. } => {
                format!("EKF with the {} residual", settings.residual)
            }
        }
    }

    /// Number of residuals it produces.
    pub fn n_residuals(&self) -> usize {
        match self {
            GeneratorSpec::Uio { params, .. } => params.L1.nrows(),
            GeneratorSpec::Ekf { .. } => crate::spec::N_OUTPUTS,
        }
    }

    /// Integration substeps it spends per sample (for the work bound).
    fn substeps(&self) -> u64 {
        match self {
            GeneratorSpec::Uio { .. } => 0,
            GeneratorSpec::Ekf { settings, .. } => settings.substeps as u64,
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
    /// An observer is unstable: its residual would diverge.
    #[error(
        "generator `{name}`: F has spectral radius {rho} >= 1, so the observer is unstable and its residual would diverge"
    )]
    Unstable {
        /// Generator.
        name: String,
        /// ρ(F).
        rho: f64,
    },
    /// Simulation failed.
    #[error("scenario `{scenario}` {run}: {source}")]
    Simulation {
        /// Scenario.
        scenario: String,
        /// Which run.
        run: RunId,
        /// Cause.
        source: SimError,
    },
    /// A residual was not finite.
    #[error(
        "generator `{name}` produced a non-finite residual at t = {} s (scenario `{scenario}`)",
        crate::error::show_time(*.time)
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

/// Which run of a scenario: its kind and index. Each kind has its own
/// block of noise streams, so calibration and evaluation runs never share
/// noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunId {
    /// Monte Carlo run i: noise stream i.
    Evaluation(u64),
    /// Calibration run i: noise stream [`CALIBRATION_STREAM`] + i.
    Calibration(u64),
}

impl RunId {
    /// The noise stream of this run.
    pub fn stream(self) -> u64 {
        match self {
            RunId::Evaluation(i) => i,
            RunId::Calibration(i) => CALIBRATION_STREAM + i,
        }
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunId::Evaluation(i) => write!(f, "run {i}"),
            RunId::Calibration(i) => write!(f, "calibration run {i}"),
        }
    }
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
        crate::files::write_atomic(path, |w| self.write_csv_to(w))
    }

    /// Write the CSV text to any writer.
    pub fn write_csv_to(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        let c = self.r.first().map_or(0, Vec::len);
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
    }
}

/// The result for one (generator, scenario) pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// Generator name.
    pub generator: String,
    /// Generator kind ([`GeneratorSpec::kind`]).
    pub kind: String,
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
    run: RunId,
    gens: &[GeneratorSpec],
    C: &DMatrix<f64>,
    mut per_sample: impl FnMut(usize, f64, &[bool], bool, usize, &[f64]) -> Result<(), EvalError>,
) -> Result<Vec<u64>, EvalError> {
    let name = scenario_name(sc);
    let mut built: Vec<_> = gens.iter().map(|g| g.build(sc, C)).collect();
    let mut r: Vec<Vec<f64>> = built.iter().map(|g| vec![0.0; g.n_residuals()]).collect();
    let mut active = vec![false; sc.faults.len()];
    for (k, s) in samples(sc, run.stream()).enumerate() {
        let s = s.map_err(|source| EvalError::Simulation {
            scenario: name.clone(),
            run,
            source,
        })?;
        for (a, f) in active.iter_mut().zip(&sc.faults) {
            *a = f.active(s.t);
        }
        let disturbed = sc.disturbances.iter().any(|d| d.active(s.t));
        let m = Measurement {
            y: s.y.as_slice(),
            u: s.u.as_slice(),
            truth: Some(s.x.as_slice()),
        };
        for (g, (generator, rg)) in built.iter_mut().zip(r.iter_mut()).enumerate() {
            generator.step(&m, rg);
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

/// Check the settings and that every generator fits the scenario's system
/// (shapes, a stable F), which is returned: everything that can be checked
/// before a run starts.
pub fn check_inputs(
    sc: &Scenario,
    gens: &[GeneratorSpec],
    s: &EvaluationSettings,
) -> Result<System, EvalError> {
    let bad = |m: String| Err(EvalError::Settings(m));
    if s.runs == 0 || s.runs > MAX_RUNS {
        return bad(format!(
            "runs must be between 1 and {MAX_RUNS}, got {}",
            s.runs
        ));
    }
    if s.calibration_runs == 0 || s.calibration_runs > MAX_CALIBRATION_RUNS {
        return bad(format!(
            "calibration_runs must be between 1 and {MAX_CALIBRATION_RUNS}, got {}",
            s.calibration_runs
        ));
    }
    let n = sc.n_samples() as u64;
    let truth_steps = if sc.linear.is_some() {
        1
    } else {
        sc.substeps as u64
    };
    let per_sample: u64 = truth_steps + gens.iter().map(GeneratorSpec::substeps).sum::<u64>();
    let work = (s.runs + s.calibration_runs) as u64 * n * per_sample;
    if work > MAX_EVALUATION_STEPS {
        return bad(format!(
            "{} runs + {} calibration runs of {n} samples with {per_sample} integration steps each is {work:e} steps; at most {MAX_EVALUATION_STEPS:e} are allowed",
            s.runs, s.calibration_runs
        ));
    }
    if s.keep_trace && n > MAX_TRACE_SAMPLES {
        return bad(format!(
            "run 0's residual trace (--csv-dir) is kept in memory; runs of {n} samples exceed its limit of {MAX_TRACE_SAMPLES}"
        ));
    }
    if s.threshold.kind == ThresholdKind::Adaptive && n > MAX_ADAPTIVE_SAMPLES {
        return bad(format!(
            "the adaptive band stores one band per sample; runs of {n} samples exceed its limit of {MAX_ADAPTIVE_SAMPLES}: use --threshold fixed or online"
        ));
    }
    if !(s.horizon.is_finite() && s.horizon > 0.0 && s.horizon <= sc.duration) {
        return bad(format!(
            "horizon must be in (0, duration = {} s], got {}",
            crate::spec::num(sc.duration),
            crate::spec::num(s.horizon)
        ));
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
            let rho = eigenvalues(&params.F)
                .map(|e| spectral_radius(&e))
                .map_err(|e| EvalError::Mismatch {
                    name: name.clone(),
                    scenario: scenario_name(sc),
                    message: e.to_string(),
                })?;
            if rho.is_nan() || rho >= 1.0 {
                return Err(EvalError::Unstable {
                    name: name.clone(),
                    rho,
                });
            }
        }
    }
    Ok(sys)
}

/// Run `f` on the runs `0..runs` in parallel, handing the results to `fold`
/// in run order. Runs are taken in batches of twice the thread count, so at
/// most that many results are held at once; the fold order, and therefore
/// the result, does not depend on the thread count.
fn in_run_order<T: Send>(
    runs: u64,
    f: impl Fn(u64) -> Result<T, EvalError> + Sync,
    mut fold: impl FnMut(T),
) -> Result<(), EvalError> {
    let batch = (2 * rayon::current_num_threads()).max(1) as u64;
    let mut start = 0;
    while start < runs {
        let end = (start + batch).min(runs);
        let results: Vec<T> = (start..end)
            .into_par_iter()
            .map(&f)
            .collect::<Result<_, _>>()?;
        results.into_iter().for_each(&mut fold);
        start = end;
    }
    Ok(())
}

/// Calibrate every generator on fault-free runs of `sc`.
pub fn calibrate(
    sc: &Scenario,
    gens: &[GeneratorSpec],
    s: &EvaluationSettings,
) -> Result<Vec<Calibration>, EvalError> {
    let sys = check_inputs(sc, gens, s)?;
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
    let mut cals: Vec<Calibrator> = gens
        .iter()
        .map(|g| Calibrator::new(s.threshold, g.n_residuals(), n, settle))
        .collect();
    let template = cals.clone();
    in_run_order(
        s.calibration_runs as u64,
        |i| {
            let mut runs: Vec<_> = template.iter().map(Calibrator::run).collect();
            run_generators(
                &clean,
                RunId::Calibration(i),
                gens,
                C,
                |_, _, _, _, g, r| {
                    runs[g].push(r);
                    Ok(())
                },
            )?;
            Ok(runs.into_iter().map(|r| r.finish()).collect::<Vec<_>>())
        },
        |stats| {
            for (c, st) in cals.iter_mut().zip(stats) {
                c.add(st);
            }
        },
    )?;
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
    let sys = check_inputs(&sc, gens, s)?;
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
    let sys = check_inputs(&sc, gens, s)?;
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
            let restarts = run_generators(
                sc,
                RunId::Evaluation(run),
                gens,
                C,
                |k, t, active, disturbed, g, r| {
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
                },
            )?;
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
        .map(|(((g, agg), cal), trace)| {
            let mut summary = agg.summary(dt);
            for (i, f) in summary.faults.iter_mut().enumerate() {
                f.label = sc.fault_label(i);
            }
            PairResult {
                generator: g.name().to_string(),
                kind: g.kind(),
                scenario: name.clone(),
                summary,
                aggregate: agg,
                calibration: cal,
                trace,
            }
        })
        .collect())
}
