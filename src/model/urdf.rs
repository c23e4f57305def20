//! Reading an arm from URDF: a kinematic tree becomes the serial chain
//! asked for, as Pinocchio's reduced models do.
//!
//! The arm is the path of joints from the base link (the URDF's root, or
//! [`ChainSelection::base`]) to the tip link ([`ChainSelection::tip`], or
//! where the joints that move stop: see [`ChainSelection`]). Every other
//! link below the base is lumped (mass, centre of mass and inertia) into
//! the chain body it hangs from: through `fixed` joints, or through moving
//! joints locked at a stated position ([`ChainSelection::lock`]). Links
//! fixed to the base do not move and are ignored. A `<mimic>` joint off the
//! chain is locked where its relation to the joint it mimics puts it; on
//! the chain it is refused, never ignored.

#![allow(non_snake_case)]

use super::serial::{Body, JointKind, MAX_JOINTS, SerialArm, motion};
use super::spatial::{RigidInertia, Xform, axis_angle};
use crate::fields::{FieldError, num};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::BTreeMap;

/// Which part of a URDF tree is the arm, and where the rest is held.
///
/// ```
/// use uio_fdi::model::{ChainSelection, SerialArm};
/// let text = std::fs::read_to_string("designs/robots/panda.urdf")?;
/// let sel = ChainSelection {
///     tip: Some("panda_hand".into()),
///     lock: [("panda_finger_joint1".to_string(), 0.02)].into(),
///     ..ChainSelection::default()
/// };
/// let arm = SerialArm::try_from_urdf_with(&text, &sel)?;
/// assert_eq!(arm.dof(), 7);
/// // The second finger mimics the first: locked where its <mimic> puts it.
/// assert_eq!(arm.locked[1], ("panda_finger_joint2".to_string(), 0.02));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChainSelection {
    /// The link the arm is mounted on (default: the URDF's root). The
    /// joints above it must be fixed.
    pub base: Option<String>,
    /// The arm's last link. Without one the chain follows the joints that
    /// move (and are not locked) from the base for as long as they lie on
    /// one path; where they branch it is refused, naming the branch.
    pub tip: Option<String>,
    /// Positions (rad or m) of the moving joints off the chain, by name.
    pub lock: BTreeMap<String, f64>,
}

impl ChainSelection {
    /// This selection with a lock for every moving joint off the chain that
    /// has none and follows no `<mimic>`: at 0, or the limit nearest it.
    /// What `init` writes, so that a spec states every locked position.
    pub fn completed(&self, text: &str) -> Result<Self, FieldError> {
        let robot = parse(text)?;
        let tree = Tree::new(&robot)?;
        // Without a tip the chain is where the unlocked joints lead; lock
        // nothing that would decide it.
        let (_, _, chain) = tree.chain(self)?;
        let mut out = self.clone();
        for j in tree.joints.values() {
            if on(&chain, &j.name)
                || kind_of(j)?.is_none()
                || j.mimic.is_some()
                || !tree.carried(j, &chain)
            {
                continue;
            }
            out.lock
                .entry(j.name.clone())
                .or_insert_with(|| default_lock(j));
        }
        Ok(out)
    }

    /// Whether a [`FieldError`] of the loader names this selection's own
    /// settings (`base`, `tip`, `lock.JOINT`) rather than the URDF.
    pub fn names(field: &str) -> bool {
        ["base", "tip", "lock."]
            .iter()
            .any(|f| field.starts_with(f))
    }
}

impl SerialArm {
    /// Read a serial chain from URDF text: the whole URDF must be one chain
    /// of moving joints (fixed branches are lumped or ignored). See
    /// [`SerialArm::try_from_urdf_with`] for trees. Gravity and friction
    /// start at zero.
    pub fn try_from_urdf(text: &str) -> Result<Self, FieldError> {
        Self::try_from_urdf_with(text, &ChainSelection::default())
    }

