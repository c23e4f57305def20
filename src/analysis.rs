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
use crate::conditions::{System, Transfers};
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

/// Conditions that decouple the residual from inputs, states and disturbance.
pub const DECOUPLING: [u8; 5] = [17, 18, 19, 20, 21];

/// The result of [`analyze`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// Per fault: detectable under exact disturbance decoupling.
    pub detectable: Vec<bool>,
    /// r × r: pair (i, k) isolable (diagonal: the fault is detectable).
    pub isolable: Vec<Vec<bool>>,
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
}

/// Normal rank of [[A − zI, B_d, B_f,S], [C, D_d, D_f,S]] for faults S.
pub fn normal_rank(sys: &System, faults: &[usize]) -> Result<usize, LinalgError> {
    let (n, l, j) = (sys.n(), sys.l(), sys.j());
    let cols = n + j + faults.len();
    let mut best = 0;
    for z in GENERIC_Z {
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
        best = best.max(linalg::rank(&m)?);
    }
    Ok(best)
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

fn constraint_matrix(terms: &[Term], hard: &[u8], len: usize) -> Affine {
    Affine::stack(
        len,
        terms
            .iter()
            .filter(|t| hard.contains(&t.condition))
            .map(|t| &t.map),
    )
}

/// A random member of the null space of `a`.
/// Orthonormal basis of the solutions of the (homogeneous) constraints.
fn null_basis(a: &Affine) -> Result<DMatrix<f64>, LinalgError> {
    Ok(linalg::row_and_null_space(&a.M)?.1)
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
    hard: &[u8],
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
        for z in GENERIC_Z {
            let Some(tr) = Transfers::at(sys, &p, z) else {
                continue;
            };
            // Zero up to rounding relative to the observer's own gain.
            let scale = 1e-9 * tr.outputs.norm() * (sys.Df.norm() + sys.Bf.norm()).max(1.0);
            for (i, v) in visible.iter_mut().enumerate() {
                *v |= tr.faults.column(i).norm() > scale;
            }
        }
    }
    Ok(visible)
}

/// The analysis of a structure.
pub fn analyze(sys: &System) -> Result<Analysis, LinalgError> {
    let r = sys.r();
    let base_rank = normal_rank(sys, &[])?;
    let rank_with_fault = (0..r)
        .map(|i| normal_rank(sys, &[i]))
        .collect::<Result<Vec<_>, _>>()?;
    let detectable: Vec<bool> = rank_with_fault.iter().map(|&k| k > base_rank).collect();
    // A pair is isolable when both columns together raise the rank by 2.
    let isolable = (0..r)
        .map(|i| {
            (0..r)
                .map(|k| {
                    if i == k {
                        Ok(detectable[i])
                    } else {
                        Ok(normal_rank(sys, &[i.min(k), i.max(k)])? == base_rank + 2)
                    }
                })
                .collect::<Result<Vec<bool>, LinalgError>>()
        })
        .collect::<Result<Vec<_>, _>>()?;
    let all: Vec<usize> = (0..r).collect();
    let visible = visible_faults(sys, &generic_F(sys.n()), &DECOUPLING)?;
    Ok(Analysis {
        detectable,
        isolable,
        base_rank,
        rank_with_fault,
        rank_with_all_faults: normal_rank(sys, &all)?,
        conditions_17_21_with_fault_response: visible.iter().any(|&v| v),
        visible_under_17_21: visible,
    })
}

/// The hard set chosen by `hard: feasible`, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeasibleSelection {
    /// Conditions imposed exactly.
    pub hard: Vec<u8>,
    /// Conditions dropped to keep a fault visible.
    pub dropped: Vec<u8>,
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
    let candidates: [(&[u8], &[u8]); 3] = [
        (&DECOUPLING, &[]),
        (&[17, 20, 21], &[18, 19]),
        (&[17], &[18, 19, 20, 21]),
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
                format!(
                    "dropped {:?} (with them no fault reaches the residual); faults reaching it: {}",
                    dropped,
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
        hard: vec![17],
        dropped: vec![18, 19, 20, 21],
        visible: vec![false; sys.r()],
        note: "no fault reaches the residual even with only (17) imposed".into(),
    })
}
