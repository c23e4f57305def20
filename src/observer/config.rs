//! What a residual generator is, as data: enough to build a fresh one for
//! each run, and to write it into a detector file and read it back.

#![allow(non_snake_case)]

use super::{Ekf, Momentum, MomentumSettings, NonlinearStep, ResidualGenerator, TwoLinkEkf, Uio};
use crate::conditions::UioParams;
use crate::fields::{FieldError, matrix_from_rows};
use crate::model::Dynamics;
use crate::model::{
    Arm, CompensationSettings, Coulomb, EkfResidual, EkfSettings, TwoLinkArm, rows,
};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A residual generator to build, self-contained.
#[derive(Debug, Clone, PartialEq)]
pub enum GeneratorConfig {
    /// An observer of eq. (11).
    Uio {
        /// Name in the results.
        name: String,
        /// Its parameters.
        params: UioParams,
        /// The plant's output matrix (for the start z(0) = T C⁺ y(0)).
        C: DMatrix<f64>,
        /// Nonlinear compensation, if the observer file asks for it.
        compensation: Option<Box<NonlinearStep>>,
    },
    /// The EKF baseline on the nonlinear arm.
    Ekf {
        /// Name in the results.
        name: String,
        /// The arm model the filter uses.
        arm: Arm,
        /// Width ε of the smoothed Coulomb term.
        coulomb_smoothing: f64,
        /// Sampling period (s).
        dt: f64,
        /// Measurement-noise variance per sensor (R).
        noise_variance: Vec<f64>,
        /// Settings.
        settings: EkfSettings,
    },
    /// The generalized momentum observer on the arm's model.
    Momentum {
        /// Name in the results.
        name: String,
        /// The arm model it holds (the start of its estimate, with online
        /// estimation).
        arm: Arm,
        /// Sampling period (s).
        dt: f64,
        /// Settings.
        settings: MomentumSettings,
    },
}

impl GeneratorConfig {
    /// The generalized momentum observer named `momentum` on `plant`'s arm:
    /// it needs the joint torques and every angle and rate measured (y =
    /// [q; q̇]); online estimation needs the paper's closed-form arm, whose
    /// base parameters it estimates.
    pub fn momentum(
        plant: &crate::model::Plant,
        settings: MomentumSettings,
    ) -> Result<Self, FieldError> {
        let arm = plant.arm().ok_or_else(|| {
            FieldError::new(
                "momentum",
                format!(
                    "the momentum observer needs a robot arm's model; the plant is {}",
                    plant.kind
                ),
            )
        })?;
        if plant.n_outputs() != plant.n_states() {
            return Err(FieldError::new(
                "momentum",
                "the momentum observer reads every joint angle and rate (C = I)",
            ));
        }
        settings
            .validate()
            .map_err(|m| FieldError::new("momentum", m))?;
        if let Some(b) = &settings.bound {
            b.validate(arm.joints())
                .map_err(|m| FieldError::new("momentum.bound", m))?;
        }
        if settings.adapt.is_some() && !matches!(arm, Arm::TwoLink(_)) {
            return Err(FieldError::new(
                "momentum.adapt",
                format!(
                    "online estimation of the base parameters is written for the paper's closed-form arm; {} runs the momentum observer on its nominal model only",
                    plant.kind
                ),
            ));
        }
        Ok(GeneratorConfig::Momentum {
            name: "momentum".into(),
            arm: arm.clone(),
            dt: plant.dt,
            settings,
        })
    }

    /// The EKF baseline named `ekf` on `plant`'s arm and EKF settings, with
    /// measurement-noise variances `noise_variance` (its R).
    ///
    /// The EKF integrates a robot's nonlinear model, every state measured;
    /// on a plant given by its linear model this says so, naming the plant.
    pub fn ekf(plant: &crate::model::Plant, noise_variance: &[f64]) -> Result<Self, FieldError> {
        let arm = plant.arm().ok_or_else(|| {
            FieldError::new(
                "ekf",
                format!(
                    "the EKF baseline integrates a robot arm's nonlinear model; the plant is {}",
                    plant.kind
                ),
            )
        })?;
        let n = plant.n_states();
        for (what, len) in [
            ("noise variances", noise_variance.len()),
            (
                "process noises (ekf.process_noise)",
                plant.ekf.process_noise.len(),
            ),
        ] {
            if len != n {
                return Err(FieldError::new(
                    "ekf",
                    format!("the EKF of {} takes {n} {what}, got {len}", plant.kind),
                ));
            }
        }
        Ok(GeneratorConfig::Ekf {
            name: "ekf".into(),
            arm: arm.clone(),
            coulomb_smoothing: plant.coulomb_smoothing,
            dt: plant.dt,
            noise_variance: noise_variance.to_vec(),
            settings: plant.ekf.clone(),
        })
    }

