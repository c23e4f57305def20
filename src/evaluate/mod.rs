//! Evaluation: detectors calibrated on fault-free runs, measured on held-out
//! fault-free runs and on Monte Carlo runs of scenarios with faults.
//!
//! A **detector** is residual generators (UIOs, the EKF) and a test
//! ([`crate::detection`]) with thresholds. For a scenario, [`calibrate`]
//! runs its fault-free version (faults removed, disturbances kept), on
//! disjoint blocks of noise streams:
//! 1. **statistics** (`stats_runs` runs, streams 2³² + i): per residual the
//!    mean, spread and autocovariances (standardisation, prewhitening) and
//!    the paper's bands;
//! 2. **thresholds** (streams 2·2³² + i, at least 10/R hours for the
//!    smallest budget R): each test's statistic without alarms, one
//!    maximum per run and residual, a Gumbel fit, thresholds for every
//!    budget ([`crate::detection::budget`]);
//! 3. **signatures** (streams 4·2³² + i): each sensor's step fault injected
//!    into a few runs, the residuals' response compared with the same run
//!    without it;
//! 4. **held-out** (streams 3·2³² + i, as long as the thresholds' runs):
//!    the false-alarm rate of every detector, measured, with its 95 %
//!    Poisson upper bound.
//!
//! [`evaluate`] then runs the scenario itself (run i on stream i): each
//! sample's alarms and diagnoses go to a [`crate::metrics::RunAccumulator`]; runs are
//! spread over threads by rayon and merged in run order, so the result is
//! the same whatever the thread count, and memory does not grow with the
//! number of runs.

#![allow(non_snake_case)]

mod bound_fit;
mod calibrate;
mod comparison;
mod drive;
mod follow;
mod monte_carlo;
mod on_log;
mod output;
mod plan;

pub use calibrate::{calibrate, calibrate_on_logs, calibration_runs};
pub use comparison::{Comparison, ComparisonError, OnResults, Unit};
pub use drive::{Calibrated, HeldOut};
pub use follow::Follower;
pub use monte_carlo::{
    AlarmInterval, DetectorResult, RocPoint, RunEpisode, Trace, evaluate, write_episode_row,
    write_episodes_csv, write_intervals_csv,
};
#[cfg(feature = "bags")]
pub use on_log::{BagDetection, detect_bag};
pub use on_log::{LogDetection, LogRun, NonFinite, detect_csv, run_log};
pub use output::{EvaluationOutput, RunFiles};
pub use plan::{
    Calibration, EkfOverrides, EkfSetting, GeneratorChoice, GeneratorError, check_savable,
    detector_name, observer_name, plans_for,
};

use crate::conditions::{eigenvalues, spectral_radius};
use crate::detection::{IsolationSettings, TestKind, TestSettings};
use crate::limits::{
    MAX_ADAPTIVE_SAMPLES, MAX_CALIBRATION_RUNS, MAX_EVALUATION_STEPS, MAX_RUNS, MAX_TRACE_SAMPLES,
};
use crate::metrics::FaultWindow;
use crate::model::ModelError;
use crate::observer::GeneratorConfig;
use crate::scenario::Scenario;
use crate::scenario::SimError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// First noise stream of each kind of run.
pub const CALIBRATION_STREAM: u64 = 1 << 32;
/// Threshold runs.
pub const THRESHOLD_STREAM: u64 = 2 << 32;
/// Held-out runs.
pub const HELD_OUT_STREAM: u64 = 3 << 32;
/// Signature runs.
pub const SIGNATURE_STREAM: u64 = 4 << 32;

/// Settings of a calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationSettings {
    /// False-alarm budgets (alarms per hour of fault-free time): one set of
    /// thresholds each.
    pub false_alarm_rates: Vec<f64>,
    /// The paper's bands with this t_β instead of a budget.
    pub t_beta: Option<f64>,
    /// Runs for the statistics and bands.
    pub stats_runs: usize,
    /// Fault-free time for the thresholds (h); default 10 / the smallest budget.
    pub hours: Option<f64>,
    /// At least this many threshold runs.
    pub min_runs: usize,
    /// Held-out fault-free time (h); default that of the thresholds.
    pub held_out_hours: Option<f64>,
    /// Thresholds aim at `safety` × the budget, so that the fit's own error
    /// keeps the true rate within the budget.
    pub safety: f64,
    /// Runs per sensor of the signature injection.
    pub signature_runs: usize,
    /// Size of the injected fault, in standard deviations of the sensor's noise.
    pub signature_size: f64,
    /// Further false-alarm rates (per hour) whose thresholds are tracked on
    /// held-out and evaluation runs for detection only (ROC curves).
    pub roc_rates: Vec<f64>,
    /// On recorded logs: the length (s) of the blocks whose maxima are
    /// fitted (a simulated run is one block).
    pub block_seconds: f64,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        Self {
            false_alarm_rates: vec![1.0],
            t_beta: None,
            stats_runs: 20,
            hours: None,
            min_runs: 20,
            held_out_hours: None,
            safety: 0.5,
            signature_runs: 4,
            signature_size: 3.0,
            roc_rates: vec![],
            block_seconds: 60.0,
        }
    }
}

