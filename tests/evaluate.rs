//! Evaluation: residual generators on simulated robots, Monte Carlo.

#![allow(non_snake_case)]

mod common;
use common::*;
use nalgebra::Vector4;
use std::path::Path;
use uio_fdi::conditions::System;
use uio_fdi::conditions::Transfers;
use uio_fdi::design;
use uio_fdi::detection::{IsolationSettings, TestKind, TestSettings};
use uio_fdi::evaluate::{
    CalibrationSettings, DetectorPlan, EvaluationSettings, calibrate, check_inputs, evaluate,
};
use uio_fdi::observer::GeneratorConfig;
use uio_fdi::observer::{Ekf, Measurement, ResidualGenerator, Uio};
use uio_fdi::scenario::{ClosedLoop, Scenario, samples};
use uio_fdi::settings::{HardConditions, Method};

fn meas<'a>(y: &'a [f64], u: &'a [f64]) -> Measurement<'a> {
    Measurement { y, u, truth: None }
}

fn scenario_file(dir: &Path, body: &str) -> Scenario {
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("designs/manipulator-2dof.yaml");
    let p = dir.join("s.yaml");
    std::fs::write(&p, format!("spec: {}\n{body}", spec.display())).unwrap();
    Scenario::load(&p).unwrap()
}

fn exact_design() -> uio_fdi::conditions::UioParams {
    let spec = paper_spec();
    let s = uio_fdi::settings::DesignSection {
        method: Method::Qp,
        hard: HardConditions::Feasible,
        ..spec.design
    };
    design::design(&spec.plant, &s, &|_, _| {}).unwrap().params
}

/// Largest |r_c| over a run, per channel.
fn max_residuals(sc: &Scenario, p: &uio_fdi::conditions::UioParams) -> Vec<f64> {
    let sys = System::of(&sc.plant).unwrap();
    let mut g = Uio::new(p.clone(), &sys.C);
    let mut r = vec![0.0; 4];
    let mut peak = vec![0.0f64; 4];
    for s in samples(sc, 0) {
        let s = s.unwrap();
        g.step(&meas(&s.y, &s.u), &mut r);
        for (m, v) in peak.iter_mut().zip(&r) {
            *m = m.max(v.abs());
        }
    }
    peak
}

#[test]
fn exact_design_on_the_linear_plant() {
    let dir = tempfile::tempdir().unwrap();
    let p = exact_design();
    let base = "duration: 20.0\nseed: 1\nnoise_variance: [0, 0, 0, 0]\ntruth: linear\n";
    // Fault-free but disturbed (B_d entry) and driven by the PID: r ≡ 0.
    let dist = "disturbances:\n  - {channel: 1, magnitude: 0.3, start: 2, end: 8}\n  - {channel: 2, magnitude: -0.2, start: 5, end: 15}\n";
    let sc = scenario_file(dir.path(), &format!("{base}{dist}"));
    let peak = max_residuals(&sc, &p);
    assert!(
        peak.iter().all(|v| *v < 1e-9),
        "fault-free residual {peak:?}"
    );

    // Each fault alone moves exactly the residuals its transfer column reaches.
    let sys = System::of(&paper_plant()).unwrap();
    let tr = Transfers::at(&sys, &p, 1.7).unwrap();
    let analysis = uio_fdi::analysis::analyze(&sys).unwrap();
    for sensor in 1..=4 {
        let sc = scenario_file(
            dir.path(),
            &format!(
                "{base}{dist}faults:\n  - {{sensor: {sensor}, magnitude: 0.2, start: 10, shape: ramp, rise_time: 1}}\n"
            ),
        );
        let peak = max_residuals(&sc, &p);
        let moved: Vec<bool> = peak.iter().map(|v| *v > 1e-6).collect();
        let reachable: Vec<bool> = (0..4)
            .map(|c| tr.faults[(c, sensor - 1)].abs() > 1e-9)
            .collect();
        assert_eq!(moved, reachable, "f{sensor}: peaks {peak:?}");
        // And that is what the analysis says: f1, f2 invisible, f3, f4 seen.
        assert_eq!(
            moved.iter().any(|m| *m),
            analysis.visible_under_17_21[sensor - 1],
            "f{sensor}"
        );
        assert!(
            peak.iter().all(|v| *v < 1e-9 || *v > 1e-4),
            "f{sensor}: no half-visible channel {peak:?}"
        );
    }
}

