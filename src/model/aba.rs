//! The articulated-body algorithm: forward dynamics q̈ = M(q)⁻¹ (τ − c − g)
//! of a serial arm in O(n) (Featherstone 2008, §7.3), without friction.
//!
//! It runs in base-aligned coordinates about each body's own joint origin:
//! every spatial quantity of body i has the base's axes, so nothing is
//! rotated between bodies, but is taken about p_i, the origin of joint i,
//! so that a body's inertia is never expressed about a distant point. (About
//! one common point, Featherstone's "absolute coordinates" of §7.3, the
//! m p² terms of the wrist's inertia about the shoulder, or about a base a
//! kilometre away, swamp its own inertia and cost it digits: 5e-13 relative
//! on the PUMA at the origin, 2e-6 a kilometre away.) Moving a quantity to
//! the parent's point is then a translation only, a few 3 × 3 products per
//! joint. The work arrays live in an [`AbaWorkspace`], so that a simulator
//! that keeps one calls [`SerialArm::forward_dynamics_in`] without
//! allocating.

#![allow(non_snake_case)]

use super::SerialArm;
use super::spatial::{RigidInertia, Sv, skew};
use nalgebra::{DVector, Matrix3, Vector3};

/// An articulated-body inertia as its 3 × 3 blocks [[A, B], [Bᵀ, C]]
/// (A and C symmetric), acting on [ω; v].
#[derive(Debug, Clone, Copy)]
struct Blocks {
    A: Matrix3<f64>,
    B: Matrix3<f64>,
    C: Matrix3<f64>,
}

impl Blocks {
    const ZERO: Self = Self {
        A: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        B: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        C: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    #[inline]
    fn apply(&self, m: &Sv<f64>) -> Sv<f64> {
        Sv::new(
            self.A * m.ang + self.B * m.lin,
            self.B.tr_mul(&m.ang) + self.C * m.lin,
        )
    }

    /// The rigid inertia `I` of a body whose frame has rotation `R` (body
    /// to base coordinates): the same inertia in base-aligned axes about the
    /// body's own origin, with its mass and first moment h.
    #[inline]
    fn rigid_in_base(I: &RigidInertia, R: &Matrix3<f64>) -> (Self, f64, Vector3<f64>) {
        let I = I.rotated(R);
        (
            Self {
                A: I.Ibar,
                B: skew(&I.h),
                C: Matrix3::from_diagonal_element(I.m),
            },
            I.m,
            I.h,
        )
    }

    /// The same inertia about a point `d` from the present one (same
    /// axes): with D = d×, A' = A + B D − D Bᵀ − D C D, B' = B − D C.
    #[inline]
    fn moved_by(&self, d: &Vector3<f64>) -> Self {
        let D = skew(d);
        let BD = self.B * D;
        let DC = D * self.C;
        Self {
            A: self.A + BD + BD.transpose() - DC * D,
            B: self.B - DC,
            C: self.C,
        }
    }

    #[inline]
    fn add(&mut self, o: &Self) {
        self.A += o.A;
        self.B += o.B;
        self.C += o.C;
    }
}

/// The work arrays of [`SerialArm::forward_dynamics_in`] for one arm.
#[derive(Debug, Clone)]
pub struct AbaWorkspace {
    s: Vec<Sv<f64>>,
    c: Vec<Sv<f64>>,
    ia: Vec<Blocks>,
    pa: Vec<Sv<f64>>,
    u_col: Vec<Sv<f64>>,
    d: Vec<f64>,
    u: Vec<f64>,
    r: Vec<Vector3<f64>>,
}

impl AbaWorkspace {
    /// Room for an arm of `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            s: vec![Sv::zero(); n],
            c: vec![Sv::zero(); n],
            ia: vec![Blocks::ZERO; n],
            pa: vec![Sv::zero(); n],
            u_col: vec![Sv::zero(); n],
            d: vec![0.0; n],
            u: vec![0.0; n],
            r: vec![Vector3::zeros(); n],
        }
    }
}

