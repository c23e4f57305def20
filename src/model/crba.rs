//! The composite-rigid-body algorithm: the joint-space inertia matrix M(q)
//! of a serial arm (Featherstone 2008, §6.2).

#![allow(non_snake_case)]

use super::spatial::{RigidInertia, Sv};
use super::{MAX_JOINTS, SerialArm};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

impl SerialArm {
    /// M(q), symmetric positive definite for a valid arm.
    pub fn mass_matrix(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let n = self.dof();
        let mut M = DMatrix::zeros(n, n);
        self.mass_matrix_into(q.as_slice(), &mut M);
        M
    }

    /// [`SerialArm::mass_matrix`] into `M` (n × n): nothing is allocated.
    ///
    /// As the ABA, in base-aligned axes about each joint's origin: the
    /// composite inertias then move to the parent by a translation (outer
    /// products, no rotation), and the columns of M by cross products.
    pub fn mass_matrix_into(&self, q: &[f64], M: &mut DMatrix<f64>) {
        let n = self.dof();
        assert_eq!(q.len(), n, "mass_matrix: q must have {n} entries");
        assert_eq!(M.shape(), (n, n), "mass_matrix: M must be {n} x {n}");
        // On the stack: an arm has at most MAX_JOINTS bodies. r[i] = p_i −
        // p_{i−1}; s[i] the motion subspace about p_i.
        let mut r = [Vector3::<f64>::zeros(); MAX_JOINTS];
        let mut s = [Sv::<f64>::zero(); MAX_JOINTS];
        let mut ic = [RigidInertia::zero(); MAX_JOINTS];
        let mut R = Matrix3::<f64>::identity();
        for i in 0..n {
            let b = &self.bodies[i];
            let (Ri, ri, si) = self.joint_in_base(i, &R, q[i]);
            R = Ri;
            (r[i], s[i]) = (ri, si);
            ic[i] = b.inertia.rotated(&R);
        }
        // Composite inertias: each body with everything outboard of it.
        for i in (1..n).rev() {
            let moved = ic[i].moved_by(&-r[i]);
            ic[i - 1] = ic[i - 1].plus(&moved);
        }
        for i in 0..n {
            let mut f = ic[i].apply(&s[i]);
            M[(i, i)] = s[i].dot(&f);
            for j in (0..i).rev() {
                // The force moved from p_{j+1} to p_j = p_{j+1} − r_{j+1}.
                f.ang += r[j + 1].cross(&f.lin);
                let v = s[j].dot(&f);
                M[(i, j)] = v;
                M[(j, i)] = v;
            }
        }
    }

    /// Kinetic energy ½ q̇ᵀ M(q) q̇.
    pub fn kinetic_energy(&self, q: &DVector<f64>, qd: &DVector<f64>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }
}