    /// Read the chain `sel` selects from URDF text. Refuses, naming the
    /// link or joint: joint types other than revolute, continuous,
    /// prismatic and fixed; closed chains; unphysical inertias; branches
    /// of moving joints the selection does not resolve; a lock that is
    /// missing, unknown or outside the joint's limits; `<mimic>` on the
    /// chain.
    pub fn try_from_urdf_with(text: &str, sel: &ChainSelection) -> Result<Self, FieldError> {
        Self::try_from_robot(&parse(text)?, sel)
    }

    /// The chain `sel` selects from a parsed URDF robot.
    pub fn try_from_robot(
        robot: &urdf_rs::Robot,
        sel: &ChainSelection,
    ) -> Result<Self, FieldError> {
        let tree = Tree::new(robot)?;
        let (base, tip, chain) = tree.chain(sel)?;
        let locked = tree.locks(base, &chain, sel)?;
        let mut lump = Lumping {
            tree: &tree,
            chain: &chain,
            locked: &locked,
            bodies: Vec::new(),
        };
        lump.walk(base, None, Xform::identity())?;
        let bodies = lump.bodies;
        check_masses(&bodies)?;
        if bodies.is_empty() {
            return Err(FieldError::new(
                "URDF",
                format!("the chain from `{base}` to `{tip}` has no moving joint"),
            ));
        }
        let n = bodies.len();
        Ok(Self {
            name: robot.name.clone(),
            bodies,
            gravity: Vector3::zeros(),
            fd: vec![0.0; n],
            fs: vec![0.0; n],
            locked: locked
                .into_iter()
                .map(|(j, v)| (j.to_string(), v))
                .collect(),
        })
    }
}

fn parse(text: &str) -> Result<urdf_rs::Robot, FieldError> {
    urdf_rs::read_from_string(text)
        .map_err(|e| FieldError::new("URDF", format!("cannot be parsed: {e}")))
}

/// Whether joint `name` is on `chain`.
fn on(chain: &[&urdf_rs::Joint], name: &str) -> bool {
    chain.iter().any(|c| c.name == name)
}

/// Where an off-chain joint is locked unless a position is stated: at 0,
/// or the limit nearest it.
fn default_lock(j: &urdf_rs::Joint) -> f64 {
    limits(j).map_or(0.0, |[lo, hi]| 0.0f64.clamp(lo, hi))
}