    /// Its name.
    pub fn name(&self) -> &str {
        match self {
            GeneratorConfig::Uio { name, .. }
            | GeneratorConfig::Ekf { name, .. }
            | GeneratorConfig::Momentum { name, .. } => name,
        }
    }

    /// The same generator under another name.
    pub fn renamed(mut self, new: &str) -> Self {
        match &mut self {
            GeneratorConfig::Uio { name, .. }
            | GeneratorConfig::Ekf { name, .. }
            | GeneratorConfig::Momentum { name, .. } => *name = new.to_string(),
        }
        self
    }

    /// What kind of generator it is, in one line (tables say which residual
    /// the EKF reports).
    pub fn kind(&self) -> String {
        match self {
            GeneratorConfig::Uio { .. } => "UIO".into(),
            GeneratorConfig::Ekf { settings, .. } => {
                format!("EKF with the {} residual", settings.residual)
            }
            GeneratorConfig::Momentum { settings, .. } => format!(
                "generalized momentum observer (K = {} 1/s{}{})",
                settings.gain,
                match &settings.adapt {
                    Some(a) => format!(
                        ", base parameters estimated online, memory {} s",
                        a.memory_s
                    ),
                    None => String::new(),
                },
                match &settings.bound {
                    Some(_) => ", divided by its state-dependent bound",
                    None => "",
                }
            ),
        }
    }

    /// Number of residuals it produces.
    pub fn n_residuals(&self) -> usize {
        match self {
            GeneratorConfig::Uio { params, .. } => params.L1.nrows(),
            GeneratorConfig::Ekf { noise_variance, .. } => noise_variance.len(),
            GeneratorConfig::Momentum { arm, .. } => arm.joints(),
        }
    }

    /// Number of measurements it reads.
    pub fn n_outputs(&self) -> usize {
        match self {
            GeneratorConfig::Uio { params, .. } => params.G.ncols(),
            GeneratorConfig::Ekf { noise_variance, .. } => noise_variance.len(),
            GeneratorConfig::Momentum { arm, .. } => 2 * arm.joints(),
        }
    }

    /// Whether its residual rests on the arm's dynamic model (the EKF, the
    /// momentum observer, a UIO of the linearised model) rather than on the
    /// kinematics alone (the kinematic observer, whose residual no model
    /// error reaches): the channels a change of the model can move.
    pub fn model_based(&self) -> bool {
        match self {
            GeneratorConfig::Uio {
                params,
                C,
                compensation,
                ..
            } => compensation.is_some() || !is_kinematic(params, C),
            GeneratorConfig::Ekf { .. } | GeneratorConfig::Momentum { .. } => true,
        }
    }

    /// Integration substeps it spends per sample (for the work bound).
    pub fn substeps(&self) -> u64 {
        match self {
            GeneratorConfig::Uio { compensation, .. } => compensation
                .as_ref()
                .map_or(0, |c| c.settings.substeps as u64),
            GeneratorConfig::Ekf { settings, .. } => settings.substeps as u64,
            // Its model is evaluated once per sample.
            GeneratorConfig::Momentum { .. } => 1,
        }
    }

    /// Whether its residual needs the true state (simulation only).
    pub fn needs_truth(&self) -> bool {
        match self {
            GeneratorConfig::Uio { .. } => false,
            GeneratorConfig::Ekf { settings, .. } => settings.residual == EkfResidual::StateError,
            GeneratorConfig::Momentum { .. } => false,
        }
    }

