//! A serial-chain arm of revolute and prismatic joints (read from URDF by
//! [`super::urdf`]).
//!
//! Bodies are numbered 1..n from the base; body i moves with joint i. A
//! joint's `tree` transform places its frame in the previous body's frame,
//! its `axis` (in its own frame) is the motion direction, and the body's
//! frame is the joint frame moved by q. Gravity and friction are not in
//! URDF's inertial model: they are settings of the arm
//! ([`SerialArm::with_gravity`], [`SerialArm::with_friction`]).

#![allow(non_snake_case)]

use super::spatial::{RigidInertia, Xform, axis_angle};
use crate::fields::FieldError;
use nalgebra::{Matrix3, Vector3};

/// The largest number of moving joints an arm may have: two states each,
/// within [`crate::limits::MAX_PLANT_STATES`].
pub const MAX_JOINTS: usize = crate::limits::MAX_PLANT_STATES / 2;

/// How a joint moves its child.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis by q (rad); URDF `revolute` or `continuous`.
    Revolute,
    /// Translation along the axis by q (m).
    Prismatic,
}

/// One moving body of the chain and the joint that moves it.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// The URDF joint's name.
    pub joint: String,
    /// The URDF child link's name.
    pub link: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// From the previous body's frame (or the base) to this joint's frame at q = 0.
    pub tree: Xform<f64>,
    /// The body's inertia in its own frame, with every link fixed or
    /// locked to it lumped in.
    pub inertia: RigidInertia,
    /// The URDF's position limits [lower, upper], where it states them
    /// (not for `continuous` joints).
    pub limits: Option<[f64; 2]>,
}

/// (k, ±1) where `a` is ±e_k exactly.
#[inline]
fn principal(a: &Vector3<f64>) -> Option<(usize, f64)> {
    (0..3).find_map(|k| {
        let others = (0..3).filter(|&j| j != k).all(|j| a[j] == 0.0);
        (others && a[k].abs() == 1.0).then_some((k, a[k]))
    })
}

/// A serial-chain arm: the bodies from the base outwards, gravity, and
/// per-joint friction τ_f = f_d q̇ + f_s σ(q̇).
#[derive(Debug, Clone, PartialEq)]
pub struct SerialArm {
    /// The robot's name in its URDF.
    pub name: String,
    /// The moving bodies, base first.
    pub bodies: Vec<Body>,
    /// Gravitational acceleration in the base frame (m/s²).
    pub gravity: Vector3<f64>,
    /// Viscous friction per joint (N m s or N s/m).
    pub fd: Vec<f64>,
    /// Coulomb friction per joint (N m or N).
    pub fs: Vec<f64>,
    /// The URDF joints off the chain that move, and the positions they are
    /// locked at (their links are lumped into the chain).
    pub locked: Vec<(String, f64)>,
}

