//! The design spec file (`designs/*.yaml`): the plant as the paper states it —
//! robot parameters (Table 1), PID gains (Table 2), reference, sampling and the
//! fault / disturbance structure of eq. (10) and (30).
//!
//! Parsing is strict (`deny_unknown_fields`) and [`DesignSpec::validate`] turns
//! the raw file into a [`Plant`] whose every number is finite and every matrix
//! has the shape its role requires; errors name the field.

#![allow(non_snake_case)]

use crate::conditions::{Condition, Weights};
use crate::error::{Error, Result, SpecError};
use crate::files;
use crate::ga::GaSettings;
use crate::model::{Coulomb, TwoLinkArm};
use crate::qp::QpSettings;
use nalgebra::{DMatrix, Vector2};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Number of states of the 2-DOF arm, x = [q1, q2, dq1, dq2].
pub const N_STATES: usize = 4;
/// Number of inputs (joint torques).
pub const N_INPUTS: usize = 2;
/// Number of sensors: every state is measured (C = I4, eq. 9).
pub const N_OUTPUTS: usize = 4;

/// The raw design spec as written in YAML.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSpec {
    /// Robot parameters (Table 1).
    pub robot: RobotSpec,
    /// PID gains (Table 2).
    pub controller: ControllerSpec,
    /// Joint reference q_d(t) = amplitude · sin(omega · t) for both joints.
    pub reference: ReferenceSpec,
    /// Sampling period and discretisation method (eq. 7-9).
    pub sampling: SamplingSpec,
    /// Fault and disturbance structure (eq. 10, 30).
    pub structure: StructureSpec,
    /// Operating point of the linearisation (default: the rest pose q = 0).
    #[serde(default)]
    pub linearization: LinearizationSpec,
    /// Observer design settings (all optional).
    #[serde(default)]
    pub design: DesignSection,
    /// Settings of the EKF baseline (all optional).
    #[serde(default)]
    pub ekf: crate::observer::EkfSettings,
    /// Settings of the nonlinear compensation of observers (all optional).
    #[serde(default)]
    pub compensation: crate::observer::CompensationSettings,
}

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
pub enum HardSpec {
    /// Every condition of (17)-(21) that can hold with a fault response.
    #[default]
    Feasible,
    /// None: every term of (24) is weighted least squares ((17) still holds through J = T B).
    None,
    /// An explicit list of conditions from (17)-(21).
    List(Vec<Condition>),
}

impl Serialize for HardSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            HardSpec::Feasible => s.serialize_str("feasible"),
            HardSpec::None => s.serialize_str("none"),
            HardSpec::List(v) => v.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for HardSpec {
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
            Raw::Name(n) if n == "feasible" => Ok(HardSpec::Feasible),
            Raw::Name(n) if n == "none" => Ok(HardSpec::None),
            Raw::Name(n) => Err(serde::de::Error::custom(format!(
                "hard must be {want}, got `{n}`"
            ))),
            Raw::List(v) => v
                .into_iter()
                .map(Condition::try_from)
                .collect::<std::result::Result<Vec<_>, _>>()
                .map(HardSpec::List)
                .map_err(|e| serde::de::Error::custom(format!("hard: {e}"))),
        }
    }
}

