//! The whole study behind `uio-fdi report`: design with each method, check
//! and analyse, calibrate every generator × test at equal false-alarm
//! budgets, evaluate them on every shipped scenario, and measure ROC
//! curves. [`run`] produces a plain [`StudyResults`]; [`figures`] draws
//! from it and [`index`] writes the page, so that `report --format yaml`
//! can print the numbers without drawing anything.

pub mod figures;
pub mod index;
pub mod plants;
pub mod robust;

use crate::analysis::{self, Analysis};
use crate::conditions::System;
use crate::design::ObserverFile;
use crate::design::{self, CheckReport};
use crate::detection::{DetectorFile, IsolationSettings, TestKind, TestSettings};
use crate::error::{Error, Result};
use crate::evaluate::{
    self, Calibrated, CalibrationSettings, DetectorPlan, DetectorResult, EvaluationSettings,
    HeldOut, RocPoint, plans_for,
};
use crate::fields::FieldError;
use crate::files::FileError;
use crate::files::{self, OutputSet};
use crate::ga::History;
use crate::metrics::Summary;
use crate::observer::GeneratorConfig;
use crate::scenario::{Scenario, Trace, simulate};
use crate::settings::{HardConditions, Method};
use crate::spec::{DesignSpec, Spec};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Settings of the study.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudySettings {
    /// Folder with `manipulator-2dof.yaml`, `paper-published.observer.yaml` and `scenarios/`.
    pub designs: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Monte Carlo runs per scenario.
    pub runs: usize,
    /// Fewer runs, shorter calibration, fewer generations (tests, CI).
    pub quick: bool,
}

/// The false-alarm budgets the study compares at (per hour): 1 per hour
/// and 1 per minute.
pub const BUDGETS: [f64; 2] = [1.0, 60.0];

/// The budget of the groups other than the paper scenario's (per hour):
/// 1 per minute, which needs 10 minutes of calibration instead of 10 hours.
pub const OTHER_BUDGET: f64 = 60.0;

/// The ROC levels (per hour): 0.1 per hour to 100 per minute.
pub const ROC_RATES: [f64; 7] = [0.1, 1.0, 10.0, 60.0, 300.0, 1000.0, 6000.0];

impl Default for StudySettings {
    /// `designs/` → `reports/`, 100 runs.
    fn default() -> Self {
        Self::new(
            PathBuf::from("designs"),
            PathBuf::from("reports"),
            None,
            false,
        )
    }
}

impl StudySettings {
    /// From `designs` to `out`; `runs` defaults to 100, or 8 when `quick`.
    pub fn new(designs: PathBuf, out: PathBuf, runs: Option<usize>, quick: bool) -> Self {
        Self {
            designs,
            out,
            runs: runs.unwrap_or(if quick { 8 } else { 100 }),
            quick,
        }
    }

    /// The evaluation settings the study uses.
    pub fn evaluation(&self) -> EvaluationSettings {
        let calibration = if self.quick {
            CalibrationSettings {
                false_alarm_rates: BUDGETS.to_vec(),
                stats_runs: 4,
                hours: Some(0.25),
                min_runs: 4,
                held_out_hours: Some(0.25),
                signature_runs: 2,
                roc_rates: ROC_RATES.to_vec(),
                ..CalibrationSettings::default()
            }
        } else {
            CalibrationSettings {
                false_alarm_rates: BUDGETS.to_vec(),
                roc_rates: ROC_RATES.to_vec(),
                ..CalibrationSettings::default()
            }
        };
        EvaluationSettings {
            runs: self.runs,
            calibration,
            ..EvaluationSettings::default()
        }
    }

    /// The tests compared, with their default settings.
    pub fn tests(&self) -> Vec<TestSettings> {
        TestKind::ALL.iter().map(|&k| TestSettings::of(k)).collect()
    }

    /// The evaluation settings of every group but the paper scenario's
    /// (and of the other plants): [`OTHER_BUDGET`] only, no ROC levels,
    /// and the default calibration length for it unless `quick`.
    pub fn other_evaluation(&self) -> EvaluationSettings {
        let mut e = self.evaluation();
        e.calibration.roc_rates.clear();
        e.calibration.false_alarm_rates = vec![OTHER_BUDGET];
        if !self.quick {
            e.calibration.hours = None;
            e.calibration.held_out_hours = None;
        }
        e
    }

    /// The tests calibrated for scenarios other than the paper's group:
    /// the two sequential tests (the comparison with the paper's bands is
    /// the paper scenario's; this keeps the report within two minutes).
    pub fn other_tests(&self) -> Vec<TestSettings> {
        [TestKind::Cusum, TestKind::Glr]
            .iter()
            .map(|&k| TestSettings::of(k))
            .collect()
    }
}

