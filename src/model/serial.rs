//! A serial-chain arm of revolute and prismatic joints, read from URDF.
//!
//! Bodies are numbered 1..n from the base; body i moves with joint i. The
//! chain's geometry is the URDF's: a joint's `origin` places its frame in
//! the parent link's frame, its `axis` (in its own frame) is the motion
//! direction, and the child link's frame is the joint frame moved by q.
//! Links attached by `fixed` joints are lumped into the moving body they
//! hang from (a tool, a flange), or ignored when they hang from the base.
//! Gravity and friction are not in URDF's inertial model: they are
//! settings of the arm ([`SerialArm::with_gravity`], [`SerialArm::with_friction`]).

#![allow(non_snake_case)]

use super::spatial::{RigidInertia, Xform, axis_angle};
use crate::fields::{FieldError, num};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::BTreeMap;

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
    /// The body's inertia in its own frame, fixed links lumped in.
    pub inertia: RigidInertia,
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
}

/// A validated URDF link inertia: mass, centre of mass and rotational
/// inertia about it, in the link frame.
fn link_inertia(link: &urdf_rs::Link, moving: bool) -> Result<RigidInertia, FieldError> {
    let field = format!("link `{}`", link.name);
    let i = &link.inertial;
    let m = i.mass.value;
    let bad = |what: String| Err(FieldError::new(field.clone(), what));
    let all = [
        m,
        i.inertia.ixx,
        i.inertia.ixy,
        i.inertia.ixz,
        i.inertia.iyy,
        i.inertia.iyz,
        i.inertia.izz,
    ]
    .into_iter()
    .chain(i.origin.xyz.0)
    .chain(i.origin.rpy.0);
    if let Some(v) = all.into_iter().find(|v| !v.is_finite()) {
        return bad(format!(
            "the inertial element has a non-finite number ({})",
            num(v)
        ));
    }
    if m < 0.0 || (moving && m == 0.0) {
        return bad(format!(
            "mass must be positive{}, got {}",
            if moving {
                " (it is moved by a joint)"
            } else {
                ""
            },
            num(m)
        ));
    }
    let t = &i.inertia;
    let I = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    if m > 0.0 {
        let eig = SymmetricEigen::try_new(I, 1e-15, 1000).ok_or_else(|| {
            FieldError::new(
                field.clone(),
                "the eigenvalues of its inertia tensor did not converge",
            )
        })?;
        let mut p: Vec<f64> = eig.eigenvalues.iter().copied().collect();
        p.sort_by(f64::total_cmp);
        let scale = p[2].abs().max(f64::MIN_POSITIVE);
        if p[0] <= 1e-12 * scale {
            return bad(format!(
                "the inertia tensor is not positive definite (principal moments {}, {}, {})",
                num(p[0]),
                num(p[1]),
                num(p[2])
            ));
        }
        // A real mass distribution has I1 + I2 ≥ I3 for its principal moments.
        if p[0] + p[1] < p[2] * (1.0 - 1e-9) {
            return bad(format!(
                "the principal moments {}, {}, {} break the triangle inequality I1 + I2 >= I3: no mass distribution has them",
                num(p[0]),
                num(p[1]),
                num(p[2])
            ));
        }
    }
    let R = rpy(&i.origin.rpy.0);
    Ok(RigidInertia::new(
        m,
        Vector3::from(i.origin.xyz.0),
        R * I * R.transpose(),
    ))
}

/// URDF's rpy: R = R_z(yaw) R_y(pitch) R_x(roll).
fn rpy(v: &[f64; 3]) -> Matrix3<f64> {
    let [r, p, y] = *v;
    axis_angle(&Vector3::z(), y) * axis_angle(&Vector3::y(), p) * axis_angle(&Vector3::x(), r)
}

/// The Plücker transform from a parent frame to a frame placed by `origin`.
fn placement(origin: &urdf_rs::Pose, field: &str) -> Result<Xform<f64>, FieldError> {
    if let Some(v) = origin
        .xyz
        .0
        .iter()
        .chain(&origin.rpy.0)
        .find(|v| !v.is_finite())
    {
        return Err(FieldError::new(
            field,
            format!("the origin has a non-finite number ({})", num(*v)),
        ));
    }
    Ok(Xform {
        E: rpy(&origin.rpy.0).transpose(),
        r: Vector3::from(origin.xyz.0),
    })
}