impl CalibrationSettings {
    /// Check the settings; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if self.false_alarm_rates.is_empty() && self.t_beta.is_none() {
            return Err("give at least one false-alarm rate (or t_beta)".into());
        }
        for r in self.false_alarm_rates.iter().chain(&self.roc_rates) {
            if !(r.is_finite() && *r > 0.0 && *r <= 3.6e6) {
                return Err(format!(
                    "a false-alarm rate must be in (0, 3600000] per hour, got {r}"
                ));
            }
        }
        if let Some(t) = self.t_beta
            && !(t.is_finite() && t > 0.0)
        {
            return Err(format!("t_beta must be positive, got {t}"));
        }
        if self.stats_runs == 0 || self.stats_runs > MAX_CALIBRATION_RUNS {
            return Err(format!(
                "stats_runs must be between 1 and {MAX_CALIBRATION_RUNS}, got {}",
                self.stats_runs
            ));
        }
        for (name, h) in [
            ("hours", self.hours),
            ("held_out_hours", self.held_out_hours),
        ] {
            if let Some(h) = h
                && !(h.is_finite() && h > 0.0)
            {
                return Err(format!("{name} must be positive, got {h}"));
            }
        }
        if self.min_runs == 0 || self.min_runs > MAX_CALIBRATION_RUNS {
            return Err(format!(
                "min_runs must be between 1 and {MAX_CALIBRATION_RUNS}, got {}",
                self.min_runs
            ));
        }
        if !(self.block_seconds.is_finite() && self.block_seconds > 0.0) {
            return Err(format!(
                "block_seconds must be positive, got {}",
                self.block_seconds
            ));
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return Err(format!("safety must be in (0, 1], got {}", self.safety));
        }
        if self.signature_runs == 0 || self.signature_runs > 1000 {
            return Err(format!(
                "signature_runs must be between 1 and 1000, got {}",
                self.signature_runs
            ));
        }
        if !(self.signature_size.is_finite() && self.signature_size > 0.0) {
            return Err(format!(
                "signature_size must be positive, got {}",
                self.signature_size
            ));
        }
        Ok(())
    }

    /// The smallest budget (per hour), if any.
    pub fn smallest_rate(&self) -> Option<f64> {
        self.false_alarm_rates.iter().copied().reduce(f64::min)
    }

    /// Threshold-calibration hours: the setting, else [`budget_hours`](Self::budget_hours).
    pub fn threshold_hours(&self) -> f64 {
        self.hours.unwrap_or_else(|| self.budget_hours())
    }

    /// The hours the smallest budget needs (10 / budget); with fewer, the
    /// thresholds extrapolate the fitted tail.
    pub fn budget_hours(&self) -> f64 {
        10.0 / self.smallest_rate().unwrap_or(10.0)
    }
}

/// Evaluation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvaluationSettings {
    /// Monte Carlo runs per scenario.
    pub runs: usize,
    /// Override of the scenarios' seeds.
    pub seed: Option<u64>,
    /// Detection horizon after a fault's onset (s).
    pub horizon: f64,
    /// Samples before this time (s) raise no alarm (observer start-up).
    pub settle: f64,
    /// Keep run 0's residuals, statistics and alarms.
    pub keep_trace: bool,
    /// Keep every run's alarm intervals.
    pub keep_intervals: bool,
    /// Track the detectors' ROC threshold levels (detection at each).
    pub track_roc: bool,
    /// Calibration.
    pub calibration: CalibrationSettings,
}

impl Default for EvaluationSettings {
    fn default() -> Self {
        Self {
            runs: 100,
            seed: None,
            horizon: 5.0,
            settle: 2.0,
            keep_trace: false,
            keep_intervals: false,
            track_roc: true,
            calibration: CalibrationSettings::default(),
        }
    }
}

