//! Jacobians of a serial arm's forward dynamics by the complex step.
//!
//! With q̈ = M⁻¹ (τ − c − g − τ_f) and RNEA(q, q̇, q̈(q, q̇)) = τ − τ_f for
//! every (q, q̇), differentiating gives ∂q̈/∂x = −M⁻¹ ∂RNEA/∂x at fixed q̈,
//! and ∂q̈/∂τ = M⁻¹. The partials of RNEA come from running it on q + i h e_j
//! (Squire & Trapp 1998): Im RNEA / h is the derivative to rounding, with
//! no step to tune, because no difference of nearby values is taken.

#![allow(non_snake_case)]

use super::{ContinuousModel, Coulomb, ModelError, SerialArm};
use nalgebra::{Complex, DMatrix, DVector};

/// The complex step: small enough that its square vanishes next to 1 in
/// f64, large enough that nothing underflows.
const H: f64 = 1e-20;

impl SerialArm {
    /// Friction torques f_d q̇ + f_s σ(q̇) and their derivative per joint.
    pub fn friction(&self, qd: &DVector<f64>, coulomb: Coulomb) -> (DVector<f64>, DVector<f64>) {
        let n = self.dof();
        let mut t = DVector::zeros(n);
        let mut d = DVector::zeros(n);
        for i in 0..n {
            let (s, ds) = coulomb.eval(qd[i]);
            t[i] = self.fd[i] * qd[i] + self.fs[i] * s;
            d[i] = self.fd[i] + self.fs[i] * ds;
        }
        (t, d)
    }

    /// q̈ = M⁻¹ (τ − c − g − τ_f) with friction by `coulomb`.
    pub fn acceleration(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &DVector<f64>,
        coulomb: Coulomb,
    ) -> DVector<f64> {
        let (tf, _) = self.friction(qd, coulomb);
        self.forward_dynamics(q, qd, &(tau - tf))
    }

    /// ∂RNEA/∂q and ∂RNEA/∂q̇ at (q, q̇, q̈), gravity included, by the
    /// complex step.
    pub fn rnea_partials(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        qdd: &DVector<f64>,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = self.dof();
        let c = |v: &DVector<f64>| -> Vec<Complex<f64>> {
            v.iter().map(|x| Complex::new(*x, 0.0)).collect()
        };
        let (qc, qdc, qddc) = (c(q), c(qd), c(qdd));
        let mut dq = DMatrix::zeros(n, n);
        let mut dqd = DMatrix::zeros(n, n);
        for j in 0..n {
            let mut p = qc.clone();
            p[j].im = H;
            for (i, t) in self.rnea_generic(&p, &qdc, &qddc, true).iter().enumerate() {
                dq[(i, j)] = t.im / H;
            }
            let mut p = qdc.clone();
            p[j].im = H;
            for (i, t) in self.rnea_generic(&qc, &p, &qddc, true).iter().enumerate() {
                dqd[(i, j)] = t.im / H;
            }
        }
        (dq, dqd)
    }

    /// The Jacobians of ẋ = f(x, τ) for x = [q; q̇]: A = ∂f/∂x (2n × 2n) and
    /// B = ∂f/∂τ (2n × n), with friction by `coulomb`. None if M(q) is not
    /// positive definite (it always is for an arm that passed validation,
    /// unless its numbers overflow).
    pub fn state_jacobians(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &DVector<f64>,
        coulomb: Coulomb,
    ) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
        let n = self.dof();
        let qdd = self.acceleration(q, qd, tau, coulomb);
        let (dq, mut dqd) = self.rnea_partials(q, qd, &qdd);
        let (_, dfric) = self.friction(qd, coulomb);
        for i in 0..n {
            dqd[(i, i)] += dfric[i];
        }
        let chol = self.mass_matrix(q).cholesky()?;
        let minv = chol.inverse();
        let mut A = DMatrix::zeros(2 * n, 2 * n);
        A.view_mut((0, n), (n, n)).fill_with_identity();
        A.view_mut((n, 0), (n, n)).copy_from(&(-&minv * dq));
        A.view_mut((n, n), (n, n)).copy_from(&(-&minv * dqd));
        let mut B = DMatrix::zeros(2 * n, n);
        B.view_mut((n, 0), (n, n)).copy_from(&minv);
        Some((A, B))
    }

    /// The linear model at rest at joint positions `q_e`: x_e = [q_e; 0],
    /// held by u_e = g(q_e), the gravity torques; A_c and B_c there. As for
    /// the closed-form arm ([`super::linearize`]), the Coulomb term's
    /// derivative is taken as zero, so Coulomb friction is an unmodelled
    /// bounded torque of the linear model.
    pub fn linearize(&self, q_e: &DVector<f64>) -> Result<ContinuousModel, ModelError> {
        let n = self.dof();
        let qd = DVector::zeros(n);
        let u_e = self.gravity_torques(q_e);
        if u_e.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::NonFinite { what: "g(q_e)" });
        }
        let residual = self.acceleration(q_e, &qd, &u_e, Coulomb::Sign).norm();
        if residual.is_nan() {
            return Err(ModelError::NonFinite {
                what: "q̈ at the rest pose",
            });
        }
        if !(residual.is_finite() && residual <= 1e-9) {
            return Err(ModelError::NotAnEquilibrium { residual });
        }
        let (Ac, Bc) = self
            .state_jacobians(q_e, &qd, &u_e, Coulomb::Sign)
            .ok_or(ModelError::NonFinite { what: "M(q_e)" })?;
        if Ac
            .iter()
            .chain(Bc.iter())
            .chain(u_e.iter())
            .any(|v| !v.is_finite())
        {
            return Err(ModelError::NonFinite {
                what: "A_c, B_c or u_e",
            });
        }
        let mut x_e = DVector::zeros(2 * n);
        x_e.rows_mut(0, n).copy_from(q_e);
        Ok(ContinuousModel { Ac, Bc, x_e, u_e })
    }
}
