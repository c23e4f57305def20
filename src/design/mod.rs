//! Design orchestration: spec → (QP, GA, analytic) → observer.
//!
//! - `qp`: the two QP stages for one F (the spec's `design.F`, else ρ* I).
//! - `hybrid` (default): a GA over F only; each member's T, G, J, L1, L2
//!   come from the QP stages under the spec's `hard` setting, so the GA
//!   searches the non-convex part and the QP solves the convex part exactly.
//! - `ga`: the paper's method, a GA over F, T, G, L1, L2 (J = T B) on the
//!   fitness (24) with every term soft, seeded with the QP design at the
//!   initial F.
//! - `analytic`: the Chen–Patton UIO ([`analytic::chen_patton`]).
//! - `kinematic`: each joint angle against the trapezoidal integral of its
//!   measured rate ([`kinematic::observer`]), model-free.
//!
//! A design is saved as an observer file ([`ObserverFile`]: the matrices,
//! how they were obtained, the plant they were designed for); the file turns
//! back into a runtime generator with [`ObserverFile::generator`].
//!
//! No design with ρ(F) ≥ 1 is returned: the GA ranks such members as
//! inadmissible and fails rather than return one, and every method checks
//! the final ρ(F).

#![allow(non_snake_case)]

pub mod analytic;
pub mod bank;
mod job;
pub mod kinematic;
mod observer_file;
pub mod predict;

use crate::analysis::{self, generic_F};
use crate::conditions::{
    self, Condition, ConditionReport, ConditionsError, DECOUPLING, Fitness, System, UioParams,
    Weights, eigenvalues, spectral_radius, stages,
};
use crate::ga::{self, Cost, CostFunction, GaError, History};
use crate::linalg::LinalgError;
use crate::model::{Discretization, ModelError, Plant};
use crate::qp::{self, QpDesign, QpError, QpSettings, QpStatus};
use crate::settings::{DesignSection, HardConditions, Method, Objective};
pub use job::{DesignJob, DesignOverrides, JobError, check_file};
use nalgebra::DMatrix;
pub use observer_file::{DesignRecord, FitnessRecord, ObserverFile, PlantRecord, StageRecord};
use std::path::PathBuf;
use std::time::Instant;

