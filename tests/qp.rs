//! The QP stages: status first, then tolerance (as clarabel's own tests do).

#![allow(non_snake_case)]

mod common;
use common::*;
use nalgebra::DMatrix;
use uio_fdi::analysis::generic_F;
use uio_fdi::conditions::DECOUPLING;
use uio_fdi::conditions::stages;
use uio_fdi::conditions::{Condition, ConditionReport, Transfers, Weights};
use uio_fdi::linalg::{Affine, normalize_rows, row_and_null_space};
use uio_fdi::qp::rows;
use uio_fdi::qp::{
    NullSpace, QpSettings, QpStatus, constrained_least_squares, design_for_f, solve_stage,
    weight_of,
};

#[test]
fn equality_constrained_least_squares_by_hand() {
    // minimise (x − 1)² + (y − 2)² subject to x − y = 0: x = y = 1.5.
    let soft = Affine::probe(2, |t| {
        DMatrix::from_row_slice(2, 1, &[t[0] - 1.0, t[1] - 2.0])
    });
    let hard = Affine::probe(2, |t| DMatrix::from_row_slice(1, 1, &[t[0] - t[1]]));
    // Redundant copies of the constraint must not upset the solver.
    let s = constrained_least_squares(&[(1.0, &soft)], &[&hard, &hard], 2, &QpSettings::default())
        .unwrap();
    assert_eq!(s.status, QpStatus::Solved);
    assert!(
        (s.theta[0] - 1.5).abs() < 1e-7 && (s.theta[1] - 1.5).abs() < 1e-7,
        "{:?}",
        s.theta
    );
    assert!(s.hard_residual < 1e-14);
    // No constraints at all.
    let s = constrained_least_squares(&[(1.0, &soft)], &[], 2, &QpSettings::default()).unwrap();
    assert_eq!(s.status, QpStatus::Solved);
    assert!((s.theta[1] - 2.0).abs() < 1e-6);
}

#[test]
fn all_decoupling_conditions_hold_when_disturbance_enters_through_b() {
    let sys = input_disturbance_system();
    let F = DMatrix::identity(4, 4) * 0.5;
    let d = design_for_f(
        &sys,
        &F,
        &DECOUPLING,
        &Weights::default(),
        &QpSettings::default(),
    )
    .unwrap();
    assert!(
        d.is_success(),
        "{:?} {:?}",
        d.stage1.status,
        d.stage2.status
    );
    let rep = ConditionReport::evaluate(&sys, &d.params).unwrap();
    for k in DECOUPLING {
        assert!(rep.residual(k) < 1e-8, "({k}) = {}", rep.residual(k));
    }
    // Every fault reaches the residual; the disturbance and the input do not.
    let tr = Transfers::at(&sys, &d.params, 1.7).unwrap();
    for i in 0..4 {
        assert!(
            tr.faults.column(i).norm() > 1e-3,
            "fault {i}: {}",
            tr.faults.column(i).norm()
        );
    }
    assert!(tr.disturbances.norm() < 1e-8 && tr.inputs.norm() < 1e-8);
}

#[test]
fn paper_structure_all_hard_sees_velocity_faults_only() {
    let sys = paper_system();
    let F = generic_F(4);
    let d = design_for_f(
        &sys,
        &F,
        &DECOUPLING,
        &Weights::default(),
        &QpSettings::default(),
    )
    .unwrap();
    assert!(d.is_success());
    assert!(d.stage1.hard_residual < 1e-8 && d.stage2.hard_residual < 1e-8);
    let tr = Transfers::at(&sys, &d.params, 1.7).unwrap();
    assert!(tr.faults.column(0).norm() < 1e-8 && tr.faults.column(1).norm() < 1e-8);
    assert!(tr.faults.column(2).norm() > 1e-3 && tr.faults.column(3).norm() > 1e-3);
    assert!(tr.disturbances.norm() < 1e-8);
}

