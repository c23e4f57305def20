//! The results of an evaluation as data: what `evaluate --format yaml`
//! writes and the Python package returns as dicts.

use super::{DetectorResult, EvaluationSettings, HeldOut, RocPoint};
use crate::detection::budget::TailCheck;
use crate::metrics::{ChangeSummary, FaultSummary, Summary, WholeRun};
use crate::scenario::{ChangeSpec, FamilySpec};

/// The settings and one row per (detector, budget, scenario), serialisable.
#[derive(serde::Serialize)]
pub struct EvaluationOutput<'a> {
    settings: &'a EvaluationSettings,
    results: Vec<ResultRow<'a>>,
}

#[derive(serde::Serialize)]
struct ResultRow<'a> {
    detector: &'a str,
    generators: &'a [String],
    kinds: &'a [String],
    test: &'a str,
    false_alarm_budget_per_hour: Option<f64>,
    t_beta: Option<f64>,
    scenario: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    scenario_family: Option<&'a FamilySpec>,
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    scenario_changes: &'a [ChangeSpec],
    held_out: Option<HeldOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    budget_held: Option<bool>,
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    tail_checks: &'a [Option<TailCheck>],
    thresholds: &'a [f64],
    zero_by_design: &'a [bool],
    lag1_autocorrelation_before: &'a [f64],
    lag1_autocorrelation_after: &'a [f64],
    calibration_hours: f64,
    calibration_extrapolated: bool,
    calibration_source: &'a str,
    runs: u64,
    false_alarms_per_hour: f64,
    false_alarm_run_fraction: f64,
    disturbance_alarms_per_min: f64,
    fault_free_time_s: f64,
    disturbance_time_s: f64,
    generator_restarts: u64,
    whole_run: &'a WholeRun,
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    changes: &'a [ChangeSummary],
    faults: &'a [FaultSummary],
    signature: &'a [Vec<f64>],
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    roc: &'a [RocPoint],
}

impl<'a> EvaluationOutput<'a> {
    /// Rows of the results.
    pub fn new(settings: &'a EvaluationSettings, results: &'a [DetectorResult]) -> Self {
        Self {
            settings,
            results: results
                .iter()
                .map(|p| {
                    let s: &Summary = &p.summary;
                    ResultRow {
                        detector: &p.detector,
                        generators: &p.generators,
                        kinds: &p.kinds,
                        test: &p.test,
                        false_alarm_budget_per_hour: p.rate,
                        t_beta: p.t_beta,
                        scenario: &p.scenario,
                        scenario_family: p.family.as_ref(),
                        scenario_changes: &p.changes,
                        held_out: p.held_out,
                        budget_held: p.budget_held,
                        tail_checks: &p.tail_checks,
                        thresholds: &p.thresholds,
                        zero_by_design: &p.zero_by_design,
                        lag1_autocorrelation_before: &p.lag1_before,
                        lag1_autocorrelation_after: &p.lag1_after,
                        calibration_hours: p.calibration_hours,
                        calibration_extrapolated: p.extrapolated,
                        calibration_source: &p.calibration_source,
                        runs: s.runs,
                        false_alarms_per_hour: s.false_alarms_per_hour,
                        false_alarm_run_fraction: s.false_alarm_run_fraction,
                        disturbance_alarms_per_min: s.disturbance_alarms_per_min,
                        fault_free_time_s: s.fault_free_time_s,
                        disturbance_time_s: s.disturbance_time_s,
                        generator_restarts: s.generator_restarts,
                        whole_run: &s.whole_run,
                        changes: &s.changes,
                        faults: &s.faults,
                        signature: &s.signature,
                        roc: &p.roc,
                    }
                })
                .collect(),
        }
    }
}

/// Where per-run CSV files of an evaluation go (each `None` writes none).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunFiles {
    /// Run 0's residuals, statistics and alarms per (detector, scenario).
    pub traces: Option<std::path::PathBuf>,
    /// Every run's alarm episodes per (detector, scenario).
    pub alarms: Option<std::path::PathBuf>,
    /// With `alarms`: each residual's raw alarm intervals instead.
    pub raw_alarms: bool,
}

impl RunFiles {
    /// Stage the files of one scenario's `results` (sampled every `dt`
    /// seconds) in `out`, named `DETECTOR[@BUDGET]__SCENARIO.csv`.
    pub fn stage(
        &self,
        out: &mut crate::files::OutputSet,
        dt: f64,
        results: &[DetectorResult],
    ) -> Result<(), crate::files::FileError> {
        for r in results {
            let budget = r.rate.map(|v| format!("@{v}")).unwrap_or_default();
            let stem = format!("{}{budget}__{}", r.detector.replace('/', "-"), r.scenario);
            if let (Some(dir), Some(tr)) = (&self.traces, &r.trace) {
                out.add(&dir.join(format!("{stem}.csv")), |w| tr.write_csv_to(w))?;
            }
            if let Some(dir) = &self.alarms {
                out.add(&dir.join(format!("{stem}.csv")), |w| {
                    match self.raw_alarms {
                        true => super::write_intervals_csv(w, &r.intervals, dt, 0.0, true),
                        false => super::write_episodes_csv(w, &r.episodes, dt, 0.0, true),
                    }
                })?;
            }
        }
        Ok(())
    }
}