/// Why a design failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The model stage failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A decomposition failed.
    #[error(transparent)]
    Linalg(#[from] LinalgError),
    /// The QP could not be set up.
    #[error(transparent)]
    Qp(#[from] QpError),
    /// A QP stage ended without a usable solution.
    #[error("QP {stage} ended with status {status:?} (hard-condition residual {hard_residual:e})")]
    QpStatus {
        /// Which stage.
        stage: &'static str,
        /// Its status.
        status: QpStatus,
        /// Its hard residual.
        hard_residual: f64,
    },
    /// The GA failed.
    #[error("genetic algorithm: {0}")]
    Ga(#[from] GaError),
    /// Conditions could not be evaluated.
    #[error(transparent)]
    Conditions(#[from] ConditionsError),
    /// The analytic method does not apply.
    #[error("analytic (Chen–Patton) design: {0}")]
    Analytic(String),
    /// The kinematic method does not apply.
    #[error("kinematic design: {0}")]
    Kinematic(String),
    /// The structure cannot be designed for.
    #[error("structure: {0}")]
    Structure(String),
    /// The design settings are invalid (the message names the field).
    #[error("design settings: {0}")]
    Settings(String),
    /// The result would be unstable.
    #[error("the design has spectral radius {0} >= 1")]
    Unstable(f64),
    /// The fault-to-noise ratio could not be computed.
    #[error(transparent)]
    FaultToNoise(#[from] crate::fault_to_noise::FaultToNoiseError),
}

/// A finished design.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The observer.
    pub params: UioParams,
    /// Conditions (16)-(23).
    pub conditions: ConditionReport,
    /// Fitness (24) under the spec's weights.
    pub fitness: Fitness,
    /// How it was obtained.
    pub record: DesignRecord,
    /// GA history, for GA methods.
    pub history: Option<History>,
    /// The plant it was designed for.
    pub designed_for: PlantRecord,
}

/// Reject structures with a fault or disturbance that enters nowhere.
pub fn check_structure(sys: &System) -> Result<(), DesignError> {
    for i in 0..sys.r() {
        if sys.Bf.column(i).norm() == 0.0 && sys.Df.column(i).norm() == 0.0 {
            return Err(DesignError::Structure(format!(
                "fault {} enters nowhere: column {} of both Bf and Df is zero",
                i + 1,
                i + 1
            )));
        }
    }
    for i in 0..sys.j() {
        if sys.Bd.column(i).norm() == 0.0 && sys.Dd.column(i).norm() == 0.0 {
            return Err(DesignError::Structure(format!(
                "disturbance {} enters nowhere: column {} of both Bd and Dd is zero",
                i + 1,
                i + 1
            )));
        }
    }
    Ok(())
}

/// The hard conditions for a `hard` setting, with a note saying why.
pub fn resolve_hard(
    sys: &System,
    hard: &HardConditions,
) -> Result<(Vec<Condition>, String), DesignError> {
    Ok(match hard {
        HardConditions::Feasible => {
            let sel = analysis::select_feasible(sys)?;
            (sel.hard, format!("feasible: {}", sel.note))
        }
        HardConditions::None => (
            vec![Condition::InputDecoupled],
            "none: every term of (24) is weighted least squares; (17) holds through J = T B".into(),
        ),
        HardConditions::List(l) => {
            let mut v: Vec<Condition> = l.clone();
            if !v.contains(&Condition::InputDecoupled) {
                v.push(Condition::InputDecoupled);
            }
            v.sort_unstable();
            v.dedup();
            (
                v,
                "explicit list from the spec or command line; (17) holds through J = T B".into(),
            )
        }
    })
}

/// Fitness of a design: (24) with the spec's weights.
pub fn fitness_of(
    sys: &System,
    p: &UioParams,
    s: &DesignSection,
) -> Result<Fitness, ConditionsError> {
    conditions::fitness(sys, p, &s.weights, s.rho_star)
}

fn f_from_genes(n: usize, genes: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(n, n, &genes[..n * n])
}

/// Penalised cost of an unstable F: above any stable member's fitness and
/// increasing with ρ, so selection is pushed back inside the unit circle.
fn unstable_cost(rho: f64) -> Cost {
    Cost {
        value: 1e9 * (1.0 + rho),
        admissible: false,
    }
}

/// A member that could not be evaluated.
const FAILED: Cost = Cost {
    value: f64::INFINITY,
    admissible: false,
};

/// The GA cost of a fitness evaluation: inadmissible when unstable or not
/// evaluable, else the fitness (24).
fn fitness_cost(f: Result<Fitness, ConditionsError>) -> Cost {
    match f {
        Ok(f) if f.spectral_radius >= 1.0 => unstable_cost(f.spectral_radius),
        Ok(f) if f.total.is_finite() => Cost {
            value: f.total,
            admissible: true,
        },
        _ => FAILED,
    }
}

/// The `hybrid` problem: genes = vec F.
struct HybridProblem<'a> {
    sys: &'a System,
    hard: &'a [Condition],
    weights: Weights,
    rho_star: f64,
    qp: QpSettings,
    /// With `fault_to_noise`: the noise, band and faults it is measured on.
    fault_to_noise: Option<FaultToNoiseGoal>,
}

/// What the `fault_to_noise` objective measures.
struct FaultToNoiseGoal {
    noise: Vec<f64>,
    /// rad/sample.
    band: [f64; 2],
    /// The faults the hard conditions let reach the residual.
    faults: Vec<bool>,
}

/// Frequencies sampled over a band (the search's objective and the
/// prediction of [`predict`] measure the ratio alike).
const BAND_POINTS: usize = 16;

impl FaultToNoiseGoal {
    /// 1 / the worst ratio of `p` (the GA minimises), +∞ when a fault is
    /// not seen at all.
    fn cost(&self, sys: &System, p: &UioParams) -> Cost {
        match crate::fault_to_noise::FaultToNoise::of(sys, p, &self.noise, self.band, BAND_POINTS) {
            Ok(r) => {
                let w = r.worst(&self.faults);
                Cost {
                    value: if w > 0.0 { 1.0 / w } else { f64::INFINITY },
                    admissible: w > 0.0,
                }
            }
            Err(_) => FAILED,
        }
    }
}

impl HybridProblem<'_> {
    fn solve(&self, F: &DMatrix<f64>) -> Option<QpDesign> {
        qp::design_for_f(self.sys, F, self.hard, &self.weights, &self.qp)
            .ok()
            .filter(QpDesign::is_success)
    }
}

impl CostFunction for HybridProblem<'_> {
    fn dim(&self) -> usize {
        self.sys.n() * self.sys.n()
    }
    fn cost(&self, genes: &[f64]) -> Cost {
        let F = f_from_genes(self.sys.n(), genes);
        let Ok(eigs) = eigenvalues(&F) else {
            return FAILED;
        };
        let rho = spectral_radius(&eigs);
        if rho >= 1.0 {
            return unstable_cost(rho);
        }
        match (self.solve(&F), &self.fault_to_noise) {
            (Some(d), Some(goal)) => goal.cost(self.sys, &d.params),
            (Some(d), None) => fitness_cost(conditions::fitness(
                self.sys,
                &d.params,
                &self.weights,
                self.rho_star,
            )),
            (None, _) => FAILED,
        }
    }
}