#[test]
fn ekf_estimation_error_converges_on_noise_free_data() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario_file(
        dir.path(),
        "duration: 10.0\nseed: 1\nnoise_variance: [0, 0, 0, 0]\n",
    );
    let plant = &sc.plant;
    // R = 0.01 (the paper's noise level) so that the filter converges over
    // many samples instead of jumping to the first measurement.
    let mut ekf = Ekf::new(
        plant.arm().unwrap().clone(),
        plant.observer_coulomb(),
        plant.dt,
        &[1e-2; 4],
        plant.ekf.clone(),
    );
    let x0 = Vector4::new(0.3, -0.2, 1.0, -1.0);
    ekf.start_at(x0.as_slice());
    let mut r = [0.0; 4];
    let mut errors = Vec::new();
    let mut x_true_next = None;
    for s in ClosedLoop::new(&sc, 0) {
        let s = s.unwrap();
        if let Some(pred) = x_true_next.take() {
            let e: Vector4<f64> = Vector4::from_column_slice(&s.x) - pred;
            errors.push((s.t, e.norm()));
        }
        ekf.step(&meas(&s.y, &s.u), &mut r);
        x_true_next = Some(Vector4::from_column_slice(ekf.estimate().as_slice()));
    }
    let initial = x0.norm();
    let early = errors
        .iter()
        .filter(|(t, _)| *t < 0.2)
        .map(|(_, e)| *e)
        .fold(0.0, f64::max);
    let late = errors
        .iter()
        .filter(|(t, _)| *t > 5.0)
        .map(|(_, e)| *e)
        .fold(0.0, f64::max);
    assert!(
        early > 0.1 * initial,
        "the error is still visible early: {early}"
    );
    // The one-step prediction error settles to the model mismatch of the
    // smoothed Coulomb term: a small fraction of the initial error.
    assert!(
        late < 0.01 * initial,
        "late prediction error {late} vs initial {initial}"
    );
}

fn ekf(sc: &Scenario) -> GeneratorConfig {
    GeneratorConfig::ekf(&sc.plant, &sc.noise_variances()).unwrap()
}

fn uio(name: &str, params: uio_fdi::conditions::UioParams) -> GeneratorConfig {
    GeneratorConfig::Uio {
        name: name.into(),
        params,
        C: nalgebra::DMatrix::identity(4, 4),
        compensation: None,
    }
}

fn plans(gens: &[GeneratorConfig], kinds: &[TestKind]) -> Vec<DetectorPlan> {
    let tests: Vec<TestSettings> = kinds.iter().map(|&k| TestSettings::of(k)).collect();
    uio_fdi::evaluate::plans_for(gens, &tests, IsolationSettings::default())
}

fn small() -> EvaluationSettings {
    EvaluationSettings {
        runs: 6,
        calibration: CalibrationSettings {
            stats_runs: 3,
            hours: Some(0.05),
            min_runs: 3,
            held_out_hours: Some(0.05),
            signature_runs: 2,
            roc_rates: vec![10.0, 100.0],
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn calibration_and_monte_carlo_are_deterministic_across_threads() {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).unwrap();
    let mut short = sc.clone();
    short.duration = 30.0;
    let gens = vec![uio("qp", exact_design()), ekf(&short)];
    let pl = plans(&gens, &[TestKind::Adaptive, TestKind::Glr]);
    let s = small();
    let once = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let cal = calibrate(&short, &gens, &pl, &s, &|_, _| {}).unwrap();
            let res = evaluate(&short, &cal, &s, &|| {}).unwrap();
            (cal, res)
        })
    };
    let (a, b) = (once(1), once(2));
    assert_eq!(a.0, b.0, "calibrations differ");
    assert_eq!(a.1, b.1, "results differ");
    assert_eq!(a.1[0].summary.runs, 6);
    // Not trivially empty: the EKF's GLR reacts to f1 at 15 s.
    let ekf_glr = a.1.iter().find(|r| r.detector == "ekf/glr").unwrap();
    assert!(ekf_glr.summary.faults[0].detection_rate > 0.0);
    assert!(ekf_glr.held_out.is_some());
    assert_eq!(ekf_glr.roc.len(), 2);
}