/// A result row of `r` (shared by the study's own detectors and the
/// shipped ones).
fn result_row(r: &DetectorResult) -> ResultRow {
    ResultRow {
        detector: r.detector.clone(),
        generator: r.generators.join("+"),
        kind: r.kinds.join("+"),
        test: r.test.clone(),
        rate_per_hour: r.rate,
        scenario: r.scenario.clone(),
        held_out: r.held_out,
        summary: r.summary.clone(),
        roc: r.roc.clone(),
    }
}

/// A shipped detector file and what rebuilding it needs.
struct ShippedFile {
    path: PathBuf,
    /// The file as shipped.
    file: DetectorFile,
    /// Its generators, tests and isolation settings.
    from: Calibrated,
    /// Its budget (per hour).
    rate: f64,
    /// The scenario it is calibrated on.
    scenario: Scenario,
    /// Whether that scenario is a family's (`scenarios/robust/`).
    robust: bool,
}

/// Every `designs/detectors/*.detector.yaml`, with its scenario.
fn load_shipped(s: &StudySettings) -> Result<Vec<ShippedFile>> {
    let dir = s.designs.join("detectors");
    if !dir.is_dir() {
        return Ok(vec![]);
    }
    let paths = files_in(&dir, |p| {
        p.file_name()
            .is_some_and(|n| n.to_string_lossy().ends_with(".detector.yaml"))
    })?;
    let mut out = Vec::new();
    for path in paths {
        let file = DetectorFile::load(&path)?;
        let stem = path
            .file_name()
            .map(|n| {
                n.to_string_lossy()
                    .trim_end_matches(".detector.yaml")
                    .to_string()
            })
            .unwrap_or_default();
        // A nominal detector's scenario, or a family's (robust/).
        let scenarios = s.designs.join("scenarios");
        let nominal = scenarios.join(format!("{stem}.yaml"));
        let family = scenarios.join("robust").join(format!("{stem}.yaml"));
        let (sc_path, robust) = match (nominal.is_file(), family.is_file()) {
            (true, false) => (nominal, false),
            (false, true) => (family, true),
            (both, _) => {
                return Err(invalid(
                    &path,
                    "name",
                    format!(
                        "a shipped detector NAME.detector.yaml is calibrated on scenarios/NAME.yaml or scenarios/robust/NAME.yaml; {}",
                        if both {
                            "both exist".to_string()
                        } else {
                            format!(
                                "neither {} nor {} exists",
                                nominal.display(),
                                family.display()
                            )
                        }
                    ),
                ));
            }
        };
        let scenario = Scenario::load(&sc_path)?;
        let Some(rate) = file.provenance.false_alarm_rate_per_hour else {
            return Err(invalid(
                &path,
                "provenance.false_alarm_rate_per_hour",
                "the study rebuilds detectors set by a false-alarm budget, not by t_beta".into(),
            ));
        };
        let from = Calibrated::from_file(&file).map_err(|source| FileError::Invalid {
            path: path.clone(),
            source,
        })?;
        out.push(ShippedFile {
            path,
            file,
            from,
            rate,
            scenario,
            robust,
        });
    }
    Ok(out)
}

/// The plan that recalibrates `f` from generators `first..` of a list.
fn shipped_plan(f: &ShippedFile, first: usize) -> DetectorPlan {
    DetectorPlan {
        name: f.file.name.clone(),
        generators: (first..first + f.from.generators.len()).collect(),
        test: f.from.test.clone(),
        isolation: f.from.isolation,
        rates: Some(vec![f.rate]),
    }
}

/// The rebuilt detector `c` of shipped file `f` (its rule for `f`'s
/// budget) with its evaluation rows.
fn rebuilt(
    f: &ShippedFile,
    c: &Calibrated,
    rows: Vec<ResultRow>,
    quick: bool,
) -> Result<ShippedDetector> {
    let rule = c
        .rules
        .iter()
        .position(|r| r.rate == Some(f.rate))
        .unwrap_or(0);
    let file = c.file(rule).map_err(|e| FileError::invalid(&f.path, e))?;
    let same_as_shipped = if quick {
        None
    } else {
        Some(file.to_yaml(&f.path)? == files::read_to_string(&f.path)?)
    };
    Ok(ShippedDetector {
        name: f.file.name.clone(),
        path: f.path.clone(),
        scenario: evaluate::scenario_name(&f.scenario),
        test: c.test.label(),
        generators: c.generators.iter().map(|g| g.name().to_string()).collect(),
        file,
        same_as_shipped,
        results: rows,
    })
}