#[test]
fn soft_everything_is_solved() {
    let sys = paper_system();
    let d = design_for_f(
        &sys,
        &(DMatrix::identity(4, 4) * 0.5),
        &[Condition::InputDecoupled],
        &Weights::default(),
        &QpSettings::default(),
    )
    .unwrap();
    assert!(d.is_success());
    // Nothing hard beyond J = T B.
    assert_eq!(d.stage1.hard_residual, 0.0);
    let rep = ConditionReport::evaluate(&sys, &d.params).unwrap();
    assert!(rep.residual(Condition::InputDecoupled) < 1e-12);
}

/// A stable F with complex pairs and a non-normal part: ρ = 0.9 scaled
/// from a fixed pseudo-random matrix.
fn awkward_F(n: usize, seed: u64) -> DMatrix<f64> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let F = DMatrix::from_fn(n, n, |_, _| next());
    let rho = uio_fdi::conditions::spectral_radius(&uio_fdi::conditions::eigenvalues(&F).unwrap());
    F * (0.9 / rho)
}

fn with_null_space(n: NullSpace) -> QpSettings {
    QpSettings {
        null_space: n,
        ..QpSettings::default()
    }
}

/// A stage's objective Σ w_k ‖M_k θ + c_k‖² + ε‖θ‖² over its soft terms.
fn objective(terms: &[stages::Term], hard: &[Condition], w: &Weights, theta: &[f64]) -> f64 {
    let eps = QpSettings::default().regularization;
    terms
        .iter()
        .filter(|t| !hard.contains(&t.condition))
        .map(|t| weight_of(t.condition, w) * t.map.eval(theta).iter().map(|v| v * v).sum::<f64>())
        .sum::<f64>()
        + eps * theta.iter().map(|v| v * v).sum::<f64>()
}

/// Each stage solved through the row blocks and through the dense SVD, on
/// the same data (stage 2 from the SVD's T), reaches the same optimum with
/// its hard conditions to rounding. The minimisers themselves are compared
/// by value only: along directions that only ε‖θ‖² weighs (ε = 1e-8)
/// clarabel's answer is within its tolerance but not the exact minimiser,
/// and both forms miss it by about 1 % there on the paper's structure.
#[test]
fn row_blocks_and_the_dense_svd_solve_each_stage_alike() {
    use Condition::*;
    let hard_sets: [&[Condition]; 3] = [
        &DECOUPLING,
        &[InputDecoupled, StatesOutOfE, StatesOutOfR],
        &[InputDecoupled, DisturbanceOutOfE, DisturbanceOutOfR],
    ];
    let w = Weights::default();
    let (svd, rows) = (
        with_null_space(NullSpace::Svd),
        with_null_space(NullSpace::Rows),
    );
    for (name, sys) in [
        ("paper", paper_system()),
        ("input disturbance", input_disturbance_system()),
        ("PUMA", puma_system()),
    ] {
        let n = sys.n();
        let Fs = [
            generic_F(n),
            DMatrix::identity(n, n) * 0.5,
            awkward_F(n, 1),
            awkward_F(n, 2),
        ];
        for (k, F) in Fs.iter().enumerate() {
            for hard in hard_sets {
                let terms = stages::stage1_terms(&sys, F);
                let len = stages::stage1_len(&sys);
                let a = solve_stage(&terms, hard, &w, len, &svd).unwrap();
                let b = solve_stage(&terms, hard, &w, len, &rows).unwrap();
                let (T, _) = stages::unpack_stage1(&sys, &a.theta);
                let terms2 = stages::stage2_terms(&sys, &T);
                let len2 = stages::stage2_len(&sys);
                let a2 = solve_stage(&terms2, hard, &w, len2, &svd).unwrap();
                let b2 = solve_stage(&terms2, hard, &w, len2, &rows).unwrap();
                let what = format!("{name}, F {k}, {hard:?}");
                for s in [&a, &b, &a2, &b2] {
                    assert_eq!(s.status, QpStatus::Solved, "{what}");
                }
                assert!(
                    b.hard_residual < 1e-10 && b2.hard_residual < 1e-10,
                    "{what}: {:e} {:e}",
                    b.hard_residual,
                    b2.hard_residual
                );
                for (terms, x, y) in [(&terms, &a, &b), (&terms2, &a2, &b2)] {
                    let (ox, oy) = (
                        objective(terms, hard, &w, &x.theta),
                        objective(terms, hard, &w, &y.theta),
                    );
                    assert!(
                        (ox - oy).abs() <= 1e-9 * ox,
                        "{what}: svd {ox:e}, rows {oy:e}"
                    );
                }
            }
        }
    }
}

