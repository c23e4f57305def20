//! From "these residual generators under these tests at this budget" to
//! calibrated detectors: the one path the command line, the study, the
//! Python package and the tests take.
//!
//! - [`GeneratorChoice`]: observer files, the EKF and the momentum observer
//!   → checked [`GeneratorConfig`]s for a plant;
//! - [`plans_for`]: one detector per generator and test (what `evaluate`
//!   compares);
//! - [`Calibration`]: one detector over all the generators, one test, one
//!   budget → a [`Calibrated`] detector that kept its budget on held-out runs
//!   (or an error that says it did not);
//! - [`run_log`]: a calibrated detector over a recorded log → its alarms.
//!
//! ```
//! use uio_fdi::evaluate::{Calibration, GeneratorChoice};
//! use uio_fdi::scenario::Scenario;
//! use std::path::Path;
//!
//! let root = Path::new(env!("CARGO_MANIFEST_DIR"));
//! let sc = Scenario::load(&root.join("designs/scenarios/paper.yaml"))?;
//! let gens = GeneratorChoice::default()
//!     .observer_file(&root.join("designs/observers/hybrid.observer.yaml"))?
//!     .build(&sc.plant, &sc.noise_variances())?;
//! let mut cal = Calibration::new("hybrid-glr", gens).budget(60.0);
//! cal.settings.calibration.hours = Some(0.1);
//! cal.settings.calibration.held_out_hours = Some(0.1);
//! cal.settings.calibration.stats_runs = 4;
//! cal.settings.calibration.signature_runs = 2;
//! let detector = cal.on_scenario(&sc, None)?;
//! assert_eq!(detector.rules[0].rate, Some(60.0));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::{
    Calibrated, DetectorPlan, EvalError, EvaluationSettings, calibrate, calibrate_on_logs,
};
use crate::conditions::System;
use crate::design::ObserverFile;
use crate::detection::{IsolationSettings, TestSettings};
use crate::fields::FieldError;
use crate::files::FileError;
use crate::logs::Log;
use crate::model::{EkfSettings, ModelError, Plant};
use crate::observer::{GeneratorConfig, MomentumSettings};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};

/// What went wrong choosing the generators. The command line names its
/// flags for each kind.
#[derive(Debug, thiserror::Error)]
pub enum GeneratorError {
    /// An observer file cannot be read or does not fit the plant.
    #[error(transparent)]
    Observer(#[from] FileError),
    /// Two observers have the same name.
    #[error("two observers are named `{0}`: rename one of the files")]
    DuplicateName(String),
    /// The EKF cannot be built, or its settings are wrong.
    #[error("the EKF: {message}")]
    Ekf {
        /// What was wrong: the plant, the process noise, or the settings
        /// (whose message names the field).
        setting: EkfSetting,
        /// What is wrong with it.
        message: String,
    },
    /// The momentum observer cannot be built on this plant.
    #[error("the momentum observer: {}: {}", .0.field, .0.message)]
    Momentum(FieldError),
    /// The generators cannot be saved in a detector file.
    #[error("{0}")]
    NotSavable(String),
    /// The plant's model cannot be discretised.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// What an EKF error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EkfSetting {
    /// The plant has no EKF.
    Plant,
    /// The process-noise override has the wrong length.
    ProcessNoise,
    /// The sensors' noise variances (R) are missing or invalid.
    NoiseVariance,
    /// The settings after the overrides are invalid.
    Settings,
}

fn ekf_error(setting: EkfSetting, message: String) -> GeneratorError {
    GeneratorError::Ekf { setting, message }
}

/// The EKF's settings over the spec's `ekf:` section.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EkfOverrides {
    /// Process-noise variances Q per sample, one per state.
    pub process_noise: Option<Vec<f64>>,
    /// RK4 substeps of the prediction.
    pub substeps: Option<usize>,
}

