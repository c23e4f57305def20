//! What any UIO can achieve for a structure, before a design is tried.
//!
//! **Detectability and isolability** under exact disturbance decoupling are
//! normal-rank tests on the system matrix (Rosenbrock) P(z) =
//! [[A − zI, B_d], [C, D_d]]: fault i is detectable when appending its
//! columns [B_f,i; D_f,i] raises the normal rank, and a pair (i, k) is
//! isolable when appending both raises it by 2. The normal rank is the rank
//! at a generic z, taken as the largest rank over a few fixed real points.
//!
//! **Conditions (17)-(21) with a fault response.** With F fixed, (17), (18),
//! (20) are linear in (T, G, J) and, with T fixed, (19), (21) are linear in
//! (L1, L2). A generic member of those solution spaces (a random combination
//! of null-space bases, for a generic stable F) shows which faults still
//! reach the residual: the columns of the fault transfer W(z) P_f(z) that are
//! non-zero for that member are non-zero for almost every member.

#![allow(non_snake_case)]

use crate::conditions::stages::{self, Term};
use crate::conditions::{Condition, DECOUPLING, System, Transfers};
use crate::linalg::{self, Affine, LinalgError};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Real points at which ranks and transfers are evaluated ("generic z"):
/// irrational-looking values away from the unit circle, where the
/// eigenvalues of A and of any stable F lie.
pub const GENERIC_Z: [f64; 3] = [1.723_805_1, -1.913_114_7, 2.618_033_9];

/// A "yes" whose margin (relative singular value) is below this rests on
/// terms so small against the rest of the model (O(Δt²) discretisation
/// terms, say) that no noise level seen in practice lets a test use it: a
/// fault must be roughly 1/margin times the noise to be told apart from
/// what the answer separates it from. On the 2-DOF arm at Δt = 0.01, the
/// zero-order-hold artefacts that make (f1, f3) "isolable" under B_d ∝ B
/// have margins near 2e-5, the genuine O(Δt) answers 5e-3 and more.
pub const WEAK_MARGIN: f64 = 1e-4;

/// The result of [`analyze`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// Per fault: detectable under exact disturbance decoupling.
    pub detectable: Vec<bool>,
    /// Per fault: the margin of that answer, σ_{base+1} / σ_1 of the
    /// equilibrated Rosenbrock matrix with the fault's column appended (the
    /// relative distance to a matrix on which the fault is not detectable;
    /// at or below the rank tolerance 1e-10 for a "no").
    pub detectable_margin: Vec<f64>,
    /// r × r: pair (i, k) isolable (diagonal: the fault is detectable).
    pub isolable: Vec<Vec<bool>>,
    /// r × r: the margin of each pair's answer, σ_{base+2} / σ_1 with both
    /// columns appended (diagonal: the detectability margin).
    pub isolable_margin: Vec<Vec<f64>>,
    /// Normal rank of [[A − zI, B_d], [C, D_d]].
    pub base_rank: usize,
    /// Normal rank with each fault's columns appended.
    pub rank_with_fault: Vec<usize>,
    /// Normal rank with every fault appended: base + this many faults can be
    /// told apart at once.
    pub rank_with_all_faults: usize,
    /// Which faults reach the residual of a generic observer that satisfies
    /// (17)-(21) exactly.
    pub visible_under_17_21: Vec<bool>,
    /// Whether (17)-(21) can hold with a non-zero fault response.
    pub conditions_17_21_with_fault_response: bool,
    /// "Yes" answers whose margin is below [`WEAK_MARGIN`]: mathematically
    /// right, useless against noise.
    pub weak: Vec<String>,
}

/// The equilibrated Rosenbrock matrix [[A − zI, B_d, B_f,S], [C, D_d, D_f,S]]
/// at z, for faults S (see [`linalg::equilibrate`]: the answer does not
/// depend on the units of faults, disturbances or equations).
fn rosenbrock(sys: &System, faults: &[usize], z: f64) -> DMatrix<f64> {
    let (n, l, j) = (sys.n(), sys.l(), sys.j());
    let cols = n + j + faults.len();
    let mut m = DMatrix::zeros(n + l, cols);
    m.view_mut((0, 0), (n, n))
        .copy_from(&(&sys.A - DMatrix::identity(n, n) * z));
    m.view_mut((n, 0), (l, n)).copy_from(&sys.C);
    m.view_mut((0, n), (n, j)).copy_from(&sys.Bd);
    m.view_mut((n, n), (l, j)).copy_from(&sys.Dd);
    for (k, &f) in faults.iter().enumerate() {
        m.view_mut((0, n + j + k), (n, 1))
            .copy_from(&sys.Bf.column(f));
        m.view_mut((n, n + j + k), (l, 1))
            .copy_from(&sys.Df.column(f));
    }
    linalg::equilibrate(&m)
}