/// A detector to calibrate: which generators, which test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorPlan {
    /// Name in the results (e.g. `hybrid/glr`).
    pub name: String,
    /// Indices into the generator list; their residuals are concatenated.
    pub generators: Vec<usize>,
    /// The test.
    pub test: TestSettings,
    /// Isolation.
    pub isolation: IsolationSettings,
    /// The budgets (per hour) this detector gets thresholds for, if not
    /// every budget of the calibration settings (a detector meant for one
    /// budget need not be run at the others).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rates: Option<Vec<f64>>,
}

/// Evaluation failures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// Bad settings (the message names the setting).
    #[error("evaluation settings: {0}")]
    Settings(String),
    /// A generator or detector does not fit the scenario.
    #[error("`{name}` does not fit scenario `{scenario}`: {message}")]
    Mismatch {
        /// Generator or detector.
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
        crate::fields::show_time(*.time)
    )]
    NonFinite {
        /// Generator.
        name: String,
        /// Scenario.
        scenario: String,
        /// Time.
        time: f64,
    },
    /// A calibration could not be made.
    #[error("calibration of `{name}`: {message}")]
    Calibration {
        /// Detector.
        name: String,
        /// What failed.
        message: String,
    },
    /// A calibrated detector broke its budget on held-out runs: it was not
    /// kept.
    #[error(
        "`{name}` breaks its budget of {budget} false alarms per hour on held-out runs: {alarms} alarms in {hours:.2} h ({:.2} per hour), significantly more (at 5 %) than the budget allows; it was not written. Calibrate on more hours, or on the family of robots and conditions it must cover",
        *.alarms as f64 / .hours
    )]
    BudgetBroken {
        /// Detector.
        name: String,
        /// Its budget (per hour).
        budget: f64,
        /// Held-out alarms.
        alarms: u64,
        /// Held-out hours.
        hours: f64,
        /// The calibration's notes (how its thresholds were set).
        notes: Vec<String>,
    },
    /// The model stage failed.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Which run of a scenario: its kind and index. Each kind has its own
/// block of noise streams, so that calibration, held-out and evaluation
/// runs never share noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunId {
    /// Monte Carlo run i: noise stream i.
    Evaluation(u64),
    /// Statistics run i.
    Calibration(u64),
    /// Threshold run i.
    Threshold(u64),
    /// Held-out run i.
    HeldOut(u64),
    /// Signature run i.
    Signature(u64),
}

impl RunId {
    /// The noise stream of this run.
    pub fn stream(self) -> u64 {
        match self {
            RunId::Evaluation(i) => i,
            RunId::Calibration(i) => CALIBRATION_STREAM + i,
            RunId::Threshold(i) => THRESHOLD_STREAM + i,
            RunId::HeldOut(i) => HELD_OUT_STREAM + i,
            RunId::Signature(i) => SIGNATURE_STREAM + i,
        }
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunId::Evaluation(i) => write!(f, "run {i}"),
            RunId::Calibration(i) => write!(f, "calibration run {i}"),
            RunId::Threshold(i) => write!(f, "threshold run {i}"),
            RunId::HeldOut(i) => write!(f, "held-out run {i}"),
            RunId::Signature(i) => write!(f, "signature run {i}"),
        }
    }
}

/// The scenario's name: its file stem.
pub fn scenario_name(sc: &Scenario) -> String {
    sc.path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into())
}

/// The fault windows of a scenario, in samples.
pub fn fault_windows(sc: &Scenario) -> Vec<FaultWindow> {
    let n = sc.n_samples();
    let dt = sc.plant.dt;
    let to_k = |t: f64| ((t / dt) - 1e-9).ceil().max(0.0) as usize;
    sc.faults
        .iter()
        .map(|f| FaultWindow {
            sensor: f.sensor,
            onset: to_k(f.start).min(n),
            end: if f.end.is_finite() {
                to_k(f.end).min(n)
            } else {
                n
            },
            magnitude: f.magnitude,
        })
        .collect()
}

/// The fault-free version of a scenario: faults removed, disturbances kept.
pub fn fault_free(sc: &Scenario) -> Scenario {
    let mut clean = sc.clone();
    clean.faults.clear();
    clean
}

/// The scenario with the settings' seed.
pub fn seeded(scenario: &Scenario, s: &EvaluationSettings) -> Scenario {
    let mut sc = scenario.clone();
    if let Some(seed) = s.seed {
        sc.seed = seed;
    }
    sc
}

