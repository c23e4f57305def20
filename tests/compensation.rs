//! Nonlinear compensation: the model error of the linearisation, removed
//! from an observer's residual on the nonlinear arm.

use std::path::Path;
use uio_fdi::conditions::System;
use uio_fdi::design::ObserverFile;
use uio_fdi::observer::{Compensation, GeneratorConfig, Measurement};
use uio_fdi::scenario::{Scenario, samples};

/// RMS and maximum over residuals and samples after 2 s of the residual of
/// `observer` (with `compensation`) on run 0 of `scenario` with its noise
/// scaled to variance `noise`, faults and disturbances removed.
fn residual_size(
    observer: &str,
    scenario: &str,
    compensation: Compensation,
    noise: f64,
) -> (f64, f64) {
    let mut sc = Scenario::load(Path::new(scenario)).unwrap();
    sc.faults.clear();
    sc.disturbances.clear();
    sc.noise_std = vec![noise.sqrt(); 4];
    let sys = System::of(&sc.plant).unwrap();
    let mut file = ObserverFile::load(Path::new(observer)).unwrap();
    file.compensation = compensation;
    let spec: GeneratorConfig = file
        .generator(Path::new(observer), "o".into(), &sc.plant, &sys, false)
        .unwrap();
    let mut g = spec.build();
    let mut r = vec![0.0; spec.n_residuals()];
    let (mut sum, mut n, mut max) = (0.0, 0usize, 0.0f64);
    for s in samples(&sc, 0) {
        let s = s.unwrap();
        let m = Measurement {
            y: s.y.as_slice(),
            u: s.u.as_slice(),
            truth: None,
        };
        g.step(&m, &mut r);
        if s.t >= 2.0 {
            for v in &r {
                sum += v * v;
                n += 1;
                max = max.max(v.abs());
            }
        }
    }
    ((sum / n as f64).sqrt(), max)
}

#[test]
fn compensation_removes_the_model_error_of_the_noise_free_residual() {
    // The exact design of the torque structure has residuals on the
    // kinematics only, which carry no model error to remove; the paper
    // structure's exact design keeps the dynamic rows, where the Coulomb,
    // Coriolis and inertia terms the linear model lacks show up.
    let obs = "designs/observers/hybrid.observer.yaml";
    let sc = "designs/scenarios/paper.yaml";
    let (plain, plain_max) = residual_size(obs, sc, Compensation::None, 0.0);
    let (comp, comp_max) = residual_size(obs, sc, Compensation::Nonlinear, 0.0);
    println!("noise-free RMS {plain:.3e} -> {comp:.3e}, max {plain_max:.3e} -> {comp_max:.3e}");
    assert!(
        plain > 1e-3,
        "the linear model's error should be visible: {plain}"
    );
    assert!(comp < plain / 10.0, "compensated {comp} against {plain}");
    for noise in [1e-6, 1e-2] {
        let (p, _) = residual_size(obs, sc, Compensation::None, noise);
        let (c, _) = residual_size(obs, sc, Compensation::Nonlinear, noise);
        println!("noise variance {noise:e}: RMS {p:.3e} -> {c:.3e}");
        // With noise, φ(y, u) passes noise of its own; the model error must
        // still shrink where it dominates (encoder noise).
        if noise < 1e-4 {
            assert!(c < p / 3.0, "at encoder noise {c} against {p}");
        }
    }
}

#[test]
fn compensation_refuses_a_plant_whose_state_is_not_measured() {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).unwrap();
    let mut sys = System::of(&sc.plant).unwrap();
    sys.C[(0, 0)] = 0.5;
    let mut file = ObserverFile::load(Path::new("designs/observers/hybrid.observer.yaml")).unwrap();
    file.compensation = Compensation::Nonlinear;
    let e = file
        .generator(Path::new("o.yaml"), "o".into(), &sc.plant, &sys, true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("compensation") && e.contains("C = I"), "{e}");
}

#[test]
fn a_compensated_generator_survives_its_detector_file_form() {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).unwrap();
    let sys = System::of(&sc.plant).unwrap();
    let path = Path::new("designs/observers/hybrid-compensated.observer.yaml");
    let file = ObserverFile::load(path).unwrap();
    assert_eq!(file.compensation, Compensation::Nonlinear);
    let g = file
        .generator(path, "c".into(), &sc.plant, &sys, false)
        .unwrap();
    let text = serde_yaml::to_string(&g.record().unwrap()).unwrap();
    assert!(text.contains("compensation:"), "{text}");
    let back: uio_fdi::observer::GeneratorRecord = serde_yaml::from_str(&text).unwrap();
    assert_eq!(back.config("generators[0]").unwrap(), g);
    // A broken record names the field.
    let bad = text.replace("coulomb_smoothing: 0.01", "coulomb_smoothing: -1");
    let back: uio_fdi::observer::GeneratorRecord = serde_yaml::from_str(&bad).unwrap();
    let e = back.config("generators[0]").unwrap_err();
    assert!(
        e.field.contains("generators[0].compensation"),
        "{}",
        e.field
    );
}
