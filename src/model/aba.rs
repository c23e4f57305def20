//! The articulated-body algorithm: forward dynamics q̈ = M(q)⁻¹ (τ − c − g)
//! of a serial arm in O(n) (Featherstone 2008, §7.3), without friction.
//!
//! It runs in base coordinates (Featherstone's "absolute coordinates",
//! §7.3's remark): each body's inertia is moved to the base once, so the
//! backward pass adds articulated inertias without transforming them, and
//! velocities and accelerations add without transforms. In link
//! coordinates each step of the backward pass moves a 6 × 6 articulated
//! inertia to the parent frame, the costliest step of the algorithm. The
//! work arrays live in an [`AbaWorkspace`], so that a simulator that keeps
//! one calls [`SerialArm::forward_dynamics_in`] without allocating.

#![allow(non_snake_case)]

use super::JointKind;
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
    /// to base coordinates) and origin `p` in the base: the same inertia in
    /// base coordinates, about the base's origin.
    #[inline]
    /// Also returns its mass and first moment h in the base.
    fn rigid_in_base(
        I: &RigidInertia,
        R: &Matrix3<f64>,
        p: &Vector3<f64>,
    ) -> (Self, f64, Vector3<f64>) {
        // Ī_O = R Ī Rᵀ − m p× p× − p× h× − h× p× with h = R h_body, by the
        // parallel-axis theorem; a× b× = b aᵀ − (a·b) 1 writes it without
        // the cross-product matrices.
        let h = R * I.h;
        let m = I.m;
        let ph = p.dot(&h);
        let mut A = R * I.Ibar * R.transpose()
            - (p * p.transpose()) * m
            - h * p.transpose()
            - p * h.transpose();
        let diag = m * p.dot(p) + 2.0 * ph;
        for k in 0..3 {
            A[(k, k)] += diag;
        }
        let hO = p * m + h;
        (
            Self {
                A,
                B: skew(&hO),
                C: Matrix3::from_diagonal_element(m),
            },
            m,
            hO,
        )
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
        // Body i's frame in the base: rotation R (body to base coordinates)
        // and origin p; everything below is in base coordinates.
        let mut R = Matrix3::<f64>::identity();
        let mut p = Vector3::<f64>::zeros();
        let mut v = Sv::<f64>::zero();
        for i in 0..n {
            let b = &self.bodies[i];
            // The joint frame at q = 0 (M: its rotation to base coordinates),
            // then the joint's motion in it: for a revolute joint
            // Rot(a, q) = c 1 + s a× + (1 − c) a aᵀ, and Rot a = a.
            p += R * b.tree.r;
            let M = R * b.tree.E.transpose();
            let Ma = M * b.axis;
            let s = match b.kind {
                JointKind::Revolute => {
                    let (sn, cs) = q[i].sin_cos();
                    R = M * cs + (M * skew(&b.axis)) * sn + (Ma * (1.0 - cs)) * b.axis.transpose();
                    Sv::new(Ma, p.cross(&Ma))
                }
                JointKind::Prismatic => {
                    R = M;
                    p += Ma * q[i];
                    Sv::new(Vector3::zeros(), Ma)
                }
            };
            let vj = s.scale(qd[i]);
            v = v + vj;
            ws.c[i] = v.cross_motion(&vj);
            let (I, m, h) = Blocks::rigid_in_base(&b.inertia, &R, &p);
            // I v for a rigid body: (Ī ω + h × v, m v − h × ω).
            let Iv = Sv::new(I.A * v.ang + h.cross(&v.lin), v.lin * m - h.cross(&v.ang));
            ws.pa[i] = v.cross_force(&Iv);
            ws.ia[i] = I;
            ws.s[i] = s;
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
                // Iᵃ = I − U Uᵀ / D, blockwise.
                let ia = &ws.ia[i];
                let Ia = Blocks {
                    A: ia.A - U.ang * (U.ang.transpose() / D),
                    B: ia.B - U.ang * (U.lin.transpose() / D),
                    C: ia.C - U.lin * (U.lin.transpose() / D),
                };
                let pa = ws.pa[i] + Ia.apply(&ws.c[i]) + U.scale(u / D);
                ws.ia[i - 1].add(&Ia);
                ws.pa[i - 1] = ws.pa[i - 1] + pa;
            }
        }
        let mut a = Sv::new(Vector3::zeros(), -self.gravity);
        for (i, out) in qdd.iter_mut().enumerate() {
            let a1 = a + ws.c[i];
            *out = (ws.u[i] - dot(&ws.u_col[i], &a1)) / ws.d[i];
            a = a1 + ws.s[i].scale(*out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::spatial::{Xform, axis_angle};
    use super::*;

    #[test]
    fn a_rigid_inertia_in_base_coordinates_is_its_parallel_axis_transform() {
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
        let (got, m, h) = Blocks::rigid_in_base(&I, &x.E.transpose(), &x.r);
        assert_eq!(m, 2.5);
        assert!((h - want.h).amax() < 1e-14);
        assert!(
            (got.A - want.Ibar).amax() < 1e-14,
            "{}",
            (got.A - want.Ibar).amax()
        );
        assert!((got.B - skew(&want.h)).amax() < 1e-14);
        assert!((got.C - Matrix3::from_diagonal_element(2.5)).amax() == 0.0);
    }
}