/// Settle time in samples.
pub fn settle_samples(s: &EvaluationSettings, dt: f64) -> usize {
    (s.settle / dt).round() as usize
}

/// Number of threshold runs for a scenario: enough fault-free time after
/// the settling time for the smallest budget.
pub fn threshold_runs(sc: &Scenario, s: &EvaluationSettings) -> usize {
    let per_run = (sc.duration - s.settle).max(sc.plant.dt);
    let hours = s.calibration.threshold_hours();
    ((hours * 3600.0 / per_run).ceil() as usize).max(s.calibration.min_runs)
}

/// Number of held-out runs: as long as the thresholds' runs unless set.
pub fn held_out_runs(sc: &Scenario, s: &EvaluationSettings) -> usize {
    match s.calibration.held_out_hours {
        Some(h) => {
            let per_run = (sc.duration - s.settle).max(sc.plant.dt);
            ((h * 3600.0 / per_run).ceil() as usize).max(1)
        }
        None => threshold_runs(sc, s),
    }
}

/// A calibrated detector samples at the period `dt` of the scenario `scenario`.
pub(crate) fn check_dt(c: &Calibrated, dt: f64, scenario: &str) -> Result<(), EvalError> {
    if (c.dt - dt).abs() > 1e-12 * dt {
        return Err(EvalError::Mismatch {
            name: c.name.clone(),
            scenario: scenario.to_string(),
            message: format!(
                "the detector samples at dt = {} s, the scenario at {} s",
                c.dt, dt
            ),
        });
    }
    Ok(())
}

/// Check the settings, the generators and the plans against a scenario
/// before any run: shapes, a stable F, test settings, and the work they
/// imply.
pub fn check_inputs(
    sc: &Scenario,
    gens: &[GeneratorConfig],
    plans: &[DetectorPlan],
    s: &EvaluationSettings,
) -> Result<(), EvalError> {
    let bad = |m: String| Err(EvalError::Settings(m));
    if s.runs == 0 || s.runs > MAX_RUNS {
        return bad(format!(
            "runs must be between 1 and {MAX_RUNS}, got {}",
            s.runs
        ));
    }
    if !(s.horizon.is_finite() && s.horizon > 0.0 && s.horizon <= sc.duration) {
        return bad(format!(
            "horizon must be in (0, duration = {} s], got {}",
            crate::fields::num(sc.duration),
            crate::fields::num(s.horizon)
        ));
    }
    if !(s.settle.is_finite() && s.settle >= 0.0 && s.settle < sc.duration) {
        return bad(format!(
            "settle must be in [0, duration = {} s), got {}",
            sc.duration, s.settle
        ));
    }
    s.calibration.validate().map_err(EvalError::Settings)?;
    let n = sc.n_samples();
    for p in plans {
        check_plan(p, gens, s, n)?;
    }
    check_work(sc, gens, s)?;
    for g in gens {
        check_observer(sc, g)?;
    }
    Ok(())
}

/// One plan against its generators and the settings.
fn check_plan(
    p: &DetectorPlan,
    gens: &[GeneratorConfig],
    s: &EvaluationSettings,
    n: usize,
) -> Result<(), EvalError> {
    let bad = |m: String| Err(EvalError::Settings(m));
    p.test
        .validate(n)
        .map_err(|m| EvalError::Settings(format!("{}: {m}", p.name)))?;
    p.isolation
        .validate()
        .map_err(|m| EvalError::Settings(format!("{}: {m}", p.name)))?;
    if p.generators.is_empty() || p.generators.iter().any(|&g| g >= gens.len()) {
        return bad(format!("{}: its generators are not in the list", p.name));
    }
    if let Some(rates) = &p.rates
        && (rates.is_empty()
            || rates.iter().any(|r| {
                !(r.is_finite() && *r > 0.0 && s.calibration.false_alarm_rates.contains(r))
            }))
    {
        return bad(format!(
            "{}: its budgets {rates:?} must be some of the calibration's {:?}",
            p.name, s.calibration.false_alarm_rates
        ));
    }
    let channels = p.generators.iter().map(|&g| gens[g].n_residuals()).sum();
    p.test
        .validate_channels(channels)
        .map_err(|m| EvalError::Settings(format!("{}: {m}", p.name)))?;
    let own = p.generators.iter().map(|&g| &gens[g]);
    p.isolation
        .check_model_change(&crate::detection::detector::model_channels(own))
        .map_err(|m| EvalError::Settings(format!("{}: {m}", p.name)))?;
    if p.test.kind == TestKind::Adaptive && n as u64 > MAX_ADAPTIVE_SAMPLES {
        return bad(format!(
            "the adaptive band stores one band per sample; runs of {n} samples exceed its limit of {MAX_ADAPTIVE_SAMPLES}: use the fixed or online band"
        ));
    }
    Ok(())
}