/// Rebuild and evaluate a shipped detector on its own (its scenario is
/// not the first of a study group, or its budget not the group's):
/// calibrated with the defaults of `uio-fdi calibrate` over the hours the
/// file records (a budget below 1 per hour may have been fitted on fewer
/// than 10 / budget hours, extrapolating the fitted tail).
fn rebuild_alone(
    s: &StudySettings,
    f: &ShippedFile,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<ShippedDetector> {
    // `calibrate`'s defaults, or the quick study's shorter calibration.
    let base = if s.quick {
        s.evaluation().calibration
    } else {
        CalibrationSettings {
            // The recorded hours are whole threshold runs; asking for a
            // hair less asks for the same number of runs.
            hours: Some(f.file.provenance.calibration_hours * (1.0 - 1e-9)),
            safety: f
                .file
                .provenance
                .safety
                .unwrap_or(CalibrationSettings::default().safety),
            ..CalibrationSettings::default()
        }
    };
    let e = EvaluationSettings {
        runs: s.runs,
        settle: f.file.settle as f64 * f.file.dt,
        calibration: CalibrationSettings {
            false_alarm_rates: vec![f.rate],
            roc_rates: vec![],
            ..base
        },
        ..EvaluationSettings::default()
    };
    let sc = &f.scenario;
    let total = e.calibration.stats_runs
        + evaluate::threshold_runs(sc, &e)
        + evaluate::held_out_runs(sc, &e)
        + e.calibration.signature_runs
        + e.runs;
    let cal = evaluate::calibrate(sc, &f.from.generators, &[shipped_plan(f, 0)], &e, progress)?;
    let done = std::sync::atomic::AtomicUsize::new(total - e.runs);
    let results = evaluate::evaluate(sc, &cal, &e, &|| {
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(d, total)
    })?;
    rebuilt(
        f,
        &cal[0],
        results.iter().map(result_row).collect(),
        s.quick,
    )
}

/// What [`run`] reports as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress<'a> {
    /// A stage starts: designs, analysis, calibration, evaluation, figures, index.
    Stage(&'a str),
    /// Within calibration and evaluation: runs finished of the stage's.
    Runs {
        /// Runs finished.
        done: usize,
        /// Runs in the stage.
        total: usize,
    },
}

/// The stages of a report, in order.
pub const STAGES: [&str; 8] = [
    "designs",
    "analysis",
    "calibration",
    "evaluation",
    "robustness",
    "plants",
    "figures",
    "index",
];

/// One design of the study and what `check` says of it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignSummary {
    /// Name (the generator's name in the evaluation).
    pub name: String,
    /// How it was made.
    pub method: String,
    /// Conditions, fitness, gains.
    pub check: CheckReport,
    /// GA history, for GA designs.
    #[serde(skip)]
    pub history: Option<History>,
    /// The observer file (written to `observers/`).
    #[serde(skip)]
    pub file: ObserverFile,
}

/// Scenarios whose detectors are calibrated on one of them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    /// The scenario the detectors are calibrated on (its faults removed,
    /// its disturbances kept).
    pub calibrated_on: String,
    /// The scenarios evaluated with them.
    pub scenarios: Vec<String>,
}

/// One calibrated detector's thresholds and held-out rates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationSummary {
    /// Detector (`generator/test`).
    pub detector: String,
    /// Generator.
    pub generator: String,
    /// Test label.
    pub test: String,
    /// The scenario calibrated on.
    pub calibrated_on: String,
    /// Fault-free hours the thresholds were fitted on.
    pub calibration_hours: f64,
    /// Whether that was short of 10 / the smallest budget.
    pub extrapolated: bool,
    /// Per budget: thresholds and the held-out rates.
    pub budgets: Vec<BudgetSummary>,
    /// Lag-1 autocorrelation per residual before prewhitening.
    pub lag1_before: Vec<f64>,
    /// After.
    pub lag1_after: Vec<f64>,
    /// Residuals zero by design.
    pub zero_by_design: Vec<bool>,
    /// Notes.
    pub notes: Vec<String>,
}

/// One budget of a calibrated detector.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BudgetSummary {
    /// Budget (per hour).
    pub rate_per_hour: Option<f64>,
    /// Thresholds per residual.
    pub thresholds: Vec<f64>,
    /// Held-out rates.
    pub held_out: Option<HeldOut>,
    /// Whether they are consistent with the budget (none without one).
    pub budget_held: Option<bool>,
}

/// One detector at one budget on one scenario, for tables and YAML.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultRow {
    /// Detector (`generator/test`).
    pub detector: String,
    /// Generator.
    pub generator: String,
    /// Generator kind.
    pub kind: String,
    /// Test label.
    pub test: String,
    /// Budget (per hour).
    pub rate_per_hour: Option<f64>,
    /// Scenario.
    pub scenario: String,
    /// The detector's held-out rates.
    pub held_out: Option<HeldOut>,
    /// Metrics on the scenario.
    pub summary: Summary,
    /// ROC points (first budget only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub roc: Vec<RocPoint>,
}

/// A detector shipped in `designs/detectors/` (`NAME.detector.yaml`,
/// calibrated on `designs/scenarios/NAME.yaml`), rebuilt by the study:
/// recalibrated from its own generators, test and isolation settings with
/// the defaults of `uio-fdi calibrate`, and evaluated on its scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ShippedDetector {
    /// Its name (as in the file).
    pub name: String,
    /// The shipped file.
    pub path: PathBuf,
    /// The scenario it is calibrated on and evaluated on.
    pub scenario: String,
    /// The rebuilt file (written to `detectors/`).
    #[serde(skip)]
    pub file: DetectorFile,
    /// Whether the rebuild is byte for byte the shipped file (not
    /// compared in a quick study, whose calibration is shorter).
    pub same_as_shipped: Option<bool>,
    /// Test label.
    pub test: String,
    /// Its generators.
    pub generators: Vec<String>,
    /// The evaluation on its scenario.
    pub results: Vec<ResultRow>,
}

