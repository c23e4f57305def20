//! Families of true robots and conditions: a scenario that declares what it
//! is unsure of (the robot's parameters, a payload, the sensors' noise, the
//! disturbances) as ranges, drawn afresh for every run, and changes of the
//! true robot in the middle of a run (a payload picked up at time t).
//!
//! Run `i` of a scenario (on noise stream `s`) draws its member from
//! ChaCha8 seeded with the scenario's seed mixed with [`FAMILY_SALT`], on
//! the same stream `s`: every run kind (statistics, thresholds, held-out,
//! evaluation) has its own streams, so calibration, held-out and evaluation
//! runs see disjoint members, and a run's member does not depend on how
//! runs are spread over threads. Every range is uniform.

use crate::fields::{FieldError, check_finite, num};
use crate::model::Arm;
use crate::model::spatial::RigidInertia;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Mixed into the scenario's seed for the family's draws, so that they do
/// not share a stream with the sensors' noise.
pub const FAMILY_SALT: u64 = 0x6a09_e667_f3bc_c908;

/// The heaviest payload a family or change may declare (kg): a bound on
/// input numbers, far above any arm's rating.
pub const MAX_PAYLOAD_KG: f64 = 1e4;

/// Factors on the spec's arm parameters for the simulated robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TruthScale {
    /// On the inertia parameters p1, p2, p3 (a payload scales all three).
    pub p: f64,
    /// On the viscous friction f_d1, f_d2.
    pub fd: f64,
    /// On the Coulomb friction f_s1, f_s2.
    pub fs: f64,
}

impl Default for TruthScale {
    fn default() -> Self {
        Self {
            p: 1.0,
            fd: 1.0,
            fs: 1.0,
        }
    }
}

impl TruthScale {
    /// The spec's arm with these factors applied, checked. Only the paper's
    /// closed-form arm has the parameters p, fd, fs they scale.
    pub(super) fn apply(&self, arm: &Arm) -> Result<Arm, FieldError> {
        let arm = match arm {
            Arm::TwoLink(a) => a,
            Arm::Serial(_) if *self == TruthScale::default() => return Ok(arm.clone()),
            Arm::Serial(_) => {
                return Err(FieldError::new(
                    "truth_scale",
                    "scales the paper's closed-form arm's p, fd and fs; a URDF arm's true robot is its own URDF file (edit a copy of it)",
                ));
            }
        };
        for (name, v) in [("p", self.p), ("fd", self.fd), ("fs", self.fs)] {
            check_finite(&format!("truth_scale.{name}"), &[v])?;
            // Zero friction is a legitimate truth; a zero or negative inertia
            // is not a robot.
            if v < 0.0 || (name == "p" && v == 0.0) {
                return Err(FieldError::new(
                    format!("truth_scale.{name}"),
                    format!(
                        "must be {}, got {v}",
                        if name == "p" {
                            "positive"
                        } else {
                            "non-negative"
                        }
                    ),
                ));
            }
        }
        Ok(Arm::TwoLink(self.on(arm)))
    }

    /// The closed-form arm `arm` with these factors on its parameters.
    pub fn on(&self, arm: &crate::model::TwoLinkArm) -> crate::model::TwoLinkArm {
        crate::model::TwoLinkArm::new(
            arm.p.map(|v| v * self.p),
            arm.fd.map(|v| v * self.fd),
            arm.fs.map(|v| v * self.fs),
        )
    }
}

/// A closed interval [low, high], drawn uniformly.
pub type Range = [f64; 2];

/// Ranges of the factors on the closed-form arm's parameters (one factor
/// each per run: a payload scales p1..p3 together).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ScaleRanges {
    /// Factor on the inertia parameters p1, p2, p3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p: Option<Range>,
    /// Factor on the viscous friction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fd: Option<Range>,
    /// Factor on the Coulomb friction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fs: Option<Range>,
}

/// A point mass carried at a URDF arm's last body (the flange).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Mass (kg).
    pub mass: f64,
    /// Its position in the last body's frame (m).
    #[serde(default)]
    pub offset: [f64; 3],
}

/// A payload of uncertain mass at a URDF arm's last body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadRange {
    /// Mass range (kg).
    pub mass: Range,
    /// Its position in the last body's frame (m).
    #[serde(default)]
    pub offset: [f64; 3],
}

/// Ranges of one of the scenario's disturbances (the same index in its
/// `disturbances:` list); what is left out keeps the scenario's value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceRange {
    /// Its size (rad/s for `entry: state`, N m for `entry: torque`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub magnitude: Option<Range>,
    /// Either sign, with equal probability.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub either_sign: bool,
    /// Its onset (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Range>,
    /// How long it acts (s); its end is start + duration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<Range>,
}

