//! The design settings: a spec's `design:` section (method, hard conditions,
//! weights, seeds, the QP and GA settings), validated field by field.
//!
//! They sit between the solvers whose settings they gather ([`crate::qp`],
//! [`crate::ga`]) and the readers and writers of files ([`crate::spec`],
//! the observer files that record them).

use crate::conditions::{Condition, Weights};
use crate::fields::{FieldError, check_finite, check_non_negative, matrix_from_rows};
use crate::ga::GaSettings;
use crate::qp::QpSettings;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Observer design method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// GA over F only; each member's T, G, J, L1, L2 from the QP stages.
    #[default]
    Hybrid,
    /// The paper's GA over F, T, G, L1, L2 (J = T B), every term soft.
    Ga,
    /// The QP stages for one F (the spec's `design.F`, else ρ* I).
    Qp,
    /// The classical Chen–Patton UIO with the spec's poles.
    Analytic,
    /// The generalised observer scheme: one observer per fault, decoupled
    /// from it (QP stages at the spec's F under `hard`), stacked in one file.
    Bank,
    /// Each joint angle against the trapezoidal integral of its measured
    /// rate, one pole per joint (the spec's `design.poles`, else ρ* each).
    Kinematic,
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Method::Hybrid => "hybrid",
            Method::Ga => "ga",
            Method::Qp => "qp",
            Method::Analytic => "analytic",
            Method::Bank => "bank",
            Method::Kinematic => "kinematic",
        })
    }
}

/// Which conditions the QP imposes exactly.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum HardConditions {
    /// Every condition of (17)-(21) that can hold with a fault response.
    #[default]
    Feasible,
    /// None: every term of (24) is weighted least squares ((17) still holds through J = T B).
    None,
    /// An explicit list of conditions from (17)-(21).
    List(Vec<Condition>),
}

impl Serialize for HardConditions {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            HardConditions::Feasible => s.serialize_str("feasible"),
            HardConditions::None => s.serialize_str("none"),
            HardConditions::List(v) => v.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for HardConditions {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Name(String),
            List(Vec<u8>),
        }
        let want = "`feasible`, `none` or a list of condition numbers from 17 to 21";
        match Raw::deserialize(d)
            .map_err(|_| serde::de::Error::custom(format!("hard must be {want}")))?
        {
            Raw::Name(n) if n == "feasible" => Ok(HardConditions::Feasible),
            Raw::Name(n) if n == "none" => Ok(HardConditions::None),
            Raw::Name(n) => Err(serde::de::Error::custom(format!(
                "hard must be {want}, got `{n}`"
            ))),
            Raw::List(v) => v
                .into_iter()
                .map(Condition::try_from)
                .collect::<std::result::Result<Vec<_>, _>>()
                .map(HardConditions::List)
                .map_err(|e| serde::de::Error::custom(format!("hard: {e}"))),
        }
    }
}

impl std::str::FromStr for HardConditions {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "feasible" => Ok(HardConditions::Feasible),
            "none" => Ok(HardConditions::None),
            list => list
                .split(',')
                .map(|c| {
                    let n = c.trim().parse::<u8>().map_err(|_| {
                        format!("`{list}` is not feasible, none or a list like 17,20,21")
                    })?;
                    Condition::try_from(n).map_err(|e| format!("`{list}`: {e}"))
                })
                .collect::<std::result::Result<Vec<_>, _>>()
                .map(HardConditions::List),
        }
    }
}

/// The `design:` section of a spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DesignSection {
    /// Design method.
    pub method: Method,
    /// Hard conditions of the QP stages.
    pub hard: HardConditions,
    /// Weights of the fitness (24).
    pub weights: Weights,
    /// Target eigenvalue modulus ρ* of the fitness's eigenvalue term.
    pub rho_star: f64,
    /// F for the `qp` method and the first seed of the GAs (default ρ* I).
    #[serde(rename = "F", skip_serializing_if = "Option::is_none")]
    pub f: Option<Vec<Vec<f64>>>,
    /// Poles of the `analytic` method (default ρ* for each state).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub poles: Option<Vec<f64>>,
    /// Seed of the GA.
    pub seed: u64,
    /// What `hybrid`'s search over F minimises.
    pub objective: Objective,
    /// Measurement-noise variance per sensor for `fault_to_noise` (default
    /// 0.01 each, the paper's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_variance: Option<Vec<f64>>,
    /// Frequency band (rad/s, [low, high]) over which `fault_to_noise`
    /// takes the fault's gain; [0, 0] (the default) is DC.
    pub band: [f64; 2],
    /// QP stage settings.
    pub qp: QpSettings,
    /// GA settings.
    pub ga: GaSettings,
}

/// What a design's search over F minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The paper's weighted fitness (24).
    #[default]
    Fitness24,
    /// 1 / the worst fault-to-noise ratio over the faults the hard
    /// conditions let reach the residual ([`crate::fault_to_noise`]).
    FaultToNoise,
}

impl std::fmt::Display for Objective {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Objective::Fitness24 => "fitness24",
            Objective::FaultToNoise => "fault_to_noise",
        })
    }
}