/// A URDF's links and joints as a tree.
struct Tree<'a> {
    links: BTreeMap<&'a str, &'a urdf_rs::Link>,
    joints: BTreeMap<&'a str, &'a urdf_rs::Joint>,
    /// The joint each link is the child of.
    parent: BTreeMap<&'a str, &'a urdf_rs::Joint>,
    /// The joints each link is the parent of, in the URDF's order.
    children: BTreeMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    root: &'a str,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, FieldError> {
        let links = link_table(robot)?;
        let mut t = Tree {
            links,
            joints: BTreeMap::new(),
            parent: BTreeMap::new(),
            children: BTreeMap::new(),
            root: "",
        };
        for j in &robot.joints {
            t.add(j)?;
        }
        t.root = root_link(&t.links, &t.parent)?;
        t.check_connected()?;
        Ok(t)
    }

    fn add(&mut self, j: &'a urdf_rs::Joint) -> Result<(), FieldError> {
        let field = format!("joint `{}`", j.name);
        for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !self.links.contains_key(l.as_str()) {
                return Err(FieldError::new(
                    field,
                    format!("its {role} link `{l}` is not defined"),
                ));
            }
        }
        if self.joints.insert(j.name.as_str(), j).is_some() {
            return Err(FieldError::new(field, "is defined twice"));
        }
        if let Some(other) = self.parent.insert(j.child.link.as_str(), j) {
            return Err(FieldError::new(
                field,
                format!(
                    "link `{}` is the child of both joint `{}` and this one: a closed chain, which a serial arm cannot have",
                    j.child.link, other.name
                ),
            ));
        }
        self.children
            .entry(j.parent.link.as_str())
            .or_default()
            .push(j);
        Ok(())
    }

    /// Every link is reached from the root: with one parent per link, the
    /// links that are not form a loop of joints.
    fn check_connected(&self) -> Result<(), FieldError> {
        let mut seen = std::collections::BTreeSet::new();
        let mut stack = vec![self.root];
        while let Some(l) = stack.pop() {
            if seen.insert(l) {
                stack.extend(self.children_of(l).iter().map(|j| j.child.link.as_str()));
            }
        }
        match self.links.keys().find(|l| !seen.contains(*l)) {
            None => Ok(()),
            Some(l) => Err(FieldError::new(
                format!("joint `{}`", self.parent[l].name),
                format!(
                    "link `{l}` cannot be reached from the root `{}`: the joints form a loop",
                    self.root
                ),
            )),
        }
    }

    /// The joints above `link`, nearest first (the tree has no loop:
    /// [`Tree::check_connected`]).
    fn ancestors(&self, link: &str) -> impl Iterator<Item = &'a urdf_rs::Joint> + '_ {
        std::iter::successors(self.parent.get(link).copied(), |j| {
            self.parent.get(j.parent.link.as_str()).copied()
        })
    }

    /// The base, the tip and the joints between them that `sel` selects.
    #[allow(clippy::type_complexity)]
    fn chain(
        &self,
        sel: &ChainSelection,
    ) -> Result<(&'a str, &'a str, Vec<&'a urdf_rs::Joint>), FieldError> {
        let base = self.base(sel)?;
        let tip = match &sel.tip {
            Some(t) => self.link(t, "tip")?,
            None => self.default_tip(base, sel)?,
        };
        Ok((base, tip, self.path(base, tip)?))
    }

    fn children_of(&self, link: &str) -> &[&'a urdf_rs::Joint] {
        self.children.get(link).map_or(&[], Vec::as_slice)
    }

    fn link(&self, name: &str, role: &str) -> Result<&'a str, FieldError> {
        self.links
            .get_key_value(name)
            .map(|(k, _)| *k)
            .ok_or_else(|| FieldError::new(role, format!("link `{name}` is not in the URDF")))
    }

    /// The base link; the joints above it must not move.
    fn base(&self, sel: &ChainSelection) -> Result<&'a str, FieldError> {
        let base = match &sel.base {
            Some(b) => self.link(b, "base")?,
            None => return Ok(self.root),
        };
        for j in self.ancestors(base) {
            if kind_of(j)?.is_some() {
                return Err(FieldError::new(
                    format!("joint `{}`", j.name),
                    format!(
                        "moves the base link `{base}` (it lies above it): the base must be fixed"
                    ),
                ));
            }
        }
        Ok(base)
    }

    /// Whether the subtree below `j` (and `j` itself) has a joint that moves
    /// and is not locked.
    fn moves(&self, j: &urdf_rs::Joint, sel: &ChainSelection) -> Result<bool, FieldError> {
        // A <mimic> joint is held when the joint it follows is.
        let held = sel.lock.contains_key(&j.name)
            || j.mimic
                .as_ref()
                .is_some_and(|m| sel.lock.contains_key(&m.joint));
        if kind_of(j)?.is_some() && !held {
            return Ok(true);
        }
        for c in self.children_of(&j.child.link) {
            if self.moves(c, sel)? {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Without a named tip: follow the one branch that moves.
    fn default_tip(&self, base: &'a str, sel: &ChainSelection) -> Result<&'a str, FieldError> {
        let mut link = base;
        loop {
            let mut moving = Vec::new();
            for j in self.children_of(link) {
                if self.moves(j, sel)? {
                    moving.push(*j);
                }
            }
            match moving.as_slice() {
                [] => return Ok(link),
                [j] => link = j.child.link.as_str(),
                [a, b, ..] => {
                    return Err(FieldError::new(
                        format!("joint `{}`", b.name),
                        format!(
                            "link `{link}` is the parent of both joint `{}` and this one, and joints move below both: a branched tree, not a serial chain; name the arm's last link as its tip (a spec's robot.tip) and lock the joints of the other branches (robot.lock)",
                            a.name
                        ),
                    ));
                }
            }
        }
    }

    /// The joints from `base` down to `tip`, base first.
    fn path(&self, base: &str, tip: &'a str) -> Result<Vec<&'a urdf_rs::Joint>, FieldError> {
        if tip == base {
            return Ok(Vec::new());
        }
        let mut path = Vec::new();
        for j in self.ancestors(tip) {
            path.push(j);
            if j.parent.link == base {
                path.reverse();
                return Ok(path);
            }
        }
        Err(FieldError::new(
            "tip",
            format!("link `{tip}` is not below the base link `{base}`"),
        ))
    }

    /// The positions of the moving joints below `base` that are off the
    /// chain: stated in `sel.lock`, or given by their `<mimic>`.
    fn locks(
        &self,
        base: &str,
        chain: &[&urdf_rs::Joint],
        sel: &ChainSelection,
    ) -> Result<Vec<(&'a str, f64)>, FieldError> {
        let on_chain = |name: &str| on(chain, name);
        for j in chain {
            if let Some(m) = &j.mimic {
                return Err(FieldError::new(
                    format!("joint `{}`", j.name),
                    format!(
                        "mimics joint `{}` (<mimic>) and is on the arm's chain: coupled joints are not supported; end the chain before it (tip) or lock it",
                        m.joint
                    ),
                ));
            }
        }
        for (name, v) in &sel.lock {
            let field = format!("lock.{name}");
            let Some(j) = self.joints.get(name.as_str()) else {
                return Err(FieldError::new(field, "names no joint of the URDF"));
            };
            if kind_of(j)?.is_none() {
                return Err(FieldError::new(
                    field,
                    "is a fixed joint: it has no position",
                ));
            }
            if on_chain(name) {
                return Err(FieldError::new(
                    field,
                    "is on the arm's chain: a chain joint moves",
                ));
            }
            if !self.below(&j.child.link, base) {
                return Err(FieldError::new(
                    field,
                    format!("is not below the base link `{base}`"),
                ));
            }
            check_in_limits(j, *v, &field)?;
        }
        let mut out = Vec::new();
        let mut missing = Vec::new();
        for j in self.joints.values() {
            if on_chain(&j.name) || kind_of(j)?.is_none() || !self.carried(j, chain) {
                continue;
            }
            match self.lock_of(j, sel, &on_chain, 0)? {
                Some(v) => out.push((j.name.as_str(), v)),
                None => missing.push(*j),
            }
        }
        if !missing.is_empty() {
            return Err(missing_locks(&missing));
        }
        Ok(out)
    }

    /// The locked position of off-chain joint `j`, or None if none is stated.
    fn lock_of(
        &self,
        j: &urdf_rs::Joint,
        sel: &ChainSelection,
        on_chain: &dyn Fn(&str) -> bool,
        depth: usize,
    ) -> Result<Option<f64>, FieldError> {
        let field = format!("joint `{}`", j.name);
        let stated = sel.lock.get(&j.name).copied();
        let Some(m) = &j.mimic else {
            return Ok(stated);
        };
        let Some(src) = self.joints.get(m.joint.as_str()) else {
            return Err(FieldError::new(
                field,
                format!("mimics joint `{}`, which is not in the URDF", m.joint),
            ));
        };
        if on_chain(&src.name) {
            return Err(FieldError::new(
                field,
                format!(
                    "mimics joint `{}` of the arm's chain (<mimic>): it would move with it, which a serial chain cannot hold",
                    src.name
                ),
            ));
        }
        if depth > self.joints.len() {
            return Err(FieldError::new(field, "its <mimic> relations form a loop"));
        }
        let Some(vs) = self.lock_of(src, sel, on_chain, depth + 1)? else {
            return Ok(None);
        };
        let v = m.multiplier.unwrap_or(1.0) * vs + m.offset.unwrap_or(0.0);
        if let Some(s) = stated
            && (s - v).abs() > 1e-12 * v.abs().max(1.0)
        {
            return Err(FieldError::new(
                format!("lock.{}", j.name),
                format!(
                    "is {} but the joint mimics `{}` locked at {}, which puts it at {}",
                    num(s),
                    src.name,
                    num(vs),
                    num(v)
                ),
            ));
        }
        check_in_limits(j, v, &field)?;
        Ok(Some(v))
    }

    /// Whether joint `j` hangs from a body the chain moves (else it is
    /// fixed to the base, and where it stands does not matter).
    fn carried(&self, j: &urdf_rs::Joint, chain: &[&urdf_rs::Joint]) -> bool {
        self.ancestors(&j.parent.link)
            .any(|p| on(chain, &p.name) && kind_of(p).ok().flatten().is_some())
    }

    /// Whether `link` is `base` or below it.
    fn below(&self, link: &str, base: &str) -> bool {
        link == base || self.ancestors(link).any(|j| j.parent.link == base)
    }
}

/// The refusal of off-chain joints with no stated position, with a
/// `lock:` section that would state them.
fn missing_locks(missing: &[&urdf_rs::Joint]) -> FieldError {
    let names: Vec<String> = missing.iter().map(|j| format!("`{}`", j.name)).collect();
    let suggestion: Vec<String> = missing
        .iter()
        .map(|j| format!("{}: {}", j.name, num(default_lock(j))))
        .collect();
    FieldError::new(
        format!("joint `{}`", missing[0].name),
        format!(
            "joints {} move but are off the arm's chain: lock each at a position (e.g. lock: {{{}}})",
            names.join(", "),
            suggestion.join(", ")
        ),
    )
}

/// A joint's position limits, where the URDF states them.
fn limits(j: &urdf_rs::Joint) -> Option<[f64; 2]> {
    let l = &j.limit;
    let stated = matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
    );
    (stated && l.lower < l.upper && l.lower.is_finite() && l.upper.is_finite())
        .then_some([l.lower, l.upper])
}

fn check_in_limits(j: &urdf_rs::Joint, v: f64, field: &str) -> Result<(), FieldError> {
    if !v.is_finite() {
        return Err(FieldError::new(
            field,
            format!("must be finite, got {}", num(v)),
        ));
    }
    match limits(j) {
        Some([lo, hi]) if v < lo - 1e-9 || v > hi + 1e-9 => Err(FieldError::new(
            field,
            format!(
                "{} is outside joint `{}`'s limits [{}, {}]",
                num(v),
                j.name,
                num(lo),
                num(hi)
            ),
        )),
        _ => Ok(()),
    }
}

/// The walk from the base that makes the chain's bodies and lumps every
/// other link into the body it hangs from.
struct Lumping<'t, 'a> {
    tree: &'t Tree<'a>,
    chain: &'t [&'a urdf_rs::Joint],
    locked: &'t [(&'a str, f64)],
    bodies: Vec<Body>,
}