impl EkfOverrides {
    /// Lay the overrides over `settings` and check the result.
    pub fn apply(&self, settings: &mut EkfSettings) -> Result<(), GeneratorError> {
        if let Some(q) = &self.process_noise {
            let n = settings.process_noise.len();
            if q.len() != n {
                return Err(ekf_error(
                    EkfSetting::ProcessNoise,
                    format!("needs {n} variances (one per state), got {}", q.len()),
                ));
            }
            settings.process_noise = q.clone();
        }
        if let Some(n) = self.substeps {
            settings.substeps = n;
        }
        settings
            .validate()
            .map_err(|m| ekf_error(EkfSetting::Settings, m))
    }
}

/// Which residual generators a detector or an evaluation uses.
///
/// ```
/// use std::path::Path;
/// use uio_fdi::evaluate::GeneratorChoice;
/// let sc = uio_fdi::scenario::Scenario::load(Path::new("designs/scenarios/paper.yaml"))?;
/// let gens = GeneratorChoice::default()
///     .observer_file(Path::new("designs/observers/hybrid.observer.yaml"))?
///     .ekf()
///     .build(&sc.plant, &sc.noise_variances())?;
/// let names: Vec<_> = gens.iter().map(|g| g.name()).collect();
/// assert_eq!(names, ["hybrid", "ekf"]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Default)]
pub struct GeneratorChoice {
    /// Observer files: (name, the file's path, the file).
    pub observers: Vec<(String, PathBuf, ObserverFile)>,
    /// The EKF baseline, with these overrides of the spec's settings.
    pub ekf: Option<EkfOverrides>,
    /// The generalized momentum observer.
    pub momentum: Option<MomentumSettings>,
    /// Run observers on a plant other than the one they were designed for.
    pub allow_mismatch: bool,
}

impl GeneratorChoice {
    /// Add the observer file at `path`, named after the file.
    pub fn observer_file(mut self, path: &Path) -> Result<Self, GeneratorError> {
        let file = ObserverFile::load(path)?;
        self.observers
            .push((observer_name(path), path.to_path_buf(), file));
        Ok(self)
    }

    /// Add the EKF with the spec's settings.
    pub fn ekf(mut self) -> Self {
        self.ekf = Some(EkfOverrides::default());
        self
    }

    /// Add the momentum observer.
    pub fn momentum(mut self, settings: MomentumSettings) -> Self {
        self.momentum = Some(settings);
        self
    }

    /// Whether anything was chosen.
    pub fn is_empty(&self) -> bool {
        self.observers.is_empty() && self.ekf.is_none() && self.momentum.is_none()
    }

    /// The generators for `plant`, each checked (shape, stability, the plant
    /// an observer was designed for); `noise_variance` is the EKF's R.
    pub fn build(
        &self,
        plant: &Plant,
        noise_variance: &[f64],
    ) -> Result<Vec<GeneratorConfig>, GeneratorError> {
        self.build_for(plant, noise_variance, None)
    }

    /// As [`build`](Self::build); an observer that does not fit says that it
    /// was asked for `context` (a scenario's path).
    pub fn build_for(
        &self,
        plant: &Plant,
        noise_variance: &[f64],
        context: Option<&Path>,
    ) -> Result<Vec<GeneratorConfig>, GeneratorError> {
        let sys = System::of(plant)?;
        let mut gens: Vec<GeneratorConfig> = Vec::new();
        for (name, path, file) in &self.observers {
            if gens.iter().any(|g| g.name() == name) {
                return Err(GeneratorError::DuplicateName(name.clone()));
            }
            let g = file.generator(path, name.clone(), plant, &sys, self.allow_mismatch);
            gens.push(g.map_err(|e| in_context(e, context))?);
        }
        if let Some(o) = &self.ekf {
            check_noise(plant.n_outputs(), noise_variance)?;
            let mut g = GeneratorConfig::ekf(plant, noise_variance)
                .map_err(|e| ekf_error(EkfSetting::Plant, e.message))?;
            if let GeneratorConfig::Ekf { settings, .. } = &mut g {
                o.apply(settings)?;
            }
            gens.push(g);
        }
        if let Some(m) = &self.momentum {
            gens.push(
                GeneratorConfig::momentum(plant, m.clone()).map_err(GeneratorError::Momentum)?,
            );
        }
        Ok(gens)
    }
}

