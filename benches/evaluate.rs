//! Monte Carlo throughput on the paper scenario with the published UIO and
//! the EKF, each under the GLR test at a budget of 1 false alarm per hour:
//! simulation, both generators, tests, diagnoses and metrics (the
//! calibration is made once, outside the timed loop). Throughput is in
//! simulated seconds per second (criterion's elem/s, one element per
//! simulated second); run with RAYON_NUM_THREADS=1 for the per-CPU figure.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::path::Path;
use uio_fdi::conditions::System;
use uio_fdi::design::ObserverFile;
use uio_fdi::detection::{IsolationSettings, TestKind, TestSettings};
use uio_fdi::evaluate::{CalibrationSettings, EvaluationSettings, calibrate, evaluate, plans_for};
use uio_fdi::observer::GeneratorConfig;
use uio_fdi::scenario::Scenario;

fn monte_carlo(c: &mut Criterion) {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).expect("scenario");
    let sys = System::of(&sc.plant).expect("system");
    let file =
        ObserverFile::load(Path::new("designs/paper-published.observer.yaml")).expect("observer");
    let gens = vec![
        GeneratorConfig::Uio {
            name: "published".into(),
            params: file.params(&sys).expect("params"),
            C: sys.C.clone(),
            compensation: None,
        },
        GeneratorConfig::ekf(&sc.plant, &sc.noise_variances()).unwrap(),
    ];
    let plans = plans_for(
        &gens,
        &[TestSettings::of(TestKind::Glr)],
        IsolationSettings::default(),
    );
    let s = EvaluationSettings {
        runs: 20,
        calibration: CalibrationSettings {
            hours: Some(0.5),
            held_out_hours: Some(0.1),
            ..Default::default()
        },
        ..Default::default()
    };
    let cal = calibrate(&sc, &gens, &plans, &s, &|_, _| {}).expect("calibration");
    let mut g = c.benchmark_group("evaluate");
    g.sample_size(10);
    g.throughput(Throughput::Elements((s.runs as f64 * sc.duration) as u64));
    g.bench_function("paper_uio_ekf_glr_20_runs", |b| {
        b.iter(|| evaluate(&sc, &cal, &s, &|| {}).expect("evaluation"))
    });
    g.finish();
}

criterion_group!(benches, monte_carlo);
criterion_main!(benches);
