//! Specs of plants other than the paper's closed-form arm: a plant given by
//! its linear model (`plant: linear`), and a serial arm from URDF
//! (`robot: {urdf: FILE}`). Both end as a [`Plant`] like the paper's arm:
//! a URDF arm with `controller:` and `reference:` runs scenarios under its
//! joint PID, and a linear plant under its open-loop `input:`.

#![allow(non_snake_case)]

use super::{SamplingSpec, Spec, StructureSpec, check_linear_model};
use crate::fields::{FieldError, check_finite, check_non_negative, matrix_from_rows};
use crate::files::{self, FileError, Result};
use crate::limits::MAX_PLANT_STATES;
use crate::model::{
    Arm, ChainSelection, CompensationSettings, ContinuousModel, Control, DiscreteModel,
    EkfResidual, EkfSettings, LinearPlant, PidGains, Plant, PlantModel, ReferenceSpec, SerialArm,
    discretize,
};
use crate::settings::DesignSection;
use nalgebra::{DMatrix, DVector, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Read and validate a spec file of any plant kind; the kind is read from
/// the keys (`plant: linear`, `robot: {urdf: …}`, else the paper's arm).
pub(super) fn load(path: &Path) -> Result<Spec> {
    let text = files::read_to_string(path)?;
    // A file that does not parse as YAML at all gets the robot schema's
    // own message.
    let kind = files::parse_yaml::<serde_yaml::Value>(&text, path)
        .ok()
        .map(|v| {
            if v.get("plant").and_then(|p| p.as_str()) == Some("linear") {
                Kind::Linear
            } else if v.get("robot").and_then(|r| r.get("urdf")).is_some() {
                Kind::Urdf
            } else {
                Kind::Robot
            }
        })
        .unwrap_or(Kind::Robot);
    let invalid = |source| FileError::invalid(path, source);
    match kind {
        Kind::Robot => {
            let spec: super::DesignSpec = files::parse_yaml(&text, path)?;
            spec.validate().map_err(invalid)
        }
        Kind::Linear => {
            let spec: LinearDesignSpec = files::parse_yaml(&text, path)?;
            spec.validate().map_err(invalid)
        }
        Kind::Urdf => {
            let spec: UrdfDesignSpec = files::parse_yaml(&text, path)?;
            let dir = path.parent().unwrap_or(Path::new(""));
            spec.validate(dir).map_err(|e| match e {
                UrdfSpecError::Spec(source) => invalid(source),
                UrdfSpecError::File(f) => f,
            })
        }
    }
}

enum Kind {
    Robot,
    Linear,
    Urdf,
}

/// The `linear:` section: the continuous (A_c, B_c) or the discrete (A, B)
/// model, and C.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinearSection {
    #[serde(rename = "A_c")]
    ac: Option<Vec<Vec<f64>>>,
    #[serde(rename = "B_c")]
    bc: Option<Vec<Vec<f64>>>,
    #[serde(rename = "A")]
    a: Option<Vec<Vec<f64>>>,
    #[serde(rename = "B")]
    b: Option<Vec<Vec<f64>>>,
    #[serde(rename = "C")]
    c: Vec<Vec<f64>>,
}

/// A spec with `plant: linear`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinearDesignSpec {
    /// `linear`: [`AnySpec::load`] chose this schema by it.
    #[allow(dead_code)]
    plant: String,
    linear: LinearSection,
    sampling: SamplingSpec,
    structure: StructureSpec,
    /// The open-loop input of scenarios on this plant (default zero).
    #[serde(default = "zero_input")]
    input: ReferenceSpec,
    #[serde(default)]
    design: DesignSection,
}

fn zero_input() -> ReferenceSpec {
    ReferenceSpec {
        amplitude: 0.0,
        omega: 0.0,
    }
}

/// The number of states of a matrix given as rows, refused above the limit.
fn states(field: &str, rows: &[Vec<f64>]) -> std::result::Result<usize, FieldError> {
    let n = rows.len();
    if n == 0 {
        return Err(FieldError::new(
            field,
            "is empty: a plant has at least one state",
        ));
    }
    if n > MAX_PLANT_STATES {
        return Err(FieldError::new(
            field,
            format!(
                "has {n} rows (states); at most {MAX_PLANT_STATES} are supported (a design's QP stages grow as n⁴)"
            ),
        ));
    }
    Ok(n)
}