impl Lumping<'_, '_> {
    /// Visit the joints below `link`, whose frame is `to_link` from the
    /// frame of its owner body (None: fixed to the base).
    fn walk(
        &mut self,
        link: &str,
        owner: Option<usize>,
        to_link: Xform<f64>,
    ) -> Result<(), FieldError> {
        for j in self.tree.children_of(link) {
            let field = format!("joint `{}`", j.name);
            let place = to_link.then(&placement(&j.origin, &field)?);
            let kind = kind_of(j)?;
            let child = self.tree.links[j.child.link.as_str()];
            let on_chain = on(self.chain, &j.name);
            if let (true, Some(kind)) = (on_chain, kind) {
                self.body(j, kind, place, child)?;
                self.walk(
                    &j.child.link,
                    Some(self.bodies.len() - 1),
                    Xform::identity(),
                )?;
                continue;
            }
            let locked = self.locked.iter().find(|(n, _)| *n == j.name);
            let to_child = match (kind, locked) {
                (Some(kind), Some((_, q))) => place.then(&motion(kind, &axis(j, &field)?, *q)),
                // Fixed, or fixed to the base (where it stands does not matter).
                _ => place,
            };
            if let Some(b) = owner {
                let lumped = link_inertia(child)?.to_parent(&to_child);
                self.bodies[b].inertia = self.bodies[b].inertia.plus(&lumped);
            }
            self.walk(&j.child.link, owner, to_child)?;
        }
        Ok(())
    }

