//! A bank of observers, the generalised observer scheme (Chen & Patton;
//! Frank): observer i treats fault i as one more unknown input, so its
//! residual is decoupled from fault i (and from the disturbances) and
//! responds to the others. Which members stay quiet then names the faulty
//! sensor: for fault i, member i is quiet and member j ≠ i responds wherever
//! the pair (i, j) is isolable.
//!
//! The members are stacked into one observer of eq. (11) with
//! `z = [z_1; …; z_k]`: `F = diag(F_i)`, `G = [G_i]`, `J = [J_i]`,
//! `T = [T_i]`, `L1 = diag(L1_i)`, `L2 = [L2_i]`, so the bank is one observer file (q = k n
//! states, the members' residuals one after another) that every command
//! runs as it runs any other observer. (17)-(21) hold for the stack wherever
//! they hold for every member, since each member's unknown inputs include
//! the spec's.

#![allow(non_snake_case)]

use super::{DesignError, require_success, resolve_hard};
use crate::conditions::{System, UioParams};
use crate::qp::{self, QpDesign, QpSettings};
use crate::settings::HardConditions;
use nalgebra::DMatrix;

/// The system with fault `i` made an unknown input: B_d ← [B_d, B_f e_i],
/// D_d ← [D_d, D_f e_i].
pub fn with_fault_as_disturbance(sys: &System, i: usize) -> System {
    let append = |d: &DMatrix<f64>, f: &DMatrix<f64>| {
        let mut out = DMatrix::zeros(d.nrows(), d.ncols() + 1);
        out.columns_mut(0, d.ncols()).copy_from(d);
        out.column_mut(d.ncols()).copy_from(&f.column(i));
        out
    };
    System {
        Bd: append(&sys.Bd, &sys.Bf),
        Dd: append(&sys.Dd, &sys.Df),
        ..sys.clone()
    }
}

/// One member of a bank: the observer decoupled from its fault.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    /// The QP design for the member's system.
    pub design: QpDesign,
    /// The conditions held exactly for it.
    pub hard: Vec<crate::conditions::Condition>,
    /// Why (the feasibility note of its system).
    pub note: String,
}

/// Design the members for F0 under `hard` (each on its own system) with the
/// QP stages, one per fault.
pub fn members(
    sys: &System,
    F0: &DMatrix<f64>,
    hard: &HardConditions,
    weights: &crate::conditions::Weights,
    settings: &QpSettings,
) -> Result<Vec<Member>, DesignError> {
    (0..sys.r())
        .map(|i| {
            let s = with_fault_as_disturbance(sys, i);
            let (hard, note) = resolve_hard(&s, hard)?;
            let design = require_success(qp::design_for_f(&s, F0, &hard, weights, settings)?)?;
            // What the conditions allow this member to see, against what
            // the QP's member does see: a fault lost between the two is said.
            let allowed = crate::analysis::visible_faults(&s, F0, &hard)?;
            let seen = crate::analysis::faults_reaching(&s, &design.params);
            let lost: Vec<String> = (0..sys.r())
                .filter(|&j| j != i && allowed[j] && !seen[j])
                .map(|j| format!("f{}", j + 1))
                .collect();
            let note = if lost.is_empty() {
                note
            } else {
                format!(
                    "{note}; this member's residual misses {} (set design.F to another F)",
                    lost.join(", ")
                )
            };
            Ok(Member { design, hard, note })
        })
        .collect()
}

/// The members stacked into one observer (see the module docs).
pub fn stack(members: &[UioParams]) -> UioParams {
    let q: usize = members.iter().map(|p| p.F.nrows()).sum();
    let rho: usize = members.iter().map(|p| p.L1.nrows()).sum();
    let (n, l, m) = (
        members[0].T.ncols(),
        members[0].G.ncols(),
        members[0].J.ncols(),
    );
    let mut out = UioParams {
        F: DMatrix::zeros(q, q),
        G: DMatrix::zeros(q, l),
        J: DMatrix::zeros(q, m),
        L1: DMatrix::zeros(rho, q),
        L2: DMatrix::zeros(rho, l),
        T: DMatrix::zeros(q, n),
    };
    let (mut z, mut r) = (0, 0);
    for p in members {
        let (qi, ri) = (p.F.nrows(), p.L1.nrows());
        out.F.view_mut((z, z), (qi, qi)).copy_from(&p.F);
        out.G.view_mut((z, 0), (qi, l)).copy_from(&p.G);
        out.J.view_mut((z, 0), (qi, m)).copy_from(&p.J);
        out.T.view_mut((z, 0), (qi, n)).copy_from(&p.T);
        out.L1.view_mut((r, z), (ri, qi)).copy_from(&p.L1);
        out.L2.view_mut((r, 0), (ri, l)).copy_from(&p.L2);
        z += qi;
        r += ri;
    }
    out
}