/// The `ga` problem: genes = [vec F, vec T, vec G, vec L1, vec L2], J = T B.
struct FullProblem<'a> {
    sys: &'a System,
    weights: Weights,
    rho_star: f64,
}

impl FullProblem<'_> {
    fn params(&self, genes: &[f64]) -> UioParams {
        let n = self.sys.n();
        let F = f_from_genes(n, genes);
        let th1 = &genes[n * n..n * n + stages::stage1_len(self.sys)];
        let th2 = &genes[n * n + stages::stage1_len(self.sys)..];
        stages::assemble(self.sys, &F, th1, th2)
    }
    fn genes(p: &UioParams) -> Vec<f64> {
        p.F.iter()
            .chain(p.T.iter())
            .chain(p.G.iter())
            .chain(p.L1.iter())
            .chain(p.L2.iter())
            .copied()
            .collect()
    }
}

impl CostFunction for FullProblem<'_> {
    fn dim(&self) -> usize {
        self.sys.n() * self.sys.n() + stages::stage1_len(self.sys) + stages::stage2_len(self.sys)
    }
    fn cost(&self, genes: &[f64]) -> Cost {
        fitness_cost(conditions::fitness(
            self.sys,
            &self.params(genes),
            &self.weights,
            self.rho_star,
        ))
    }
}

fn stage_records(d: &QpDesign) -> Vec<StageRecord> {
    vec![
        StageRecord {
            stage: "stage1 (T, G)".into(),
            status: d.stage1.status,
            iterations: d.stage1.iterations,
            hard_residual: d.stage1.hard_residual,
        },
        StageRecord {
            stage: "stage2 (L1, L2)".into(),
            status: d.stage2.status,
            iterations: d.stage2.iterations,
            hard_residual: d.stage2.hard_residual,
        },
    ]
}

fn require_success(d: QpDesign) -> Result<QpDesign, DesignError> {
    for (stage, s) in [("stage1 (T, G)", &d.stage1), ("stage2 (L1, L2)", &d.stage2)] {
        if !s.status.is_success() {
            return Err(DesignError::QpStatus {
                stage,
                status: s.status,
                hard_residual: s.hard_residual,
            });
        }
    }
    Ok(d)
}

/// Design an observer for `plant` with the settings `s` (the spec's design
/// section after any command-line overrides). `on_generation(g, best)` is
/// called after each GA generation.
///
/// ```
/// use uio_fdi::settings::Method;
/// let spec = uio_fdi::spec::DesignSpec::load("designs/manipulator-2dof.yaml".as_ref())?;
/// let mut s = spec.design.clone();
/// s.method = Method::Qp; // the convex stages at one F: fast
/// let d = uio_fdi::design::design(&spec.plant, &s, &|_, _| {})?;
/// assert!(d.conditions.spectral_radius < 1.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn design(
    plant: &Plant,
    s: &DesignSection,
    on_generation: &(dyn Fn(usize, f64) + Sync),
) -> Result<Design, DesignError> {
    let sys = System::of(plant)?;
    design_system(&sys, plant.dt, plant.discretization, s, on_generation)
}