    /// The body a moving joint of the chain moves.
    fn body(
        &mut self,
        j: &urdf_rs::Joint,
        kind: JointKind,
        tree: Xform<f64>,
        child: &urdf_rs::Link,
    ) -> Result<(), FieldError> {
        let field = format!("joint `{}`", j.name);
        if self.bodies.len() == MAX_JOINTS {
            return Err(FieldError::new(
                field,
                format!("the chain has more than {MAX_JOINTS} moving joints"),
            ));
        }
        self.bodies.push(Body {
            joint: j.name.clone(),
            link: child.name.clone(),
            kind,
            axis: axis(j, &field)?,
            tree,
            inertia: link_inertia(child)?,
            limits: limits(j),
        });
        Ok(())
    }
}

/// How a URDF joint moves: None for `fixed`; refused for the types a
/// serial arm cannot have.
fn kind_of(j: &urdf_rs::Joint) -> Result<Option<JointKind>, FieldError> {
    match j.joint_type {
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
            Ok(Some(JointKind::Revolute))
        }
        urdf_rs::JointType::Prismatic => Ok(Some(JointKind::Prismatic)),
        urdf_rs::JointType::Fixed => Ok(None),
        ref other => Err(FieldError::new(
            format!("joint `{}`", j.name),
            format!(
                "has type {}; an arm has only revolute, continuous, prismatic and fixed joints",
                format!("{other:?}").to_lowercase()
            ),
        )),
    }
}

