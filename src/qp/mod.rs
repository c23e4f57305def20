//! The convex stages of the design, solved with clarabel.
//!
//! With F fixed, (T, G) solve a constrained least-squares problem: the hard
//! conditions among (18), (20) are equality constraints, the soft ones and
//! the fault term ‖G D_f − T B_f − I‖² are weighted squares (weights of (24)),
//! plus ε‖θ‖² so that the minimiser is unique; J = T B makes (17) exact.
//! With T then fixed, (L1, L2) solve the same kind of problem for (19),
//! (21) and ‖L2 D_f − I‖². This is the only module that uses clarabel.
//!
//! Every clarabel status is mapped to a [`QpStatus`]; only `Solved` counts
//! as success. The hard conditions' null space is found one of two ways
//! ([`NullSpace`]):
//!
//! - `svd`: the equality constraints are reduced to an orthonormal basis of
//!   their row space by one SVD (they are often redundant, e.g. (21) is
//!   empty when D_d = 0), clarabel solves with them, and the solved point is
//!   projected onto their null space;
//! - `rows` ([`rows`]): the null space comes row block by row block from the
//!   conditions' matrix form, and clarabel solves the problem reduced to it,
//!   without constraints; O(n³)-sized pieces instead of one O(n⁶) SVD.
//!
//! Either way hard conditions hold to rounding; the residual is measured and
//! reported, and a residual above [`HARD_TOL`] is a failure, not a success.

#![allow(non_snake_case)]

pub mod rows;

use crate::conditions::stages::{self, RowForm, Term};
use crate::conditions::{Condition, System, UioParams, Weights};
use crate::linalg::{self, Affine, LinalgError};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A hard condition must hold to this after a solve: the largest |entry|
/// of its left-hand side, each divided by the norm of its row of
/// coefficients (so that the test does not depend on units).
pub const HARD_TOL: f64 = 1e-8;

/// Settings of the QP stages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpSettings {
    /// ε of the regulariser ε‖θ‖² that makes the minimiser unique.
    pub regularization: f64,
    /// clarabel's gap and feasibility tolerances.
    pub tolerance: f64,
    /// clarabel's iteration limit.
    pub max_iter: u32,
    /// How the hard conditions' null space is found.
    pub null_space: NullSpace,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self {
            regularization: 1e-8,
            tolerance: 1e-10,
            max_iter: 200,
            null_space: NullSpace::Auto,
        }
    }
}

/// How a stage finds the null space of its hard conditions.
///
/// Both give the same subspace and the same optimum (to 1e-10 relative in
/// `tests/qp.rs`); they differ in cost and in how the solve is posed to
/// clarabel, and so in where clarabel stops along directions that only the
/// regulariser weighs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NullSpace {
    /// `svd` up to [`AUTO_ROWS_ABOVE`] unknowns, `rows` above.
    Auto,
    /// One SVD of the whole (row-normalised) hard map; clarabel gets its
    /// row space as equality constraints and the solution is projected on
    /// the null space. O(k³) in the stage's k unknowns.
    Svd,
    /// The hard map in matrix form Θ R + F Θ S, solved by row blocks of
    /// the real Schur form of F ([`rows`]); clarabel solves the problem
    /// reduced to the null space, without constraints. Falls back to `svd`
    /// where a row block is rank deficient or ill conditioned, and where
    /// the reduced solve fails.
    Rows,
}

/// `auto` uses `rows` above this many unknowns in a stage. Below it the SVD
/// takes well under a millisecond, and its global rank decision is the
/// reference (the paper's 2-DOF arm has 32 unknowns per stage; a 12-state
/// arm with 12 sensors 288, where the SVD is most of a design's time).
pub const AUTO_ROWS_ABOVE: usize = 64;

impl QpSettings {
    /// Check the settings; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.regularization.is_finite() && self.regularization > 0.0) {
            return Err(format!(
                "qp.regularization must be positive, got {}",
                self.regularization
            ));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1e-3) {
            return Err(format!(
                "qp.tolerance must be in (0, 1e-3), got {}",
                self.tolerance
            ));
        }
        if self.max_iter == 0 || self.max_iter > crate::limits::MAX_QP_ITERATIONS {
            return Err(format!(
                "qp.max_iter must be between 1 and {}, got {}",
                crate::limits::MAX_QP_ITERATIONS,
                self.max_iter
            ));
        }
        Ok(())
    }
}