/// Design an observer for the discrete system `sys` sampled at `dt` (and
/// discretised by `discretization`, which the observer file records): the
/// same as [`design`] for a plant given by its linear model alone.
pub fn design_system(
    sys: &System,
    dt: f64,
    discretization: Discretization,
    s: &DesignSection,
    on_generation: &(dyn Fn(usize, f64) + Sync),
) -> Result<Design, DesignError> {
    s.validate(sys.n())
        .map_err(|e| DesignError::Settings(e.to_string()))?;
    let start = Instant::now();
    check_structure(sys)?;
    let F0 = s.initial_f(sys.n());
    let raw = match s.method {
        Method::Qp => qp_design(sys, s, F0)?,
        Method::Hybrid => hybrid_design(sys, s, F0, dt, on_generation)?,
        Method::Ga => ga_design(sys, s, F0, on_generation)?,
        Method::Bank => bank_design(sys, s, F0)?,
        Method::Kinematic => kinematic_design(sys, s, dt)?,
        Method::Analytic => analytic_design(sys, s)?,
    };
    let Raw {
        params,
        hard,
        hard_note,
        solver,
        evaluations,
        history,
        termination,
    } = raw;
    let conditions = ConditionReport::evaluate(sys, &params)?;
    if conditions.spectral_radius.is_nan() || conditions.spectral_radius >= 1.0 {
        return Err(DesignError::Unstable(conditions.spectral_radius));
    }
    let fitness = fitness_of(sys, &params, s)?;
    Ok(Design {
        params,
        conditions,
        fitness,
        record: DesignRecord {
            method: s.method.to_string(),
            hard,
            hard_note,
            settings: s.clone(),
            seed: s.seed,
            solver,
            evaluations,
            wall_time_s: start.elapsed().as_secs_f64(),
            termination,
        },
        history,
        designed_for: PlantRecord::new(sys, dt, discretization),
    })
}

/// What a method returns before the common checks.
struct Raw {
    params: UioParams,
    hard: Vec<Condition>,
    hard_note: String,
    solver: Vec<StageRecord>,
    evaluations: usize,
    history: Option<History>,
    termination: Option<ga::Termination>,
}

/// The QP stages for the initial F.
fn qp_design(sys: &System, s: &DesignSection, F0: DMatrix<f64>) -> Result<Raw, DesignError> {
    let (hard, note) = resolve_hard(sys, &s.hard)?;
    let d = require_success(qp::design_for_f(sys, &F0, &hard, &s.weights, &s.qp)?)?;
    let rec = stage_records(&d);
    Ok(Raw {
        params: d.params,
        hard,
        hard_note: note,
        solver: rec,
        evaluations: 1,
        history: None,
        termination: None,
    })
}

