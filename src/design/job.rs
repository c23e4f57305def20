//! A design spec file to an observer file: what `uio-fdi design` and
//! Python's `design` do, with settings laid over the spec's `design:`
//! section.

use super::{Design, DesignError, design_system};
use crate::conditions::ConditionsError;
use crate::conditions::System;
use crate::fields::FieldError;
use crate::files::{self, FileError};
use crate::observer::Compensation;
use crate::settings::{DesignSection, HardConditions, Method, Objective};
use crate::spec::{DesignSpec, Spec};
use std::path::{Path, PathBuf};

/// Why a design job failed: a file (the spec, the observer file, the
/// output), the design, or the conditions of a check.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// Reading or writing a file, or its content.
    #[error(transparent)]
    File(#[from] FileError),
    /// The design (or the plant's model) failed.
    #[error(transparent)]
    Design(#[from] DesignError),
    /// The conditions of a check could not be evaluated.
    #[error(transparent)]
    Conditions(#[from] ConditionsError),
}

impl From<crate::model::ModelError> for JobError {
    fn from(e: crate::model::ModelError) -> Self {
        JobError::Design(e.into())
    }
}

impl From<crate::linalg::LinalgError> for JobError {
    fn from(e: crate::linalg::LinalgError) -> Self {
        JobError::Design(e.into())
    }
}

/// Settings laid over a spec's `design:` section; each `None` keeps the
/// spec's value.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DesignOverrides {
    /// `design.method`.
    pub method: Option<Method>,
    /// `design.hard` (not for the analytic and kinematic methods, whose
    /// construction fixes which conditions hold).
    pub hard: Option<HardConditions>,
    /// `design.seed`.
    pub seed: Option<u64>,
    /// `design.ga.population`.
    pub population: Option<usize>,
    /// `design.ga.generations`.
    pub generations: Option<usize>,
    /// `design.ga.stall_generations`.
    pub stall_generations: Option<usize>,
    /// `design.objective`.
    pub objective: Option<Objective>,
    /// `design.band` (rad/s).
    pub band: Option<[f64; 2]>,
    /// `design.poles`.
    pub poles: Option<Vec<f64>>,
}

impl DesignOverrides {
    /// `section` with these laid over, checked for a plant of `n` states.
    /// An error names the setting (`design.hard`, `design.ga.population`).
    pub fn apply(&self, section: &DesignSection, n: usize) -> Result<DesignSection, FieldError> {
        let mut s = section.clone();
        s.method = self.method.unwrap_or(s.method);
        if let Some(h) = &self.hard {
            if matches!(s.method, Method::Analytic | Method::Kinematic) {
                return Err(FieldError::new(
                    "design.hard",
                    format!(
                        "does not apply to method {}: its construction fixes which conditions hold",
                        s.method
                    ),
                ));
            }
            s.hard = h.clone();
        }
        s.seed = self.seed.unwrap_or(s.seed);
        s.ga.population = self.population.unwrap_or(s.ga.population);
        s.ga.generations = self.generations.unwrap_or(s.ga.generations);
        s.ga.stall_generations = self.stall_generations.unwrap_or(s.ga.stall_generations);
        s.objective = self.objective.unwrap_or(s.objective);
        s.band = self.band.unwrap_or(s.band);
        if let Some(p) = &self.poles {
            s.poles = Some(p.clone());
        }
        s.validate(n)?;
        Ok(s)
    }
}

/// One design to run: a loaded spec and the settings to design with.
///
/// ```no_run
/// use uio_fdi::design::{DesignJob, DesignOverrides};
/// use uio_fdi::observer::Compensation;
/// use uio_fdi::settings::Method;
/// use std::path::Path;
///
/// let mut job = DesignJob::load(Path::new("designs/manipulator-2dof.yaml"))?;
/// let overrides = DesignOverrides { method: Some(Method::Qp), ..Default::default() };
/// job.settings = overrides.apply(&job.spec.design, job.system.n())?;
/// let design = job.run(&|_, _| {})?;
/// job.write(&design, Path::new("/tmp/qp.observer.yaml"), Compensation::None)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct DesignJob {
    /// Where the spec was read from (the observer file names it relative
    /// to itself).
    pub spec_path: PathBuf,
    /// The spec.
    pub spec: Spec,
    /// Its discrete system.
    pub system: System,
    /// The settings to design with (the spec's, until changed).
    pub settings: DesignSection,
}

impl DesignJob {
    /// Read the spec at `path`.
    pub fn load(path: &Path) -> Result<Self, JobError> {
        let spec = DesignSpec::load(path)?;
        let system = System::of(&spec.plant)?;
        Ok(DesignJob {
            spec_path: path.to_path_buf(),
            settings: spec.design.clone(),
            spec,
            system,
        })
    }

    /// Design; `on_generation(g, best)` after each GA generation.
    pub fn run(&self, on_generation: &(dyn Fn(usize, f64) + Sync)) -> Result<Design, DesignError> {
        let p = &self.spec.plant;
        design_system(
            &self.system,
            p.dt,
            p.discretization,
            &self.settings,
            on_generation,
        )
    }

    /// Write `design` to `output` as an observer file that names the spec
    /// relative to its folder. `Compensation::Nonlinear` asks for the
    /// nonlinear compensation (the design is the same), refused now, not at
    /// the first evaluation, on a plant it cannot run on.
    pub fn write(
        &self,
        design: &Design,
        output: &Path,
        compensation: Compensation,
    ) -> Result<(), JobError> {
        let out_dir = match output.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut file = design.to_file(Some(files::relative_path(&self.spec_path, &out_dir)));
        file.compensation = compensation;
        if compensation == Compensation::Nonlinear {
            let plant = &self.spec.plant;
            file.generator(output, String::new(), plant, &self.system, true)?;
        }
        Ok(file.save(output)?)
    }
}

/// The conditions (16)-(23), fitness and gains of the observer file at
/// `observer`, against the spec at `spec` or else the one the file names.
/// Returns the spec's path with the report.
///
/// ```
/// use std::path::Path;
/// let (spec, report) = uio_fdi::design::check_file(
///     Path::new("designs/observers/hybrid.observer.yaml"), None)?;
/// assert!(spec.ends_with("manipulator-2dof.yaml"));
/// assert!(report.stable);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn check_file(
    observer: &Path,
    spec: Option<&Path>,
) -> Result<(PathBuf, super::CheckReport), JobError> {
    let file = super::ObserverFile::load(observer)?;
    let Some(spec_path) = spec
        .map(Path::to_path_buf)
        .or_else(|| file.spec_path(observer))
    else {
        let e = FieldError::new(
            "spec",
            "the observer file names no spec (no `spec:` key): give the design spec's path as `spec`",
        );
        return Err(FileError::invalid(observer, e).into());
    };
    let job = DesignJob::load(&spec_path)?;
    let params = file
        .params(&job.system)
        .map_err(|e| FileError::invalid(observer, e))?;
    let report = super::check(&job.system, &params, &job.settings)?;
    Ok((spec_path, report))
}