/// The outcome of one QP, our own reading of clarabel's status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpStatus {
    /// Solved to tolerance and the hard conditions hold to [`HARD_TOL`].
    Solved,
    /// clarabel's `AlmostSolved`: reduced accuracy, not a success.
    ReducedAccuracy,
    /// Primal infeasible (or almost).
    Infeasible,
    /// Dual infeasible (or almost): the objective is unbounded.
    Unbounded,
    /// Iteration or time limit.
    IterationLimit,
    /// Numerical error or insufficient progress.
    NumericalError,
    /// Solved, but the hard conditions are violated beyond [`HARD_TOL`].
    ConstraintViolation,
    /// Not run, or stopped by a callback.
    Failed,
}

impl QpStatus {
    fn from_clarabel(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::ReducedAccuracy,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpStatus::Infeasible
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                QpStatus::Unbounded
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::IterationLimit,
            SolverStatus::NumericalError | SolverStatus::InsufficientProgress => {
                QpStatus::NumericalError
            }
            SolverStatus::Unsolved | SolverStatus::CallbackTerminated => QpStatus::Failed,
        }
    }

    /// Whether this outcome is a usable solution.
    pub fn is_success(self) -> bool {
        self == QpStatus::Solved
    }
}

/// Errors before a solve could run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// clarabel refused the problem data or settings.
    #[error("clarabel setup failed: {0}")]
    Setup(String),
    /// A decomposition failed.
    #[error(transparent)]
    Linalg(#[from] LinalgError),
    /// The problem data is not finite.
    #[error("QP data has non-finite entries (F or T not finite?)")]
    NonFinite,
}

/// The solution of one stage.
#[derive(Debug, Clone, PartialEq)]
pub struct StageSolution {
    /// The unknowns θ.
    pub theta: Vec<f64>,
    /// Outcome.
    pub status: QpStatus,
    /// clarabel iterations.
    pub iterations: u32,
    /// Largest |entry| of the hard conditions at θ.
    pub hard_residual: f64,
}

