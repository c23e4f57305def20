//! The 2-DOF arm of eq. (2) (Paviglianiti et al., 2010; Table 1).

use super::{Coulomb, Dynamics, Input, State};
use nalgebra::{DMatrix, Matrix2, Matrix4, Matrix4x2, Vector2};

/// The planar two-link arm of eq. (1)-(4), without gravity (as in the paper):
///
/// M(q) = [[p1 + 2 p3 cos q2, p2 + p3 cos q2], [p2 + p3 cos q2, p2]],
/// C(q, dq) = [−p3 sin q2 (2 dq1 dq2 + dq2²) + f_d1 dq1 + f_s1 sgn dq1,
///             p3 sin q2 dq1² + f_d2 dq2 + f_s2 sgn dq2].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkArm {
    /// Inertia parameters p1, p2, p3.
    pub p: [f64; 3],
    /// Viscous friction f_d1, f_d2.
    pub fd: [f64; 2],
    /// Coulomb friction f_s1, f_s2.
    pub fs: [f64; 2],
}

impl TwoLinkArm {
    /// A new arm; the caller guarantees M(q) is positive definite (the spec
    /// validation checks p1 p2 − p2² − p3² > 0).
    pub fn new(p: [f64; 3], fd: [f64; 2], fs: [f64; 2]) -> Self {
        Self { p, fd, fs }
    }

    /// The inertia matrix M(q), which depends on q2 only.
    #[inline]
    pub fn mass_matrix(&self, q2: f64) -> Matrix2<f64> {
        let [p1, p2, p3] = self.p;
        let c = q2.cos();
        Matrix2::new(p1 + 2.0 * p3 * c, p2 + p3 * c, p2 + p3 * c, p2)
    }

    /// M(q)⁻¹ in closed form (M is symmetric positive definite, so det > 0).
    #[inline]
    pub fn mass_inverse(&self, q2: f64) -> Matrix2<f64> {
        let m = self.mass_matrix(q2);
        let det = m.m11 * m.m22 - m.m12 * m.m21;
        Matrix2::new(m.m22, -m.m12, -m.m21, m.m11) / det
    }

    /// The Coriolis, centrifugal and friction vector C(q, dq) of eq. (2).
    #[inline]
    pub fn bias(&self, q2: f64, dq: &Vector2<f64>, coulomb: Coulomb) -> Vector2<f64> {
        let p3 = self.p[2];
        let s = q2.sin();
        let (sg1, _) = coulomb.eval(dq.x);
        let (sg2, _) = coulomb.eval(dq.y);
        Vector2::new(
            -p3 * s * (2.0 * dq.x * dq.y + dq.y * dq.y) + self.fd[0] * dq.x + self.fs[0] * sg1,
            p3 * s * dq.x * dq.x + self.fd[1] * dq.y + self.fs[1] * sg2,
        )
    }
}

impl TwoLinkArm {
    /// f(x, u) on the fixed-size state (what [`Dynamics::derivative`]
    /// computes, for the EKF and the compensation).
    #[inline]
    pub fn rate(&self, x: &State, u: &Input, coulomb: Coulomb) -> State {
        let (sg1, _) = coulomb.eval(x[2]);
        let (sg2, _) = coulomb.eval(x[3]);
        self.rate_from(x, u, x[1].sin_cos(), [sg1, sg2])
    }

    /// [`rate`](Self::rate) and [`rate_jacobians`](Self::rate_jacobians) at
    /// one point, their sine, cosine and friction terms computed once: the
    /// same bits as the two calls.
    #[inline]
    pub fn rate_with_jacobians(
        &self,
        x: &State,
        u: &Input,
        coulomb: Coulomb,
    ) -> (State, Matrix4<f64>, Matrix4x2<f64>) {
        let sc = x[1].sin_cos();
        let f1 = coulomb.eval(x[2]);
        let f2 = coulomb.eval(x[3]);
        let (a, b) = self.jacobians_from(x, u, sc, [f1, f2]);
        (self.rate_from(x, u, sc, [f1.0, f2.0]), a, b)
    }