/// What a scenario is unsure of (its `family:` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FamilySpec {
    /// The closed-form arm's parameters, as factors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth_scale: Option<ScaleRanges>,
    /// A URDF arm's payload at its last body.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload: Option<PayloadRange>,
    /// A factor on each moving link's inertia of a URDF arm (mass, first
    /// moment and rotational inertia), drawn per link.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_mass_scale: Option<Range>,
    /// A factor on every sensor's noise variance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_scale: Option<Range>,
    /// Per disturbance of the scenario, its ranges.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub disturbances: Vec<DisturbanceRange>,
}

/// A change of the true robot in the middle of a run (a `changes:` entry).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChangeSpec {
    /// When it happens (s): the robot integrated from the first sample at
    /// or after it is the changed one.
    pub at: f64,
    /// The closed-form arm's parameters from then on, as factors on the
    /// run's own (a payload picked up: `{p: 1.3}`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth_scale: Option<TruthScale>,
    /// A URDF arm picks up this payload at its last body.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload: Option<Payload>,
}

impl ChangeSpec {
    /// A short label: `p x1.3 at 30 s`, `payload 2 kg at 30 s`.
    pub fn label(&self) -> String {
        let what = match (&self.truth_scale, &self.payload) {
            (Some(s), _) => {
                let mut v = vec![];
                for (name, f) in [("p", s.p), ("fd", s.fd), ("fs", s.fs)] {
                    if f != 1.0 {
                        v.push(format!("{name} x{}", num(f)));
                    }
                }
                if v.is_empty() {
                    "no change".to_string()
                } else {
                    v.join(", ")
                }
            }
            (None, Some(p)) => format!("payload {} kg", num(p.mass)),
            (None, None) => "no change".to_string(),
        };
        format!("{what} at {} s", num(self.at))
    }
}

fn check_range(field: &str, r: Range, min: f64, positive: bool) -> Result<(), FieldError> {
    check_finite(field, &r)?;
    if r[0] > r[1] {
        return Err(FieldError::new(
            field,
            format!(
                "is [low, high] and low must not exceed high, got [{}, {}]",
                num(r[0]),
                num(r[1])
            ),
        ));
    }
    if r[0] < min || (positive && r[0] <= 0.0) {
        return Err(FieldError::new(
            field,
            format!(
                "must be {} {}, got [{}, {}]",
                if positive { "above" } else { "at least" },
                num(min),
                num(r[0]),
                num(r[1])
            ),
        ));
    }
    Ok(())
}

fn check_payload(field: &str, mass: &[f64], offset: &[f64; 3]) -> Result<(), FieldError> {
    check_finite(&format!("{field}.offset"), offset)?;
    if mass.iter().any(|m| m.is_nan() || *m > MAX_PAYLOAD_KG) {
        return Err(FieldError::new(
            format!("{field}.mass"),
            format!("must be at most {} kg", num(MAX_PAYLOAD_KG)),
        ));
    }
    if offset.iter().any(|v| v.abs() > 1e3) {
        return Err(FieldError::new(
            format!("{field}.offset"),
            "must be within 1000 m of the last body's frame",
        ));
    }
    Ok(())
}