/// Normal rank of the Rosenbrock matrix for faults S, and per index i the
/// largest relative singular value σ_{i+1} / σ_1 over the generic points.
fn rank_and_margins(sys: &System, faults: &[usize]) -> Result<(usize, Vec<f64>), LinalgError> {
    let mut best = 0;
    let mut margins: Vec<f64> = vec![];
    for z in GENERIC_Z {
        let sv = linalg::singular_values(&rosenbrock(sys, faults, z))?;
        let top = sv.first().copied().unwrap_or(0.0);
        if top == 0.0 {
            continue;
        }
        best = best.max(sv.iter().filter(|s| **s > linalg::RANK_RTOL * top).count());
        if margins.len() < sv.len() {
            margins.resize(sv.len(), 0.0);
        }
        for (m, s) in margins.iter_mut().zip(&sv) {
            *m = m.max(s / top);
        }
    }
    Ok((best, margins))
}

/// Normal rank of [[A − zI, B_d, B_f,S], [C, D_d, D_f,S]] for faults S,
/// decided on the equilibrated matrix.
pub fn normal_rank(sys: &System, faults: &[usize]) -> Result<usize, LinalgError> {
    Ok(rank_and_margins(sys, faults)?.0)
}

/// A fixed, generic stable F (n × n): ρ* I plus a deterministic random
/// perturbation, scaled so that ρ(F) stays well inside the unit circle.
pub fn generic_F(n: usize) -> DMatrix<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_f00d);
    let mut f = DMatrix::identity(n, n) * 0.5;
    for v in f.iter_mut() {
        let z: f64 = StandardNormal.sample(&mut rng);
        *v += 0.3 * z / (n as f64).sqrt();
    }
    f
}

fn constraint_matrix(terms: &[Term], hard: &[Condition], len: usize) -> Affine {
    Affine::stack(
        len,
        terms
            .iter()
            .filter(|t| hard.contains(&t.condition))
            .map(|t| &t.map),
    )
}

/// Orthonormal basis of the solutions of the (homogeneous) constraints,
/// decided on unit rows (each equation's scale does not matter).
fn null_basis(a: &Affine) -> Result<DMatrix<f64>, LinalgError> {
    Ok(linalg::row_and_null_space(&linalg::normalize_rows(&a.M))?.1)
}

/// A random member of the span of `null`'s columns.
fn random_member(null: &DMatrix<f64>, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let xi = DMatrix::from_fn(null.ncols(), 1, |_, _| StandardNormal.sample(rng));
    (null * xi).iter().copied().collect()
}

/// Which faults reach the residual of a generic observer for which the
/// `hard` conditions hold exactly with this F (see the module docs).
pub fn visible_faults(
    sys: &System,
    F: &DMatrix<f64>,
    hard: &[Condition],
) -> Result<Vec<bool>, LinalgError> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x715_1b1e);
    let mut visible = vec![false; sys.r()];
    // Stage 1 depends on F only; stage 2 on each draw's T.
    let null1 = null_basis(&constraint_matrix(
        &stages::stage1_terms(sys, F),
        hard,
        stages::stage1_len(sys),
    ))?;
    // Two independent generic members guard against an unlucky draw.
    for _ in 0..2 {
        let th1 = random_member(&null1, &mut rng);
        let (T, _) = stages::unpack_stage1(sys, &th1);
        let null2 = null_basis(&constraint_matrix(
            &stages::stage2_terms(sys, &T),
            hard,
            stages::stage2_len(sys),
        ))?;
        let th2 = random_member(&null2, &mut rng);
        let p = stages::assemble(sys, F, &th1, &th2);
        for (v, r) in visible.iter_mut().zip(faults_reaching(sys, &p)) {
            *v |= r;
        }
    }
    Ok(visible)
}

/// Which faults reach the residual of observer `p` at any of the generic
/// points [`GENERIC_Z`]: a response above rounding, measured against the
/// observer's gain times the fault's effect on y, which does not depend
/// on the units the fault is written in.
pub fn faults_reaching(sys: &System, p: &crate::conditions::UioParams) -> Vec<bool> {
    let mut seen = vec![false; sys.r()];
    let n = sys.n();
    for z in GENERIC_Z {
        let Some(tr) = Transfers::at(sys, p, z) else {
            continue;
        };
        let Some(ra) = (DMatrix::identity(n, n) * z - &sys.A).try_inverse() else {
            continue;
        };
        let pf = &sys.C * ra * &sys.Bf + &sys.Df;
        let w = tr.outputs.norm();
        for (i, v) in seen.iter_mut().enumerate() {
            let scale = 1e-9 * w * pf.column(i).norm();
            *v |= scale > 0.0 && tr.faults.column(i).norm() > scale;
        }
    }
    seen
}

