//! The design spec file (`designs/*.yaml`): the plant as the paper states it —
//! robot parameters (Table 1), PID gains (Table 2), reference, sampling and the
//! fault / disturbance structure of eq. (10) and (30).
//!
//! Parsing is strict (`deny_unknown_fields`) and [`DesignSpec::validate`] turns
//! the raw file into a [`Plant`] whose every number is finite and every matrix
//! has the shape its role requires; errors name the field.

#![allow(non_snake_case)]

pub mod init;
mod models;

use crate::fields::{
    FieldError, check_finite, check_non_negative, check_squares, matrix_from_rows, num,
};
use crate::files::Result;
use crate::limits::MAX_STRUCTURE_COLUMNS;
use crate::model::{
    Arm, CompensationSettings, Control, Discretization, EkfSettings, N_OUTPUTS, N_STATES, PidGains,
    Plant, PlantModel, ReferenceSpec, Structure, TwoLinkArm,
};
use crate::settings::DesignSection;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A validated spec: the plant, and the settings for designing observers
/// for it.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The plant: arm, controller, sampling, structure.
    pub plant: Plant,
    /// The `design:` section.
    pub design: DesignSection,
}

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
    pub ekf: EkfSettings,
    /// Settings of the nonlinear compensation of observers (all optional).
    #[serde(default)]
    pub compensation: CompensationSettings,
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

pub(crate) fn default_coulomb_smoothing() -> f64 {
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

/// Fault and disturbance matrices of eq. (10), as lists of rows, or
/// shorthands for the usual structures of an arm.
///
/// ```yaml
/// structure:
///   faults: sensors              # or Bf and Df
///   disturbances: joint_torques  # or Bd and Dd
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StructureSpec {
    /// Which sensors can fail, instead of `Bf` and `Df`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<FaultShorthand>,
    /// Where the disturbances enter, instead of `Bd` and `Dd`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbances: Option<DisturbanceShorthand>,
    /// Fault entry into the state equation (n × r).
    #[serde(rename = "Bf", default, skip_serializing_if = "Option::is_none")]
    pub bf: Option<Vec<Vec<f64>>>,
    /// Fault entry into the output equation (l × r).
    #[serde(rename = "Df", default, skip_serializing_if = "Option::is_none")]
    pub df: Option<Vec<Vec<f64>>>,
    /// Disturbance entry into the state equation (n × j).
    #[serde(rename = "Bd", default, skip_serializing_if = "Option::is_none")]
    pub bd: Option<Vec<Vec<f64>>>,
    /// Disturbance entry into the output equation (l × j).
    #[serde(rename = "Dd", default, skip_serializing_if = "Option::is_none")]
    pub dd: Option<Vec<Vec<f64>>>,
}

/// Sensor faults by shorthand: an additive fault on each sensor named
/// (`Df` its columns of the identity, `Bf = 0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultShorthand {
    /// Every sensor.
    Sensors,
    /// An arm's joint position sensors (the first half of y = [q; q̇]).
    JointPositions,
    /// An arm's joint rate sensors (the second half of y = [q; q̇]).
    JointRates,
}

/// Disturbances by shorthand, one per joint of an arm with x = [q; q̇].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceShorthand {
    /// An unknown torque on each joint: `Bd = [0; I]`, whose span is the
    /// input matrix's (M(q) is invertible).
    JointTorques,
    /// An unknown rate on each joint angle, as the paper's `B_d` for the
    /// 2-DOF arm: `Bd = [I; 0]`.
    JointPositions,
}

/// Operating point of the linearisation: joint angles; velocities are zero.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearizationSpec {
    /// Joint angles q (rad) of the rest pose to linearise at.
    #[serde(default)]
    pub q: [f64; 2],
}

