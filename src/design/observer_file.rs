//! The observer YAML file: F, G, J, L1, L2, T as top-level keys (lists of
//! rows), optionally the spec it was designed for and the design record.

#![allow(non_snake_case)]

use crate::conditions::{
    Condition, ConditionReport, System, UioParams, Weights, eigenvalues, spectral_radius,
};
use crate::fields::FieldError;
use crate::fields::matrix_from_rows;
use crate::files;
use crate::files::{FileError, Result};
use crate::ga::{History, Termination};
use crate::limits::MAX_OBSERVER_STATES;
use crate::model::{Discretization, Plant, State, rows};
use crate::observer::{Compensation, GeneratorConfig, NonlinearStep};
use crate::qp::QpStatus;
use crate::settings::DesignSection;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One QP stage's outcome, as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageRecord {
    /// "stage1 (T, G)" or "stage2 (L1, L2)".
    pub stage: String,
    /// Outcome.
    pub status: QpStatus,
    /// clarabel iterations.
    pub iterations: u32,
    /// Largest |entry| of the hard conditions.
    pub hard_residual: f64,
}

/// The fitness (24) of the observer, term by term.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitnessRecord {
    /// Total.
    pub total: f64,
    /// Weighted terms keyed w1 … w7.
    pub terms: BTreeMap<String, f64>,
    /// The weights used.
    pub weights: Weights,
    /// ρ* of the eigenvalue term.
    pub rho_star: f64,
}

/// How a design was obtained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignRecord {
    /// hybrid | ga | qp | analytic.
    pub method: String,
    /// Conditions imposed exactly.
    pub hard: Vec<Condition>,
    /// Why this hard set.
    pub hard_note: String,
    /// The design settings actually used (after command-line overrides).
    pub settings: DesignSection,
    /// GA seed.
    pub seed: u64,
    /// QP outcomes (the final design's stages).
    pub solver: Vec<StageRecord>,
    /// Number of fitness evaluations.
    pub evaluations: usize,
    /// Wall time of the design (s): printed by `design`, never written, so
    /// that a file is byte-identical each time the same design is made
    /// (files written by earlier versions may still carry it).
    #[serde(default, skip_serializing)]
    pub wall_time_s: f64,
    /// Why the GA stopped, for GA methods.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub termination: Option<Termination>,
}

/// The plant an observer was designed for: sampling and the matrices of
/// eq. (10) it was designed against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantRecord {
    /// Sampling period (s).
    pub dt: f64,
    /// Discretisation of the linear model.
    pub discretization: Discretization,
    /// n × n.
    pub A: Vec<Vec<f64>>,
    /// n × m.
    pub B: Vec<Vec<f64>>,
    /// l × n.
    pub C: Vec<Vec<f64>>,
    /// n × r.
    pub Bf: Vec<Vec<f64>>,
    /// l × r.
    pub Df: Vec<Vec<f64>>,
    /// n × j.
    pub Bd: Vec<Vec<f64>>,
    /// l × j.
    pub Dd: Vec<Vec<f64>>,
}

impl PlantRecord {
    /// The record of a system sampled at `dt` with `discretization`.
    pub fn new(sys: &System, dt: f64, discretization: Discretization) -> Self {
        Self {
            dt,
            discretization,
            A: rows(&sys.A),
            B: rows(&sys.B),
            C: rows(&sys.C),
            Bf: rows(&sys.Bf),
            Df: rows(&sys.Df),
            Bd: rows(&sys.Bd),
            Dd: rows(&sys.Dd),
        }
    }

