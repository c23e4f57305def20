//! The plant as the rest of the toolkit sees it, validated: the arm, its
//! controller and reference, the sampling, and the fault / disturbance
//! structure of eq. (10). [`crate::spec`] reads it from a file.

#![allow(non_snake_case)]

use super::{CompensationSettings, Coulomb, EkfSettings, TwoLinkArm};
use crate::fields::{SpecError, check_finite};
use nalgebra::{DMatrix, Vector2};
use serde::{Deserialize, Serialize};

/// Number of states of the 2-DOF arm, x = [q1, q2, dq1, dq2].
pub const N_STATES: usize = 4;
/// Number of inputs (joint torques).
pub const N_INPUTS: usize = 2;
/// Number of sensors: every state is measured (C = I4, eq. 9).
pub const N_OUTPUTS: usize = 4;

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
    /// EKF baseline settings.
    pub ekf: EkfSettings,
    /// Nonlinear compensation settings.
    pub compensation: CompensationSettings,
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