impl DesignSpec {
    /// Read and validate a design spec file of any plant kind: the paper's
    /// closed-form arm (this schema), a URDF arm (`robot: {urdf: …}`) or a
    /// linear plant (`plant: linear`).
    ///
    /// ```
    /// let spec = uio_fdi::spec::DesignSpec::load("designs/manipulator-2dof.yaml".as_ref())?;
    /// assert_eq!((spec.plant.n_states(), spec.plant.n_outputs()), (4, 4));
    /// assert_eq!(spec.plant.dt, 0.01);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn load(path: &Path) -> Result<Spec> {
        models::load(path)
    }

    /// Check every number and shape and build the [`Plant`] and its design
    /// settings.
    pub fn validate(&self) -> Result<Spec, FieldError> {
        let r = &self.robot;
        check_non_negative("robot.p", &r.p)?;
        check_non_negative("robot.fd", &r.fd)?;
        check_non_negative("robot.fs", &r.fs)?;
        check_finite("robot.coulomb_smoothing", &[r.coulomb_smoothing])?;
        if r.coulomb_smoothing <= 0.0 {
            return Err(FieldError::new(
                "robot.coulomb_smoothing",
                format!("must be positive, got {}", r.coulomb_smoothing),
            ));
        }
        let [p1, p2, p3] = r.p;
        // det M(q) = p1 p2 - p2² - p3² cos²(q2): positive for every q iff this is.
        // Written so that an overflow (NaN or ∞) fails the test too.
        let det_min = p1 * p2 - p2 * p2 - p3 * p3;
        if !(p2 > 0.0 && det_min > 0.0 && det_min.is_finite()) {
            return Err(FieldError::new(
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
        self.sampling.validate()?;
        check_finite("linearization.q", &self.linearization.q)?;
        self.design.validate(N_STATES)?;
        self.ekf.validate().map_err(|m| FieldError::new("ekf", m))?;
        if self.ekf.process_noise.len() != N_STATES {
            return Err(FieldError::new(
                "ekf.process_noise",
                format!(
                    "has {} entries; the arm has {N_STATES} states (q1, q2, dq1, dq2)",
                    self.ekf.process_noise.len()
                ),
            ));
        }
        self.compensation.validate("compensation")?;

        let structure = self.structure.validate(N_STATES, N_OUTPUTS, true)?;

        let plant = Plant {
            model: PlantModel::Arm(Arm::TwoLink(TwoLinkArm::new(r.p, r.fd, r.fs))),
            kind: "the paper's closed-form 2-DOF arm".into(),
            coulomb_smoothing: r.coulomb_smoothing,
            control: Some(Control {
                pid: PidGains {
                    kp: DVector::from_column_slice(&c.kp),
                    kd: DVector::from_column_slice(&c.kd),
                    ki: DVector::from_column_slice(&c.ki),
                },
                reference: self.reference,
                center: DVector::zeros(2),
            }),
            dt: self.sampling.dt,
            discretization: self.sampling.discretization,
            structure,
            operating_q: DVector::from_column_slice(&self.linearization.q),
            ekf: self.ekf.clone(),
            compensation: self.compensation,
        };
        // Derived quantities must be finite too: huge but finite parameters
        // can overflow in M(q)⁻¹, A_c or the discretisation.
        let (cont, disc) = crate::model::linear_models(&plant)
            .map_err(|e| FieldError::new("robot", format!("the linear model is unusable: {e}")))?;
        check_linear_model(
            "robot",
            &[
                ("A_c", &cont.Ac),
                ("B_c", &cont.Bc),
                ("A", &disc.A),
                ("B", &disc.B),
            ],
        )?;
        Ok(Spec {
            plant,
            design: self.design.clone(),
        })
    }
}

impl SamplingSpec {
    /// Check the sampling period.
    pub(crate) fn validate(&self) -> std::result::Result<(), FieldError> {
        check_finite("sampling.dt", &[self.dt])?;
        if self.dt <= 0.0 {
            return Err(FieldError::new(
                "sampling.dt",
                format!("must be positive, got {}", self.dt),
            ));
        }
        Ok(())
    }
}

impl StructureSpec {
    /// The structure's four matrices for `n` states and `l` sensors, each
    /// checked for its shape, size and finite squares.
    pub(crate) fn validate(
        &self,
        n: usize,
        l: usize,
        arm: bool,
    ) -> std::result::Result<Structure, FieldError> {
        let (df, bf) = self.fault_rows(n, l, arm)?;
        let (bd, dd) = self.disturbance_rows(n, l, arm)?;
        let Df = matrix_from_rows(
            "structure.Df",
            &df,
            (l, None),
            &format!("l x r: l = {l} sensors, r faults"),
        )?;
        check_columns("structure.Df", &Df, "faults")?;
        let r = Df.ncols();
        let Bf = matrix_from_rows(
            "structure.Bf",
            &bf,
            (n, Some(r)),
            &format!("n x r: n = {n} states, r = {r} faults from Df"),
        )?;
        let Bd = matrix_from_rows(
            "structure.Bd",
            &bd,
            (n, None),
            &format!("n x j: n = {n} states, j disturbances"),
        )?;
        check_columns("structure.Bd", &Bd, "disturbances")?;
        let j = Bd.ncols();
        let Dd = matrix_from_rows(
            "structure.Dd",
            &dd,
            (l, Some(j)),
            &format!("l x j: l = {l} sensors, j = {j} disturbances from Bd"),
        )?;
        for (field, m) in [
            ("structure.Bf", &Bf),
            ("structure.Df", &Df),
            ("structure.Bd", &Bd),
            ("structure.Dd", &Dd),
        ] {
            check_squares(field, m)?;
        }
        Ok(Structure { Bf, Df, Bd, Dd })
    }

    /// `Df` and `Bf`, as written or from the shorthand.
    fn fault_rows(
        &self,
        n: usize,
        l: usize,
        arm: bool,
    ) -> std::result::Result<(Rows, Rows), FieldError> {
        let need = "needs the faults: `faults: sensors` (or joint_positions, joint_rates), or the matrices Df and Bf";
        let f = match written_or(
            self.faults,
            [&self.df, &self.bf],
            "faults",
            "Df and Bf",
            need,
        )? {
            Ok(written) => return Ok(written),
            Err(f) => f,
        };
        let joints = match f {
            FaultShorthand::Sensors => 0,
            _ => arm_joints(n, l, arm, "structure.faults")?,
        };
        let sensors = f.sensors(l, joints);
        let df = (0..l)
            .map(|i| sensors.iter().map(|&s| unit(s == i)).collect())
            .collect();
        Ok((df, vec![vec![0.0; sensors.len()]; n]))
    }

    /// `Bd` and `Dd`, as written or from the shorthand.
    fn disturbance_rows(
        &self,
        n: usize,
        l: usize,
        arm: bool,
    ) -> std::result::Result<(Rows, Rows), FieldError> {
        let need = "needs the disturbances: `disturbances: joint_torques` (or joint_positions), or the matrices Bd and Dd";
        let d = match written_or(
            self.disturbances,
            [&self.bd, &self.dd],
            "disturbances",
            "Bd and Dd",
            need,
        )? {
            Ok(written) => return Ok(written),
            Err(d) => d,
        };
        let k = arm_joints(n, l, arm, "structure.disturbances")?;
        let first = match d {
            DisturbanceShorthand::JointPositions => 0,
            DisturbanceShorthand::JointTorques => k,
        };
        let bd = (0..n)
            .map(|i| (0..k).map(|j| unit(i == first + j)).collect())
            .collect();
        Ok((bd, vec![vec![0.0; k]; l]))
    }
}

impl FaultShorthand {
    /// The sensors (0-based) it lets fail among `l`; for the joint
    /// shorthands, of an arm of `joints` joints with y = [q; q̇].
    pub fn sensors(self, l: usize, joints: usize) -> Vec<usize> {
        match self {
            FaultShorthand::Sensors => (0..l).collect(),
            FaultShorthand::JointPositions => (0..joints).collect(),
            FaultShorthand::JointRates => (joints..2 * joints).collect(),
        }
    }
}

/// Exactly one of a shorthand (`Err`: to be expanded) and the pair of
/// matrices it stands for (`Ok`: as written); `need` says what is missing
/// when neither is given.
fn written_or<S: Copy>(
    short: Option<S>,
    [a, b]: [&Option<Rows>; 2],
    key: &str,
    matrices: &str,
    need: &str,
) -> std::result::Result<std::result::Result<(Rows, Rows), S>, FieldError> {
    match (short, a, b) {
        (None, Some(a), Some(b)) => Ok(Ok((a.clone(), b.clone()))),
        (None, _, _) => Err(FieldError::new("structure", need)),
        (Some(s), None, None) => Ok(Err(s)),
        (Some(_), _, _) => Err(FieldError::new(
            format!("structure.{key}"),
            format!("is a shorthand for {matrices}: give one or the other"),
        )),
    }
}

/// Refuse a linear model whose matrices overflow when squared (huge but
/// finite parameters can overflow in M(q)⁻¹, A_c or the discretisation);
/// `field` names the spec section they came from.
pub(crate) fn check_linear_model(
    field: &str,
    ms: &[(&str, &nalgebra::DMatrix<f64>)],
) -> std::result::Result<(), FieldError> {
    for (name, m) in ms {
        check_squares(field, m).map_err(|e| {
            FieldError::new(field, format!("{name} of the linear model: {}", e.message))
        })?;
    }
    Ok(())
}

/// Refuse a structure matrix with more columns (faults or disturbances)
/// than [`MAX_STRUCTURE_COLUMNS`]: the analysis compares every pair.
/// A matrix as a list of rows.
type Rows = Vec<Vec<f64>>;

/// 1 where an identity has a one.
fn unit(one: bool) -> f64 {
    if one { 1.0 } else { 0.0 }
}

/// The joints of an arm whose states and sensors are [q; q̇]: the
/// shorthands that name joints need one.
fn arm_joints(
    n: usize,
    l: usize,
    arm: bool,
    field: &str,
) -> std::result::Result<usize, FieldError> {
    if arm && n.is_multiple_of(2) && n == l && n > 0 {
        return Ok(n / 2);
    }
    Err(FieldError::new(
        field,
        format!(
            "names joints, so it needs an arm whose {n} states and {l} sensors are its joint positions and rates"
        ),
    ))
}

fn check_columns(
    field: &str,
    m: &nalgebra::DMatrix<f64>,
    what: &str,
) -> std::result::Result<(), FieldError> {
    if m.ncols() > MAX_STRUCTURE_COLUMNS {
        return Err(FieldError::new(
            field,
            format!(
                "has {} columns ({what}); at most {MAX_STRUCTURE_COLUMNS} are supported (the analysis compares every pair)",
                m.ncols()
            ),
        ));
    }
    Ok(())
}