impl std::str::FromStr for HardSpec {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "feasible" => Ok(HardSpec::Feasible),
            "none" => Ok(HardSpec::None),
            list => list
                .split(',')
                .map(|c| {
                    let n = c.trim().parse::<u8>().map_err(|_| {
                        format!("`{list}` is not feasible, none or a list like 17,20,21")
                    })?;
                    Condition::try_from(n).map_err(|e| format!("`{list}`: {e}"))
                })
                .collect::<std::result::Result<Vec<_>, _>>()
                .map(HardSpec::List),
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
    pub hard: HardSpec,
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
            hard: HardSpec::default(),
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
    /// Check every field (prefix `design.` in messages).
    pub fn validate(&self) -> Result<(), SpecError> {
        let w = self.weights.to_array();
        for (i, v) in w.iter().enumerate() {
            check_non_negative(&format!("design.weights.w{}", i + 1), &[*v])?;
        }
        check_finite("design.rho_star", &[self.rho_star])?;
        if !(0.0..1.0).contains(&self.rho_star) {
            return Err(SpecError::new(
                "design.rho_star",
                format!(
                    "must be in [0, 1) (a stable eigenvalue modulus), got {}",
                    self.rho_star
                ),
            ));
        }
        if let HardSpec::List(l) = &self.hard
            && let Some(c) = l.iter().find(|c| !(17..=21).contains(&c.number()))
        {
            {
                return Err(SpecError::new(
                    "design.hard",
                    format!(
                        "condition {c} cannot be hard: only (17)-(21) are equalities; (22)/(23) ask for a non-zero fault response, which the fitness pursues softly"
                    ),
                ));
            }
        }
        if self.objective == Objective::FaultToNoise && self.method != Method::Hybrid {
            return Err(SpecError::new(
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
                return Err(SpecError::new(
                    "design.noise_variance",
                    "is zero on every sensor: a fault-to-noise ratio needs some noise",
                ));
            }
        }
        check_non_negative("design.band", &self.band)?;
        if self.band[0] > self.band[1] {
            return Err(SpecError::new(
                "design.band",
                format!("[{}, {}] is not [low, high]", self.band[0], self.band[1]),
            ));
        }
        if matches!(self.method, Method::Analytic | Method::Kinematic)
            && self.hard != HardSpec::Feasible
        {
            return Err(SpecError::new(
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
                (N_STATES, Some(N_STATES)),
                "n x n: n = 4 states",
            )?;
            let eigs = crate::conditions::eigenvalues(&m)
                .map_err(|e| SpecError::new("design.F", e.to_string()))?;
            let rho = crate::conditions::spectral_radius(&eigs);
            if rho >= 1.0 {
                return Err(SpecError::new(
                    "design.F",
                    format!("has spectral radius {rho:.4} >= 1: the observer would be unstable"),
                ));
            }
        }
        if let Some(p) = &self.poles {
            check_finite("design.poles", p)?;
            if self.method == Method::Kinematic {
                if p.len() != N_STATES / 2 {
                    return Err(SpecError::new(
                        "design.poles",
                        format!(
                            "method kinematic needs one pole per joint ({}), got {} (give them with --poles, e.g. --poles 0.999,0.999)",
                            N_STATES / 2,
                            p.len()
                        ),
                    ));
                }
                if let Some(x) = p.iter().find(|x| !(0.0..1.0).contains(*x)) {
                    return Err(SpecError::new(
                        "design.poles",
                        format!(
                            "{x} is not in [0, 1): method kinematic's poles are real filter poles"
                        ),
                    ));
                }
            } else if p.len() != N_STATES {
                return Err(SpecError::new(
                    "design.poles",
                    format!("needs one pole per state ({N_STATES}), got {}", p.len()),
                ));
            }
            if let Some(x) = p.iter().find(|x| x.abs() >= 1.0) {
                return Err(SpecError::new(
                    "design.poles",
                    format!("{x} is not inside the unit circle"),
                ));
            }
        }
        self.qp
            .validate()
            .map_err(|m| SpecError::new("design.qp", m))?;
        self.ga
            .validate()
            .map_err(|m| SpecError::new("design.ga", m))?;
        Ok(())
    }

    /// The F of the `qp` method and first GA seed: `F` if given, else ρ* I.
    pub fn initial_f(&self) -> DMatrix<f64> {
        match &self.f {
            Some(rows) => DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j]),
            None => DMatrix::identity(N_STATES, N_STATES) * self.rho_star,
        }
    }

    /// Noise variances for `fault_to_noise` (default 0.01 per sensor).
    pub fn noise(&self, sensors: usize) -> Vec<f64> {
        self.noise_variance
            .clone()
            .unwrap_or_else(|| vec![0.01; sensors])
    }

    /// The poles of the `analytic` method.
    pub fn poles(&self) -> Vec<f64> {
        self.poles_of(N_STATES)
    }

    /// The spec's poles, else ρ* for each of `n`.
    pub fn poles_of(&self, n: usize) -> Vec<f64> {
        self.poles.clone().unwrap_or_else(|| vec![self.rho_star; n])
    }
}

/// Robot parameters of eq. (2) and Table 1.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Inertia parameters p1, p2, p3 (kg m²).
    pub p: [f64; 3],
    /// Viscous friction coefficients f_d1, f_d2 (N m s).
    pub fd: [f64; 2],
    /// Coulomb friction levels f_s1, f_s2 (N m).
    pub fs: [f64; 2],
    /// Width ε (rad/s) of the smoothed Coulomb term tanh(dq/ε) used by model-based
    /// observers such as the EKF. The simulated "true" robot always uses sgn(dq).
    #[serde(default = "default_coulomb_smoothing")]
    pub coulomb_smoothing: f64,
}

fn default_coulomb_smoothing() -> f64 {
    0.01
}

