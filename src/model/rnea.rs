//! The recursive Newton–Euler algorithm: inverse dynamics
//! τ = M(q) q̈ + c(q, q̇) + g(q) of a serial arm (Featherstone 2008, §5.3),
//! without friction.
//!
//! Generic over the scalar, so that [`super::jacobians`] can run it on
//! complex numbers for exact derivatives by the complex step.

#![allow(non_snake_case)]

use super::SerialArm;
use super::spatial::{Real, Sv};
use nalgebra::DVector;

impl SerialArm {
    /// τ = RNEA(q, q̇, q̈) on any scalar; `with_gravity` adds the arm's
    /// gravity (as an upward acceleration of the base). Friction is not
    /// included. The slices must have [`SerialArm::dof`] entries.
    pub fn rnea_generic<T: Real>(
        &self,
        q: &[T],
        qd: &[T],
        qdd: &[T],
        with_gravity: bool,
    ) -> Vec<T> {
        let n = self.dof();
        assert!(
            q.len() == n && qd.len() == n && qdd.len() == n,
            "rnea: q, q̇, q̈ must have {n} entries"
        );
        let g = if with_gravity {
            self.gravity.map(T::from_real)
        } else {
            nalgebra::Vector3::zeros()
        };
        // The base accelerates upwards at −g: every body then feels gravity
        // without a separate force term.
        let mut v = Sv::<T>::zero();
        let mut a = Sv::new(nalgebra::Vector3::zeros(), -g);
        let mut xs = Vec::with_capacity(n);
        let mut f = Vec::with_capacity(n);
        for i in 0..n {
            let x = self.joint_xform(i, q[i]);
            let s = self.subspace::<T>(i);
            let vj = s.scale(qd[i]);
            v = x.motion(&v) + vj;
            a = x.motion(&a) + s.scale(qdd[i]) + v.cross_motion(&vj);
            let I = &self.bodies[i].inertia;
            f.push(I.apply(&a) + v.cross_force(&I.apply(&v)));
            xs.push(x);
        }
        let mut tau = vec![T::zero(); n];
        for i in (0..n).rev() {
            tau[i] = self.subspace::<T>(i).dot(&f[i]);
            if i > 0 {
                let back = xs[i].force_back(&f[i]);
                f[i - 1] = f[i - 1] + back;
            }
        }
        tau
    }

    /// Inverse dynamics with gravity, without friction: the torques (forces
    /// for prismatic joints) that give acceleration `qdd` at (q, q̇).
    pub fn inverse_dynamics(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        qdd: &DVector<f64>,
    ) -> DVector<f64> {
        DVector::from_vec(self.rnea_generic(q.as_slice(), qd.as_slice(), qdd.as_slice(), true))
    }

    /// The bias c(q, q̇) + g(q): Coriolis, centrifugal and gravity terms.
    pub fn bias(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DVector<f64> {
        self.inverse_dynamics(q, qd, &DVector::zeros(self.dof()))
    }

    /// The gravity torques g(q) alone: what holds the arm still at q.
    pub fn gravity_torques(&self, q: &DVector<f64>) -> DVector<f64> {
        let z = DVector::zeros(self.dof());
        self.inverse_dynamics(q, &z, &z)
    }
}