    /// f(x, u) from sin q2, cos q2 and the Coulomb terms.
    #[inline]
    fn rate_from(&self, x: &State, u: &Input, (s, c): (f64, f64), [sg1, sg2]: [f64; 2]) -> State {
        // The hot path of every simulation: one sin_cos, M⁻¹ in closed form.
        let [p1, p2, p3] = self.p;
        let (dq1, dq2) = (x[2], x[3]);
        let r1 =
            u.x - (-p3 * s * (2.0 * dq1 * dq2 + dq2 * dq2) + self.fd[0] * dq1 + self.fs[0] * sg1);
        let r2 = u.y - (p3 * s * dq1 * dq1 + self.fd[1] * dq2 + self.fs[1] * sg2);
        let m11 = p1 + 2.0 * p3 * c;
        let m12 = p2 + p3 * c;
        let inv_det = 1.0 / (m11 * p2 - m12 * m12);
        State::new(
            dq1,
            dq2,
            (p2 * r1 - m12 * r2) * inv_det,
            (m11 * r2 - m12 * r1) * inv_det,
        )
    }

    /// ∂f/∂x and ∂f/∂u on the fixed-size state.
    pub fn rate_jacobians(
        &self,
        x: &State,
        u: &Input,
        coulomb: Coulomb,
    ) -> (Matrix4<f64>, Matrix4x2<f64>) {
        let sc = x[1].sin_cos();
        self.jacobians_from(x, u, sc, [coulomb.eval(x[2]), coulomb.eval(x[3])])
    }

    /// ∂f/∂x and ∂f/∂u from sin q2, cos q2 and the Coulomb terms with their
    /// derivatives.
    #[inline]
    fn jacobians_from(
        &self,
        x: &State,
        u: &Input,
        (s, c): (f64, f64),
        [(sg1, dsg1), (sg2, dsg2)]: [(f64, f64); 2],
    ) -> (Matrix4<f64>, Matrix4x2<f64>) {
        // One sin_cos and one friction evaluation per joint (this runs at
        // every EKF substep); the same arithmetic as mass_inverse and bias.
        let [p1, p2, p3] = self.p;
        let (dq1, dq2) = (x[2], x[3]);
        let m = Matrix2::new(p1 + 2.0 * p3 * c, p2 + p3 * c, p2 + p3 * c, p2);
        let det = m.m11 * m.m22 - m.m12 * m.m21;
        let minv = Matrix2::new(m.m22, -m.m12, -m.m21, m.m11) / det;
        let bias = Vector2::new(
            -p3 * s * (2.0 * dq1 * dq2 + dq2 * dq2) + self.fd[0] * dq1 + self.fs[0] * sg1,
            p3 * s * dq1 * dq1 + self.fd[1] * dq2 + self.fs[1] * sg2,
        );
        let qdd = minv * (u - bias);
        // qdd = M⁻¹(τ − C): ∂qdd/∂q2 = M⁻¹(−∂M/∂q2 · qdd − ∂C/∂q2); qdd does not depend on q1.
        let dm_dq2 = Matrix2::new(-2.0 * p3 * s, -p3 * s, -p3 * s, 0.0);
        let dc_dq2 = Vector2::new(-p3 * c * (2.0 * dq1 * dq2 + dq2 * dq2), p3 * c * dq1 * dq1);
        let dqdd_dq2 = minv * (-dm_dq2 * qdd - dc_dq2);
        let dc_ddq = Matrix2::new(
            -2.0 * p3 * s * dq2 + self.fd[0] + self.fs[0] * dsg1,
            -2.0 * p3 * s * (dq1 + dq2),
            2.0 * p3 * s * dq1,
            self.fd[1] + self.fs[1] * dsg2,
        );
        let dqdd_ddq = -minv * dc_ddq;
        let mut a = Matrix4::zeros();
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        for i in 0..2 {
            a[(2 + i, 1)] = dqdd_dq2[i];
            a[(2 + i, 2)] = dqdd_ddq[(i, 0)];
            a[(2 + i, 3)] = dqdd_ddq[(i, 1)];
        }
        let mut b = Matrix4x2::zeros();
        b.fixed_view_mut::<2, 2>(2, 0).copy_from(&minv);
        (a, b)
    }
}

impl Dynamics for TwoLinkArm {
    type Workspace = ();

    fn workspace(&self) {}

    fn joints(&self) -> usize {
        2
    }