#[test]
fn evaluation_settings_are_checked() {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).unwrap();
    let gens = vec![ekf(&sc)];
    let pl = plans(&gens, &[TestKind::Adaptive]);
    let e = check_inputs(
        &sc,
        &gens,
        &pl,
        &EvaluationSettings {
            runs: 0,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("runs must be between 1 and"), "{e}");
    let mut short = sc.clone();
    short.duration = 0.5;
    let e = check_inputs(
        &short,
        &gens,
        &pl,
        &EvaluationSettings {
            settle: 0.1,
            horizon: 0.5,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("longer than the run"), "{e}");
    let mut p = exact_design();
    p.L1 = nalgebra::DMatrix::zeros(3, 4);
    let e = check_inputs(&sc, &[uio("bad", p)], &[], &EvaluationSettings::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("L2 has shape 4x4 but the plant needs 3x4"),
        "{e}"
    );
}

#[test]
fn ekf_restart_after_a_numerical_failure_is_counted() {
    let plant = paper_plant();
    let mut ekf = Ekf::new(
        plant.arm().unwrap().clone(),
        plant.observer_coulomb(),
        plant.dt,
        &[1e-2; 4],
        plant.ekf.clone(),
    );
    let mut r = [0.0; 4];
    let u = nalgebra::Vector2::zeros();
    ekf.step(&meas(&[0.0; 4], u.as_slice()), &mut r);
    assert_eq!(ekf.restarts(), 0);
    // A NaN measurement poisons the state; the filter restarts and says so.
    ekf.step(&meas(&[f64::NAN, 0.0, 0.0, 0.0], u.as_slice()), &mut r);
    assert_eq!(ekf.restarts(), 1);
    ekf.step(&meas(&[0.1, 0.0, 0.0, 0.0], u.as_slice()), &mut r);
    assert!(ekf.estimate().iter().all(|v| v.is_finite()));
    assert!(r.iter().all(|v| v.is_finite()));
}

#[test]
fn the_fixed_size_ekf_of_the_paper_s_arm_gives_the_general_filter_s_bits() {
    // The Monte Carlo runs use the fixed-size filter on the closed-form
    // arm; every residual of a faulty, disturbed paper run, each residual
    // kind, and the state it saves, are the general filter's to the bit.
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).unwrap();
    let plant = &sc.plant;
    let Some(uio_fdi::model::Arm::TwoLink(arm)) = plant.arm() else {
        unreachable!()
    };
    for residual in [
        uio_fdi::model::EkfResidual::Innovation,
        uio_fdi::model::EkfResidual::Posterior,
        uio_fdi::model::EkfResidual::StateError,
    ] {
        let mut settings = plant.ekf.clone();
        settings.residual = residual;
        settings.substeps = 4;
        let noise = sc.noise_variances();
        let mut general = Ekf::new(
            plant.arm().unwrap().clone(),
            plant.observer_coulomb(),
            plant.dt,
            &noise,
            settings.clone(),
        );
        let mut fixed = uio_fdi::observer::TwoLinkEkf::new(
            *arm,
            plant.observer_coulomb(),
            plant.dt,
            &noise,
            settings,
        );
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        let (mut sa, mut sb) = (vec![0.0; general.state_len()], vec![0.0; fixed.state_len()]);
        for s in samples(&sc, 3) {
            let s = s.unwrap();
            let m = Measurement {
                y: &s.y,
                u: &s.u,
                truth: Some(&s.x),
            };
            general.step(&m, &mut a);
            fixed.step(&m, &mut b);
            assert_eq!(a, b, "{residual} at t = {}", s.t);
        }
        general.save_state(&mut sa);
        fixed.save_state(&mut sb);
        assert_eq!(sa, sb, "{residual}");
    }
}