impl LinearDesignSpec {
    fn validate(&self) -> std::result::Result<Spec, FieldError> {
        self.sampling.validate()?;
        check_finite("input.amplitude", &[self.input.amplitude])?;
        check_finite("input.omega", &[self.input.omega])?;
        let l = &self.linear;
        let (continuous, a_rows, b_rows, a_name, b_name) = match (&l.ac, &l.bc, &l.a, &l.b) {
            (Some(a), Some(b), None, None) => (true, a, b, "linear.A_c", "linear.B_c"),
            (None, None, Some(a), Some(b)) => (false, a, b, "linear.A", "linear.B"),
            _ => {
                return Err(FieldError::new(
                    "linear",
                    "give either the continuous model (A_c and B_c) or the discrete one (A and B), not both and not half",
                ));
            }
        };
        let n = states(a_name, a_rows)?;
        let A = matrix_from_rows(
            a_name,
            a_rows,
            (n, Some(n)),
            &format!("n x n: n = {n} states"),
        )?;
        let B = matrix_from_rows(
            b_name,
            b_rows,
            (n, None),
            &format!("n x m: n = {n} states, m inputs"),
        )?;
        let C = matrix_from_rows(
            "linear.C",
            &l.c,
            (l.c.len(), Some(n)),
            &format!("l x n: l sensors, n = {n} states"),
        )?;
        if B.ncols() > MAX_PLANT_STATES {
            return Err(FieldError::new(
                b_name,
                format!(
                    "has {} inputs; at most {MAX_PLANT_STATES} are supported",
                    B.ncols()
                ),
            ));
        }
        if C.nrows() > MAX_PLANT_STATES {
            return Err(FieldError::new(
                "linear.C",
                format!(
                    "has {} sensors; at most {MAX_PLANT_STATES} are supported",
                    C.nrows()
                ),
            ));
        }
        check_linear_model("linear", &[(a_name, &A), (b_name, &B), ("linear.C", &C)])?;
        self.design.validate(n)?;
        let structure = self.structure.validate(n, C.nrows(), false)?;
        let (continuous, mut discrete) = if continuous {
            let cont = ContinuousModel {
                Ac: A,
                Bc: B,
                x_e: DVector::zeros(n),
                u_e: DVector::zeros(0),
            };
            let disc = discretize(&cont, self.sampling.dt, self.sampling.discretization)
                .map_err(|e| FieldError::new("linear", format!("cannot be discretised: {e}")))?;
            (Some(cont), disc)
        } else {
            let disc = DiscreteModel {
                A,
                B,
                C: DMatrix::identity(n, n),
                dt: self.sampling.dt,
                method: self.sampling.discretization,
            };
            (None, disc)
        };
        check_linear_model("linear", &[("A", &discrete.A), ("B", &discrete.B)])?;
        discrete.C = C;
        let kind = format!(
            "a linear plant ({n} states, {} sensors)",
            discrete.C.nrows()
        );
        Ok(Spec {
            plant: Plant {
                model: PlantModel::Linear(LinearPlant {
                    continuous,
                    discrete,
                    input: self.input,
                }),
                kind,
                coulomb_smoothing: super::default_coulomb_smoothing(),
                control: None,
                dt: self.sampling.dt,
                discretization: self.sampling.discretization,
                structure,
                operating_q: DVector::zeros(0),
                ekf: EkfSettings::default(),
                compensation: CompensationSettings::default(),
            },
            design: self.design.clone(),
        })
    }
}

/// The `robot:` section of a URDF arm.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfRobotSpec {
    /// The URDF file, relative to the spec's folder.
    urdf: PathBuf,
    /// The link the arm is mounted on (default: the URDF's root).
    #[serde(default)]
    base: Option<String>,
    /// The arm's last link (default: where the moving joints stop).
    #[serde(default)]
    tip: Option<String>,
    /// Positions of the moving joints off the chain (fingers), by name.
    #[serde(default)]
    lock: BTreeMap<String, f64>,
    /// Gravitational acceleration in the base frame (m/s²; default none).
    #[serde(default)]
    gravity: [f64; 3],
    /// Viscous friction per joint (default none).
    #[serde(default)]
    fd: Option<Vec<f64>>,
    /// Coulomb friction per joint (default none).
    #[serde(default)]
    fs: Option<Vec<f64>>,
    /// Width ε (rad/s) of the smoothed Coulomb term tanh(dq/ε) of the EKF
    /// (the simulated robot uses sgn(dq)).
    #[serde(default = "super::default_coulomb_smoothing")]
    coulomb_smoothing: f64,
}