/// A GA over F, each member completed by the QP stages (with the fault-to-noise objective, the goal checked against the band and noise).
fn hybrid_design(
    sys: &System,
    s: &DesignSection,
    F0: DMatrix<f64>,
    dt: f64,
    on_generation: &(dyn Fn(usize, f64) + Sync),
) -> Result<Raw, DesignError> {
    let (hard, note) = resolve_hard(sys, &s.hard)?;
    let fault_to_noise = match s.objective {
        Objective::Fitness24 => None,
        Objective::FaultToNoise => {
            let nyquist = std::f64::consts::PI / dt;
            if s.band[1] > nyquist {
                return Err(DesignError::Settings(format!(
                    "design.band: {} rad/s is above the Nyquist frequency π/Δt = {nyquist} rad/s",
                    s.band[1]
                )));
            }
            let noise = s.noise(sys.l());
            if noise.len() != sys.l() {
                return Err(DesignError::Settings(format!(
                    "design.noise_variance: {} entries for {} sensors",
                    noise.len(),
                    sys.l()
                )));
            }
            Some(FaultToNoiseGoal {
                noise,
                band: s.band.map(|w| w * dt),
                faults: analysis::visible_faults(sys, &generic_F(sys.n()), &hard)?,
            })
        }
    };
    let problem = HybridProblem {
        sys,
        hard: &hard,
        weights: s.weights,
        rho_star: s.rho_star,
        qp: s.qp,
        fault_to_noise,
    };
    let seeds = vec![
        F0.iter().copied().collect(),
        generic_F(sys.n()).iter().copied().collect(),
    ];
    let center: Vec<f64> = (DMatrix::identity(sys.n(), sys.n()) * s.rho_star)
        .iter()
        .copied()
        .collect();
    let r = ga::run(&problem, &s.ga, s.seed, &seeds, &center, on_generation)?;
    let F = f_from_genes(sys.n(), &r.best);
    let d = problem.solve(&F).ok_or(DesignError::QpStatus {
        stage: "stage1/stage2 for the GA's best F",
        status: QpStatus::Failed,
        hard_residual: f64::NAN,
    })?;
    let d = require_success(d)?;
    let rec = stage_records(&d);
    let note = match &problem.fault_to_noise {
        None => note,
        Some(goal) => {
            let r = crate::fault_to_noise::FaultToNoise::of(
                sys,
                &d.params,
                &goal.noise,
                goal.band,
                BAND_POINTS,
            )?;
            format!(
                "{note}; objective fault_to_noise (band {:?} rad/s): ratio per fault {}",
                s.band,
                r.ratio
                    .iter()
                    .enumerate()
                    .map(|(j, v)| format!("f{} {v:.3}", j + 1))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    };
    Ok(Raw {
        params: d.params,
        hard,
        hard_note: note,
        solver: rec,
        evaluations: r.evaluations,
        history: Some(r.history),
        termination: Some(r.termination),
    })
}

/// The paper's GA over every matrix, seeded with the QP design at the initial F.
fn ga_design(
    sys: &System,
    s: &DesignSection,
    F0: DMatrix<f64>,
    on_generation: &(dyn Fn(usize, f64) + Sync),
) -> Result<Raw, DesignError> {
    let (seed_hard, _) = resolve_hard(sys, &s.hard)?;
    let seed_design = require_success(qp::design_for_f(sys, &F0, &seed_hard, &s.weights, &s.qp)?)?;
    let problem = FullProblem {
        sys,
        weights: s.weights,
        rho_star: s.rho_star,
    };
    let mut center = vec![0.0; problem.dim()];
    for (c, f) in center
        .iter_mut()
        .zip((DMatrix::identity(sys.n(), sys.n()) * s.rho_star).iter())
    {
        *c = *f;
    }
    let seeds = vec![FullProblem::genes(&seed_design.params)];
    let r = ga::run(&problem, &s.ga, s.seed, &seeds, &center, on_generation)?;
    let note = format!(
        "ga: every term of (24) soft, as in the paper; (17) holds through J = T B; seeded with the QP design at the initial F under hard {:?}",
        seed_hard
    );
    Ok(Raw {
        params: problem.params(&r.best),
        hard: vec![Condition::InputDecoupled],
        hard_note: note,
        solver: stage_records(&seed_design),
        evaluations: r.evaluations + 1,
        history: Some(r.history),
        termination: Some(r.termination),
    })
}

/// One observer per fault, decoupled from it, stacked.
fn bank_design(sys: &System, s: &DesignSection, F0: DMatrix<f64>) -> Result<Raw, DesignError> {
    // F = ρ* I makes the rows of T decouple, and for a member whose
    // own fault shares a row with another (f3 and f4 through the
    // dq coupling of A22) the QP's T then leaves no residual at all;
    // a generic F keeps every fault that (17)-(21) allow in reach.
    // The spec's design.F, if given, is used as it is.
    let F0 = if s.f.is_some() {
        F0
    } else {
        generic_F(sys.n())
    };
    let members = bank::members(sys, &F0, &s.hard, &s.weights, &s.qp)?;
    // The stack holds exactly what every member holds.
    let hard: Vec<Condition> = DECOUPLING
        .into_iter()
        .filter(|c| members.iter().all(|m| m.hard.contains(c)))
        .collect();
    let note = format!(
        "bank of {} observers, observer i decoupled from fault i: {}",
        members.len(),
        members
            .iter()
            .enumerate()
            .map(|(i, m)| format!("[{}] {}", i + 1, m.note))
            .collect::<Vec<_>>()
            .join("; ")
    );
    let params: Vec<UioParams> = members.iter().map(|m| m.design.params.clone()).collect();
    let solver = members
        .iter()
        .enumerate()
        .flat_map(|(i, m)| {
            stage_records(&m.design).into_iter().map(move |mut r| {
                r.stage = format!("observer {}: {}", i + 1, r.stage);
                r
            })
        })
        .collect();
    Ok(Raw {
        params: bank::stack(&params),
        hard,
        hard_note: note,
        solver,
        evaluations: members.len(),
        history: None,
        termination: None,
    })
}

/// Each joint angle against the trapezoidal integral of its measured rate.
fn kinematic_design(sys: &System, s: &DesignSection, dt: f64) -> Result<Raw, DesignError> {
    let p = kinematic::observer(sys, dt, &s.poles_of(sys.n() / 2))?;
    Ok(Raw {
        params: p,
        hard: vec![],
        hard_note: "kinematic: each q against the trapezoidal integral of its measured rate, model-free (decoupled from whatever enters the accelerations on the arm itself); on the spec's Euler model (17)-(21) hold only to O(dt)".into(),
        solver: vec![],
        evaluations: 0,
        history: None,
        termination: None,
    })
}

/// The Chen–Patton construction.
fn analytic_design(sys: &System, s: &DesignSection) -> Result<Raw, DesignError> {
    let p = analytic::chen_patton(sys, &s.poles_of(sys.n()))?;
    Ok(Raw {
        params: p,
        hard: DECOUPLING.to_vec(),
        hard_note: "analytic: the Chen–Patton construction satisfies (17)-(21) by design".into(),
        solver: vec![],
        evaluations: 0,
        history: None,
        termination: None,
    })
}

impl Design {
    /// The observer file of this design; `spec` is the spec's path relative
    /// to where the file will be written.
    pub fn to_file(&self, spec: Option<PathBuf>) -> ObserverFile {
        let mut f = ObserverFile::from_params(&self.params);
        f.spec = spec;
        f.designed_for = Some(self.designed_for.clone());
        f.eigenvalues = Some(self.conditions.eigenvalues.clone());
        f.conditions = Some(self.conditions.clone());
        f.fitness = Some(FitnessRecord {
            total: self.fitness.total,
            terms: (1..=7)
                .map(|i| (format!("w{i}"), self.fitness.weighted[i - 1]))
                .collect(),
            weights: self.record.settings.weights,
            rho_star: self.record.settings.rho_star,
        });
        f.design = Some(self.record.clone());
        f.history = self.history.clone();
        f
    }
}

/// Gains of the residual generator at a generic real z: per fault, the norm
/// of its column of the fault transfer W P_f; per disturbance and input, of
/// theirs. Zero disturbance and input gains are what (17)-(21) are for.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gains {
    /// The point z.
    pub z: f64,
    /// Per fault.
    pub fault: Vec<f64>,
    /// Per disturbance.
    pub disturbance: Vec<f64>,
    /// Per input.
    pub input: Vec<f64>,
}

/// What `check` reports for any observer.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckReport {
    /// ρ(F), condition (16).
    pub spectral_radius: f64,
    /// Whether ρ(F) < 1.
    pub stable: bool,
    /// Eigenvalues of F as [re, im].
    pub eigenvalues: Vec<[f64; 2]>,
    /// ‖LHS‖_F of (17)-(23), keyed "17" … "23".
    pub residuals: std::collections::BTreeMap<String, f64>,
    /// The fitness (24) under the spec's weights.
    pub fitness: FitnessRecord,
    /// Transfer gains.
    pub gains: Gains,
}

