//! The articulated-body algorithm: forward dynamics q̈ = M(q)⁻¹ (τ − c − g)
//! of a serial arm in O(n) (Featherstone 2008, §7.3), without friction.
//!
//! The work arrays live in an [`AbaWorkspace`], so that a simulator that
//! keeps one calls [`SerialArm::forward_dynamics_in`] without allocating.
//! Articulated inertias move to the parent frame blockwise (3 × 3 blocks
//! rotated once, then the offset's cross products) rather than as two dense
//! 6 × 6 products.

#![allow(non_snake_case)]

use super::SerialArm;
use super::spatial::{Sv, Xform, skew};
use nalgebra::{DVector, Matrix3, Matrix6, Vector3, Vector6};

fn v6(s: &Sv<f64>) -> Vector6<f64> {
    Vector6::new(s.ang.x, s.ang.y, s.ang.z, s.lin.x, s.lin.y, s.lin.z)
}

fn sv(v: &Vector6<f64>) -> Sv<f64> {
    Sv::new(
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    )
}

/// Xᵀ I X for a symmetric 6 × 6 `I` given in B coordinates and x = ᴮX_A:
/// the same inertia in A coordinates.
fn to_parent(I: &Matrix6<f64>, x: &Xform<f64>) -> Matrix6<f64> {
    let E = &x.E;
    let Et = E.transpose();
    let A: Matrix3<f64> = I.fixed_view::<3, 3>(0, 0).into_owned();
    let B: Matrix3<f64> = I.fixed_view::<3, 3>(0, 3).into_owned();
    let C: Matrix3<f64> = I.fixed_view::<3, 3>(3, 3).into_owned();
    let (A, B, C) = (Et * A * E, Et * B * E, Et * C * E);
    let rx = skew(&x.r);
    let tr = B + rx * C;
    let tl = A - B * rx + rx * B.transpose() - rx * C * rx;
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&tl);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&tr);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&tr.transpose());
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&C);
    out
}

/// The work arrays of [`SerialArm::forward_dynamics_in`] for one arm.
#[derive(Debug, Clone)]
pub struct AbaWorkspace {
    x: Vec<Xform<f64>>,
    s: Vec<Vector6<f64>>,
    c: Vec<Vector6<f64>>,
    ia: Vec<Matrix6<f64>>,
    pa: Vec<Vector6<f64>>,
    u_col: Vec<Vector6<f64>>,
    d: Vec<f64>,
    u: Vec<f64>,
}

impl AbaWorkspace {
    /// Room for an arm of `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            x: vec![Xform::identity(); n],
            s: vec![Vector6::zeros(); n],
            c: vec![Vector6::zeros(); n],
            ia: vec![Matrix6::zeros(); n],
            pa: vec![Vector6::zeros(); n],
            u_col: vec![Vector6::zeros(); n],
            d: vec![0.0; n],
            u: vec![0.0; n],
        }
    }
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
        let mut qdd = DVector::zeros(n);
        self.forward_dynamics_in(
            &mut AbaWorkspace::new(n),
            q.as_slice(),
            qd.as_slice(),
            tau.as_slice(),
            qdd.as_mut_slice(),
        );
        qdd
    }

    /// [`SerialArm::forward_dynamics`] into `qdd`, with the work arrays of
    /// `ws` (made by `AbaWorkspace::new(self.dof())`): nothing is allocated.
    pub fn forward_dynamics_in(
        &self,
        ws: &mut AbaWorkspace,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        qdd: &mut [f64],
    ) {
        let n = self.dof();
        assert!(
            q.len() == n && qd.len() == n && tau.len() == n && qdd.len() == n,
            "forward_dynamics: q, q̇, τ and q̈ must have {n} entries"
        );
        assert!(
            ws.d.len() == n,
            "the workspace is for {} joints, not {n}",
            ws.d.len()
        );
        let mut v = Sv::<f64>::zero();
        for i in 0..n {
            let x = self.joint_xform(i, q[i]);
            let s = self.subspace::<f64>(i);
            let vj = s.scale(qd[i]);
            v = x.motion(&v) + vj;
            ws.c[i] = v6(&v.cross_motion(&vj));
            let I = &self.bodies[i].inertia;
            ws.ia[i] = I.matrix();
            ws.pa[i] = v6(&v.cross_force(&I.apply(&v)));
            ws.x[i] = x;
            ws.s[i] = v6(&s);
        }
        for i in (0..n).rev() {
            let U = ws.ia[i] * ws.s[i];
            let D = ws.s[i].dot(&U);
            let u = tau[i] - ws.s[i].dot(&ws.pa[i]);
            ws.u_col[i] = U;
            ws.d[i] = D;
            ws.u[i] = u;
            if i > 0 {
                let Ia: Matrix6<f64> = ws.ia[i] - U * U.transpose() / D;
                let pa = ws.pa[i] + Ia * ws.c[i] + U * (u / D);
                let moved = to_parent(&Ia, &ws.x[i]);
                ws.ia[i - 1] += moved;
                ws.pa[i - 1] += v6(&ws.x[i].force_back(&sv(&pa)));
            }
        }
        let mut a = Sv::new(Vector3::zeros(), -self.gravity);
        for (i, out) in qdd.iter_mut().enumerate() {
            let a1 = v6(&ws.x[i].motion(&a)) + ws.c[i];
            *out = (ws.u[i] - ws.u_col[i].dot(&a1)) / ws.d[i];
            a = sv(&(a1 + ws.s[i] * *out));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blockwise_transform_is_xt_i_x() {
        let x = Xform {
            E: super::super::spatial::axis_angle(&Vector3::new(0.2, 0.9, -0.4).normalize(), 1.3),
            r: Vector3::new(0.3, -0.8, 0.5),
        };
        let mut I = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 * 0.1 - 0.4);
        I = I * I.transpose() + Matrix6::identity();
        let X = x.motion_matrix();
        let want = X.transpose() * I * X;
        assert!((to_parent(&I, &x) - want).amax() < 1e-13 * want.amax());
    }
}