fn dot(a: &Sv<f64>, b: &Sv<f64>) -> f64 {
    a.ang.dot(&b.ang) + a.lin.dot(&b.lin)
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
        // Body i's frame: rotation R (body to base coordinates); its origin
        // p_i is where body i's quantities are taken, and ws.r[i] = p_i −
        // p_{i−1} (from the base's origin for the first body, which only
        // the base sees).
        let mut R = Matrix3::<f64>::identity();
        let mut v = Sv::<f64>::zero();
        for i in 0..n {
            let b = &self.bodies[i];
            let (Ri, r, s) = self.joint_in_base(i, &R, q[i]);
            R = Ri;
            let vj = s.scale(qd[i]);
            v = moved(&v, &r) + vj;
            ws.c[i] = v.cross_motion(&vj);
            let (I, m, h) = Blocks::rigid_in_base(&b.inertia, &R);
            // I v for a rigid body: (Ī ω + h × v, m v − h × ω).
            let Iv = Sv::new(I.A * v.ang + h.cross(&v.lin), v.lin * m - h.cross(&v.ang));
            ws.pa[i] = v.cross_force(&Iv);
            ws.ia[i] = I;
            ws.s[i] = s;
            ws.r[i] = r;
        }
        for i in (0..n).rev() {
            let s = ws.s[i];
            let U = ws.ia[i].apply(&s);
            let D = dot(&s, &U);
            let u = tau[i] - dot(&s, &ws.pa[i]);
            ws.u_col[i] = U;
            ws.d[i] = D;
            ws.u[i] = u;
            if i > 0 {
                // Iᵃ = I − U Uᵀ / D, blockwise, then moved to the parent's
                // point p_{i−1} = p_i − r_i.
                let ia = &ws.ia[i];
                let Ia = Blocks {
                    A: ia.A - U.ang * (U.ang.transpose() / D),
                    B: ia.B - U.ang * (U.lin.transpose() / D),
                    C: ia.C - U.lin * (U.lin.transpose() / D),
                };
                let pa = ws.pa[i] + Ia.apply(&ws.c[i]) + U.scale(u / D);
                let d = -ws.r[i];
                ws.ia[i - 1].add(&Ia.moved_by(&d));
                // A force moved by d: the moment n − d × f.
                ws.pa[i - 1] = ws.pa[i - 1] + Sv::new(pa.ang - d.cross(&pa.lin), pa.lin);
            }
        }
        // Gravity as the base's upward acceleration: uniform, the same
        // about any point.
        let mut a = Sv::new(Vector3::zeros(), -self.gravity);
        for (i, out) in qdd.iter_mut().enumerate() {
            let a1 = moved(&a, &ws.r[i]) + ws.c[i];
            *out = (ws.u[i] - dot(&ws.u_col[i], &a1)) / ws.d[i];
            a = a1 + ws.s[i].scale(*out);
        }
    }
}

/// A motion vector (velocity, acceleration) taken about a point `d` from
/// the present one: the linear part of the body-fixed point there,
/// v + ω × d.
#[inline]
fn moved(m: &Sv<f64>, d: &Vector3<f64>) -> Sv<f64> {
    Sv::new(m.ang, m.lin + m.ang.cross(d))
}

#[cfg(test)]
mod tests {
    use super::super::spatial::{Xform, axis_angle};
    use super::*;

    #[test]
    fn a_rigid_inertia_rotated_then_moved_is_its_parallel_axis_transform() {
        // ᴮX_A = (E, r) puts the body's frame at origin r with rotation Eᵀ.
        let x = Xform {
            E: axis_angle(&Vector3::new(0.2, 0.9, -0.4).normalize(), 1.3),
            r: Vector3::new(0.3, -0.8, 0.5),
        };
        let I = RigidInertia::new(
            2.5,
            Vector3::new(0.1, -0.2, 0.05),
            Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25),
        );
        let want = I.to_parent(&x);
        // Rotated into the parent's axes about the body's origin, then moved
        // to the parent's origin, −r from it.
        let (rotated, m, h) = Blocks::rigid_in_base(&I, &x.E.transpose());
        assert_eq!(m, 2.5);
        assert!((h - x.E.transpose() * I.h).amax() < 1e-15);
        let got = rotated.moved_by(&-x.r);
        assert!(
            (got.A - want.Ibar).amax() < 1e-14,
            "{}",
            (got.A - want.Ibar).amax()
        );
        assert!((got.B - skew(&want.h)).amax() < 1e-14);
        assert!((got.C - Matrix3::from_diagonal_element(2.5)).amax() == 0.0);
    }
}