/// A moving joint's unit axis.
fn axis(j: &urdf_rs::Joint, field: &str) -> Result<Vector3<f64>, FieldError> {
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
    Ok(a.normalize())
}

/// Every body the chain moves carries mass.
fn check_masses(bodies: &[Body]) -> Result<(), FieldError> {
    match bodies
        .iter()
        .find(|b| b.inertia.m.is_nan() || b.inertia.m <= 0.0)
    {
        None => Ok(()),
        Some(b) => Err(FieldError::new(
            format!("link `{}`", b.link),
            format!(
                "mass must be positive (it is moved by joint `{}`), with the links fixed or locked to it, got {}",
                b.joint,
                num(b.inertia.m)
            ),
        )),
    }
}

/// A validated URDF link inertia: mass, centre of mass and rotational
/// inertia about it, in the link frame.
fn link_inertia(link: &urdf_rs::Link) -> Result<RigidInertia, FieldError> {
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
    if m < 0.0 {
        return bad(format!("mass must be positive, got {}", num(m)));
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

/// A URDF robot's links by name, each defined once.
fn link_table(robot: &urdf_rs::Robot) -> Result<BTreeMap<&str, &urdf_rs::Link>, FieldError> {
    let max = crate::limits::MAX_URDF_LINKS;
    if robot.links.len() > max || robot.joints.len() > max {
        return Err(FieldError::new(
            "URDF",
            format!(
                "has {} links and {} joints; at most {max} of each are supported",
                robot.links.len(),
                robot.joints.len()
            ),
        ));
    }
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
