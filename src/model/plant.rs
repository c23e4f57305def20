//! The plant as the rest of the toolkit sees it, validated: the arm, its
//! controller and reference, the sampling, and the fault / disturbance
//! structure of eq. (10). [`crate::spec`] reads it from a file.

#![allow(non_snake_case)]

use super::serial_dynamics::SerialWorkspace;
use super::{
    CompensationSettings, ContinuousModel, Coulomb, DiscreteModel, Discretization, Dynamics,
    EkfSettings, ModelError, SerialArm, TwoLinkArm,
};
use crate::fields::{FieldError, check_finite};
use nalgebra::{DMatrix, DVector, Vector2};
use serde::{Deserialize, Serialize};

/// Number of states of the paper's 2-DOF arm, x = [q1, q2, dq1, dq2].
pub const N_STATES: usize = 4;
/// Number of sensors of the paper's arm: every state is measured (C = I4, eq. 9).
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
    pub fn validate(&self) -> Result<(), FieldError> {
        check_finite("reference.amplitude", &[self.amplitude])?;
        check_finite("reference.omega", &[self.omega])
    }
}

/// PID gains per joint, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct PidGains {
    /// Proportional gains.
    pub kp: DVector<f64>,
    /// Derivative gains.
    pub kd: DVector<f64>,
    /// Integral gains.
    pub ki: DVector<f64>,
}

/// A robot's joint controllers and the reference they track.
#[derive(Debug, Clone, PartialEq)]
pub struct Control {
    /// PID gains, one per joint.
    pub pid: PidGains,
    /// The joint reference q_d(t) = centre + amplitude · sin(omega · t).
    pub reference: ReferenceSpec,
    /// The reference's centre per joint (rad or m; zero unless a spec says).
    pub center: DVector<f64>,
}

/// The robot of a robot plant.
#[derive(Debug, Clone, PartialEq)]
pub enum Arm {
    /// The paper's closed-form 2-DOF arm, eq. (2).
    TwoLink(TwoLinkArm),
    /// A serial arm read from URDF.
    Serial(SerialArm),
}

/// The scratch memory of an [`Arm`]'s dynamics.
#[derive(Debug, Clone)]
pub enum ArmWorkspace {
    /// The closed form needs none.
    TwoLink,
    /// The articulated-body algorithm's (boxed: it is large, and made once
    /// per simulation).
    Serial(Box<SerialWorkspace>),
}

impl Arm {
    /// The linear model at rest at joint angles `q` (n entries).
    pub fn linearize(&self, q: &[f64]) -> Result<ContinuousModel, ModelError> {
        match self {
            Arm::TwoLink(a) => super::linearize(a, Vector2::from_column_slice(q)),
            Arm::Serial(a) => a.linearize(&DVector::from_column_slice(q)),
        }
    }
}

impl Dynamics for Arm {
    type Workspace = ArmWorkspace;

    fn workspace(&self) -> ArmWorkspace {
        match self {
            Arm::TwoLink(_) => ArmWorkspace::TwoLink,
            Arm::Serial(a) => ArmWorkspace::Serial(Box::new(a.workspace())),
        }
    }

    fn joints(&self) -> usize {
        match self {
            Arm::TwoLink(a) => a.joints(),
            Arm::Serial(a) => a.joints(),
        }
    }

    #[inline]
    fn derivative(
        &self,
        ws: &mut ArmWorkspace,
        x: &[f64],
        u: &[f64],
        coulomb: Coulomb,
        dx: &mut [f64],
    ) {
        match (self, ws) {
            (Arm::TwoLink(a), _) => a.derivative(&mut (), x, u, coulomb, dx),
            (Arm::Serial(a), ArmWorkspace::Serial(w)) => a.derivative(w, x, u, coulomb, dx),
            (Arm::Serial(a), w) => {
                *w = ArmWorkspace::Serial(Box::new(a.workspace()));
                self.derivative(w, x, u, coulomb, dx)
            }
        }
    }

    fn jacobians(&self, x: &[f64], u: &[f64], coulomb: Coulomb) -> (DMatrix<f64>, DMatrix<f64>) {
        match self {
            Arm::TwoLink(a) => a.jacobians(x, u, coulomb),
            Arm::Serial(a) => a.jacobians(x, u, coulomb),
        }
    }

    fn jacobians_into(
        &self,
        x: &[f64],
        u: &[f64],
        coulomb: Coulomb,
        a: &mut DMatrix<f64>,
        b: &mut DMatrix<f64>,
    ) {
        match self {
            Arm::TwoLink(arm) => arm.jacobians_into(x, u, coulomb, a, b),
            Arm::Serial(arm) => arm.jacobians_into(x, u, coulomb, a, b),
        }
    }