/// Everything the study found, as data.
#[derive(Serialize)]
pub struct StudyResults {
    /// The settings used.
    pub settings: StudySettings,
    /// The evaluation settings used.
    pub evaluation: EvaluationSettings,
    /// The tests compared on the paper scenario's group.
    pub tests: Vec<TestSettings>,
    /// The tests of the other groups.
    pub other_tests: Vec<TestSettings>,
    /// Isolation settings of every detector.
    pub isolation: IsolationSettings,
    /// Calibration groups.
    pub groups: Vec<Group>,
    /// Scenarios left out, and why.
    pub left_out: Vec<String>,
    /// Designs and their conditions.
    pub designs: Vec<DesignSummary>,
    /// What any UIO can achieve on the spec's structure.
    pub analysis: Analysis,
    /// The `hard: feasible` decision.
    pub feasible_note: String,
    /// Calibrated detectors.
    pub detectors: Vec<CalibrationSummary>,
    /// Results per detector, budget and scenario.
    pub results: Vec<ResultRow>,
    /// The shipped detectors, rebuilt and evaluated.
    pub shipped: Vec<ShippedDetector>,
    /// The detectors calibrated on families against the nominal ones.
    pub robustness: robust::Robustness,
    /// The paper scenario's name.
    pub paper: String,
    /// Full results (traces, delay histograms) for the figures.
    #[serde(skip)]
    pub full: Vec<DetectorResult>,
    /// Run 0 of the paper scenario: the ground truth.
    #[serde(skip)]
    pub truth: Option<Trace>,
    /// The paper scenario (fault labels, onsets).
    #[serde(skip)]
    pub paper_scenario: Option<Scenario>,
    /// The quick study of the other plants (`designs/scenarios/plants/`).
    pub plants: Vec<plants::PlantStudy>,
}

fn invalid(path: &Path, field: &str, message: String) -> Error {
    FileError::invalid(path, FieldError::new(field, message)).into()
}

/// The entries of `dir` that `keep` accepts, sorted.
fn files_in(dir: &Path, keep: impl Fn(&Path) -> bool) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|source| FileError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| keep(p))
        .collect();
    v.sort();
    Ok(v)
}

/// The shipped scenarios: every `*.yaml` in `designs/scenarios`, sorted, with `paper` first.
pub fn shipped_scenarios(designs: &Path) -> Result<Vec<PathBuf>> {
    let dir = designs.join("scenarios");
    let mut v = files_in(&dir, |p| p.extension().is_some_and(|x| x == "yaml"))?;
    v.sort_by_key(|p| (p.file_stem().is_none_or(|s| s != "paper"), p.clone()));
    if v.is_empty() {
        return Err(invalid(
            &dir,
            "scenarios",
            "no scenario files (*.yaml) found".into(),
        ));
    }
    Ok(v)
}

/// The scenarios of `designs/scenarios/robust/` (none without it).
fn robust_scenarios(designs: &Path) -> Result<Vec<Scenario>> {
    let dir = designs.join("scenarios").join("robust");
    if !dir.is_dir() {
        return Ok(vec![]);
    }
    files_in(&dir, |p| p.extension().is_some_and(|x| x == "yaml"))?
        .iter()
        .map(|p| Ok(Scenario::load(p)?))
        .collect()
}

/// The path with links and `..` resolved (as given if it cannot be), so
/// that two spellings of one spec file compare equal.
pub(crate) fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Scenarios that share a plant and an operating condition (spec, noise,
/// duration, integration, truth, initial state): a detector calibrated on
/// one of them serves all. The first in order (paper first) is the one
/// calibrated on.
fn groups(scenarios: &[Scenario]) -> Vec<Vec<usize>> {
    let key = |sc: &Scenario| {
        format!(
            "{:?}|{:?}|{}|{}|{:?}|{}|{:?}",
            canonical(&sc.spec_path),
            sc.noise_std,
            sc.duration,
            sc.substeps,
            sc.truth,
            sc.faults_in_loop,
            sc.initial_state
        )
    };
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, sc) in scenarios.iter().enumerate() {
        let k = key(sc);
        match out.iter_mut().find(|(kk, _)| *kk == k) {
            Some((_, v)) => v.push(i),
            None => out.push((k, vec![i])),
        }
    }
    out.into_iter().map(|(_, v)| v).collect()
}