/// The `linearization:` section of a URDF arm: the rest pose.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfLinearization {
    /// Joint positions q_e (default all zero).
    #[serde(default)]
    q: Option<Vec<f64>>,
}

/// The joint reference of a URDF arm: q_d = center + amplitude sin(omega t).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfReferenceSpec {
    amplitude: f64,
    omega: f64,
    /// Per joint (default all zero).
    #[serde(default)]
    center: Option<Vec<f64>>,
}

/// The joint PID gains of a URDF arm, one per joint.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfControllerSpec {
    kp: Vec<f64>,
    kd: Vec<f64>,
    ki: Vec<f64>,
}

/// The `ekf:` section of a URDF arm: each setting optional, over the
/// defaults for its number of joints.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfEkfSpec {
    process_noise: Option<Vec<f64>>,
    residual: Option<EkfResidual>,
    substeps: Option<usize>,
    initial_covariance: Option<f64>,
    min_measurement_variance: Option<f64>,
}

impl UrdfEkfSpec {
    /// The settings for an arm of `n` joints, checked.
    fn settings(&self, n: usize) -> std::result::Result<EkfSettings, FieldError> {
        let d = EkfSettings::for_joints(n);
        let e = EkfSettings {
            process_noise: self.process_noise.clone().unwrap_or(d.process_noise),
            residual: self.residual.unwrap_or(d.residual),
            substeps: self.substeps.unwrap_or(d.substeps),
            initial_covariance: self.initial_covariance.unwrap_or(d.initial_covariance),
            min_measurement_variance: self
                .min_measurement_variance
                .unwrap_or(d.min_measurement_variance),
        };
        e.validate().map_err(|m| FieldError::new("ekf", m))?;
        if e.process_noise.len() != 2 * n {
            return Err(FieldError::new(
                "ekf.process_noise",
                format!(
                    "has {} entries; the arm has {} states (q and dq of {n} joints)",
                    e.process_noise.len(),
                    2 * n
                ),
            ));
        }
        Ok(e)
    }
}

/// A spec whose robot is a URDF file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfDesignSpec {
    robot: UrdfRobotSpec,
    /// Joint PID gains: scenarios need them (with `reference`).
    #[serde(default)]
    controller: Option<UrdfControllerSpec>,
    /// The joint reference, every joint.
    #[serde(default)]
    reference: Option<UrdfReferenceSpec>,
    /// Settings of the EKF baseline, each over [`EkfSettings::for_joints`].
    #[serde(default)]
    ekf: UrdfEkfSpec,
    sampling: SamplingSpec,
    structure: StructureSpec,
    #[serde(default)]
    linearization: UrdfLinearization,
    #[serde(default)]
    design: DesignSection,
}

/// A URDF spec's failure: its own content, or the URDF file it names.
enum UrdfSpecError {
    Spec(FieldError),
    File(FileError),
}

impl From<FieldError> for UrdfSpecError {
    fn from(e: FieldError) -> Self {
        UrdfSpecError::Spec(e)
    }
}