impl Default for DesignSection {
    fn default() -> Self {
        Self {
            method: Method::default(),
            hard: HardConditions::default(),
            weights: Weights::default(),
            rho_star: 0.5,
            f: None,
            poles: None,
            seed: 1,
            objective: Objective::default(),
            noise_variance: None,
            band: [0.0, 0.0],
            qp: QpSettings::default(),
            ga: GaSettings::default(),
        }
    }
}

impl DesignSection {
    /// Check every field (prefix `design.` in messages) for a plant with
    /// `n` states.
    pub fn validate(&self, n: usize) -> Result<(), FieldError> {
        let w = self.weights.to_array();
        for (i, v) in w.iter().enumerate() {
            check_non_negative(&format!("design.weights.w{}", i + 1), &[*v])?;
        }
        check_finite("design.rho_star", &[self.rho_star])?;
        if !(0.0..1.0).contains(&self.rho_star) {
            return Err(FieldError::new(
                "design.rho_star",
                format!(
                    "must be in [0, 1) (a stable eigenvalue modulus), got {}",
                    self.rho_star
                ),
            ));
        }
        if let HardConditions::List(l) = &self.hard
            && let Some(c) = l.iter().find(|c| !(17..=21).contains(&c.number()))
        {
            {
                return Err(FieldError::new(
                    "design.hard",
                    format!(
                        "condition {c} cannot be hard: only (17)-(21) are equalities; (22)/(23) ask for a non-zero fault response, which the fitness pursues softly"
                    ),
                ));
            }
        }
        if self.objective == Objective::FaultToNoise && self.method != Method::Hybrid {
            return Err(FieldError::new(
                "design.objective",
                format!(
                    "fault_to_noise is searched over F by method hybrid; method {} has no search to steer",
                    self.method
                ),
            ));
        }
        if let Some(v) = &self.noise_variance {
            check_non_negative("design.noise_variance", v)?;
            if v.iter().all(|x| *x == 0.0) {
                return Err(FieldError::new(
                    "design.noise_variance",
                    "is zero on every sensor: a fault-to-noise ratio needs some noise",
                ));
            }
        }
        check_non_negative("design.band", &self.band)?;
        if self.band[0] > self.band[1] {
            return Err(FieldError::new(
                "design.band",
                format!("[{}, {}] is not [low, high]", self.band[0], self.band[1]),
            ));
        }
        if matches!(self.method, Method::Analytic | Method::Kinematic)
            && self.hard != HardConditions::Feasible
        {
            return Err(FieldError::new(
                "design.hard",
                format!(
                    "does not apply to method {}: its construction fixes which conditions hold; remove `hard` or choose hybrid, ga or qp",
                    self.method
                ),
            ));
        }
        if let Some(f) = &self.f {
            let m = matrix_from_rows(
                "design.F",
                f,
                (n, Some(n)),
                &format!("n x n: n = {n} states"),
            )?;
            let eigs = crate::conditions::eigenvalues(&m)
                .map_err(|e| FieldError::new("design.F", e.to_string()))?;
            let rho = crate::conditions::spectral_radius(&eigs);
            if rho >= 1.0 {
                return Err(FieldError::new(
                    "design.F",
                    format!("has spectral radius {rho:.4} >= 1: the observer would be unstable"),
                ));
            }
        }
        if let Some(p) = &self.poles {
            check_finite("design.poles", p)?;
            if self.method == Method::Kinematic {
                if p.len() != n / 2 {
                    return Err(FieldError::new(
                        "design.poles",
                        format!(
                            "method kinematic needs one pole per joint ({}), got {} (give them as `design.poles`, e.g. [0.999, 0.999])",
                            n / 2,
                            p.len()
                        ),
                    ));
                }
                if let Some(x) = p.iter().find(|x| !(0.0..1.0).contains(*x)) {
                    return Err(FieldError::new(
                        "design.poles",
                        format!(
                            "{x} is not in [0, 1): method kinematic's poles are real filter poles"
                        ),
                    ));
                }
            } else if p.len() != n {
                return Err(FieldError::new(
                    "design.poles",
                    format!("needs one pole per state ({n}), got {}", p.len()),
                ));
            }
            if let Some(x) = p.iter().find(|x| x.abs() >= 1.0) {
                return Err(FieldError::new(
                    "design.poles",
                    format!("{x} is not inside the unit circle"),
                ));
            }
        }
        self.qp
            .validate()
            .map_err(|m| FieldError::new("design.qp", m))?;
        self.ga
            .validate()
            .map_err(|m| FieldError::new("design.ga", m))?;
        Ok(())
    }

    /// The F of the `qp` method and first GA seed: `F` if given, else ρ* I
    /// of size `n`.
    pub fn initial_f(&self, n: usize) -> DMatrix<f64> {
        match &self.f {
            Some(rows) => DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j]),
            None => DMatrix::identity(n, n) * self.rho_star,
        }
    }

    /// Noise variances for `fault_to_noise` (default 0.01 per sensor).
    pub fn noise(&self, sensors: usize) -> Vec<f64> {
        self.noise_variance
            .clone()
            .unwrap_or_else(|| vec![0.01; sensors])
    }

    /// The spec's poles, else ρ* for each of `n`.
    pub fn poles_of(&self, n: usize) -> Vec<f64> {
        self.poles.clone().unwrap_or_else(|| vec![self.rho_star; n])
    }
}