/// What the study reads and checks before any work.
struct Inputs {
    spec_path: PathBuf,
    spec: crate::spec::Spec,
    sys: System,
    /// The study spec's scenarios with sensor noise.
    scenarios: Vec<Scenario>,
    /// The scenarios left out, each with why.
    left_out: Vec<String>,
    plant_scenarios: Vec<Scenario>,
    published: ObserverFile,
    published_path: PathBuf,
}

/// Read the spec, the published observer and the scenarios, and sort the
/// scenarios into the study's and those left out.
fn inputs(s: &StudySettings) -> Result<Inputs> {
    let spec_path = s.designs.join("manipulator-2dof.yaml");
    let spec = DesignSpec::load(&spec_path)?;
    let plant = &spec.plant;
    let sys = System::of(plant)?;
    let all: Vec<Scenario> = shipped_scenarios(&s.designs)?
        .iter()
        .map(|p| Scenario::load(p))
        .collect::<Result<_, FileError>>()?;
    let plant_scenarios = plants::load(s)?;
    // The study designs on its spec; scenarios of another spec (the torque
    // structure's) need observers designed for that spec, and are left out
    // here, said so in the index.
    let own_spec = canonical(&spec_path);
    let (all, other_spec): (Vec<Scenario>, Vec<Scenario>) = all
        .into_iter()
        .partition(|sc| canonical(&sc.spec_path) == own_spec);
    let published_path = s.designs.join("paper-published.observer.yaml");
    let published = ObserverFile::load(&published_path)?;
    for sc in &all {
        let sc_sys = System::of(&sc.plant)?;
        published.generator_params(&published_path, &sc.plant, &sc_sys, false)?;
    }
    // Noise-free scenarios give thresholds set by rounding: left out.
    let (scenarios, quiet): (Vec<Scenario>, Vec<Scenario>) = all
        .into_iter()
        .partition(|sc| sc.noise_std.iter().any(|v| *v > 0.0));
    let left_out: Vec<String> = quiet
        .iter()
        .map(|sc| {
            format!(
                "{} (noise-free: thresholds calibrated on it would be set by rounding errors)",
                evaluate::scenario_name(sc)
            )
        })
        .chain(other_spec.iter().map(|sc| {
            format!(
                "{} (on {}, not the study's spec: evaluate it with observers designed for that spec)",
                evaluate::scenario_name(sc),
                sc.spec_path
                    .file_name()
                    .map_or_else(|| sc.spec_path.display().to_string(), |f| f.to_string_lossy().into_owned())
            )
        }))
        .collect();
    if scenarios.is_empty() {
        return Err(invalid(
            &s.designs.join("scenarios"),
            "scenarios",
            "no scenario with sensor noise to evaluate detectors on".into(),
        ));
    }
    Ok(Inputs {
        spec_path,
        spec,
        sys,
        scenarios,
        left_out,
        plant_scenarios,
        published,
        published_path,
    })
}

/// What each group's calibration gave, per detector: budgets, thresholds,
/// held-out rates, whiteness and notes.
fn calibration_summaries(
    calibrated: &[(usize, Vec<Calibrated>)],
    scenarios: &[Scenario],
) -> Vec<CalibrationSummary> {
    calibrated
        .iter()
        .flat_map(|(first, cal)| {
            let on = evaluate::scenario_name(&scenarios[*first]);
            cal.iter().map(move |c| CalibrationSummary {
                detector: c.name.clone(),
                generator: c.generators[0].name().to_string(),
                test: c.test.label(),
                calibrated_on: on.clone(),
                calibration_hours: c.hours,
                extrapolated: c.extrapolated,
                budgets: c
                    .rules
                    .iter()
                    .enumerate()
                    .map(|(i, r)| BudgetSummary {
                        rate_per_hour: r.rate,
                        thresholds: r.rule.threshold.clone(),
                        held_out: c.held_out.get(i).copied(),
                        budget_held: c.budget_held.get(i).copied().flatten(),
                    })
                    .collect(),
                lag1_before: c.standardizer.lag1_before(),
                lag1_after: c.lag1_after.clone(),
                zero_by_design: c.standardizer.zero_by_design(),
                notes: c.notes.clone(),
            })
        })
        .collect()
}

/// Each shipped detector rebuilt: from its group's calibration and
/// evaluation where it had one, else alone.
fn shipped_results(
    s: &StudySettings,
    shipped_files: &[ShippedFile],
    with_group: &[Option<usize>],
    calibrated: &[(usize, Vec<Calibrated>)],
    full: &[DetectorResult],
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<Vec<ShippedDetector>> {
    let mut shipped = Vec::new();
    for (f, group) in shipped_files.iter().zip(with_group) {
        shipped.push(match group {
            Some(gi) => {
                let (_, cal) = &calibrated[*gi];
                let Some(c) = cal.iter().find(|c| c.name == f.file.name) else {
                    return Err(invalid(
                        &f.path,
                        "name",
                        "its rebuild was not calibrated".into(),
                    ));
                };
                let rows = full
                    .iter()
                    .filter(|x| x.detector == f.file.name && x.rate == Some(f.rate))
                    .map(result_row)
                    .collect();
                rebuilt(f, c, rows, s.quick)?
            }
            None => rebuild_alone(s, f, &|done, total| {
                progress(Progress::Runs { done, total })
            })?,
        });
    }
    Ok(shipped)
}

/// The study's scenario groups: each calibrated on its first scenario,
/// evaluated on all of its scenarios.
struct Groups<'a> {
    s: &'a StudySettings,
    ev: &'a EvaluationSettings,
    scenarios: &'a [Scenario],
    groups: &'a [Vec<usize>],
    tests: &'a [TestSettings],
    other_tests: &'a [TestSettings],
    isolation: IsolationSettings,
    shipped_files: &'a [ShippedFile],
    progress: &'a (dyn Fn(Progress<'_>) + Sync),
}