impl UrdfDesignSpec {
    fn validate(&self, dir: &Path) -> std::result::Result<Spec, UrdfSpecError> {
        let r = &self.robot;
        check_finite("robot.gravity", &r.gravity)?;
        if !(r.coulomb_smoothing.is_finite() && r.coulomb_smoothing > 0.0) {
            return Err(FieldError::new(
                "robot.coulomb_smoothing",
                format!("must be positive, got {}", r.coulomb_smoothing),
            )
            .into());
        }
        self.sampling.validate()?;
        let path = dir.join(&r.urdf);
        let text = files::read_to_string(&path).map_err(UrdfSpecError::File)?;
        let sel = ChainSelection {
            base: r.base.clone(),
            tip: r.tip.clone(),
            lock: r.lock.clone(),
        };
        let arm = SerialArm::try_from_urdf_with(&text, &sel).map_err(|e| {
            // The selection's own fields are the spec's; the rest, the URDF's.
            match ChainSelection::names(&e.field) {
                true => {
                    UrdfSpecError::Spec(FieldError::new(format!("robot.{}", e.field), e.message))
                }
                false => UrdfSpecError::File(FileError::invalid(&path, e)),
            }
        })?;
        let n = arm.dof();
        let fd = per_joint("robot.fd", r.fd.as_deref(), n, check_non_negative)?;
        let fs = per_joint("robot.fs", r.fs.as_deref(), n, check_non_negative)?;
        let arm = arm
            .with_gravity(Vector3::from(r.gravity))
            .with_friction(fd, fs)?;
        let q = per_joint(
            "linearization.q",
            self.linearization.q.as_deref(),
            n,
            check_finite,
        )?;
        self.design.validate(2 * n)?;
        let structure = self.structure.validate(2 * n, 2 * n, true)?;
        let cont = arm.linearize(&DVector::from_vec(q)).map_err(|e| match e {
            crate::model::ModelError::NonFinite { .. } => FieldError::new(
                "robot.urdf",
                format!("the arm's numbers overflow in its dynamics: {e}"),
            ),
            e => FieldError::new("linearization.q", format!("cannot linearise there: {e}")),
        })?;
        check_linear_model("robot", &[("A_c", &cont.Ac), ("B_c", &cont.Bc)])?;
        let disc =
            discretize(&cont, self.sampling.dt, self.sampling.discretization).map_err(|e| {
                FieldError::new(
                    "robot",
                    format!("the linear model cannot be discretised: {e}"),
                )
            })?;
        check_linear_model("robot", &[("A", &disc.A), ("B", &disc.B)])?;
        let control = self.control(n)?;
        let ekf = self.ekf.settings(n)?;
        Ok(Spec {
            plant: Plant {
                kind: format!("the URDF arm `{}` ({n} joints)", arm.name),
                model: PlantModel::Arm(Arm::Serial(arm)),
                coulomb_smoothing: r.coulomb_smoothing,
                control,
                dt: self.sampling.dt,
                discretization: self.sampling.discretization,
                structure,
                operating_q: cont.x_e.rows(0, n).into_owned(),
                ekf,
                compensation: CompensationSettings::default(),
            },
            design: self.design.clone(),
        })
    }
    /// The joint PID and its reference: both or neither.
    fn control(&self, n: usize) -> std::result::Result<Option<Control>, FieldError> {
        let (c, r) = match (&self.controller, &self.reference) {
            (None, None) => return Ok(None),
            (Some(c), Some(r)) => (c, r),
            (Some(_), None) => {
                return Err(FieldError::new(
                    "reference",
                    "is missing: a controller needs the reference it tracks",
                ));
            }
            (None, Some(_)) => {
                return Err(FieldError::new(
                    "controller",
                    "is missing: a reference needs the joint PID that tracks it",
                ));
            }
        };
        let reference = ReferenceSpec {
            amplitude: r.amplitude,
            omega: r.omega,
        };
        reference.validate()?;
        let center = per_joint("reference.center", r.center.as_deref(), n, check_finite)?;
        let gains = |name: &str, v: &[f64]| {
            let v = per_joint(
                &format!("controller.{name}"),
                Some(v),
                n,
                check_non_negative,
            )?;
            Ok::<_, FieldError>(DVector::from_vec(v))
        };
        Ok(Some(Control {
            pid: PidGains {
                kp: gains("kp", &c.kp)?,
                kd: gains("kd", &c.kd)?,
                ki: gains("ki", &c.ki)?,
            },
            reference,
            center: DVector::from_vec(center),
        }))
    }
}

/// A per-joint vector of a URDF spec: `n` entries that pass `check`, or
/// zeros when the key is absent.
fn per_joint(
    name: &str,
    v: Option<&[f64]>,
    n: usize,
    check: fn(&str, &[f64]) -> std::result::Result<(), FieldError>,
) -> std::result::Result<Vec<f64>, FieldError> {
    let Some(v) = v else {
        return Ok(vec![0.0; n]);
    };
    if v.len() != n {
        return Err(FieldError::new(
            name,
            format!("has {} entries but the URDF arm has {n} joints", v.len()),
        ));
    }
    check(name, v)?;
    Ok(v.to_vec())
}