    /// A fresh generator for one run.
    pub fn build(&self) -> Box<dyn ResidualGenerator> {
        match self {
            GeneratorConfig::Uio {
                params,
                C,
                compensation,
                ..
            } => {
                let uio = Uio::new(params.clone(), C);
                Box::new(match compensation {
                    Some(c) => uio.with_compensation((**c).clone()),
                    None => uio,
                })
            }
            GeneratorConfig::Ekf {
                arm,
                coulomb_smoothing,
                dt,
                noise_variance,
                settings,
                ..
            } => {
                let coulomb = Coulomb::Smooth {
                    eps: *coulomb_smoothing,
                };
                match arm {
                    // The same bits in fixed-size arithmetic, faster.
                    Arm::TwoLink(a) => Box::new(TwoLinkEkf::new(
                        *a,
                        coulomb,
                        *dt,
                        noise_variance,
                        settings.clone(),
                    )),
                    _ => Box::new(Ekf::new(
                        arm.clone(),
                        coulomb,
                        *dt,
                        noise_variance,
                        settings.clone(),
                    )),
                }
            }
            GeneratorConfig::Momentum {
                arm, dt, settings, ..
            } => Box::new(Momentum::new(arm, *dt, settings.clone())),
        }
    }

    /// The file form of this generator. An EKF on a URDF arm has none
    /// yet (the file would have to carry the arm), and says so.
    pub fn record(&self) -> Result<GeneratorRecord, FieldError> {
        Ok(match self {
            GeneratorConfig::Uio {
                name,
                params,
                C,
                compensation,
            } => GeneratorRecord::Uio {
                name: name.clone(),
                F: rows(&params.F),
                G: rows(&params.G),
                J: rows(&params.J),
                L1: rows(&params.L1),
                L2: rows(&params.L2),
                T: rows(&params.T),
                C: rows(C),
                compensation: compensation.as_ref().map(|c| CompensationRecord {
                    p: c.arm.p,
                    fd: c.arm.fd,
                    fs: c.arm.fs,
                    coulomb_smoothing: c.coulomb_smoothing,
                    dt: c.dt,
                    settings: c.settings,
                    x_e: [c.x_e[0], c.x_e[1], c.x_e[2], c.x_e[3]],
                    A: rows(&DMatrix::from_iterator(4, 4, c.A.iter().copied())),
                    B: rows(&DMatrix::from_iterator(4, 2, c.B.iter().copied())),
                }),
            },
            GeneratorConfig::Ekf {
                name,
                arm,
                coulomb_smoothing,
                dt,
                noise_variance,
                settings,
            } => {
                let Arm::TwoLink(arm) = arm else {
                    return Err(FieldError::new(
                        name.as_str(),
                        "an EKF on a URDF arm cannot be saved in a detector file yet (the file records the paper's arm by p, fd, fs); it can be evaluated, not saved",
                    ));
                };
                GeneratorRecord::Ekf {
                    name: name.clone(),
                    p: arm.p,
                    fd: arm.fd,
                    fs: arm.fs,
                    coulomb_smoothing: *coulomb_smoothing,
                    dt: *dt,
                    noise_variance: noise_variance.clone(),
                    settings: settings.clone(),
                }
            }
            GeneratorConfig::Momentum {
                name,
                arm,
                dt,
                settings,
            } => {
                let Arm::TwoLink(arm) = arm else {
                    return Err(FieldError::new(
                        name.as_str(),
                        "a momentum observer on a URDF arm cannot be saved in a detector file yet (the file records the paper's arm by p, fd, fs); it can be evaluated, not saved",
                    ));
                };
                GeneratorRecord::Momentum {
                    name: name.clone(),
                    p: arm.p,
                    fd: arm.fd,
                    fs: arm.fs,
                    dt: *dt,
                    settings: settings.clone(),
                }
            }
        })
    }
}

/// Whether the UIO of `params` uses the kinematics alone: it reads no input
/// (J = 0) and has no nonlinear compensation, as the kinematic observer.
fn is_kinematic(params: &UioParams, _c: &DMatrix<f64>) -> bool {
    params.J.iter().all(|v| *v == 0.0)
}