/// A dense matrix as CSC; with `upper`, only the upper triangle (clarabel's
/// form for the symmetric P).
fn dense_csc(a: &DMatrix<f64>, upper: bool) -> CscMatrix<f64> {
    let (m, n) = a.shape();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        let rows = if upper { j + 1 } else { m };
        for i in 0..rows {
            let v = a[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// minimise Σ w_k ‖M_k θ + c_k‖² + ε‖θ‖² subject to M_h θ = 0 for the hard
/// (homogeneous) maps.
pub fn constrained_least_squares(
    soft: &[(f64, &Affine)],
    hard: &[&Affine],
    n_params: usize,
    settings: &QpSettings,
) -> Result<StageSolution, QpError> {
    let mut P = DMatrix::identity(n_params, n_params) * (2.0 * settings.regularization);
    let mut q = DMatrix::zeros(n_params, 1);
    for (w, a) in soft {
        if *w == 0.0 {
            continue;
        }
        let c = DMatrix::from_column_slice(a.c.len(), 1, &a.c);
        P += a.M.tr_mul(&a.M) * (2.0 * w);
        q += a.M.tr_mul(&c) * (2.0 * w);
    }
    if P.iter().chain(q.iter()).any(|v| !v.is_finite()) {
        return Err(QpError::NonFinite);
    }
    let hard_map = Affine::stack(n_params, hard.iter().copied());
    debug_assert!(
        hard_map.c.iter().all(|&v| v == 0.0),
        "hard conditions are homogeneous"
    );
    // Unit rows first: the rank of the constraints must not depend on the
    // units each condition is written in (a B_d in large units would
    // otherwise push the (18) rows below the rank tolerance).
    let (rows, null) = linalg::row_and_null_space(&linalg::normalize_rows(&hard_map.M))?;
    let k = rows.nrows();
    let (x, status, iterations) = clarabel_solve(&P, q.as_slice(), &rows, settings)?;
    let mut theta = x;
    if status.is_success() && k > 0 {
        // Project onto the constraint null space: hard conditions to rounding.
        let t = DMatrix::from_column_slice(n_params, 1, &theta);
        theta = (&null * null.tr_mul(&t)).iter().copied().collect();
    }
    Ok(checked(theta, status, iterations, &hard_map))
}

/// minimise ½ xᵀ P x + qᵀ x subject to A x = 0 with clarabel: the point,
/// our reading of its status and its iterations.
fn clarabel_solve(
    P: &DMatrix<f64>,
    q: &[f64],
    A: &DMatrix<f64>,
    settings: &QpSettings,
) -> Result<(Vec<f64>, QpStatus, u32), QpError> {
    let k = A.nrows();
    let clarabel_settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(settings.tolerance)
        .tol_gap_rel(settings.tolerance)
        .tol_feas(settings.tolerance)
        .max_iter(settings.max_iter)
        .build()
        .map_err(|e| QpError::Setup(format!("{e:?}")))?;
    let Pc = dense_csc(P, true);
    let Ac = dense_csc(A, false);
    let b = vec![0.0; k];
    let cones = if k > 0 {
        vec![SupportedConeT::ZeroConeT(k)]
    } else {
        vec![]
    };
    let mut solver = DefaultSolver::new(&Pc, q, &Ac, &b, &cones, clarabel_settings)
        .map_err(|e| QpError::Setup(e.to_string()))?;
    solver.solve();
    let sol = &solver.solution;
    Ok((
        sol.x.clone(),
        QpStatus::from_clarabel(sol.status),
        sol.iterations,
    ))
}

/// minimise Σ w_k ‖M_k θ + c_k‖² + ε‖θ‖² over θ = N φ, for an orthonormal
/// basis N of the hard conditions' null space: an unconstrained QP in φ.
pub fn reduced_least_squares(
    soft: &[(f64, &Affine)],
    hard: &[&Affine],
    null: &DMatrix<f64>,
    settings: &QpSettings,
) -> Result<StageSolution, QpError> {
    let (n_params, d) = null.shape();
    // Nᵀ N = I, so the regulariser stays ε‖φ‖².
    let mut P = DMatrix::identity(d, d) * (2.0 * settings.regularization);
    let mut q = DMatrix::zeros(d, 1);
    for (w, a) in soft {
        if *w == 0.0 {
            continue;
        }
        let MN = &a.M * null;
        let c = DMatrix::from_column_slice(a.c.len(), 1, &a.c);
        P += MN.transpose() * &MN * (2.0 * w);
        q += MN.transpose() * c * (2.0 * w);
    }
    if P.iter().chain(q.iter()).any(|v| !v.is_finite()) {
        return Err(QpError::NonFinite);
    }
    let none = DMatrix::zeros(0, d);
    let (phi, status, iterations) = clarabel_solve(&P, q.as_slice(), &none, settings)?;
    let theta: Vec<f64> = if phi.len() == d {
        (null * DMatrix::from_column_slice(d, 1, &phi))
            .iter()
            .copied()
            .collect()
    } else {
        vec![f64::NAN; n_params]
    };
    Ok(checked(
        theta,
        status,
        iterations,
        &Affine::stack(n_params, hard.iter().copied()),
    ))
}

/// The solution with its hard residual measured, and a success downgraded
/// when that residual is above [`HARD_TOL`] or θ is not finite.
fn checked(
    theta: Vec<f64>,
    mut status: QpStatus,
    iterations: u32,
    hard_map: &Affine,
) -> StageSolution {
    // Measured per unit row, like the rank decision: each condition's
    // residual relative to the size of its own coefficients.
    let hard_residual = hard_map
        .eval(&theta)
        .iter()
        .enumerate()
        .fold(0.0f64, |m, (i, v)| {
            let scale = hard_map.M.row(i).norm();
            if scale > 0.0 {
                m.max(v.abs() / scale)
            } else {
                m.max(v.abs())
            }
        });
    if status.is_success() && (hard_residual.is_nan() || hard_residual > HARD_TOL) {
        status = QpStatus::ConstraintViolation;
    }
    if theta.iter().any(|v| !v.is_finite()) {
        status = if status.is_success() {
            QpStatus::NumericalError
        } else {
            status
        };
    }
    StageSolution {
        theta,
        status,
        iterations,
        hard_residual,
    }
}

/// The weight of (24) on a soft `condition`'s squares (0 for (16), (17)).
pub fn weight_of(condition: Condition, w: &Weights) -> f64 {
    match condition {
        Condition::StatesOutOfE => w.w2,
        Condition::StatesOutOfR => w.w3,
        Condition::DisturbanceOutOfE => w.w4,
        Condition::DisturbanceOutOfR => w.w5,
        Condition::FaultsReachE => w.w6,
        Condition::FaultsReachR => w.w7,
        Condition::Stable | Condition::InputDecoupled => 0.0,
    }
}

/// Solve one stage: `terms` of [`stages::stage1_terms`] or
/// [`stages::stage2_terms`] with `len` unknowns, those in `hard` exactly and
/// the rest weighted by `w`.
pub fn solve_stage(
    terms: &[Term],
    hard: &[Condition],
    w: &Weights,
    len: usize,
    s: &QpSettings,
) -> Result<StageSolution, QpError> {
    let soft: Vec<(f64, &Affine)> = terms
        .iter()
        .filter(|t| !hard.contains(&t.condition))
        .map(|t| (weight_of(t.condition, w), &t.map))
        .collect();
    let hard_terms: Vec<&Term> = terms
        .iter()
        .filter(|t| hard.contains(&t.condition))
        .collect();
    let hard_maps: Vec<&Affine> = hard_terms.iter().map(|t| &t.map).collect();
    let by_rows = match s.null_space {
        NullSpace::Svd => false,
        NullSpace::Rows => true,
        NullSpace::Auto => len > AUTO_ROWS_ABOVE,
    };
    if by_rows && !hard_terms.is_empty() {
        let forms: Vec<&RowForm> = hard_terms.iter().map(|t| &t.form).collect();
        if let Some(null) = rows::null_space(&forms, len) {
            let reduced = reduced_least_squares(&soft, &hard_maps, &null, s)?;
            // A basis that missed the hard conditions (a Schur form off by
            // more than rounding, say) shows in the measured residual; the
            // dense SVD then decides.
            if reduced.status.is_success() {
                return Ok(reduced);
            }
        }
    }
    constrained_least_squares(&soft, &hard_maps, len, s)
}

/// The two QP stages for a fixed F.
#[derive(Debug, Clone, PartialEq)]
pub struct QpDesign {
    /// The observer.
    pub params: UioParams,
    /// Stage 1 (T, G).
    pub stage1: StageSolution,
    /// Stage 2 (L1, L2).
    pub stage2: StageSolution,
}

impl QpDesign {
    /// Both stages solved.
    pub fn is_success(&self) -> bool {
        self.stage1.status.is_success() && self.stage2.status.is_success()
    }
}

/// Solve stage 1 for F, then stage 2 for the resulting T. `hard` lists the
/// conditions (18-21) imposed exactly; (22)/(23) are always soft.
pub fn design_for_f(
    sys: &System,
    F: &DMatrix<f64>,
    hard: &[Condition],
    w: &Weights,
    s: &QpSettings,
) -> Result<QpDesign, QpError> {
    let stage1 = solve_stage(
        &stages::stage1_terms(sys, F),
        hard,
        w,
        stages::stage1_len(sys),
        s,
    )?;
    let (T, _) = stages::unpack_stage1(sys, &stage1.theta);
    let stage2 = solve_stage(
        &stages::stage2_terms(sys, &T),
        hard,
        w,
        stages::stage2_len(sys),
        s,
    )?;
    let params = stages::assemble(sys, F, &stage1.theta, &stage2.theta);
    Ok(QpDesign {
        params,
        stage1,
        stage2,
    })
}
