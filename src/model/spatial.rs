//! Spatial (6D) vector algebra for the rigid-body algorithms, after
//! Featherstone, *Rigid Body Dynamics Algorithms* (2008), ch. 2.
//!
//! Motion and force vectors are stored as their angular and linear 3-vector
//! halves; a Plücker transform as its rotation E and offset r. Everything is
//! generic over the scalar so that the recursive Newton–Euler algorithm can
//! run on complex numbers for complex-step derivatives: nothing here
//! conjugates (nalgebra's `transpose` and `dot` do not), so the imaginary
//! parts carry exact first derivatives.

#![allow(non_snake_case)]

use nalgebra::{ComplexField, Matrix3, Matrix6, Vector3};

/// The scalars the algorithms run on: `f64`, and `Complex<f64>` for
/// complex-step derivatives.
pub trait Real: ComplexField<RealField = f64> + Copy {}
impl<T: ComplexField<RealField = f64> + Copy> Real for T {}

/// A spatial motion (twist, acceleration) or force (wrench) vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sv<T: Real> {
    /// Angular part (ω for motion, the moment n for force).
    pub ang: Vector3<T>,
    /// Linear part (v for motion, the force f).
    pub lin: Vector3<T>,
}

impl<T: Real> Sv<T> {
    /// The zero vector.
    pub fn zero() -> Self {
        Self {
            ang: Vector3::zeros(),
            lin: Vector3::zeros(),
        }
    }

    /// From its two halves.
    pub fn new(ang: Vector3<T>, lin: Vector3<T>) -> Self {
        Self { ang, lin }
    }

    /// Scaled by `s`.
    #[inline]
    pub fn scale(&self, s: T) -> Self {
        Self::new(self.ang * s, self.lin * s)
    }

    /// The pairing mᵀ f of a motion and a force (power), without conjugation.
    #[inline]
    pub fn dot(&self, other: &Self) -> T {
        self.ang.dot(&other.ang) + self.lin.dot(&other.lin)
    }

    /// v ×ₘ m: how a motion vector m changes in a frame moving with v.
    #[inline]
    pub fn cross_motion(&self, m: &Self) -> Self {
        Self::new(
            self.ang.cross(&m.ang),
            self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
        )
    }

    /// v ×* f: how a force vector f changes in a frame moving with v.
    #[inline]
    pub fn cross_force(&self, f: &Self) -> Self {
        Self::new(
            self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
            self.ang.cross(&f.lin),
        )
    }

    /// As a 6-vector [angular; linear] (real part).
    pub fn to_array(&self) -> [T; 6] {
        [
            self.ang.x, self.ang.y, self.ang.z, self.lin.x, self.lin.y, self.lin.z,
        ]
    }
}

impl<T: Real> std::ops::Add for Sv<T> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::new(self.ang + o.ang, self.lin + o.lin)
    }
}

impl<T: Real> std::ops::Sub for Sv<T> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::new(self.ang - o.ang, self.lin - o.lin)
    }
}

/// A Plücker transform ᴮX_A from frame A to frame B: B's axes are E (rows in
/// A coordinates) and its origin is r (in A coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Xform<T: Real> {
    /// Rotation taking A coordinates to B coordinates.
    pub E: Matrix3<T>,
    /// Origin of B in A coordinates.
    pub r: Vector3<T>,
}

impl<T: Real> Xform<T> {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            E: Matrix3::identity(),
            r: Vector3::zeros(),
        }
    }

    /// A motion vector in A coordinates, in B coordinates.
    #[inline]
    pub fn motion(&self, m: &Sv<T>) -> Sv<T> {
        Sv::new(self.E * m.ang, self.E * (m.lin - self.r.cross(&m.ang)))
    }

    /// A force vector in B coordinates, in A coordinates (Xᵀ f, the dual of
    /// [`Xform::motion`]).
    #[inline]
    pub fn force_back(&self, f: &Sv<T>) -> Sv<T> {
        let n = self.E.tr_mul(&f.ang);
        let fl = self.E.tr_mul(&f.lin);
        Sv::new(n + self.r.cross(&fl), fl)
    }

    /// ᶜX_A = ᶜX_B ᴮX_A, with `self` = ᴮX_A and `then` = ᶜX_B.
    #[inline]
    pub fn then(&self, then: &Self) -> Self {
        Self {
            E: then.E * self.E,
            r: self.r + self.E.tr_mul(&then.r),
        }
    }

    /// As the 6 × 6 matrix acting on motion vectors [angular; linear].
    pub fn motion_matrix(&self) -> Matrix6<T> {
        let mut X = Matrix6::zeros();
        let mrx = -(self.E * skew(&self.r));
        X.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.E);
        X.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.E);
        X.fixed_view_mut::<3, 3>(3, 0).copy_from(&mrx);
        X
    }
}