/// The analysis of a structure.
pub fn analyze(sys: &System) -> Result<Analysis, LinalgError> {
    let r = sys.r();
    let base_rank = normal_rank(sys, &[])?;
    let margin_at = |m: &[f64], i: usize| m.get(i).copied().unwrap_or(0.0);
    let mut rank_with_fault = Vec::with_capacity(r);
    let mut detectable_margin = Vec::with_capacity(r);
    for i in 0..r {
        let (rank, m) = rank_and_margins(sys, &[i])?;
        rank_with_fault.push(rank);
        detectable_margin.push(margin_at(&m, base_rank));
    }
    let detectable: Vec<bool> = rank_with_fault.iter().map(|&k| k > base_rank).collect();
    // A pair is isolable when both columns together raise the rank by 2.
    let mut isolable = vec![vec![false; r]; r];
    let mut isolable_margin = vec![vec![0.0; r]; r];
    for i in 0..r {
        isolable[i][i] = detectable[i];
        isolable_margin[i][i] = detectable_margin[i];
        for k in i + 1..r {
            let (rank, m) = rank_and_margins(sys, &[i, k])?;
            isolable[i][k] = rank == base_rank + 2;
            isolable[k][i] = isolable[i][k];
            isolable_margin[i][k] = margin_at(&m, base_rank + 1);
            isolable_margin[k][i] = isolable_margin[i][k];
        }
    }
    let mut weak = Vec::new();
    for i in 0..r {
        if detectable[i] && detectable_margin[i] < WEAK_MARGIN {
            weak.push(format!(
                "f{} detectable with margin {:.1e} only",
                i + 1,
                detectable_margin[i]
            ));
        }
        for k in i + 1..r {
            if isolable[i][k] && isolable_margin[i][k] < WEAK_MARGIN {
                weak.push(format!(
                    "(f{}, f{}) isolable with margin {:.1e} only",
                    i + 1,
                    k + 1,
                    isolable_margin[i][k]
                ));
            }
        }
    }
    let all: Vec<usize> = (0..r).collect();
    let visible = visible_faults(sys, &generic_F(sys.n()), &DECOUPLING)?;
    Ok(Analysis {
        detectable,
        detectable_margin,
        isolable,
        isolable_margin,
        base_rank,
        rank_with_fault,
        rank_with_all_faults: normal_rank(sys, &all)?,
        conditions_17_21_with_fault_response: visible.iter().any(|&v| v),
        visible_under_17_21: visible,
        weak,
    })
}

/// The hard set chosen by `hard: feasible`, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeasibleSelection {
    /// Conditions imposed exactly.
    pub hard: Vec<Condition>,
    /// Conditions dropped to keep a fault visible.
    pub dropped: Vec<Condition>,
    /// Faults visible with this hard set.
    pub visible: Vec<bool>,
    /// One line saying what was decided.
    pub note: String,
}

/// `hard: feasible`: every condition of (17)-(21) that can hold together
/// with a non-zero fault response. If all of them together leave no fault
/// visible, the lowest priorities are dropped first: the states ((18),
/// (19)), then the disturbance ((20), (21)). (17) always holds (J = T B).
pub fn select_feasible(sys: &System) -> Result<FeasibleSelection, LinalgError> {
    let F = generic_F(sys.n());
    use Condition::{
        DisturbanceOutOfE as D20, DisturbanceOutOfR as D21, InputDecoupled as I17,
        StatesOutOfE as S18, StatesOutOfR as S19,
    };
    let candidates: [(&[Condition], &[Condition]); 3] = [
        (&DECOUPLING, &[]),
        (&[I17, D20, D21], &[S18, S19]),
        (&[I17], &[S18, S19, D20, D21]),
    ];
    for (hard, dropped) in candidates {
        let visible = visible_faults(sys, &F, hard)?;
        if visible.iter().any(|&v| v) {
            let seen: Vec<String> = visible
                .iter()
                .enumerate()
                .filter(|(_, v)| **v)
                .map(|(i, _)| format!("f{}", i + 1))
                .collect();
            let note = if dropped.is_empty() {
                format!(
                    "(17)-(21) all hold exactly; faults reaching the residual: {}",
                    seen.join(", ")
                )
            } else {
                let numbers: Vec<u8> = dropped.iter().map(|c| c.number()).collect();
                format!(
                    "dropped {numbers:?} (with them no fault reaches the residual); faults reaching it: {}",
                    seen.join(", ")
                )
            };
            return Ok(FeasibleSelection {
                hard: hard.to_vec(),
                dropped: dropped.to_vec(),
                visible,
                note,
            });
        }
    }
    Ok(FeasibleSelection {
        hard: vec![I17],
        dropped: vec![S18, S19, D20, D21],
        visible: vec![false; sys.r()],
        note: "no fault reaches the residual even with only (17) imposed".into(),
    })
}