/// The runs, integration steps and trace the settings ask for, within the
/// limits.
fn check_work(
    sc: &Scenario,
    gens: &[GeneratorConfig],
    s: &EvaluationSettings,
) -> Result<(), EvalError> {
    let bad = |m: String| Err(EvalError::Settings(m));
    let n = sc.n_samples();
    let thr = threshold_runs(sc, s);
    let held = held_out_runs(sc, s);
    for (name, r) in [("threshold runs", thr), ("held-out runs", held)] {
        if r > MAX_CALIBRATION_RUNS {
            return bad(format!(
                "{r} {name} are needed for the budget ({} h); at most {MAX_CALIBRATION_RUNS} are allowed: raise the false-alarm rate or set the calibration hours",
                s.calibration.threshold_hours()
            ));
        }
    }
    let sensors = gens.first().map_or(0, GeneratorConfig::n_outputs);
    let runs = (s.runs + s.calibration.stats_runs + thr + held) as u64
        + (s.calibration.signature_runs * (sensors + 1)) as u64;
    let n64 = n as u64;
    let truth_steps = if sc.linear.is_some() {
        1
    } else {
        sc.substeps as u64
    };
    let per_sample: u64 = truth_steps + gens.iter().map(GeneratorConfig::substeps).sum::<u64>();
    let work = runs * n64 * per_sample;
    if work > MAX_EVALUATION_STEPS {
        return bad(format!(
            "{runs} runs (evaluation, calibration, held-out, signatures) of {n} samples with {per_sample} integration steps each is {work:e} steps; at most {MAX_EVALUATION_STEPS:e} are allowed"
        ));
    }
    if s.keep_trace && n64 > MAX_TRACE_SAMPLES {
        return bad(format!(
            "run 0's residual trace is kept in memory; runs of {n} samples exceed its limit of {MAX_TRACE_SAMPLES}"
        ));
    }
    Ok(())
}

/// An observer's shapes against the plant, and its F stable.
fn check_observer(sc: &Scenario, g: &GeneratorConfig) -> Result<(), EvalError> {
    if let GeneratorConfig::Uio {
        name, params, C, ..
    } = g
    {
        let check = || -> Result<(), String> {
            let (l, nx) = C.shape();
            let q = params.F.nrows();
            let shapes = [
                ("F", params.F.shape(), (q, q)),
                ("G", params.G.shape(), (q, l)),
                ("T", params.T.shape(), (q, nx)),
                ("L1", params.L1.shape(), (params.L1.nrows(), q)),
                ("L2", params.L2.shape(), (params.L1.nrows(), l)),
                ("J", params.J.shape(), (q, sc.plant.n_inputs())),
            ];
            for (m, got, want) in shapes {
                if got != want {
                    return Err(format!(
                        "{m} has shape {}x{} but the plant needs {}x{}",
                        got.0, got.1, want.0, want.1
                    ));
                }
            }
            Ok(())
        };
        check().map_err(|message| EvalError::Mismatch {
            name: name.clone(),
            scenario: scenario_name(sc),
            message,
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
    Ok(())
}

/// Runs per thread in a batch of [`in_run_order`].
const RUNS_PER_THREAD: usize = 16;

/// Run `f` on the runs `0..runs` in parallel, handing the results to `fold`
/// in run order. Runs are taken in batches of [`RUNS_PER_THREAD`] times
/// the thread count, so at most that many results are held at once; the
/// fold order, and therefore the result, does not depend on the thread
/// count or the batch size.
///
/// Every batch ends in a wait for its slowest run, and the fold runs
/// while the workers wait: with two runs per thread a worker sat idle for
/// up to half a batch whenever one run was slower or a virtual CPU was
/// preempted (a report of unchanged CPU time once took 128 s instead of
/// 107 s on a 2-core VM).
pub(crate) fn in_run_order<T: Send>(
    runs: u64,
    f: impl Fn(u64) -> Result<T, EvalError> + Sync,
    mut fold: impl FnMut(T),
) -> Result<(), EvalError> {
    let batch = (RUNS_PER_THREAD * rayon::current_num_threads()).max(1) as u64;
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
