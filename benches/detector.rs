//! Per-sample cost of a streaming detector (`Detector::step`: generators,
//! test, thresholds, hypothesis bookkeeping) on a recorded paper run: the
//! published UIO, the same with nonlinear compensation, and the EKF, each
//! with the GLR test, calibrated once.
//! Goals: a UIO with GLR under 1 µs per sample, the EKF with GLR under 10 µs.
//! The `shipped` group runs the shipped detectors of families
//! (`designs/detectors/*-robust.detector.yaml`) on run 0 of their own
//! scenarios, faults, disturbances and accommodation included: goals 10 µs
//! per sample for `paper-robust`, 50 µs for `puma560-robust`.
//! The `test` group times the sequential tests alone.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use uio_fdi::conditions::System;
use uio_fdi::design::ObserverFile;
use uio_fdi::detection::{Detector, DetectorFile, IsolationSettings, TestKind, TestSettings};
use uio_fdi::evaluate::{self, CalibrationSettings, EvaluationSettings, calibrate};
use uio_fdi::observer::{Compensation, GeneratorConfig, Measurement};
use uio_fdi::scenario::{Scenario, Trace, simulate};

fn per_sample(c: &mut Criterion) {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).expect("scenario");
    let sys = System::of(&sc.plant).expect("system");
    let path = Path::new("designs/paper-published.observer.yaml");
    let mut file = ObserverFile::load(path).expect("observer");
    let plain = GeneratorConfig::Uio {
        name: "published".into(),
        params: file.params(&sys).expect("params"),
        C: sys.C.clone(),
        compensation: None,
    };
    file.compensation = Compensation::Nonlinear;
    let compensated = file
        .generator(path, "published-compensated".into(), &sc.plant, &sys, false)
        .expect("compensated observer");
    let gens = vec![
        plain,
        compensated,
        GeneratorConfig::ekf(&sc.plant, &sc.noise_variances()).unwrap(),
    ];
    let plans = evaluate::plans_for(
        &gens,
        &[TestSettings::of(TestKind::Glr)],
        IsolationSettings::default(),
    );
    let s = EvaluationSettings {
        calibration: CalibrationSettings {
            hours: Some(0.2),
            held_out_hours: Some(0.05),
            ..Default::default()
        },
        ..Default::default()
    };
    let cal = calibrate(&sc, &gens, &plans, &s, &|_, _| {}).expect("calibration");
    let trace = simulate(&sc, 0).expect("simulation");
    let n = trace.samples.len();
    let mut g = c.benchmark_group("detector");
    g.throughput(Throughput::Elements(n as u64));
    for d in &cal {
        let file = d.file(0).expect("detector file");
        let mut det = file.detector().expect("detector");
        g.bench_function(format!("{}_paper_run", d.name.replace('/', "_")), |b| {
            b.iter(|| black_box(alarms_over(&mut det, &trace)))
        });
    }
    g.finish();
}

/// Run `det` from its start over `trace`: the alarm starts it raised.
fn alarms_over(det: &mut Detector, trace: &Trace) -> usize {
    det.reset();
    let mut alarms = 0usize;
    for s in &trace.samples {
        let a = det.step(&Measurement {
            y: s.y.as_slice(),
            u: s.u.as_slice(),
            truth: None,
        });
        alarms += a.started.iter().filter(|x| **x).count();
    }
    alarms
}

/// The shipped detectors of families on run 0 of their scenarios.
fn shipped(c: &mut Criterion) {
    let mut g = c.benchmark_group("shipped");
    for name in ["paper-robust", "torque-robust", "puma560-robust"] {
        let file = DetectorFile::load(Path::new(&format!(
            "designs/detectors/{name}.detector.yaml"
        )))
        .expect("detector file");
        let sc = Scenario::load(Path::new(&format!("designs/scenarios/robust/{name}.yaml")))
            .expect("scenario");
        let trace = simulate(&sc, 0).expect("simulation");
        let mut det = file.detector().expect("detector");
        g.throughput(Throughput::Elements(trace.samples.len() as u64));
        g.bench_function(format!("{name}_run0"), |b| {
            b.iter(|| black_box(alarms_over(&mut det, &trace)))
        });
    }
    g.finish();
}

/// The sequential tests alone on four channels of white noise: what a test
/// adds per sample to any generator.
fn tests_alone(c: &mut Criterion) {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    use uio_fdi::detection::{Standardizer, TestCalibration, build_test};
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(1);
    let n = 10_000;
    let r: Vec<f64> = (0..4 * n)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    let mut g = c.benchmark_group("test");
    g.throughput(Throughput::Elements(n as u64));
    for kind in [TestKind::Cusum, TestKind::Glr] {
        let settings = TestSettings::of(kind);
        let mut test = build_test(
            &settings,
            &TestCalibration::Standardized(Standardizer::unit(4)),
        );
        let mut stat = [0.0; 4];
        g.bench_function(format!("{kind}_4_channels"), |b| {
            b.iter(|| {
                test.reset();
                let mut peak = 0.0f64;
                for (k, x) in r.chunks_exact(4).enumerate() {
                    test.step(k, x, &mut stat);
                    peak = peak.max(stat[0]);
                }
                black_box(peak)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, per_sample, shipped, tests_alone);
criterion_main!(benches);
