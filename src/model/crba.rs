//! The composite-rigid-body algorithm: the joint-space inertia matrix M(q)
//! of a serial arm (Featherstone 2008, §6.2).

#![allow(non_snake_case)]

use super::spatial::{RigidInertia, Sv};
use super::{JointKind, MAX_JOINTS, SerialArm};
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
        self.crba_sized(q, |i| q[i].sin_cos(), M);
    }

    /// [`mass_matrix_into`](Self::mass_matrix_into) with each revolute
    /// joint's angle given by its sine and cosine, `sin_cos[i] = (sin q_i,
    /// cos q_i)`, as Pinocchio takes a `continuous` joint's configuration:
    /// no trigonometry (a caller that has them, from a simulation or a
    /// previous call, skips six `sincos` on a 6-joint arm). `q` still gives
    /// the prismatic joints' positions; the revolute joints' entries of `q`
    /// and the prismatic joints' of `sin_cos` are not read. With
    /// `sin_cos[i] = q[i].sin_cos()` M is the same to the bit.
    ///
    /// ```
    /// # use nalgebra::DMatrix;
    /// let urdf = std::fs::read_to_string("designs/robots/puma560-akb.urdf")?;
    /// let arm = uio_fdi::model::SerialArm::try_from_urdf(&urdf)?;
    /// let q: [f64; 6] = [0.1, -0.7, 0.4, 1.0, -0.5, 0.3];
    /// let sc: Vec<(f64, f64)> = q.iter().map(|a| a.sin_cos()).collect();
    /// let (mut a, mut b) = (DMatrix::zeros(6, 6), DMatrix::zeros(6, 6));
    /// arm.mass_matrix_into(&q, &mut a);
    /// arm.mass_matrix_sin_cos_into(&q, &sc, &mut b);
    /// assert_eq!(a, b);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn mass_matrix_sin_cos_into(
        &self,
        q: &[f64],
        sin_cos: &[(f64, f64)],
        M: &mut DMatrix<f64>,
    ) {
        let n = self.dof();
        assert_eq!(q.len(), n, "mass_matrix: q must have {n} entries");
        assert_eq!(
            sin_cos.len(),
            n,
            "mass_matrix: sin_cos must have {n} entries"
        );
        assert_eq!(M.shape(), (n, n), "mass_matrix: M must be {n} x {n}");
        self.crba_sized(q, |i| sin_cos[i], M);
    }

    /// The CRBA with work arrays sized for the arm.
    #[inline(always)]
    fn crba_sized(&self, q: &[f64], sin_cos: impl Fn(usize) -> (f64, f64), M: &mut DMatrix<f64>) {
        // The work arrays on the stack, sized for the arm: zeroing arrays
        // for MAX_JOINTS bodies cost more than a 6-joint arm's products.
        match self.dof() {
            0..=2 => self.crba::<2>(q, sin_cos, M),
            3..=4 => self.crba::<4>(q, sin_cos, M),
            5..=6 => self.crba::<6>(q, sin_cos, M),
            7..=8 => self.crba::<8>(q, sin_cos, M),
            _ => self.crba::<MAX_JOINTS>(q, sin_cos, M),
        }
    }

    /// The CRBA with work arrays for up to N bodies (N ≥ the arm's).
    #[inline(always)]
    fn crba<const N: usize>(
        &self,
        q: &[f64],
        sin_cos: impl Fn(usize) -> (f64, f64),
        M: &mut DMatrix<f64>,
    ) {
        let n = self.dof();
        // r[i] = p_i − p_{i−1}; s[i] the motion subspace about p_i.
        let mut r = [Vector3::<f64>::zeros(); N];
        let mut s = [Sv::<f64>::zero(); N];
        let mut ic = [RigidInertia::zero(); N];
        let mut revolute = [false; N];
        let mut R = Matrix3::<f64>::identity();
        for i in 0..n {
            let b = &self.bodies[i];
            let (Ri, ri, si) = self.joint_in_base_with(i, &R, q[i], || sin_cos(i));
            R = Ri;
            (r[i], s[i]) = (ri, si);
            revolute[i] = b.kind == JointKind::Revolute;
            ic[i] = b.inertia.rotated(&R);
        }
        // Composite inertias: each body with everything outboard of it.
        for i in (1..n).rev() {
            let moved = ic[i].moved_by(&-r[i]);
            ic[i - 1] = ic[i - 1].plus(&moved);
        }
        for i in 0..n {
            // A revolute joint's subspace has no linear part: I s and the
            // pairings s·f drop its products by zero (the same values).
            let mut f = if revolute[i] {
                let a = &s[i].ang;
                Sv::new(ic[i].Ibar * a, -ic[i].h.cross(a))
            } else {
                ic[i].apply(&s[i])
            };
            let pair = |j: usize, f: &Sv<f64>| {
                if revolute[j] {
                    s[j].ang.dot(&f.ang)
                } else {
                    s[j].dot(f)
                }
            };
            M[(i, i)] = pair(i, &f);
            for j in (0..i).rev() {
                // The force moved from p_{j+1} to p_j = p_{j+1} − r_{j+1}.
                f.ang += r[j + 1].cross(&f.lin);
                let v = pair(j, &f);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of `n` links, joints alternating revolute about tilted axes
    /// and prismatic, every link's inertia off its axes.
    fn chain(n: usize) -> SerialArm {
        let mut text = String::from("<robot name=\"chain\"><link name=\"l0\"/>");
        for i in 1..=n {
            let kind = if i % 3 == 2 { "prismatic" } else { "revolute" };
            let axis = ["0 0 1", "0.6 0 0.8", "0 1 0", "0.48 0.6 0.64"][i % 4];
            text += &format!(
                r#"<link name="l{i}"><inertial><origin xyz="0.05 {} 0.1" rpy="0.1 0.2 0.3"/>
                <mass value="{}"/><inertia ixx="0.03" ixy="0.002" ixz="0.001" iyy="0.02" iyz="0.003" izz="0.025"/></inertial></link>
                <joint name="j{i}" type="{kind}"><parent link="l{}"/><child link="l{i}"/>
                <origin xyz="0.1 0.02 0.3" rpy="0.3 -0.2 0.1"/><axis xyz="{axis}"/>
                <limit lower="-3" upper="3" effort="100" velocity="5"/></joint>"#,
                0.01 * i as f64,
                1.0 + 0.1 * i as f64,
                i - 1
            );
        }
        text += "</robot>";
        SerialArm::try_from_urdf(&text)
            .expect("a valid chain")
            .with_gravity(Vector3::zeros())
    }

    #[test]
    fn every_work_array_size_gives_the_mass_matrix_rnea_gives() {
        // One arm in each of the sizes the work arrays come in (2, 4, 6, 8
        // and MAX_JOINTS), column j of M being τ for q̈ = e_j at rest.
        for n in [1, 2, 3, 5, 6, 7, 8, 9, 12] {
            let arm = chain(n);
            let q = DVector::from_fn(n, |i, _| 0.3 + 0.4 * i as f64 - 0.1 * (i * i) as f64);
            let M = arm.mass_matrix(&q);
            let zero = DVector::zeros(n);
            let mut worst: f64 = 0.0;
            for j in 0..n {
                let col =
                    arm.inverse_dynamics(&q, &zero, &DVector::from_fn(n, |i, _| f64::from(i == j)));
                worst = worst.max((M.column(j) - col).amax());
            }
            assert!(worst < 1e-12 * M.amax(), "{n} joints: {worst:e} off");
            assert!(
                (&M - M.transpose()).amax() == 0.0,
                "{n} joints: not symmetric"
            );
            // Given (sin, cos) the same M to the bit; a prismatic joint's
            // entry is not read (NaN there changes nothing).
            let sc: Vec<(f64, f64)> = (0..n)
                .map(|i| match arm.bodies[i].kind {
                    JointKind::Revolute => q[i].sin_cos(),
                    JointKind::Prismatic => (f64::NAN, f64::NAN),
                })
                .collect();
            let mut from_sc = DMatrix::zeros(n, n);
            arm.mass_matrix_sin_cos_into(q.as_slice(), &sc, &mut from_sc);
            assert_eq!(from_sc, M, "{n} joints: from (sin, cos)");
        }
    }
}
