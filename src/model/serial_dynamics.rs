//! A [`SerialArm`] as the [`Dynamics`] that simulators and observers
//! integrate: forward dynamics by the articulated-body algorithm in a
//! reused workspace, Jacobians by the complex step.

use super::{AbaWorkspace, Coulomb, Dynamics, SerialArm};
use nalgebra::{DMatrix, DVector};

/// The scratch memory of a serial arm's [`Dynamics::derivative`].
#[derive(Debug, Clone)]
pub struct SerialWorkspace {
    aba: AbaWorkspace,
    tau: Vec<f64>,
}

impl Dynamics for SerialArm {
    type Workspace = SerialWorkspace;

    fn workspace(&self) -> SerialWorkspace {
        SerialWorkspace {
            aba: AbaWorkspace::new(self.dof()),
            tau: vec![0.0; self.dof()],
        }
    }

    fn joints(&self) -> usize {
        self.dof()
    }

    fn derivative(
        &self,
        ws: &mut SerialWorkspace,
        x: &[f64],
        u: &[f64],
        coulomb: Coulomb,
        dx: &mut [f64],
    ) {
        let n = self.dof();
        let (q, qd) = x.split_at(n);
        // The same friction arithmetic as `SerialArm::friction`, without
        // its vectors.
        for i in 0..n {
            let (s, _) = coulomb.eval(qd[i]);
            ws.tau[i] = u[i] - (self.fd[i] * qd[i] + self.fs[i] * s);
        }
        let (vel, acc) = dx.split_at_mut(n);
        vel.copy_from_slice(qd);
        self.forward_dynamics_in(&mut ws.aba, q, qd, &ws.tau, acc);
    }

    fn jacobians(&self, x: &[f64], u: &[f64], coulomb: Coulomb) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = self.dof();
        let q = DVector::from_column_slice(&x[..n]);
        let qd = DVector::from_column_slice(&x[n..]);
        let tau = DVector::from_column_slice(u);
        match self.state_jacobians(&q, &qd, &tau, coulomb) {
            Some(ab) => ab,
            // M(q) not positive definite: only an arm whose numbers
            // overflow gets here, and the NaNs stop whoever uses them.
            None => (
                DMatrix::repeat(2 * n, 2 * n, f64::NAN),
                DMatrix::repeat(2 * n, n, f64::NAN),
            ),
        }
    }

    fn kinetic_energy(&self, x: &[f64]) -> f64 {
        let n = self.dof();
        SerialArm::kinetic_energy(
            self,
            &DVector::from_column_slice(&x[..n]),
            &DVector::from_column_slice(&x[n..]),
        )
    }
}