impl FamilySpec {
    /// Check the ranges against the scenario's arm and its disturbances'
    /// ends (infinite: until the end of the run).
    pub fn validate(
        &self,
        arm: Option<&Arm>,
        disturbance_ends: &[f64],
        duration: f64,
    ) -> Result<(), FieldError> {
        let two_link = matches!(arm, Some(Arm::TwoLink(_)));
        let serial = matches!(arm, Some(Arm::Serial(_)));
        if let Some(s) = &self.truth_scale {
            if !two_link {
                return Err(FieldError::new(
                    "family.truth_scale",
                    "scales the paper's closed-form arm's p, fd and fs; a URDF arm takes family.payload and family.link_mass_scale",
                ));
            }
            if let Some(r) = s.p {
                check_range("family.truth_scale.p", r, 0.0, true)?;
            }
            if let Some(r) = s.fd {
                check_range("family.truth_scale.fd", r, 0.0, false)?;
            }
            if let Some(r) = s.fs {
                check_range("family.truth_scale.fs", r, 0.0, false)?;
            }
        }
        for (name, present) in [
            ("payload", self.payload.is_some()),
            ("link_mass_scale", self.link_mass_scale.is_some()),
        ] {
            if present && !serial {
                return Err(FieldError::new(
                    format!("family.{name}"),
                    "applies to a URDF arm (robot: {urdf: ...}); the closed-form arm takes family.truth_scale",
                ));
            }
        }
        if let Some(p) = &self.payload {
            check_range("family.payload.mass", p.mass, 0.0, false)?;
            check_payload("family.payload", &p.mass, &p.offset)?;
        }
        if let Some(r) = self.link_mass_scale {
            check_range("family.link_mass_scale", r, 0.0, true)?;
        }
        if let Some(r) = self.noise_scale {
            check_range("family.noise_scale", r, 0.0, false)?;
        }
        if self.disturbances.len() > disturbance_ends.len() {
            return Err(FieldError::new(
                "family.disturbances",
                format!(
                    "has {} entries; the scenario has {} disturbances (entry i gives the ranges of disturbances[i])",
                    self.disturbances.len(),
                    disturbance_ends.len()
                ),
            ));
        }
        for (i, (r, end)) in self.disturbances.iter().zip(disturbance_ends).enumerate() {
            let f = |m: &str| format!("family.disturbances[{i}].{m}");
            if let Some(m) = r.magnitude {
                check_range(&f("magnitude"), m, f64::NEG_INFINITY, false)?;
            }
            if let Some(s) = r.start {
                check_range(&f("start"), s, 0.0, false)?;
                if s[1] >= duration {
                    return Err(FieldError::new(
                        f("start"),
                        format!(
                            "must end before the end of the run ({} s), got [{}, {}]",
                            num(duration),
                            num(s[0]),
                            num(s[1])
                        ),
                    ));
                }
            }
            if let Some(s) = r.duration {
                check_range(&f("duration"), s, 0.0, true)?;
            }
            if r.duration.is_none() && r.start.is_some() && end.is_finite() {
                // The scenario's own end would not follow a drawn start.
                return Err(FieldError::new(
                    f("duration"),
                    "a drawn start needs a drawn duration when the disturbance ends",
                ));
            }
        }
        Ok(())
    }
}

/// Add a point mass `mass` at `offset` (in the last body's frame) to `arm`.
pub(super) fn add_payload(arm: &mut crate::model::SerialArm, mass: f64, offset: &[f64; 3]) {
    if let Some(b) = arm.bodies.last_mut() {
        let point = RigidInertia::new(mass, Vector3::from(*offset), Matrix3::zeros());
        b.inertia = b.inertia.plus(&point);
    }
}

/// A validated change of the true robot.
impl ChangeSpec {
    /// Check it against the scenario's arm and duration; `field` names it.
    pub fn validate(
        &self,
        field: &str,
        arm: Option<&Arm>,
        duration: f64,
    ) -> Result<(), FieldError> {
        check_finite(&format!("{field}.at"), &[self.at])?;
        if !(self.at > 0.0 && self.at < duration) {
            return Err(FieldError::new(
                format!("{field}.at"),
                format!(
                    "must be inside the run (0, {}) s, got {}",
                    num(duration),
                    num(self.at)
                ),
            ));
        }
        match (&self.truth_scale, &self.payload, arm) {
            (Some(_), Some(_), _) | (None, None, _) => Err(FieldError::new(
                field,
                "a change is either a truth_scale (the closed-form arm) or a payload (a URDF arm)",
            )),
            (Some(s), None, Some(Arm::TwoLink(_))) => {
                for (name, v) in [("p", s.p), ("fd", s.fd), ("fs", s.fs)] {
                    check_finite(&format!("{field}.truth_scale.{name}"), &[v])?;
                    if v < 0.0 || (name == "p" && v == 0.0) {
                        return Err(FieldError::new(
                            format!("{field}.truth_scale.{name}"),
                            format!("must be positive, got {}", num(v)),
                        ));
                    }
                }
                Ok(())
            }
            (None, Some(p), Some(Arm::Serial(_))) => {
                if p.mass.is_nan() || p.mass < 0.0 {
                    return Err(FieldError::new(
                        format!("{field}.payload.mass"),
                        format!("must be non-negative, got {}", num(p.mass)),
                    ));
                }
                check_payload(&format!("{field}.payload"), &[p.mass], &p.offset)
            }
            (Some(_), None, _) => Err(FieldError::new(
                format!("{field}.truth_scale"),
                "scales the paper's closed-form arm; a URDF arm's change is a payload",
            )),
            (None, Some(_), _) => Err(FieldError::new(
                format!("{field}.payload"),
                "is carried by a URDF arm; the closed-form arm's change is a truth_scale",
            )),
        }
    }

    /// The run's true robot `arm` after this change.
    pub fn apply(&self, arm: &Arm) -> Arm {
        match (arm, &self.truth_scale, &self.payload) {
            (Arm::TwoLink(a), Some(s), _) => Arm::TwoLink(s.on(a)),
            (Arm::Serial(a), _, Some(p)) => {
                let mut a = a.clone();
                add_payload(&mut a, p.mass, &p.offset);
                Arm::Serial(a)
            }
            // Refused when read (`validate`).
            (other, _, _) => other.clone(),
        }
    }
}