    fn two_link(&self) -> Option<&TwoLinkArm> {
        match self {
            Arm::TwoLink(a) => Some(a),
            Arm::Serial(_) => None,
        }
    }

    fn kinetic_energy(&self, x: &[f64]) -> f64 {
        match self {
            Arm::TwoLink(a) => Dynamics::kinetic_energy(a, x),
            Arm::Serial(a) => Dynamics::kinetic_energy(a, x),
        }
    }
}

/// A plant known by its linear model alone (`plant: linear`).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearPlant {
    /// The continuous model, when the spec gave one.
    pub continuous: Option<ContinuousModel>,
    /// The discrete model x(k+1) = A x + B u, y = C x.
    pub discrete: DiscreteModel,
    /// The open-loop input of its scenarios, u_i(t) = amplitude · sin(omega · t)
    /// on every input (zero by default).
    pub input: ReferenceSpec,
}

/// What a plant is.
#[derive(Debug, Clone, PartialEq)]
pub enum PlantModel {
    /// A robot arm: its state is x = [q; dq], its inputs the joint torques,
    /// and every state is measured.
    Arm(Arm),
    /// A plant given by A, B, C.
    Linear(LinearPlant),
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
    /// The robot, or the linear model.
    pub model: PlantModel,
    /// What the plant is, for messages: `the paper's 2-DOF arm`, `the URDF
    /// arm `puma560` (6 joints)`, `a linear plant (3 states, 3 sensors)`.
    pub kind: String,
    /// Smoothing width for model-based observers.
    pub coulomb_smoothing: f64,
    /// The joint controllers of a robot (a URDF spec may leave them out,
    /// and then runs no scenario).
    pub control: Option<Control>,
    /// Sampling period (s).
    pub dt: f64,
    /// Discretisation method.
    pub discretization: Discretization,
    /// Fault / disturbance structure.
    pub structure: Structure,
    /// Joint angles of the linearisation point (robots; empty otherwise).
    pub operating_q: DVector<f64>,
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

    /// Reference angle and rate of joint `j` (0-based) at time t (at rest
    /// without a controller).
    pub fn reference_at(&self, t: f64, j: usize) -> (f64, f64) {
        match &self.control {
            Some(c) => {
                let (q, dq) = c.reference.at(t);
                (c.center.get(j).copied().unwrap_or(0.0) + q, dq)
            }
            None => (0.0, 0.0),
        }
    }

    /// The robot arm, if the plant is one.
    pub fn arm(&self) -> Option<&Arm> {
        match &self.model {
            PlantModel::Arm(a) => Some(a),
            PlantModel::Linear(_) => None,
        }
    }

    /// The paper's closed-form arm, if the plant is it.
    pub fn two_link(&self) -> Option<&TwoLinkArm> {
        match self.arm() {
            Some(Arm::TwoLink(a)) => Some(a),
            _ => None,
        }
    }

    /// Number of states n.
    pub fn n_states(&self) -> usize {
        self.structure.Bf.nrows()
    }

    /// Number of sensors l.
    pub fn n_outputs(&self) -> usize {
        self.structure.Df.nrows()
    }

    /// Number of inputs m.
    pub fn n_inputs(&self) -> usize {
        match &self.model {
            PlantModel::Arm(a) => a.joints(),
            PlantModel::Linear(l) => l.discrete.B.ncols(),
        }
    }

    /// The name of state i (0-based): q1..qn, dq1..dqn for a robot,
    /// x1..xn otherwise.
    pub fn state_label(&self, i: usize) -> String {
        match &self.model {
            PlantModel::Arm(a) if i < a.joints() => format!("q{}", i + 1),
            PlantModel::Arm(a) => format!("dq{}", i + 1 - a.joints()),
            PlantModel::Linear(_) => format!("x{}", i + 1),
        }
    }

    /// What sensor i (0-based) measures, for messages: `q1`, `dq2`, or
    /// `row 3 of C`.
    pub fn sensor_meaning(&self, i: usize) -> String {
        match &self.model {
            PlantModel::Arm(_) => self.state_label(i),
            PlantModel::Linear(_) => format!("row {} of C", i + 1),
        }
    }
}

impl ReferenceSpec {
    /// amplitude · sin(omega · t) and its rate at t.
    pub fn at(&self, t: f64) -> (f64, f64) {
        let ReferenceSpec { amplitude, omega } = *self;
        (
            amplitude * (omega * t).sin(),
            amplitude * omega * (omega * t).cos(),
        )
    }
}