/// The row-block basis is orthonormal, annihilates the stacked hard map and
/// has the dimension the dense SVD finds; stage 2 (no F term) likewise.
#[test]
fn row_blocks_span_the_null_space_of_the_hard_map() {
    use Condition::*;
    let sys = puma_system();
    let F = awkward_F(12, 3);
    let eigs = uio_fdi::conditions::eigenvalues(&F).unwrap();
    assert!(
        eigs.iter().any(|l| l.im.abs() > 1e-3),
        "F has complex pairs"
    );
    let stage1 = stages::stage1_terms(&sys, &F);
    let stage2 = stages::stage2_terms(&sys, &generic_F(12));
    for (terms, len) in [
        (&stage1, stages::stage1_len(&sys)),
        (&stage2, stages::stage2_len(&sys)),
    ] {
        let hard: Vec<&stages::Term> = terms
            .iter()
            .filter(|t| {
                [
                    StatesOutOfE,
                    DisturbanceOutOfE,
                    StatesOutOfR,
                    DisturbanceOutOfR,
                ]
                .contains(&t.condition)
            })
            .collect();
        let forms: Vec<&stages::RowForm> = hard.iter().map(|t| &t.form).collect();
        let N = rows::null_space(&forms, len).expect("the row split applies");
        let H = Affine::stack(len, hard.iter().map(|t| &t.map));
        let (_, dense) = row_and_null_space(&normalize_rows(&H.M)).unwrap();
        assert_eq!(N.ncols(), dense.ncols());
        let ortho = (N.transpose() * &N - DMatrix::identity(N.ncols(), N.ncols())).amax();
        assert!(ortho < 1e-12, "NᵀN − I = {ortho:e}");
        let scale = H.M.amax();
        let HN = (&H.M * &N).amax() / scale;
        assert!(HN < 1e-12, "H N = {HN:e}");
        // The same subspace: the dense basis is inside the span of N.
        let outside = (&dense - &N * (N.transpose() * &dense)).amax();
        assert!(outside < 1e-10, "{outside:e}");
    }
}

/// Where the row split does not apply it declines, and the stage falls
/// back to the dense SVD: more constraints per row than unknowns, or a
/// diagonal block whose K_b = R + σ S loses rank (here at σ = 0.5, where
/// its two columns (1, 0, 0) and (σ, σ − 0.5, 0) are parallel).
#[test]
fn row_blocks_decline_what_they_cannot_split() {
    let wide = stages::RowForm {
        rows: 2,
        R: DMatrix::from_fn(3, 4, |i, j| (i + 2 * j) as f64 + 1.0),
        coupling: Some((DMatrix::identity(2, 2) * 0.5, DMatrix::identity(3, 4))),
    };
    assert!(rows::null_space(&[&wide], 6).is_none());
    let singular = stages::RowForm {
        rows: 2,
        R: DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, -0.5, 0.0, 0.0]),
        coupling: Some((
            DMatrix::from_row_slice(2, 2, &[0.5, 0.3, 0.0, 0.2]),
            DMatrix::from_row_slice(3, 2, &[0.0, 1.0, 0.0, 1.0, 0.0, 0.0]),
        )),
    };
    assert!(rows::null_space(&[&singular], 6).is_none());
    // The same form at a σ away from 0.5 splits.
    let mut fine = singular.clone();
    fine.coupling.as_mut().unwrap().0[(0, 0)] = 0.7;
    let N = rows::null_space(&[&fine], 6).expect("splits");
    assert_eq!(N.ncols(), 2);
}
