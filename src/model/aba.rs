//! The articulated-body algorithm: forward dynamics q̈ = M(q)⁻¹ (τ − c − g)
//! of a serial arm in O(n) (Featherstone 2008, §7.3), without friction.

#![allow(non_snake_case)]

use super::SerialArm;
use super::spatial::Sv;
use nalgebra::{DVector, Matrix6, Vector3, Vector6};

fn v6(s: &Sv<f64>) -> Vector6<f64> {
    Vector6::new(s.ang.x, s.ang.y, s.ang.z, s.lin.x, s.lin.y, s.lin.z)
}

impl SerialArm {
    /// q̈ for joint torques (forces) `tau` at (q, q̇), with gravity and
    /// without friction.
    pub fn forward_dynamics(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> DVector<f64> {
        let n = self.dof();
        assert!(
            q.len() == n && qd.len() == n && tau.len() == n,
            "forward_dynamics: q, q̇, τ must have {n} entries"
        );
        let mut X = Vec::with_capacity(n);
        let mut S = Vec::with_capacity(n);
        let mut c = Vec::with_capacity(n);
        let mut IA = Vec::with_capacity(n);
        let mut pA = Vec::with_capacity(n);
        let mut v = Sv::<f64>::zero();
        for i in 0..n {
            let x = self.joint_xform(i, q[i]);
            let s = self.subspace::<f64>(i);
            let vj = s.scale(qd[i]);
            v = x.motion(&v) + vj;
            c.push(v6(&v.cross_motion(&vj)));
            let I = &self.bodies[i].inertia;
            IA.push(I.matrix());
            pA.push(v6(&v.cross_force(&I.apply(&v))));
            X.push(x.motion_matrix());
            S.push(v6(&s));
        }
        let mut U = vec![Vector6::zeros(); n];
        let mut D = vec![0.0; n];
        let mut u = vec![0.0; n];
        for i in (0..n).rev() {
            U[i] = IA[i] * S[i];
            D[i] = S[i].dot(&U[i]);
            u[i] = tau[i] - S[i].dot(&pA[i]);
            if i > 0 {
                let Ia: Matrix6<f64> = IA[i] - U[i] * U[i].transpose() / D[i];
                let pa = pA[i] + Ia * c[i] + U[i] * (u[i] / D[i]);
                IA[i - 1] += X[i].transpose() * Ia * X[i];
                pA[i - 1] += X[i].transpose() * pa;
            }
        }
        let mut a = v6(&Sv::new(Vector3::zeros(), -self.gravity));
        let mut qdd = DVector::zeros(n);
        for i in 0..n {
            let a1 = X[i] * a + c[i];
            qdd[i] = (u[i] - U[i].dot(&a1)) / D[i];
            a = a1 + S[i] * qdd[i];
        }
        qdd
    }
}
