//! Detectability and isolability on structures whose answer is derived by hand.

mod common;
use common::*;
use nalgebra::DMatrix;
use std::path::Path;
use uio_fdi::analysis::{analyze, select_feasible};
use uio_fdi::conditions::DECOUPLING;
use uio_fdi::conditions::System;
use uio_fdi::model::linear_models;
use uio_fdi::spec::DesignSpec;

#[test]
fn paper_structure_hides_position_sensor_faults() {
    // Without gravity the q-columns of A are those of the identity, so a bias
    // on a q sensor is exactly an extra rate B_d d on q for one sample: under
    // exact decoupling of B_d, f1 and f2 cannot be seen. Velocity sensor
    // faults enter through the A22 block, which B_d does not span, and with
    // rank [B_d, (A − zI)[e3 e4]] = 4 they are isolable from each other.
    let a = analyze(&paper_system()).unwrap();
    assert_eq!(a.base_rank, 6);
    assert_eq!(a.detectable, vec![false, false, true, true]);
    assert!(a.isolable[2][3] && a.isolable[3][2]);
    assert!(!a.isolable[0][1] && !a.isolable[0][2] && !a.isolable[1][3]);
    assert_eq!(a.rank_with_all_faults, 8);
    // (17)-(21) hold together with a non-zero response, to f3 and f4 only.
    assert!(a.conditions_17_21_with_fault_response);
    assert_eq!(a.visible_under_17_21, vec![false, false, true, true]);
    let sel = select_feasible(&paper_system()).unwrap();
    assert_eq!(sel.hard, DECOUPLING.to_vec());
    assert!(sel.dropped.is_empty());
}

#[test]
fn input_disturbances_leave_every_fault_detectable() {
    // B_d = B spans only the velocity rows; each (A − zI) e_i has a component
    // outside it (e1, e2 directly; e3, e4 through the dt entries), so every
    // fault is detectable, but [B_d, (A − zI) E] has only 4 rows: 2 more
    // faults at most can be told apart at once. Pairs (1,2) and (3,4) are.
    let a = analyze(&input_disturbance_system()).unwrap();
    assert_eq!(a.detectable, vec![true; 4]);
    assert_eq!(a.rank_with_all_faults, a.base_rank + 2);
    assert!(a.isolable[0][1] && a.isolable[2][3]);
    assert_eq!(a.visible_under_17_21, vec![true; 4]);
}

#[test]
fn output_disturbance_masks_its_own_sensor() {
    // A disturbance on the output of sensor 1 (D_d = e1, B_d = 0) is
    // indistinguishable from f1; base rank 4 + 1, each other fault adds 1.
    let mut s = paper_system();
    s.Bd = DMatrix::zeros(4, 1);
    s.Dd = DMatrix::from_row_slice(4, 1, &[1.0, 0.0, 0.0, 0.0]);
    let a = analyze(&s).unwrap();
    assert_eq!(a.detectable, vec![false, true, true, true]);
    assert_eq!(a.visible_under_17_21, vec![false, true, true, true]);
    // The other three against each other: rank rises by 2 for each pair.
    assert!(a.isolable[1][2] && a.isolable[1][3] && a.isolable[2][3]);
}

#[test]
fn the_shipped_torque_structure_matches_the_hand_derivation() {
    // designs/manipulator-2dof-torque.yaml: B_d = [0; I], the span of B.
    // Decoupled from it, a residual is built on q(k+1) = q(k) + Δt dq(k)
    // alone: every sensor enters it (q directly, dq through Δt), but a
    // q-sensor and the dq sensor of the same joint enter it only through
    // that joint's row, so (f1, f3) and (f2, f4) cannot be told apart by the
    // structure; every other pair can.
    let p = DesignSpec::load(Path::new("designs/manipulator-2dof-torque.yaml"))
        .unwrap()
        .plant;
    let (_, disc) = linear_models(&p).unwrap();
    let sys = System::new(&disc, &p.structure);
    let a = analyze(&sys).unwrap();
    assert_eq!(a.detectable, vec![true; 4]);
    for (i, j, isolable) in [
        (0, 1, true),
        (0, 2, false),
        (0, 3, true),
        (1, 2, true),
        (1, 3, false),
        (2, 3, true),
    ] {
        assert_eq!(a.isolable[i][j], isolable, "pair (f{}, f{})", i + 1, j + 1);
        assert_eq!(a.isolable[j][i], isolable);
    }
    assert_eq!(a.visible_under_17_21, vec![true; 4]);
    // The same answer as B_d = B itself: only the span matters.
    let b = analyze(&input_disturbance_system()).unwrap();
    assert_eq!(a.detectable, b.detectable);
    assert_eq!(a.isolable, b.isolable);
}

#[test]
fn the_detectability_prediction_follows_lordens_bound() {
    use uio_fdi::design::predict::{PredictionSettings, predict};
    let p = DesignSpec::load(Path::new("designs/manipulator-2dof.yaml")).unwrap();
    let sys = System::of(&p.plant).unwrap();
    let predict = |s| predict(&sys, p.plant.dt, p.plant.discretization, &p.design, s);
    let s = PredictionSettings {
        false_alarm_rate: 1.0,
        within_s: 0.2,
    };
    let (a, _) = predict(s).unwrap();
    // f1, f2 cannot be seen under decoupling: no step is small enough.
    assert_eq!(&a.ratio[..2], &[0.0, 0.0]);
    assert!(a.smallest_step[0].is_infinite() && a.smallest_step[1].is_infinite());
    // δ = √(2 ln γ / N), γ = 3600 / (R Δt) samples, N = 20 samples.
    let want = (2.0 * (3600.0_f64 / 0.01).ln() / 20.0).sqrt();
    assert!((a.required_snr - want).abs() < 1e-12);
    for j in 2..4 {
        assert!(a.ratio[j] > 0.0);
        assert!((a.smallest_step[j] * a.ratio[j] - want).abs() < 1e-12);
    }
    // A laxer budget or a longer delay never asks for a larger step of the
    // same generator's SNR.
    let (b, _) = predict(PredictionSettings {
        false_alarm_rate: 60.0,
        ..s
    })
    .unwrap();
    assert!(b.required_snr < a.required_snr);
}