/// A residual generator as written in a detector file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum GeneratorRecord {
    /// An observer of eq. (11): its matrices and the plant's C.
    Uio {
        /// Name.
        name: String,
        /// n × n.
        F: Vec<Vec<f64>>,
        /// n × l.
        G: Vec<Vec<f64>>,
        /// n × m.
        J: Vec<Vec<f64>>,
        /// r × n.
        L1: Vec<Vec<f64>>,
        /// r × l.
        L2: Vec<Vec<f64>>,
        /// n × n.
        T: Vec<Vec<f64>>,
        /// l × n.
        C: Vec<Vec<f64>>,
        /// The model behind the nonlinear compensation, if any.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        compensation: Option<CompensationRecord>,
    },
    /// The EKF: the arm it models, sampling, noise and settings.
    Ekf {
        /// Name.
        name: String,
        /// Inertia parameters p1..p3.
        p: [f64; 3],
        /// Viscous friction.
        fd: [f64; 2],
        /// Coulomb friction.
        fs: [f64; 2],
        /// Smoothing width ε.
        coulomb_smoothing: f64,
        /// Sampling period (s).
        dt: f64,
        /// R per sensor.
        noise_variance: Vec<f64>,
        /// Settings.
        settings: EkfSettings,
    },
    /// The generalized momentum observer on the paper's arm.
    Momentum {
        /// Name.
        name: String,
        /// Inertia parameters p1..p3 (the start of the estimate, with
        /// online estimation).
        p: [f64; 3],
        /// Viscous friction.
        fd: [f64; 2],
        /// Coulomb friction.
        fs: [f64; 2],
        /// Sampling period (s).
        dt: f64,
        /// Settings.
        settings: MomentumSettings,
    },
}

impl GeneratorRecord {
    /// The generator, every shape and number checked; `field` prefixes messages.
    pub fn config(&self, field: &str) -> Result<GeneratorConfig, FieldError> {
        match self {
            GeneratorRecord::Uio {
                name,
                F,
                G,
                J,
                L1,
                L2,
                T,
                C,
                compensation,
            } => {
                let f = |m: &str| format!("{field}.{m}");
                let C = matrix_from_rows(&f("C"), C, (C.len(), None), "l x n")?;
                let (l, n) = C.shape();
                let q = F.len();
                let F = matrix_from_rows(&f("F"), F, (q, Some(q)), "q x q")?;
                let T = matrix_from_rows(&f("T"), T, (q, Some(n)), "q x n, n = columns of C")?;
                let G = matrix_from_rows(&f("G"), G, (q, Some(l)), "q x l")?;
                let J = matrix_from_rows(&f("J"), J, (q, None), "q x m")?;
                let r = L1.len();
                let L1 = matrix_from_rows(&f("L1"), L1, (r, Some(q)), "r x q")?;
                let L2 = matrix_from_rows(&f("L2"), L2, (r, Some(l)), "r x l")?;
                let eigs = crate::conditions::eigenvalues(&F)
                    .map_err(|e| FieldError::new(f("F"), e.to_string()))?;
                let rho = crate::conditions::spectral_radius(&eigs);
                if rho.is_nan() || rho >= 1.0 {
                    return Err(FieldError::new(
                        f("F"),
                        format!("spectral radius {rho} >= 1: the observer is unstable"),
                    ));
                }
                let compensation = match compensation {
                    None => None,
                    Some(c) => Some(Box::new(c.step(&f("compensation"), &C)?)),
                };
                Ok(GeneratorConfig::Uio {
                    name: name.clone(),
                    params: UioParams { F, G, J, L1, L2, T },
                    C,
                    compensation,
                })
            }
            GeneratorRecord::Ekf {
                name,
                p,
                fd,
                fs,
                coulomb_smoothing,
                dt,
                noise_variance,
                settings,
            } => {
                let f = |m: &str| format!("{field}.{m}");
                let arm = two_link_record(field, p, fd, fs)?;
                crate::fields::check_non_negative(&f("noise_variance"), noise_variance)?;
                for (what, len) in [
                    ("noise_variance", noise_variance.len()),
                    ("settings.process_noise", settings.process_noise.len()),
                ] {
                    if len != 4 {
                        return Err(FieldError::new(
                            f(what),
                            format!("has {len} entries; the paper's arm has 4 states"),
                        ));
                    }
                }
                for (name, v) in [("coulomb_smoothing", *coulomb_smoothing), ("dt", *dt)] {
                    if !(v.is_finite() && v > 0.0) {
                        return Err(FieldError::new(
                            f(name),
                            format!("must be positive, got {v}"),
                        ));
                    }
                }
                settings
                    .validate()
                    .map_err(|m| FieldError::new(f("settings"), m))?;
                Ok(GeneratorConfig::Ekf {
                    name: name.clone(),
                    arm: Arm::TwoLink(arm),
                    coulomb_smoothing: *coulomb_smoothing,
                    dt: *dt,
                    noise_variance: noise_variance.clone(),
                    settings: settings.clone(),
                })
            }
            GeneratorRecord::Momentum {
                name,
                p,
                fd,
                fs,
                dt,
                settings,
            } => {
                let f = |m: &str| format!("{field}.{m}");
                let arm = two_link_record(field, p, fd, fs)?;
                if !(dt.is_finite() && *dt > 0.0) {
                    return Err(FieldError::new(
                        f("dt"),
                        format!("must be positive, got {dt}"),
                    ));
                }
                settings
                    .validate()
                    .map_err(|m| FieldError::new(f("settings"), m))?;
                if let Some(b) = &settings.bound {
                    b.validate(2)
                        .map_err(|m| FieldError::new(f("settings.bound"), m))?;
                    if b.is_unfitted() {
                        return Err(FieldError::new(
                            f("settings.bound"),
                            "has no coefficients: a detector file carries a fitted bound (a calibration with `momentum.bound` set fits one)",
                        ));
                    }
                }
                Ok(GeneratorConfig::Momentum {
                    name: name.clone(),
                    arm: Arm::TwoLink(arm),
                    dt: *dt,
                    settings: settings.clone(),
                })
            }
        }
    }
}