/// The cross-product matrix: skew(a) b = a × b.
#[inline]
pub fn skew<T: Real>(a: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -a.z, a.y, a.z, z, -a.x, -a.y, a.x, z)
}

/// The rotation by angle `q` about the unit axis `a` (Rodrigues).
#[inline]
pub fn axis_angle<T: Real>(a: &Vector3<f64>, q: T) -> Matrix3<T> {
    let (s, c) = (q.sin(), q.cos());
    let a = a.map(T::from_real);
    let K = skew(&a);
    Matrix3::identity() * c + K * s + (a * a.transpose()) * (T::one() - c)
}

/// The spatial inertia of a rigid body in its own frame: mass m, first
/// moment h = m c (c the centre of mass) and rotational inertia about the
/// frame's origin Ī = I_c − m skew(c)².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidInertia {
    /// Mass (kg).
    pub m: f64,
    /// First moment m c (kg m).
    pub h: Vector3<f64>,
    /// Rotational inertia about the frame's origin (kg m²).
    pub Ibar: Matrix3<f64>,
}

impl RigidInertia {
    /// From mass, centre of mass and rotational inertia about the centre of
    /// mass, all in the body's frame.
    pub fn new(m: f64, c: Vector3<f64>, Ic: Matrix3<f64>) -> Self {
        let cx = skew(&c);
        Self {
            m,
            h: c * m,
            Ibar: Ic - cx * cx * m,
        }
    }

    /// No mass.
    pub fn zero() -> Self {
        Self {
            m: 0.0,
            h: Vector3::zeros(),
            Ibar: Matrix3::zeros(),
        }
    }

    /// I v: the momentum of the body moving with v.
    #[inline]
    pub fn apply<T: Real>(&self, v: &Sv<T>) -> Sv<T> {
        let h = self.h.map(T::from_real);
        let Ibar = self.Ibar.map(T::from_real);
        let m = T::from_real(self.m);
        Sv::new(Ibar * v.ang + h.cross(&v.lin), v.lin * m - h.cross(&v.ang))
    }

    /// The same body's inertia in frame A, given ᴮX_A with `self` in B.
    pub fn to_parent(&self, x: &Xform<f64>) -> Self {
        // Rotated into the parent's axes about the body's origin (h' = Eᵀ h),
        // then moved to the parent's origin, −r from it, by the parallel-axis
        // theorem written without cross-product matrices:
        // Ī_O = Ī' + m (r·r 1 − r rᵀ) + 2 (r·h') 1 − r h'ᵀ − h' rᵀ.
        let E = &x.E;
        let rotated = Self {
            m: self.m,
            h: E.tr_mul(&self.h),
            Ibar: E.tr_mul(&(self.Ibar * E)),
        };
        rotated.moved_by(&-x.r)
    }

    /// The same inertia in axes rotated by `R` (from its frame's axes to
    /// the new ones), about the same origin: R Ī Rᵀ and R h.
    #[inline]
    pub fn rotated(&self, R: &Matrix3<f64>) -> Self {
        // R Ī Rᵀ is symmetric: its upper triangle from R Ī, mirrored.
        let A = R * self.Ibar;
        let mut Ibar = Matrix3::zeros();
        for k in 0..3 {
            for l in k..3 {
                let v = A[(k, 0)] * R[(l, 0)] + A[(k, 1)] * R[(l, 1)] + A[(k, 2)] * R[(l, 2)];
                Ibar[(k, l)] = v;
                Ibar[(l, k)] = v;
            }
        }
        Self {
            m: self.m,
            h: R * self.h,
            Ibar,
        }
    }

