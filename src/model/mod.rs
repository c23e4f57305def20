//! Robot dynamics (eq. 1-4), their linearisation at rest (eq. 5-6) and
//! discretisation (eq. 7-9).
//!
//! The nonlinear model is behind the [`Dynamics`] trait so that simulators and
//! model-based observers (the EKF) do not depend on the particular arm;
//! [`TwoLinkArm`] is the paper's 2-DOF manipulator.

mod aba;
mod crba;
mod discretize;
mod jacobians;
mod linearize;
mod manipulator;
mod observers;
mod plant;
mod rnea;
mod serial;
pub mod spatial;
mod two_joint;

pub use aba::AbaWorkspace;
pub use discretize::{DiscreteModel, discretize, expm};
pub use linearize::{ContinuousModel, equilibrium, linearize};
pub use manipulator::TwoLinkArm;
pub use observers::{CompensationSettings, EkfResidual, EkfSettings};
pub use plant::{
    Discretization, N_INPUTS, N_OUTPUTS, N_STATES, PidGains, Plant, ReferenceSpec, Structure,
};
pub use serial::{Body, JointKind, MAX_JOINTS, SerialArm};
pub use two_joint::TwoJointArm;

use nalgebra::{Matrix4, Matrix4x2, Vector2, Vector4};

/// Failures of the model stage (linearisation, discretisation).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The requested operating point does not satisfy f(x, 0) = 0.
    #[error("operating point is not an equilibrium: |f(x_e, 0)| = {residual:e}")]
    NotAnEquilibrium {
        /// Euclidean norm of f(x_e, 0).
        residual: f64,
    },
    /// A matrix that must be finite is not.
    #[error("{what} has a non-finite entry")]
    NonFinite {
        /// Which matrix.
        what: &'static str,
    },
}

/// State x = [q1, q2, dq1, dq2] (rad, rad/s).
pub type State = Vector4<f64>;
/// Input u = [τ1, τ2] (N m).
pub type Input = Vector2<f64>;

/// How the Coulomb friction term f_s sgn(dq) is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Coulomb {
    /// The exact sign, sgn(0) = 0: the "true" robot of the simulator.
    Sign,
    /// tanh(dq / eps): a differentiable stand-in for model-based observers.
    Smooth {
        /// Width of the transition (rad/s).
        eps: f64,
    },
    /// No Coulomb friction.
    Off,
}

impl Coulomb {
    /// The friction "sign" σ(v) and its derivative dσ/dv.
    ///
    /// For the exact sign the derivative is zero wherever it exists (v ≠ 0);
    /// at v = 0 the sign jumps and has no derivative, and this returns zero
    /// there too — see [`linearize`] for what that means for the linear model.
    #[inline]
    pub fn eval(self, v: f64) -> (f64, f64) {
        match self {
            Coulomb::Sign => {
                let s = if v > 0.0 {
                    1.0
                } else if v < 0.0 {
                    -1.0
                } else {
                    0.0
                };
                (s, 0.0)
            }
            Coulomb::Smooth { eps } => {
                let th = (v / eps).tanh();
                (th, (1.0 - th * th) / eps)
            }
            Coulomb::Off => (0.0, 0.0),
        }
    }
}

/// A robot whose state follows dx/dt = f(x, u) (eq. 4).
pub trait Dynamics {
    /// f(x, u) with the given Coulomb model.
    fn derivative(&self, x: &State, u: &Input, coulomb: Coulomb) -> State;

    /// The Jacobians ∂f/∂x and ∂f/∂u at (x, u).
    fn jacobians(&self, x: &State, u: &Input, coulomb: Coulomb) -> (Matrix4<f64>, Matrix4x2<f64>);

    /// Kinetic energy ½ dqᵀ M(q) dq.
    fn kinetic_energy(&self, x: &State) -> f64;
}

/// Linearise `plant` at its operating point and discretise it per its spec.
pub fn linear_models(plant: &Plant) -> Result<(ContinuousModel, DiscreteModel), ModelError> {
    let cont = linearize(&plant.arm, plant.operating_q)?;
    let disc = discretize(&cont, plant.dt, plant.discretization)?;
    Ok((cont, disc))
}

/// A matrix as a list of rows, the file format of every matrix.
pub fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// One RK4 step of length h of dx/dt = g(t, x).
#[inline]
pub fn rk4_step(x: &State, t: f64, h: f64, g: impl Fn(f64, &State) -> State) -> State {
    let k1 = g(t, x);
    let k2 = g(t + 0.5 * h, &(x + k1 * (0.5 * h)));
    let k3 = g(t + 0.5 * h, &(x + k2 * (0.5 * h)));
    let k4 = g(t + h, &(x + k3 * h));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}