    /// Whether `other` is the same plant; else what differs, saying both
    /// values (`self` is the observer's, `other` the one it would run on).
    pub fn compare(&self, other: &PlantRecord) -> Result<(), String> {
        if (self.dt - other.dt).abs() > 1e-12 * self.dt.abs().max(other.dt.abs()) {
            return Err(format!(
                "sampling period: the observer was designed for dt = {} s, this plant has dt = {} s",
                self.dt, other.dt
            ));
        }
        if self.discretization != other.discretization {
            return Err(format!(
                "discretization: the observer was designed for {}, this plant uses {}",
                self.discretization, other.discretization
            ));
        }
        let shape = |m: &[Vec<f64>]| (m.len(), m.first().map_or(0, Vec::len));
        for (name, a, b) in [
            ("A", &self.A, &other.A),
            ("B", &self.B, &other.B),
            ("C", &self.C, &other.C),
            ("Bf", &self.Bf, &other.Bf),
            ("Df", &self.Df, &other.Df),
            ("Bd", &self.Bd, &other.Bd),
            ("Dd", &self.Dd, &other.Dd),
        ] {
            let (sa, sb) = (shape(a), shape(b));
            if sa != sb {
                return Err(format!(
                    "{name}: the observer was designed for a {}x{} {name}, this plant's is {}x{}",
                    sa.0, sa.1, sb.0, sb.1
                ));
            }
            let scale = a
                .iter()
                .chain(b.iter())
                .flatten()
                .fold(1.0f64, |m, v| m.max(v.abs()));
            for (i, (ra, rb)) in a.iter().zip(b).enumerate() {
                for (j, (x, y)) in ra.iter().zip(rb).enumerate() {
                    if (x - y).abs() > 1e-9 * scale {
                        return Err(format!(
                            "{name}[{}][{}]: the observer was designed for {x}, this plant has {y}",
                            i + 1,
                            j + 1
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

/// An observer file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverFile {
    /// The design spec, relative to this file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec: Option<PathBuf>,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notes: Option<String>,
    /// The plant the observer was designed for, so that it is not run
    /// silently on another one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub designed_for: Option<PlantRecord>,
    /// n × n.
    pub F: Vec<Vec<f64>>,
    /// n × l.
    pub G: Vec<Vec<f64>>,
    /// n × m.
    pub J: Vec<Vec<f64>>,
    /// r × n.
    pub L1: Vec<Vec<f64>>,
    /// r × l.
    pub L2: Vec<Vec<f64>>,
    /// n × n.
    pub T: Vec<Vec<f64>>,
    /// `nonlinear`: run as z(k+1) = F z + G y + J u + T φ(y, u), with φ the
    /// one-step model error of the linearisation on the measurements
    /// (settings in the spec's `compensation:` section).
    #[serde(default, skip_serializing_if = "Compensation::is_none")]
    pub compensation: Compensation,
    /// Eigenvalues of F as [re, im].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eigenvalues: Option<Vec<[f64; 2]>>,
    /// The conditions (16)-(23).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conditions: Option<ConditionReport>,
    /// The fitness (24).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fitness: Option<FitnessRecord>,
    /// How it was designed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design: Option<DesignRecord>,
    /// The GA's best and mean fitness per generation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub history: Option<History>,
}

impl ObserverFile {
    /// The matrices of `p` with no record.
    pub fn from_params(p: &UioParams) -> Self {
        Self {
            spec: None,
            notes: None,
            designed_for: None,
            F: rows(&p.F),
            G: rows(&p.G),
            J: rows(&p.J),
            L1: rows(&p.L1),
            L2: rows(&p.L2),
            T: rows(&p.T),
            compensation: Compensation::None,
            eigenvalues: None,
            conditions: None,
            fitness: None,
            design: None,
            history: None,
        }
    }

    /// Read an observer file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = files::read_to_string(path)?;
        files::parse_yaml(&text, path)
    }

    /// Write atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = files::to_yaml(self).map_err(|source| FileError::Yaml {
            path: path.to_path_buf(),
            source,
        })?;
        files::write_atomic(path, |w| w.write_all(text.as_bytes()))
    }

    /// The spec named in the file, resolved against the file's folder.
    pub fn spec_path(&self, observer_path: &Path) -> Option<PathBuf> {
        self.spec.as_ref().map(|s| match observer_path.parent() {
            Some(dir) => dir.join(s),
            None => s.clone(),
        })
    }

    /// This observer as a residual generator named `name` on `plant`: shapes
    /// checked against `sys`, F stable, and the plant the
    /// observer was designed for (its `designed_for` record, else the
    /// `spec` it names) the same as `plant`, unless `allow_mismatch`.
    /// Errors name this file (`path`) and the field.
    pub fn generator(
        &self,
        path: &Path,
        name: String,
        plant: &Plant,
        sys: &System,
        allow_mismatch: bool,
    ) -> Result<GeneratorConfig> {
        let params = self.generator_params(path, plant, sys, allow_mismatch)?;
        let compensation = match self.compensation {
            Compensation::None => None,
            Compensation::Nonlinear => {
                let arm = plant.two_link().ok_or_else(|| {
                    FileError::invalid(
                        path,
                        FieldError::new(
                            "compensation",
                            format!(
                                "nonlinear compensation integrates the paper's closed-form 2-DOF arm; the plant is {}",
                                plant.kind
                            ),
                        ),
                    )
                })?;
                let (cont, disc) = crate::model::linear_models(plant).map_err(|e| {
                    FileError::invalid(path, FieldError::new("spec", e.to_string()))
                })?;
                Some(Box::new(
                    NonlinearStep::try_new(
                        "compensation",
                        *arm,
                        plant.coulomb_smoothing,
                        plant.dt,
                        plant.compensation,
                        State::from_column_slice(cont.x_e.as_slice()),
                        &disc.A,
                        &disc.B,
                        &sys.C,
                    )
                    .map_err(|source| FileError::Invalid {
                        path: path.to_path_buf(),
                        source,
                    })?,
                ))
            }
        };
        Ok(GeneratorConfig::Uio {
            name,
            params,
            C: sys.C.clone(),
            compensation,
        })
    }

    /// The parameters alone (see [`ObserverFile::generator`]).
    pub fn generator_params(
        &self,
        path: &Path,
        plant: &Plant,
        sys: &System,
        allow_mismatch: bool,
    ) -> Result<UioParams> {
        let invalid = |field: &str, message: String| FileError::Invalid {
            path: path.to_path_buf(),
            source: FieldError::new(field, message),
        };
        let params = self.params(sys).map_err(|source| FileError::Invalid {
            path: path.to_path_buf(),
            source,
        })?;
        let rho = eigenvalues(&params.F)
            .map(|e| spectral_radius(&e))
            .map_err(|e| invalid("F", e.to_string()))?;
        if rho.is_nan() || rho >= 1.0 {
            return Err(invalid(
                "F",
                format!(
                    "spectral radius {rho} >= 1: the observer is unstable (condition 16) and its residual would diverge"
                ),
            ));
        }
        if allow_mismatch {
            return Ok(params);
        }
        let actual = PlantRecord::new(sys, plant.dt, plant.discretization);
        let (recorded, source) = match (&self.designed_for, self.spec_path(path)) {
            (Some(r), _) => (r.clone(), "designed_for".to_string()),
            (None, Some(spec)) => {
                let p = crate::spec::DesignSpec::load(&spec).map_err(|e| {
                    invalid(
                        "spec",
                        format!(
                            "the spec this observer names cannot be read ({e}); set `allow_mismatch` to run it anyway"
                        ),
                    )
                })?;
                let p = p.plant;
                let disc =
                    crate::model::discrete_model(&p).map_err(|e| invalid("spec", e.to_string()))?;
                let s = System::new(&disc, &p.structure);
                (
                    PlantRecord::new(&s, p.dt, p.discretization),
                    format!("spec ({})", spec.display()),
                )
            }
            // A bare set of matrices: nothing recorded to compare with.
            (None, None) => return Ok(params),
        };
        recorded.compare(&actual).map_err(|m| {
            invalid(
                &source,
                format!("{m}; set `allow_mismatch` if you mean to run it on this plant"),
            )
        })?;
        Ok(params)
    }

    /// The parameters, with every shape checked against `sys`.
    ///
    /// At most [`MAX_OBSERVER_STATES`] observer states.
    pub fn params(&self, sys: &System) -> Result<UioParams, FieldError> {
        let (n, m, l) = (sys.n(), sys.m(), sys.l());
        // z has q entries (q = n for a full-order observer, k n for a bank
        // of k, n / 2 for the kinematic one) and the residual ρ; both are
        // read off F and L1.
        let q = self.F.len();
        if q == 0 || q > MAX_OBSERVER_STATES {
            return Err(FieldError::new(
                "F",
                format!(
                    "has {q} rows; an observer has between 1 and {MAX_OBSERVER_STATES} states (n = {n} for one full-order observer of this spec, k n for a bank of k)"
                ),
            ));
        }
        let rho = self.L1.len();
        let role = |a: &str| {
            format!(
                "{a} for this spec: q = {q} observer states, n = {n} states, m = {m} inputs, l = {l} sensors, {rho} residuals"
            )
        };
        Ok(UioParams {
            F: matrix_from_rows("F", &self.F, (q, Some(q)), &role("q x q"))?,
            G: matrix_from_rows("G", &self.G, (q, Some(l)), &role("q x l"))?,
            J: matrix_from_rows("J", &self.J, (q, Some(m)), &role("q x m"))?,
            L1: matrix_from_rows("L1", &self.L1, (rho, Some(q)), &role("residuals x q"))?,
            L2: matrix_from_rows("L2", &self.L2, (rho, Some(l)), &role("residuals x l"))?,
            T: matrix_from_rows("T", &self.T, (q, Some(n)), &role("q x n"))?,
        })
    }
}
