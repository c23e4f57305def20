//! Linearisation at rest, eq. (5)-(6).

#![allow(non_snake_case)]

use super::ModelError;
use super::{Coulomb, Input, State, TwoLinkArm};
use nalgebra::{DMatrix, DVector, Vector2};

/// The continuous-time linear model dx/dt = A_c x + B_c u of eq. (5).
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousModel {
    /// A_c = ∂f/∂x at the equilibrium (n × n).
    pub Ac: DMatrix<f64>,
    /// B_c = ∂f/∂u at the equilibrium (n × m).
    pub Bc: DMatrix<f64>,
    /// The equilibrium x_e = [q_e; 0].
    pub x_e: DVector<f64>,
    /// The input that holds it, u_e: zero for the paper's arm, the gravity
    /// torques g(q_e) for an arm under gravity.
    pub u_e: DVector<f64>,
}

/// The equilibrium x_e of f(x, 0) = 0 at the joint angles `q`.
///
/// The first two rows of f are the velocities, so f(x, 0) = 0 forces dq = 0;
/// the last two are M⁻¹(−C(q, 0)), and C(q, 0) = 0 for every q because the
/// paper's arm has no gravity term and sgn(0) = 0. The equilibria are
/// therefore the whole set {(q, 0)}; the paper's x_e = 0 is the rest pose
/// q = 0. This returns (q, 0) after checking f(x_e, 0) = 0 numerically, so a
/// model with gravity added would be caught here rather than silently
/// linearised away from an equilibrium.
pub fn equilibrium(robot: &TwoLinkArm, q: Vector2<f64>) -> Result<State, ModelError> {
    let x_e = State::new(q.x, q.y, 0.0, 0.0);
    let residual = robot.rate(&x_e, &Input::zeros(), Coulomb::Sign).norm();
    if residual.is_finite() && residual <= 1e-12 {
        Ok(x_e)
    } else {
        Err(ModelError::NotAnEquilibrium { residual })
    }
}

/// A_c and B_c at the equilibrium with joint angles `q` (eq. 6).
///
/// **The Coulomb term.** f_s sgn(dq) is piecewise constant: its derivative is
/// zero wherever it exists (dq ≠ 0) and it does not exist at dq = 0, where the
/// sign jumps by 2 f_s. The Jacobian is taken with that zero derivative (as
/// the paper's eq. 6 evidently does: its numbers are −M⁻¹ diag(f_d) exactly),
/// so Coulomb friction vanishes from A_c and B_c. In the linear model it is an
/// unmodelled torque of size up to f_s entering through B_c — a bounded input
/// that the observer does not know. (A smoothed tanh(dq/ε) would instead add
/// f_s/ε to the damping at rest, which for small ε is a huge, wrong damping
/// for any motion larger than ε; that is why the smoothed model is reserved
/// for observers that re-linearise along the trajectory, such as the EKF.)
pub fn linearize(robot: &TwoLinkArm, q: Vector2<f64>) -> Result<ContinuousModel, ModelError> {
    let x_e = equilibrium(robot, q)?;
    let (a, b) = robot.rate_jacobians(&x_e, &Input::zeros(), Coulomb::Sign);
    let Ac = DMatrix::from_iterator(4, 4, a.iter().copied());
    let Bc = DMatrix::from_iterator(4, 2, b.iter().copied());
    if Ac.iter().chain(Bc.iter()).any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite { what: "A_c or B_c" });
    }
    Ok(ContinuousModel {
        Ac,
        Bc,
        x_e: DVector::from_column_slice(x_e.as_slice()),
        u_e: DVector::zeros(2),
    })
}