impl Groups<'_> {
    /// The settings of the group whose first scenario is `first`: the
    /// paper scenario's group is compared at every budget.
    fn settings(&self, first: usize) -> EvaluationSettings {
        if first != 0 {
            self.s.other_evaluation()
        } else {
            self.ev.clone()
        }
    }

    /// Calibrate every group: the designs' generators `uio`, the EKF with
    /// the group's noise, and the shipped detectors calibrated on its
    /// scenario. Returns each group's detectors, and per shipped file the
    /// group that rebuilt it.
    #[allow(clippy::type_complexity)]
    fn calibrate(
        &self,
        uio: Vec<GeneratorConfig>,
    ) -> Result<(Vec<(usize, Vec<Calibrated>)>, Vec<Option<usize>>)> {
        let Groups {
            scenarios,
            tests,
            other_tests,
            isolation,
            shipped_files,
            progress,
            ..
        } = *self;
        let groups_idx = self.groups;
        let mut gens = uio;
        let ekf_index = gens.len();
        let named =
            |gens: &[GeneratorConfig], tests: &[TestSettings]| plans_for(gens, tests, isolation);
        let mut with_group: Vec<Option<usize>> = vec![None; shipped_files.len()];
        let mut calibrated: Vec<(usize, Vec<Calibrated>)> = Vec::new();
        let runs_of = |first: usize| {
            let e = self.settings(first);
            let sc = &scenarios[first];
            e.calibration.stats_runs
                + evaluate::threshold_runs(sc, &e)
                + evaluate::held_out_runs(sc, &e)
                + e.calibration.signature_runs
        };
        let cal_total: usize = groups_idx.iter().map(|g| runs_of(g[0])).sum();
        let cal_done = std::sync::atomic::AtomicUsize::new(0);
        for g in groups_idx {
            let sc = &scenarios[g[0]];
            // The ROC figures are of the paper scenario: its group alone
            // tracks the ROC levels, and it alone is compared at every budget.
            let ev_g = self.settings(g[0]);
            gens.truncate(ekf_index);
            gens.push(
                GeneratorConfig::ekf(&sc.plant, &sc.noise_variances())
                    .map_err(|e| crate::files::FileError::invalid(&sc.spec_path, e))?,
            );
            let mut plans = named(&gens, if g[0] == 0 { tests } else { other_tests });
            for (i, f) in shipped_files.iter().enumerate() {
                let settle = (ev_g.settle / sc.plant.dt).round() as usize;
                if canonical(&f.scenario.path) == canonical(&sc.path)
                    && ev_g.calibration.false_alarm_rates.contains(&f.rate)
                    && f.file.settle == settle
                {
                    let first = gens.len();
                    gens.extend(f.from.generators.iter().cloned());
                    plans.push(shipped_plan(f, first));
                    with_group[i] = Some(calibrated.len());
                }
            }
            let before = cal_done.load(std::sync::atomic::Ordering::Relaxed);
            let cal = evaluate::calibrate(sc, &gens, &plans, &ev_g, &|done, _| {
                progress(Progress::Runs {
                    done: before + done,
                    total: cal_total,
                })
            })?;
            cal_done.store(before + runs_of(g[0]), std::sync::atomic::Ordering::Relaxed);
            calibrated.push((g[0], cal));
        }
        Ok((calibrated, with_group))
    }

    /// Evaluate each group's detectors on its scenarios.
    fn evaluate(&self, calibrated: &[(usize, Vec<Calibrated>)]) -> Result<Vec<DetectorResult>> {
        let Groups {
            ev,
            scenarios,
            shipped_files,
            progress,
            ..
        } = *self;
        let groups_idx = self.groups;
        let total = ev.runs * scenarios.len();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let on_run = || {
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(Progress::Runs { done: d, total });
        };
        let mut full: Vec<DetectorResult> = Vec::new();
        for (g, (first, cal)) in groups_idx.iter().zip(calibrated) {
            debug_assert_eq!(g[0], *first);
            // A shipped detector is evaluated on its own scenario only (the
            // report's time; `evaluate --detector` runs it on any other).
            let own: Vec<Calibrated> = cal
                .iter()
                .filter(|c| !shipped_files.iter().any(|f| f.file.name == c.name))
                .cloned()
                .collect();
            for &i in g {
                let sc = &scenarios[i];
                let e = EvaluationSettings {
                    keep_trace: i == 0,
                    track_roc: i == 0,
                    ..self.settings(g[0])
                };
                let detectors = if i == g[0] { cal } else { &own };
                full.extend(evaluate::evaluate(sc, detectors, &e, &on_run)?);
            }
        }
        Ok(full)
    }
}