    #[inline]
    fn derivative(&self, _: &mut (), x: &[f64], u: &[f64], coulomb: Coulomb, dx: &mut [f64]) {
        let f = self.rate(
            &State::from_column_slice(x),
            &Input::from_column_slice(u),
            coulomb,
        );
        dx.copy_from_slice(f.as_slice());
    }

    fn jacobians(&self, x: &[f64], u: &[f64], coulomb: Coulomb) -> (DMatrix<f64>, DMatrix<f64>) {
        let (a, b) = self.rate_jacobians(
            &State::from_column_slice(x),
            &Input::from_column_slice(u),
            coulomb,
        );
        (
            DMatrix::from_column_slice(4, 4, a.as_slice()),
            DMatrix::from_column_slice(4, 2, b.as_slice()),
        )
    }

    fn jacobians_into(
        &self,
        x: &[f64],
        u: &[f64],
        coulomb: Coulomb,
        a: &mut DMatrix<f64>,
        b: &mut DMatrix<f64>,
    ) {
        let (ja, jb) = self.rate_jacobians(
            &State::from_column_slice(x),
            &Input::from_column_slice(u),
            coulomb,
        );
        a.copy_from_slice(ja.as_slice());
        b.copy_from_slice(jb.as_slice());
    }

    fn two_link(&self) -> Option<&TwoLinkArm> {
        Some(self)
    }

    #[inline]
    fn kinetic_energy(&self, x: &[f64]) -> f64 {
        let dq = Vector2::new(x[2], x[3]);
        0.5 * dq.dot(&(self.mass_matrix(x[1]) * dq))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> TwoLinkArm {
        TwoLinkArm::new([3.473, 0.193, 0.242], [1.3, 0.88], [1.519, 0.932])
    }

    #[test]
    fn analytic_jacobians_match_central_differences() {
        let arm = arm();
        let coulomb = Coulomb::Smooth { eps: 0.5 };
        let x = State::new(0.3, -1.1, 0.7, -0.4);
        let u = Input::new(1.5, -0.8);
        let (a, b) = arm.rate_jacobians(&x, &u, coulomb);
        let h = 1e-6;
        for j in 0..4 {
            let mut xp = x;
            let mut xm = x;
            xp[j] += h;
            xm[j] -= h;
            let col = (arm.rate(&xp, &u, coulomb) - arm.rate(&xm, &u, coulomb)) / (2.0 * h);
            for i in 0..4 {
                assert!(
                    (a[(i, j)] - col[i]).abs() < 1e-7,
                    "A[{i}][{j}]: {} vs {}",
                    a[(i, j)],
                    col[i]
                );
            }
        }
        for j in 0..2 {
            let mut up = u;
            let mut um = u;
            up[j] += h;
            um[j] -= h;
            let col = (arm.rate(&x, &up, coulomb) - arm.rate(&x, &um, coulomb)) / (2.0 * h);
            for i in 0..4 {
                assert!((b[(i, j)] - col[i]).abs() < 1e-7, "B[{i}][{j}]");
            }
        }
    }

    #[test]
    fn mass_inverse_is_inverse() {
        let arm = arm();
        for q2 in [-3.0, -1.0, 0.0, 0.5, 2.0] {
            let e = arm.mass_matrix(q2) * arm.mass_inverse(q2) - Matrix2::identity();
            assert!(e.norm() < 1e-12);
        }
    }

    #[test]
    fn coriolis_terms_conserve_energy_direction() {
        // dqᵀ (½ dM/dt dq − C_coriolis) = 0: the skew-symmetry property, so the
        // Coriolis/centrifugal forces do no work.
        let frictionless = TwoLinkArm::new([3.473, 0.193, 0.242], [0.0; 2], [0.0; 2]);
        let (q2, dq): (f64, _) = (0.9, Vector2::new(1.3, -2.1));
        let dm_dt = {
            let s = q2.sin();
            let p3 = 0.242;
            Matrix2::new(-2.0 * p3 * s, -p3 * s, -p3 * s, 0.0) * dq.y
        };
        let c = frictionless.bias(q2, &dq, Coulomb::Off);
        let power = dq.dot(&(0.5 * dm_dt * dq)) - dq.dot(&c);
        assert!(power.abs() < 1e-12, "{power}");
    }
}