/// The EKF needs one noise variance per sensor, each finite and >= 0.
fn check_noise(sensors: usize, noise_variance: &[f64]) -> Result<(), GeneratorError> {
    if noise_variance.len() != sensors {
        let m = format!(
            "the EKF needs the {sensors} sensors' noise variances, got {}",
            noise_variance.len()
        );
        return Err(ekf_error(EkfSetting::NoiseVariance, m));
    }
    crate::fields::check_non_negative("noise_variance", noise_variance)
        .map_err(|e| ekf_error(EkfSetting::NoiseVariance, e.to_string()))
}

/// An observer's name in results: its file name without `.yaml` (or
/// `.yml`) and `.observer`.
pub fn observer_name(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = name
        .strip_suffix(".yaml")
        .or_else(|| name.strip_suffix(".yml"))
        .unwrap_or(&name);
    name.strip_suffix(".observer").unwrap_or(name).to_string()
}

/// A detector file's default name: its file name without `.yaml` and
/// `.detector`.
///
/// ```
/// use std::path::Path;
/// assert_eq!(uio_fdi::evaluate::detector_name(Path::new("d/arm.detector.yaml")), "arm");
/// ```
pub fn detector_name(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = name.strip_suffix(".yaml").unwrap_or(&name);
    name.strip_suffix(".detector").unwrap_or(name).to_string()
}

/// An observer's misfit, with the scenario it was asked for.
fn in_context(e: FileError, context: Option<&Path>) -> GeneratorError {
    match (e, context) {
        (FileError::Invalid { path, source }, Some(c)) => FileError::Invalid {
            path,
            source: FieldError::new(
                source.field.clone(),
                format!("{} ({})", source.message, c.display()),
            ),
        }
        .into(),
        (other, _) => other.into(),
    }
}

/// Refuse, before any run, a generator a detector file cannot hold.
pub fn check_savable(gens: &[GeneratorConfig]) -> Result<(), GeneratorError> {
    for g in gens {
        g.record()
            .map_err(|e| GeneratorError::NotSavable(e.message))?;
    }
    Ok(())
}

/// One detector per generator and test, named `GENERATOR/TEST`.
pub fn plans_for(
    gens: &[GeneratorConfig],
    tests: &[TestSettings],
    isolation: IsolationSettings,
) -> Vec<DetectorPlan> {
    (0..gens.len())
        .flat_map(|g| tests.iter().map(move |t| (g, t)))
        .map(|(g, t)| DetectorPlan {
            name: format!("{}/{}", gens[g].name(), t.kind),
            generators: vec![g],
            test: t.clone(),
            isolation,
            rates: None,
        })
        .collect()
}

/// One detector: all `generators`' residuals, concatenated, under one test
/// at one budget. Fields are public and start at the library's defaults.
///
/// ```no_run
/// use std::path::Path;
/// use uio_fdi::detection::{TestKind, TestSettings};
/// use uio_fdi::evaluate::{Calibration, GeneratorChoice};
/// let sc = uio_fdi::scenario::Scenario::load(Path::new("designs/scenarios/paper.yaml"))?;
/// let gens = GeneratorChoice::default().ekf().build(&sc.plant, &sc.noise_variances())?;
/// // CUSUM at one false alarm per hour, on 10 h of fault-free runs.
/// let cal = Calibration::new("ekf-cusum", gens).test(TestSettings::of(TestKind::Cusum));
/// let detector = cal.on_scenario(&sc, None)?; // refused if it breaks its budget held out
/// detector.file(0)?.save(Path::new("ekf-cusum.detector.yaml"))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The detector's name.
    pub name: String,
    /// Its residual generators.
    pub generators: Vec<GeneratorConfig>,
    /// Its test.
    pub test: TestSettings,
    /// Isolation and accommodation.
    pub isolation: IsolationSettings,
    /// Calibration hours, runs, the budget (`calibration.false_alarm_rates`,
    /// one rate) and the settling time.
    pub settings: EvaluationSettings,
}