/// Run the study; `progress` is told as each stage starts and as runs
/// finish. Every input (spec, published observer, scenarios) is read and
/// checked first. Nothing is written: see [`write()`].
pub fn run(s: &StudySettings, progress: &(dyn Fn(Progress<'_>) + Sync)) -> Result<StudyResults> {
    let stage = |name: &str| progress(Progress::Stage(name));
    let Inputs {
        spec_path,
        spec,
        sys,
        scenarios,
        left_out,
        plant_scenarios,
        published,
        published_path,
    } = inputs(s)?;
    let ev = s.evaluation();
    let tests = s.tests();
    let isolation = IsolationSettings::default();

    stage("designs");
    let designs = make_designs(s, &spec, &sys, &spec_path, published, &published_path)?;

    stage("analysis");
    let analysis = analysis::analyze(&sys)?;
    let feasible = analysis::select_feasible(&sys)?;

    // Shipped detectors calibrated on a group's scenario at one of its
    // budgets are rebuilt with that group: they share its runs.
    // A quick study leaves the detectors of families out (their rebuilds
    // and the robustness section are most of its time); the page says so.
    let shipped_files: Vec<ShippedFile> = load_shipped(s)?
        .into_iter()
        .filter(|f| !(s.quick && f.robust))
        .collect();
    let other_tests = s.other_tests();
    stage("calibration");
    let groups_idx = groups(&scenarios);
    let g = Groups {
        s,
        ev: &ev,
        scenarios: &scenarios,
        groups: &groups_idx,
        tests: &tests,
        other_tests: &other_tests,
        isolation,
        shipped_files: &shipped_files,
        progress,
    };
    let uio = uio_generators(&designs, &sys, &spec_path)?;
    let (calibrated, with_group) = g.calibrate(uio)?;
    stage("evaluation");
    let full = g.evaluate(&calibrated)?;
    let paper = evaluate::scenario_name(&scenarios[0]);
    let shipped = shipped_results(s, &shipped_files, &with_group, &calibrated, &full, progress)?;
    stage("robustness");
    let robust_scenarios = robust_scenarios(&s.designs)?;
    let robustness = robust::run(
        s,
        &shipped,
        &shipped_files,
        &robust_scenarios,
        &|done, total| progress(Progress::Runs { done, total }),
    )?;
    let truth = simulate(&scenarios[0], 0).map_err(Error::from)?;
    stage("plants");
    let plant_study = plants::run(s, plant_scenarios, progress)?;
    let detectors = calibration_summaries(&calibrated, &scenarios);
    let results = full.iter().map(result_row).collect();
    let groups = groups_idx
        .iter()
        .map(|g| Group {
            calibrated_on: evaluate::scenario_name(&scenarios[g[0]]),
            scenarios: g
                .iter()
                .map(|&i| evaluate::scenario_name(&scenarios[i]))
                .collect(),
        })
        .collect();
    Ok(StudyResults {
        settings: s.clone(),
        evaluation: ev,
        tests,
        other_tests,
        isolation,
        groups,
        left_out,
        designs,
        analysis,
        feasible_note: feasible.note,
        detectors,
        results,
        shipped,
        robustness,
        paper,
        full,
        truth: Some(truth),
        paper_scenario: Some(scenarios[0].clone()),
        plants: plant_study,
    })
}

/// The designs as residual generators on `sys` (uncompensated UIOs);
/// `spec_path` names the spec in messages.
fn uio_generators(
    designs: &[DesignSummary],
    sys: &System,
    spec_path: &Path,
) -> Result<Vec<GeneratorConfig>> {
    designs
        .iter()
        .map(|d| {
            Ok(GeneratorConfig::Uio {
                name: d.name.clone(),
                params: d
                    .file
                    .params(sys)
                    .map_err(|e| invalid(spec_path, &d.name, e.to_string()))?,
                C: sys.C.clone(),
                compensation: None,
            })
        })
        .collect()
}

/// Design `name` for `spec`'s plant with settings `st`, checked on `sys`;
/// its observer file names the spec relative to `obs_dir`, where it goes.
fn summarize_design(
    spec: &Spec,
    spec_path: &Path,
    sys: &System,
    st: &crate::settings::DesignSection,
    name: String,
    method: String,
    obs_dir: &Path,
) -> Result<DesignSummary> {
    let d = design::design(&spec.plant, st, &|_, _| {})?;
    Ok(DesignSummary {
        name,
        method,
        check: design::check(sys, &d.params, &spec.design)?,
        history: d.history.clone(),
        file: d.to_file(Some(files::relative_path(spec_path, obs_dir))),
    })
}

/// Stage each design's observer file as `dir/NAME.observer.yaml`.
fn stage_observers<'a>(
    out: &mut OutputSet,
    dir: &Path,
    designs: impl IntoIterator<Item = &'a DesignSummary>,
) -> Result<()> {
    for d in designs {
        let path = dir.join(format!("{}.observer.yaml", d.name));
        let text = files::to_yaml(&d.file).map_err(|source| FileError::Yaml {
            path: path.clone(),
            source,
        })?;
        out.add_bytes(&path, text.as_bytes())?;
    }
    Ok(())
}

fn make_designs(
    s: &StudySettings,
    spec: &Spec,
    sys: &System,
    spec_path: &Path,
    published: ObserverFile,
    published_path: &Path,
) -> Result<Vec<DesignSummary>> {
    let mut out = Vec::new();
    let params = published.params(sys).map_err(|source| FileError::Invalid {
        path: published_path.to_path_buf(),
        source,
    })?;
    out.push(DesignSummary {
        name: "published".into(),
        method: "printed in the paper".into(),
        check: design::check(sys, &params, &spec.design)?,
        file: published,
        history: None,
    });
    let variants: [(&str, Method, HardConditions); 5] = [
        ("hybrid", Method::Hybrid, HardConditions::Feasible),
        ("hybrid-none", Method::Hybrid, HardConditions::None),
        ("qp", Method::Qp, HardConditions::Feasible),
        ("ga", Method::Ga, HardConditions::Feasible),
        ("analytic", Method::Analytic, HardConditions::Feasible),
    ];
    let obs_dir = s.out.join("observers");
    for (name, method, hard) in variants {
        let mut st = spec.design.clone();
        st.method = method;
        st.hard = hard.clone();
        if s.quick {
            st.ga.generations = 10;
        }
        out.push(summarize_design(
            spec,
            spec_path,
            sys,
            &st,
            name.into(),
            format!(
                "{method}, hard {}",
                match hard {
                    HardConditions::Feasible => "feasible".to_string(),
                    HardConditions::None => "none".to_string(),
                    HardConditions::List(l) => format!("{l:?}"),
                }
            ),
            &obs_dir,
        )?);
    }
    Ok(out)
}

/// What [`write()`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyOutcome {
    /// Figures written (file names in the output folder).
    pub figures: Vec<String>,
    /// The index page.
    pub index: PathBuf,
}

