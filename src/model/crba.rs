//! The composite-rigid-body algorithm: the joint-space inertia matrix M(q)
//! of a serial arm (Featherstone 2008, §6.2).

#![allow(non_snake_case)]

use super::SerialArm;
use super::spatial::RigidInertia;
use nalgebra::{DMatrix, DVector};

impl SerialArm {
    /// M(q), symmetric positive definite for a valid arm.
    pub fn mass_matrix(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let n = self.dof();
        assert_eq!(q.len(), n, "mass_matrix: q must have {n} entries");
        let xs: Vec<_> = (0..n).map(|i| self.joint_xform(i, q[i])).collect();
        // Composite inertias: each body with everything outboard of it.
        let mut ic: Vec<RigidInertia> = self.bodies.iter().map(|b| b.inertia).collect();
        for i in (1..n).rev() {
            let moved = ic[i].to_parent(&xs[i]);
            ic[i - 1] = ic[i - 1].plus(&moved);
        }
        let mut M = DMatrix::zeros(n, n);
        for i in 0..n {
            let si = self.subspace::<f64>(i);
            let mut f = ic[i].apply(&si);
            M[(i, i)] = si.dot(&f);
            for j in (0..i).rev() {
                f = xs[j + 1].force_back(&f);
                let v = self.subspace::<f64>(j).dot(&f);
                M[(i, j)] = v;
                M[(j, i)] = v;
            }
        }
        M
    }

    /// Kinetic energy ½ q̇ᵀ M(q) q̇.
    pub fn kinetic_energy(&self, q: &DVector<f64>, qd: &DVector<f64>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }
}