/// Gains of the two joint PID controllers (Table 2).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Proportional gains K_p1, K_p2.
    pub kp: [f64; 2],
    /// Derivative gains K_d1, K_d2.
    pub kd: [f64; 2],
    /// Integral gains K_i1, K_i2.
    pub ki: [f64; 2],
}

/// The sinusoidal joint reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// Amplitude (rad).
    pub amplitude: f64,
    /// Angular frequency (rad/s).
    pub omega: f64,
}

impl ReferenceSpec {
    /// Check it (a spec's `reference:` section, or a scenario's override).
    pub fn validate(&self) -> Result<(), SpecError> {
        check_finite("reference.amplitude", &[self.amplitude])?;
        check_finite("reference.omega", &[self.omega])
    }
}

/// How the continuous linear model is discretised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Discretization {
    /// Forward Euler, eq. (7)-(8): A = I + A_c Δt, B = B_c Δt.
    Euler,
    /// Exact zero-order hold through the exponential of [[A_c, B_c], [0, 0]] Δt.
    Zoh,
}

impl std::fmt::Display for Discretization {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Discretization::Euler => "euler",
            Discretization::Zoh => "zoh",
        })
    }
}

/// Sampling settings.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplingSpec {
    /// Sampling period Δt (s) of controller, sensors and observers.
    pub dt: f64,
    /// Discretisation of the linear model.
    #[serde(default = "default_discretization")]
    pub discretization: Discretization,
}

fn default_discretization() -> Discretization {
    Discretization::Euler
}

/// Fault and disturbance matrices of eq. (10), as lists of rows.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StructureSpec {
    /// Fault entry into the state equation (n × r).
    #[serde(rename = "Bf")]
    pub bf: Vec<Vec<f64>>,
    /// Fault entry into the output equation (l × r).
    #[serde(rename = "Df")]
    pub df: Vec<Vec<f64>>,
    /// Disturbance entry into the state equation (n × j).
    #[serde(rename = "Bd")]
    pub bd: Vec<Vec<f64>>,
    /// Disturbance entry into the output equation (l × j).
    #[serde(rename = "Dd")]
    pub dd: Vec<Vec<f64>>,
}

/// Operating point of the linearisation: joint angles; velocities are zero.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearizationSpec {
    /// Joint angles q (rad) of the rest pose to linearise at.
    #[serde(default)]
    pub q: [f64; 2],
}

/// PID gains, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gains.
    pub kp: Vector2<f64>,
    /// Derivative gains.
    pub kd: Vector2<f64>,
    /// Integral gains.
    pub ki: Vector2<f64>,
}

/// The fault / disturbance structure of eq. (10), validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    /// n × r.
    pub Bf: DMatrix<f64>,
    /// l × r.
    pub Df: DMatrix<f64>,
    /// n × j.
    pub Bd: DMatrix<f64>,
    /// l × j.
    pub Dd: DMatrix<f64>,
}

impl Structure {
    /// Number of faults r.
    pub fn n_faults(&self) -> usize {
        self.Df.ncols()
    }
    /// Number of disturbances j.
    pub fn n_disturbances(&self) -> usize {
        self.Bd.ncols()
    }
}

/// A validated plant: everything the model, simulator and observers need.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    /// The nonlinear arm of eq. (1)-(4).
    pub arm: TwoLinkArm,
    /// Smoothing width for model-based observers.
    pub coulomb_smoothing: f64,
    /// Controller gains.
    pub pid: PidGains,
    /// Reference amplitude and frequency.
    pub reference: ReferenceSpec,
    /// Sampling period (s).
    pub dt: f64,
    /// Discretisation method.
    pub discretization: Discretization,
    /// Fault / disturbance structure.
    pub structure: Structure,
    /// Joint angles of the linearisation point.
    pub operating_q: Vector2<f64>,
    /// Observer design settings.
    pub design: DesignSection,
    /// EKF baseline settings.
    pub ekf: crate::observer::EkfSettings,
    /// Nonlinear compensation settings.
    pub compensation: crate::observer::CompensationSettings,
}

impl Plant {
    /// The Coulomb model an observer should use (smoothed sign).
    pub fn observer_coulomb(&self) -> Coulomb {
        Coulomb::Smooth {
            eps: self.coulomb_smoothing,
        }
    }

    /// Reference angle and rate at time t.
    pub fn reference_at(&self, t: f64) -> (f64, f64) {
        let ReferenceSpec { amplitude, omega } = self.reference;
        (
            amplitude * (omega * t).sin(),
            amplitude * omega * (omega * t).cos(),
        )
    }
}