impl SerialArm {
    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.bodies.len()
    }

    /// The same arm under `gravity` (m/s², base frame).
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Self {
        self.gravity = gravity;
        self
    }

    /// The same arm with viscous `fd` and Coulomb `fs` friction per joint;
    /// their lengths must be the number of joints.
    pub fn with_friction(mut self, fd: Vec<f64>, fs: Vec<f64>) -> Result<Self, FieldError> {
        for (name, v) in [("fd", &fd), ("fs", &fs)] {
            if v.len() != self.dof() {
                return Err(FieldError::new(
                    name,
                    format!(
                        "has {} entries but the arm has {} joints",
                        v.len(),
                        self.dof()
                    ),
                ));
            }
            crate::fields::check_non_negative(name, v)?;
        }
        self.fd = fd;
        self.fs = fs;
        Ok(self)
    }

    /// The transform from body i's parent frame to body i's frame at q_i.
    #[inline]
    pub(crate) fn joint_xform<T: super::spatial::Real>(&self, i: usize, q: T) -> Xform<T> {
        let b = &self.bodies[i];
        let tree = Xform {
            E: b.tree.E.map(T::from_real),
            r: b.tree.r.map(T::from_real),
        };
        let joint = motion(b.kind, &b.axis, q);
        tree.then(&joint)
    }

    /// Joint i at q in base-aligned axes, given `R`, the rotation of body
    /// i−1 (body to base coordinates): body i's rotation, the offset of its
    /// origin from body i−1's (base axes), and its motion subspace about its
    /// own origin. For a revolute joint Rot(a, q) = c 1 + s a× + (1 − c) a aᵀ
    /// is applied to the joint frame's rotation M, and Rot a = a.
    #[inline(always)]
    pub(crate) fn joint_in_base(
        &self,
        i: usize,
        R: &Matrix3<f64>,
        q: f64,
    ) -> (Matrix3<f64>, Vector3<f64>, super::spatial::Sv<f64>) {
        self.joint_in_base_with(i, R, q, || q.sin_cos())
    }

    /// [`joint_in_base`](Self::joint_in_base) with a revolute joint's
    /// (sin q, cos q) from `sin_cos` (called for revolute joints only).
    #[inline(always)]
    pub(crate) fn joint_in_base_with(
        &self,
        i: usize,
        R: &Matrix3<f64>,
        q: f64,
        sin_cos: impl FnOnce() -> (f64, f64),
    ) -> (Matrix3<f64>, Vector3<f64>, super::spatial::Sv<f64>) {
        let b = &self.bodies[i];
        let r = R * b.tree.r;
        let M = R * b.tree.E.transpose();
        let axis = principal(&b.axis);
        // About ±e_k, M a is ± M's column k: the same value without the
        // products by zero.
        let Ma = match axis {
            Some((k, sign)) => M.column(k) * sign,
            None => M * b.axis,
        };
        match b.kind {
            JointKind::Revolute => {
                let (sn, cs) = sin_cos();
                let Ri = match axis {
                    // About ±e_k only two columns of M turn (URDF axes are
                    // mostly principal).
                    Some((k, sign)) => {
                        let (i1, i2, sn) = ((k + 1) % 3, (k + 2) % 3, sign * sn);
                        let (c1, c2) = (M.column(i1).into_owned(), M.column(i2).into_owned());
                        let mut Ri = M;
                        Ri.set_column(i1, &(c1 * cs + c2 * sn));
                        Ri.set_column(i2, &(c2 * cs - c1 * sn));
                        Ri
                    }
                    None => {
                        M * cs
                            + (M * super::spatial::skew(&b.axis)) * sn
                            + (Ma * (1.0 - cs)) * b.axis.transpose()
                    }
                };
                (Ri, r, super::spatial::Sv::new(Ma, Vector3::zeros()))
            }
            JointKind::Prismatic => (M, r + Ma * q, super::spatial::Sv::new(Vector3::zeros(), Ma)),
        }
    }

    /// The motion subspace S_i of joint i: [axis; 0] or [0; axis].
    #[inline]
    pub(crate) fn subspace<T: super::spatial::Real>(&self, i: usize) -> super::spatial::Sv<T> {
        let b = &self.bodies[i];
        let a = b.axis.map(T::from_real);
        match b.kind {
            JointKind::Revolute => super::spatial::Sv::new(a, Vector3::zeros()),
            JointKind::Prismatic => super::spatial::Sv::new(Vector3::zeros(), a),
        }
    }
}

/// The motion of a joint of `kind` about or along `axis` by q: from the
/// joint frame to the child's frame.
#[inline]
pub(crate) fn motion<T: super::spatial::Real>(
    kind: JointKind,
    axis: &Vector3<f64>,
    q: T,
) -> Xform<T> {
    match kind {
        JointKind::Revolute => Xform {
            E: axis_angle(axis, q).transpose(),
            r: Vector3::zeros(),
        },
        JointKind::Prismatic => Xform {
            E: Matrix3::identity(),
            r: axis.map(T::from_real) * q,
        },
    }
}
