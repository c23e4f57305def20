//! The QP stages: status first, then tolerance (as clarabel's own tests do).

#![allow(non_snake_case)]

mod common;
use common::*;
use nalgebra::DMatrix;
use uio_fdi::analysis::generic_F;
use uio_fdi::conditions::DECOUPLING;
use uio_fdi::conditions::{Condition, ConditionReport, Transfers, Weights};
use uio_fdi::linalg::Affine;
use uio_fdi::qp::{QpSettings, QpStatus, constrained_least_squares, design_for_f};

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