/// A number for a message: as written for ordinary sizes, in scientific
/// notation when it would take dozens of digits (1e308, 1e-300).
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Reject non-finite numbers, naming the field.
pub fn check_finite(field: &str, values: &[f64]) -> Result<(), SpecError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) if values.len() == 1 => Err(SpecError::new(
            field,
            format!("must be a finite number, got {}", num(values[i])),
        )),
        Some(i) => Err(SpecError::new(
            format!("{field}[{i}]"),
            format!("must be a finite number, got {}", num(values[i])),
        )),
    }
}

/// Reject negative (or non-finite) numbers, naming the field.
pub fn check_non_negative(field: &str, values: &[f64]) -> Result<(), SpecError> {
    check_finite(field, values)?;
    match values.iter().position(|v| *v < 0.0) {
        None => Ok(()),
        Some(i) => Err(SpecError::new(
            if values.len() == 1 {
                field.to_string()
            } else {
                format!("{field}[{i}]")
            },
            format!("must not be negative, got {}", num(values[i])),
        )),
    }
}

/// Turn a list of rows into a matrix of the expected shape.
///
/// `rows_role` / `cols_role` describe where the expected dimensions come from,
/// so that the message says why the shape is required.
pub fn matrix_from_rows(
    field: &str,
    rows: &[Vec<f64>],
    expected: (usize, Option<usize>),
    role: &str,
) -> Result<DMatrix<f64>, SpecError> {
    let nrows = rows.len();
    let ncols = rows.first().map_or(0, Vec::len);
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        return Err(SpecError::new(
            field,
            format!(
                "row {} has {} entries but row 1 has {ncols}: a matrix is a list of rows of equal length",
                i + 1,
                r.len()
            ),
        ));
    }
    let (er, ec) = expected;
    let shape_ok = nrows == er && ec.is_none_or(|c| c == ncols) && ncols > 0;
    if !shape_ok {
        let want = match ec {
            Some(c) => format!("{er}x{c}"),
            None if ncols > 0 => format!("{er}x{ncols}"),
            None => format!("{er}xk with k >= 1"),
        };
        return Err(SpecError::new(
            field,
            format!("has shape {nrows}x{ncols} but must be {want} ({role})"),
        ));
    }
    for (i, r) in rows.iter().enumerate() {
        for (j, v) in r.iter().enumerate() {
            if !v.is_finite() {
                return Err(SpecError::new(
                    format!("{field}[{}][{}]", i + 1, j + 1),
                    format!("must be a finite number, got {v}"),
                ));
            }
        }
    }
    Ok(DMatrix::from_fn(nrows, ncols, |i, j| rows[i][j]))
}