/// Check an observer against a system.
pub fn check(
    sys: &System,
    p: &UioParams,
    s: &DesignSection,
) -> Result<CheckReport, ConditionsError> {
    let c = ConditionReport::evaluate(sys, p)?;
    let f = fitness_of(sys, p, s)?;
    let col_norms = |m: &DMatrix<f64>| {
        (0..m.ncols())
            .map(|j| m.column(j).norm())
            .collect::<Vec<_>>()
    };
    let z = analysis::GENERIC_Z[0];
    let gains = match conditions::Transfers::at(sys, p, z) {
        Some(t) => Gains {
            z,
            fault: col_norms(&t.faults),
            disturbance: col_norms(&t.disturbances),
            input: col_norms(&t.inputs),
        },
        None => Gains {
            z,
            fault: vec![f64::NAN; sys.r()],
            disturbance: vec![f64::NAN; sys.j()],
            input: vec![f64::NAN; sys.m()],
        },
    };
    Ok(CheckReport {
        stable: c.spectral_radius < 1.0,
        spectral_radius: c.spectral_radius,
        eigenvalues: c.eigenvalues,
        residuals: c.residuals,
        fitness: FitnessRecord {
            total: f.total,
            terms: (1..=7)
                .map(|i| (format!("w{i}"), f.weighted[i - 1]))
                .collect(),
            weights: s.weights,
            rho_star: s.rho_star,
        },
        gains,
    })
}
