//! The observer YAML file: F, G, J, L1, L2, T as top-level keys (lists of
//! rows), optionally the spec it was designed for and the design record.

#![allow(non_snake_case)]

use crate::conditions::{ConditionReport, System, UioParams, Weights};
use crate::error::{Error, Result, SpecError};
use crate::files;
use crate::ga::{History, Termination};
use crate::model::rows;
use crate::qp::QpStatus;
use crate::spec::{DesignSection, matrix_from_rows};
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
    pub hard: Vec<u8>,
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
    /// Wall time of the design (s).
    pub wall_time_s: f64,
    /// Why the GA stopped, for GA methods.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub termination: Option<Termination>,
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
            F: rows(&p.F),
            G: rows(&p.G),
            J: rows(&p.J),
            L1: rows(&p.L1),
            L2: rows(&p.L2),
            T: rows(&p.T),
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
        let text = files::to_yaml(self).map_err(|source| Error::Yaml {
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

    /// The parameters, with every shape checked against `sys`.
    pub fn params(&self, sys: &System) -> Result<UioParams, SpecError> {
        let (n, m, l, r) = (sys.n(), sys.m(), sys.l(), sys.r());
        let role = |a: &str| {
            format!(
                "{a} for this spec: n = {n} states, m = {m} inputs, l = {l} sensors, r = {r} faults"
            )
        };
        Ok(UioParams {
            F: matrix_from_rows("F", &self.F, (n, Some(n)), &role("n x n"))?,
            G: matrix_from_rows("G", &self.G, (n, Some(l)), &role("n x l"))?,
            J: matrix_from_rows("J", &self.J, (n, Some(m)), &role("n x m"))?,
            L1: matrix_from_rows("L1", &self.L1, (r, Some(n)), &role("r x n"))?,
            L2: matrix_from_rows("L2", &self.L2, (r, Some(l)), &role("r x l"))?,
            T: matrix_from_rows("T", &self.T, (n, Some(n)), &role("n x n"))?,
        })
    }
}