impl DesignSpec {
    /// Read and validate a design spec file.
    pub fn load(path: &Path) -> Result<Plant> {
        let text = files::read_to_string(path)?;
        let spec: DesignSpec = files::parse_yaml(&text, path)?;
        spec.validate().map_err(|source| Error::Invalid {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Check every number and shape and build the [`Plant`].
    pub fn validate(&self) -> Result<Plant, SpecError> {
        let r = &self.robot;
        check_non_negative("robot.p", &r.p)?;
        check_non_negative("robot.fd", &r.fd)?;
        check_non_negative("robot.fs", &r.fs)?;
        check_finite("robot.coulomb_smoothing", &[r.coulomb_smoothing])?;
        if r.coulomb_smoothing <= 0.0 {
            return Err(SpecError::new(
                "robot.coulomb_smoothing",
                format!("must be positive, got {}", r.coulomb_smoothing),
            ));
        }
        let [p1, p2, p3] = r.p;
        // det M(q) = p1 p2 - p2² - p3² cos²(q2): positive for every q iff this is.
        // Written so that an overflow (NaN or ∞) fails the test too.
        let det_min = p1 * p2 - p2 * p2 - p3 * p3;
        if !(p2 > 0.0 && det_min > 0.0 && det_min.is_finite()) {
            return Err(SpecError::new(
                "robot.p",
                format!(
                    "the inertia matrix M(q) is not positive definite for every q: need p2 > 0 and p1·p2 − p2² − p3² > 0 (and finite), got p2 = {}, p1·p2 − p2² − p3² = {}",
                    num(p2),
                    num(det_min)
                ),
            ));
        }
        let c = &self.controller;
        check_non_negative("controller.kp", &c.kp)?;
        check_non_negative("controller.kd", &c.kd)?;
        check_non_negative("controller.ki", &c.ki)?;
        self.reference.validate()?;
        check_finite("sampling.dt", &[self.sampling.dt])?;
        if self.sampling.dt <= 0.0 {
            return Err(SpecError::new(
                "sampling.dt",
                format!("must be positive, got {}", self.sampling.dt),
            ));
        }
        check_finite("linearization.q", &self.linearization.q)?;
        self.design.validate()?;
        self.ekf.validate().map_err(|m| SpecError::new("ekf", m))?;
        self.compensation.validate("compensation")?;

        let s = &self.structure;
        let Df = matrix_from_rows(
            "structure.Df",
            &s.df,
            (N_OUTPUTS, None),
            "l x r: l = 4 sensors, r faults",
        )?;
        let r_faults = Df.ncols();
        let Bf = matrix_from_rows(
            "structure.Bf",
            &s.bf,
            (N_STATES, Some(r_faults)),
            &format!("n x r: n = 4 states, r = {r_faults} faults from Df"),
        )?;
        let Bd = matrix_from_rows(
            "structure.Bd",
            &s.bd,
            (N_STATES, None),
            "n x j: n = 4 states, j disturbances",
        )?;
        let j = Bd.ncols();
        let Dd = matrix_from_rows(
            "structure.Dd",
            &s.dd,
            (N_OUTPUTS, Some(j)),
            &format!("l x j: l = 4 sensors, j = {j} disturbances from Bd"),
        )?;

        for (field, m) in [
            ("structure.Bf", &Bf),
            ("structure.Df", &Df),
            ("structure.Bd", &Bd),
            ("structure.Dd", &Dd),
        ] {
            check_squares(field, m)?;
        }

        let plant = Plant {
            arm: TwoLinkArm::new(r.p, r.fd, r.fs),
            coulomb_smoothing: r.coulomb_smoothing,
            pid: PidGains {
                kp: Vector2::from(c.kp),
                kd: Vector2::from(c.kd),
                ki: Vector2::from(c.ki),
            },
            reference: self.reference,
            dt: self.sampling.dt,
            discretization: self.sampling.discretization,
            structure: Structure { Bf, Df, Bd, Dd },
            operating_q: Vector2::from(self.linearization.q),
            design: self.design.clone(),
            ekf: self.ekf,
            compensation: self.compensation,
        };
        // Derived quantities must be finite too: huge but finite parameters
        // can overflow in M(q)⁻¹, A_c or the discretisation.
        let (cont, disc) = crate::model::linear_models(&plant)
            .map_err(|e| SpecError::new("robot", format!("the linear model is unusable: {e}")))?;
        for (what, m) in [
            ("A_c", &cont.Ac),
            ("B_c", &cont.Bc),
            ("A", &disc.A),
            ("B", &disc.B),
        ] {
            check_squares("robot", m).map_err(|e| {
                SpecError::new(
                    "robot",
                    format!("{what} of the linear model: {}", e.message),
                )
            })?;
        }
        Ok(plant)
    }
}

/// Reject a matrix whose squared entries overflow: the design squares them
/// (least squares, ranks), so ‖M‖²_F must be a finite number.
pub fn check_squares(field: &str, m: &DMatrix<f64>) -> Result<(), SpecError> {
    let sq = m.iter().map(|v| v * v).sum::<f64>();
    if sq.is_finite() {
        Ok(())
    } else {
        Err(SpecError::new(
            field,
            format!(
                "has entries too large to compute with (largest |entry| {:e}; their squares overflow)",
                m.amax()
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ragged_matrix_is_rejected_with_row_number() {
        let rows = vec![vec![1.0, 0.0], vec![1.0]];
        let e = matrix_from_rows("structure.Bd", &rows, (2, None), "x").unwrap_err();
        assert_eq!(e.field, "structure.Bd");
        assert!(e.message.contains("row 2 has 1 entries"), "{e}");
    }

    #[test]
    fn wrong_shape_names_both_shapes() {
        let rows = vec![vec![1.0, 0.0]; 3];
        let e = matrix_from_rows("structure.Bd", &rows, (4, Some(2)), "n x j").unwrap_err();
        assert!(
            e.message.contains("3x2") && e.message.contains("4x2"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_entry_is_located() {
        let rows = vec![vec![1.0, f64::NAN], vec![0.0, 1.0]];
        let e = matrix_from_rows("structure.Df", &rows, (2, None), "x").unwrap_err();
        assert_eq!(e.field, "structure.Df[1][2]");
    }
}