impl Calibration {
    /// A detector over `generators` with the default test (GLR), isolation
    /// and budget (1 false alarm per hour).
    pub fn new(name: impl Into<String>, generators: Vec<GeneratorConfig>) -> Self {
        Self {
            name: name.into(),
            generators,
            test: TestSettings::default(),
            isolation: IsolationSettings::default(),
            settings: EvaluationSettings::default(),
        }
    }

    /// Use `test`.
    pub fn test(mut self, test: TestSettings) -> Self {
        self.test = test;
        self
    }

    /// Use `isolation`.
    pub fn isolation(mut self, isolation: IsolationSettings) -> Self {
        self.isolation = isolation;
        self
    }

    /// A budget of `per_hour` false alarms per hour of fault-free time.
    pub fn budget(mut self, per_hour: f64) -> Self {
        self.settings.calibration.false_alarm_rates = vec![per_hour];
        self
    }

    /// The plan, after the checks every calibration needs.
    fn plan(&self) -> Result<DetectorPlan, EvalError> {
        if self.generators.is_empty() {
            return Err(EvalError::Settings(
                "a detector needs residuals: give at least one generator".into(),
            ));
        }
        if self.settings.calibration.false_alarm_rates.len() > 1 {
            return Err(EvalError::Settings(
                "`calibration.false_alarm_rates`: a detector file has one budget: give one rate"
                    .into(),
            ));
        }
        check_savable(&self.generators).map_err(|e| EvalError::Settings(e.to_string()))?;
        Ok(DetectorPlan {
            name: self.name.clone(),
            generators: (0..self.generators.len()).collect(),
            test: self.test.clone(),
            isolation: self.isolation,
            rates: None,
        })
    }

    /// Calibrate on `sc`'s fault-free runs (faults removed, disturbances
    /// kept) and check the budget on held-out runs. `progress(done, total)`
    /// counts runs.
    pub fn on_scenario(
        &self,
        sc: &Scenario,
        progress: Option<&(dyn Fn(usize, usize) + Sync)>,
    ) -> Result<Calibrated, EvalError> {
        let plan = self.plan()?;
        let cal = calibrate(sc, &self.generators, &[plan], &self.settings, &|d, t| {
            if let Some(p) = progress {
                p(d, t)
            }
        })?;
        kept(cal)
    }

    /// Calibrate on recorded fault-free logs (no held-out runs).
    pub fn on_logs(&self, logs: &[Log]) -> Result<Calibrated, EvalError> {
        let plan = self.plan()?;
        if self.generators.iter().any(GeneratorConfig::needs_truth) {
            return Err(EvalError::Settings(
                "the EKF's residual is state_error (ekf.residual), which needs the true state: logs do not have it".into(),
            ));
        }
        kept(calibrate_on_logs(
            logs,
            &self.generators,
            &[plan],
            &self.settings,
        )?)
    }
}

/// The one detector calibrated, if it kept its budget on held-out runs.
fn kept(mut cal: Vec<Calibrated>) -> Result<Calibrated, EvalError> {
    let c = cal.pop().ok_or_else(|| EvalError::Calibration {
        name: String::new(),
        message: "no detector was calibrated".into(),
    })?;
    if c.budget_held.first() == Some(&Some(false)) {
        let h = &c.held_out[0].false_alarms;
        return Err(EvalError::BudgetBroken {
            name: c.name.clone(),
            budget: c.rules[0].rate.unwrap_or(f64::NAN),
            alarms: h.alarms,
            hours: h.hours,
            notes: c.notes.clone(),
        });
    }
    Ok(c)
}
