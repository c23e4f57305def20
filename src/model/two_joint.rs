//! A two-joint serial arm behind the 4-state [`Dynamics`] interface that
//! the simulator and the model-based observers use today, so that a URDF
//! arm can play the paper's robot (`tests/serial.rs` runs the paper's
//! closed loop on its URDF and on the closed form side by side).

use super::{Coulomb, Dynamics, Input, SerialArm, State};
use crate::fields::SpecError;
use nalgebra::{DVector, Matrix4, Matrix4x2};

/// A [`SerialArm`] with exactly two joints.
#[derive(Debug, Clone, PartialEq)]
pub struct TwoJointArm {
    arm: SerialArm,
}

impl TwoJointArm {
    /// `arm`, if it has two joints.
    pub fn try_new(arm: SerialArm) -> Result<Self, SpecError> {
        if arm.dof() != 2 {
            return Err(SpecError::new(
                "robot",
                format!(
                    "the URDF arm `{}` has {} joints; the 4-state simulation takes 2",
                    arm.name,
                    arm.dof()
                ),
            ));
        }
        Ok(Self { arm })
    }

    /// The arm.
    pub fn arm(&self) -> &SerialArm {
        &self.arm
    }
}

fn split(x: &State) -> (DVector<f64>, DVector<f64>) {
    (
        DVector::from_column_slice(&[x[0], x[1]]),
        DVector::from_column_slice(&[x[2], x[3]]),
    )
}

impl Dynamics for TwoJointArm {
    fn derivative(&self, x: &State, u: &Input, coulomb: Coulomb) -> State {
        let (q, qd) = split(x);
        let a = self
            .arm
            .acceleration(&q, &qd, &DVector::from_column_slice(u.as_slice()), coulomb);
        State::new(x[2], x[3], a[0], a[1])
    }

    fn jacobians(&self, x: &State, u: &Input, coulomb: Coulomb) -> (Matrix4<f64>, Matrix4x2<f64>) {
        let (q, qd) = split(x);
        let tau = DVector::from_column_slice(u.as_slice());
        match self.arm.state_jacobians(&q, &qd, &tau, coulomb) {
            Some((a, b)) => (
                Matrix4::from_iterator(a.iter().copied()),
                Matrix4x2::from_iterator(b.iter().copied()),
            ),
            // M(q) not positive definite: only an arm whose numbers
            // overflow gets here, and the NaNs stop whoever uses them.
            None => (Matrix4::repeat(f64::NAN), Matrix4x2::repeat(f64::NAN)),
        }
    }

    fn kinetic_energy(&self, x: &State) -> f64 {
        let (q, qd) = split(x);
        self.arm.kinetic_energy(&q, &qd)
    }
}