/// The paper's arm as a detector file records it (p, f_d, f_s), checked:
/// no negative parameter, M(q) positive definite for every q; `field`
/// prefixes messages.
fn two_link_record(
    field: &str,
    p: &[f64; 3],
    fd: &[f64; 2],
    fs: &[f64; 2],
) -> Result<TwoLinkArm, FieldError> {
    let f = |m: &str| format!("{field}.{m}");
    crate::fields::check_non_negative(&f("p"), p)?;
    crate::fields::check_non_negative(&f("fd"), fd)?;
    crate::fields::check_non_negative(&f("fs"), fs)?;
    let det = p[0] * p[1] - p[1] * p[1] - p[2] * p[2];
    if !(p[1] > 0.0 && det > 0.0 && det.is_finite()) {
        return Err(FieldError::new(
            f("p"),
            "the inertia matrix is not positive definite for every q",
        ));
    }
    Ok(TwoLinkArm::new(*p, *fd, *fs))
}

/// The nonlinear compensation of an observer as written in a detector file:
/// the arm, the prediction settings and the linear model it corrects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompensationRecord {
    /// Inertia parameters p1..p3.
    pub p: [f64; 3],
    /// Viscous friction.
    pub fd: [f64; 2],
    /// Coulomb friction.
    pub fs: [f64; 2],
    /// Smoothing width ε.
    pub coulomb_smoothing: f64,
    /// Sampling period (s).
    pub dt: f64,
    /// Prediction settings.
    pub settings: CompensationSettings,
    /// Operating point of the linear model.
    pub x_e: [f64; 4],
    /// Discrete A (4 × 4).
    pub A: Vec<Vec<f64>>,
    /// Discrete B (4 × 2).
    pub B: Vec<Vec<f64>>,
}

impl CompensationRecord {
    /// The model error, checked; `field` names it in messages.
    fn step(&self, field: &str, C: &DMatrix<f64>) -> Result<NonlinearStep, FieldError> {
        let f = |m: &str| format!("{field}.{m}");
        crate::fields::check_non_negative(&f("p"), &self.p)?;
        crate::fields::check_non_negative(&f("fd"), &self.fd)?;
        crate::fields::check_non_negative(&f("fs"), &self.fs)?;
        crate::fields::check_finite(&f("x_e"), &self.x_e)?;
        let A = matrix_from_rows(&f("A"), &self.A, (4, Some(4)), "4 x 4")?;
        let B = matrix_from_rows(&f("B"), &self.B, (4, Some(2)), "4 x 2")?;
        NonlinearStep::try_new(
            field,
            TwoLinkArm::new(self.p, self.fd, self.fs),
            self.coulomb_smoothing,
            self.dt,
            self.settings,
            crate::model::State::from(self.x_e),
            &A,
            &B,
            C,
        )
    }
}