/// Draw every figure, write the index page and the designed observers,
/// all staged: they land together, or nothing changes. `progress` is told
/// of the figures and index stages.
pub fn write(r: &StudyResults, progress: &(dyn Fn(Progress<'_>) + Sync)) -> Result<StudyOutcome> {
    let out_dir = &r.settings.out;
    let mut out = OutputSet::new();
    stage_observers(
        &mut out,
        &out_dir.join("observers"),
        r.designs.iter().skip(1),
    )?;
    for d in &r.shipped {
        let path = out_dir.join("detectors").join(
            d.path
                .file_name()
                .unwrap_or_else(|| std::ffi::OsStr::new("detector.yaml")),
        );
        let text = d.file.to_yaml(&path)?;
        out.add_bytes(&path, text.as_bytes())?;
    }
    let plant_observers = out_dir.join(plants::PLANTS_DIR).join("observers");
    for p in &r.plants {
        stage_observers(&mut out, &plant_observers, &p.designs)?;
    }
    progress(Progress::Stage("figures"));
    let (pngs, mut failed) = figures::all(r);
    let (plant_pngs, plant_failed) = plants::figures(&r.plants);
    failed.extend(plant_failed);
    if !failed.is_empty() {
        return Err(Error::Report(failed));
    }
    let plant_captions: Vec<(String, String)> = plant_pngs
        .iter()
        .map(|(f, _, c)| (f.clone(), c.clone()))
        .collect();
    for (file, bytes, _) in &plant_pngs {
        out.add_bytes(&out_dir.join(file), bytes)?;
    }
    let names: Vec<String> = pngs.iter().map(|(f, _, _)| f.clone()).collect();
    for (file, bytes, _) in &pngs {
        out.add_bytes(&out_dir.join(file), bytes)?;
    }
    progress(Progress::Stage("index"));
    let captions: Vec<(String, String)> = pngs.into_iter().map(|(f, _, c)| (f, c)).collect();
    let index = out_dir.join("README.md");
    out.add_bytes(&index, index::page(r, &captions).as_bytes())?;
    if !r.plants.is_empty() {
        let page = plants::page(&r.settings, &r.plants, &plant_captions);
        out.add_bytes(
            &out_dir.join(plants::PLANTS_DIR).join("README.md"),
            page.as_bytes(),
        )?;
    }
    out.commit()?;
    Ok(StudyOutcome {
        figures: names,
        index,
    })
}