impl SerialArm {
    /// Read a serial chain from URDF text. Refuses (naming the link or
    /// joint) anything that is not one chain of revolute, continuous,
    /// prismatic and fixed joints with physical inertias. Gravity and
    /// friction start at zero.
    pub fn try_from_urdf(text: &str) -> Result<Self, FieldError> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| FieldError::new("URDF", format!("cannot be parsed: {e}")))?;
        Self::try_from_robot(&robot)
    }

    /// The chain of a parsed URDF robot (see [`SerialArm::try_from_urdf`]).
    pub fn try_from_robot(robot: &urdf_rs::Robot) -> Result<Self, FieldError> {
        let links = link_table(robot)?;
        let (child_of, from) = joint_tables(robot, &links)?;
        let root = root_link(&links, &child_of)?;
        let mut bodies: Vec<Body> = Vec::new();
        // Transform from the current moving body's frame (or the base's) to
        // the frame of the link reached so far through fixed joints.
        let mut pending = Xform::identity();
        let mut link = root;
        let mut visited = 0;
        while let Some(j) = from.get(link) {
            visited += 1;
            if visited > robot.joints.len() {
                return Err(FieldError::new("URDF", "the joints form a loop"));
            }
            let field = format!("joint `{}`", j.name);
            let child = links[j.child.link.as_str()];
            let place = placement(&j.origin, &field)?;
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    Some(JointKind::Revolute)
                }
                urdf_rs::JointType::Prismatic => Some(JointKind::Prismatic),
                urdf_rs::JointType::Fixed => None,
                ref other => {
                    return Err(FieldError::new(
                        field,
                        format!(
                            "has type {}; a serial arm has only revolute, continuous, prismatic and fixed joints",
                            format!("{other:?}").to_lowercase()
                        ),
                    ));
                }
            };
            match kind {
                Some(kind) => {
                    let a = Vector3::from(j.axis.xyz.0);
                    if !a.iter().all(|v| v.is_finite()) || a.norm() < 1e-12 {
                        return Err(FieldError::new(
                            field,
                            format!(
                                "its axis {:?} is not a direction (zero, or not finite)",
                                j.axis.xyz.0
                            ),
                        ));
                    }
                    if bodies.len() == MAX_JOINTS {
                        return Err(FieldError::new(
                            field,
                            format!("the chain has more than {MAX_JOINTS} moving joints"),
                        ));
                    }
                    bodies.push(Body {
                        joint: j.name.clone(),
                        link: child.name.clone(),
                        kind,
                        axis: a.normalize(),
                        tree: pending.then(&place),
                        inertia: link_inertia(child, true)?,
                    });
                    pending = Xform::identity();
                }
                None => {
                    pending = pending.then(&place);
                    let lumped = link_inertia(child, false)?;
                    // A fixed link's inertia in the moving body's frame: the
                    // body frame sees the link through `pending`.
                    if let Some(b) = bodies.last_mut() {
                        b.inertia = b.inertia.plus(&lumped.to_parent(&pending));
                    }
                }
            }
            link = child.name.as_str();
        }
        if bodies.is_empty() {
            return Err(FieldError::new(
                "URDF",
                format!("the chain from `{root}` has no moving joint"),
            ));
        }
        let n = bodies.len();
        Ok(Self {
            name: robot.name.clone(),
            bodies,
            gravity: Vector3::zeros(),
            fd: vec![0.0; n],
            fs: vec![0.0; n],
        })
    }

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
        let joint = match b.kind {
            JointKind::Revolute => Xform {
                E: axis_angle(&b.axis, q).transpose(),
                r: Vector3::zeros(),
            },
            JointKind::Prismatic => Xform {
                E: Matrix3::identity(),
                r: b.axis.map(T::from_real) * q,
            },
        };
        tree.then(&joint)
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

/// A URDF robot's links by name, each defined once.
fn link_table(robot: &urdf_rs::Robot) -> Result<BTreeMap<&str, &urdf_rs::Link>, FieldError> {
    let mut links: BTreeMap<&str, &urdf_rs::Link> = BTreeMap::new();
    for l in &robot.links {
        if links.insert(l.name.as_str(), l).is_some() {
            return Err(FieldError::new(
                format!("link `{}`", l.name),
                "is defined twice",
            ));
        }
    }
    if links.is_empty() {
        return Err(FieldError::new("URDF", "has no links"));
    }
    Ok(links)
}

/// Per link, the joint it is the child of and the one it is the parent of
/// (at most one each: no closed chains, no branches).
#[allow(clippy::type_complexity)]
fn joint_tables<'a>(
    robot: &'a urdf_rs::Robot,
    links: &BTreeMap<&str, &urdf_rs::Link>,
) -> Result<
    (
        BTreeMap<&'a str, &'a urdf_rs::Joint>,
        BTreeMap<&'a str, &'a urdf_rs::Joint>,
    ),
    FieldError,
> {
    let mut child_of: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
    let mut from: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
    for j in &robot.joints {
        let field = format!("joint `{}`", j.name);
        for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains_key(l.as_str()) {
                return Err(FieldError::new(
                    field,
                    format!("its {role} link `{l}` is not defined"),
                ));
            }
        }
        if let Some(other) = child_of.insert(j.child.link.as_str(), j) {
            return Err(FieldError::new(
                field,
                format!(
                    "link `{}` is the child of both joint `{}` and this one: a closed chain, which a serial arm cannot have",
                    j.child.link, other.name
                ),
            ));
        }
        if let Some(other) = from.insert(j.parent.link.as_str(), j) {
            return Err(FieldError::new(
                field,
                format!(
                    "link `{}` is the parent of both joint `{}` and this one: a branched tree, not a serial chain",
                    j.parent.link, other.name
                ),
            ));
        }
    }
    Ok((child_of, from))
}

/// The one link that is no joint's child: the base.
fn root_link<'a>(
    links: &BTreeMap<&'a str, &urdf_rs::Link>,
    child_of: &BTreeMap<&str, &urdf_rs::Joint>,
) -> Result<&'a str, FieldError> {
    let roots: Vec<&str> = links
        .keys()
        .copied()
        .filter(|l| !child_of.contains_key(l))
        .collect();
    match roots.as_slice() {
        [r] => Ok(*r),
        [] => Err(FieldError::new(
            "URDF",
            "every link is some joint's child: the joints form a loop",
        )),
        _ => Err(FieldError::new(
            "URDF",
            format!(
                "links {} are each the root of a chain: a serial arm has one base",
                roots
                    .iter()
                    .map(|r| format!("`{r}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )),
    }
}