    /// The same inertia about a point `d` from the frame's origin, in the
    /// same axes (a translation of the frame by d).
    #[inline]
    pub fn moved_by(&self, d: &Vector3<f64>) -> Self {
        // The parallel-axis theorem with r = −d, the old origin seen from
        // the new one.
        let (m, h) = (self.m, self.h);
        let r = -d;
        // Ī − m r rᵀ − r hᵀ − h rᵀ + (m r·r + 2 r·h) 1, symmetric: the
        // upper triangle, mirrored.
        let diag = m * r.dot(&r) + 2.0 * r.dot(&h);
        let mut Ibar = self.Ibar;
        for k in 0..3 {
            for l in k..3 {
                let v = self.Ibar[(k, l)] - r[k] * r[l] * m - r[k] * h[l] - h[k] * r[l];
                Ibar[(k, l)] = v;
                Ibar[(l, k)] = v;
            }
            Ibar[(k, k)] += diag;
        }
        Self {
            m,
            h: h + r * m,
            Ibar,
        }
    }

    /// The sum of two bodies' inertias in the same frame.
    pub fn plus(&self, o: &Self) -> Self {
        Self {
            m: self.m + o.m,
            h: self.h + o.h,
            Ibar: self.Ibar + o.Ibar,
        }
    }

    /// As the 6 × 6 matrix [[Ī, skew(h)], [skew(h)ᵀ, m 1]].
    pub fn matrix(&self) -> Matrix6<f64> {
        let mut I = Matrix6::zeros();
        let hx = skew(&self.h);
        I.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.Ibar);
        I.fixed_view_mut::<3, 3>(0, 3).copy_from(&hx);
        I.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx.transpose());
        I.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.m));
        I
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector6;

    fn v6(s: &Sv<f64>) -> Vector6<f64> {
        Vector6::from_column_slice(&s.to_array())
    }

    fn sample() -> (Xform<f64>, Sv<f64>, Sv<f64>) {
        let E = axis_angle(&Vector3::new(0.3, -0.5, 0.8).normalize(), 0.9_f64);
        let x = Xform {
            E,
            r: Vector3::new(0.2, -0.7, 1.1),
        };
        let m = Sv::new(Vector3::new(0.4, 1.2, -0.3), Vector3::new(-2.0, 0.5, 0.9));
        let f = Sv::new(Vector3::new(1.5, -0.2, 0.7), Vector3::new(0.1, 0.3, -1.9));
        (x, m, f)
    }

    #[test]
    fn transforms_agree_with_their_matrices_and_preserve_power() {
        let (x, m, f) = sample();
        let X = x.motion_matrix();
        assert!((v6(&x.motion(&m)) - X * v6(&m)).norm() < 1e-14);
        // Forces transform by X⁻ᵀ; back by Xᵀ.
        assert!((v6(&x.force_back(&f)) - X.transpose() * v6(&f)).norm() < 1e-14);
        // Power is frame-invariant: (X m)·f_B = m·(Xᵀ f_B).
        let p_b = x.motion(&m).dot(&f);
        let p_a = m.dot(&x.force_back(&f));
        assert!((p_a - p_b).abs() < 1e-13);
        // Composition.
        let (y, _, _) = sample();
        let y = Xform {
            E: y.E.transpose(),
            r: Vector3::new(-0.4, 0.1, 0.3),
        };
        let xy = x.then(&y);
        assert!((xy.motion_matrix() - y.motion_matrix() * X).norm() < 1e-13);
    }

    #[test]
    fn inertia_moves_to_the_parent_frame_as_xt_i_x() {
        let (x, m, _) = sample();
        let I = RigidInertia::new(
            2.5,
            Vector3::new(0.1, -0.3, 0.25),
            Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.4, 0.03, -0.02, 0.03, 0.5),
        );
        let X = x.motion_matrix();
        let want = X.transpose() * I.matrix() * X;
        assert!((I.to_parent(&x).matrix() - want).norm() < 1e-13);
        assert!((v6(&I.apply(&m)) - I.matrix() * v6(&m)).norm() < 1e-14);
        // The cross products are the matrices crm(v) and crf(v) = −crm(v)ᵀ.
        let crm = |v: &Sv<f64>| {
            let mut c = Matrix6::zeros();
            c.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(&v.ang));
            c.fixed_view_mut::<3, 3>(3, 3).copy_from(&skew(&v.ang));
            c.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&v.lin));
            c
        };
        let (_, a, b) = sample();
        assert!((v6(&a.cross_motion(&b)) - crm(&a) * v6(&b)).norm() < 1e-14);
        assert!((v6(&a.cross_force(&b)) + crm(&a).transpose() * v6(&b)).norm() < 1e-14);
    }
}
