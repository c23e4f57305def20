//! Monte Carlo throughput on the paper scenario with one UIO and the EKF:
//! simulation, both generators, thresholds and metrics. Throughput is in
//! simulated seconds per second (criterion's elem/s, one element per
//! simulated second, calibration runs included); run with
//! RAYON_NUM_THREADS=1 for the per-CPU figure.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::path::Path;
use uio_fdi::design::system_of;
use uio_fdi::evaluate::{EvaluationSettings, GeneratorSpec, evaluate_scenario};
use uio_fdi::observer::ObserverFile;
use uio_fdi::scenario::Scenario;

fn monte_carlo(c: &mut Criterion) {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).expect("scenario");
    let sys = system_of(&sc.plant).expect("system");
    let file =
        ObserverFile::load(Path::new("designs/paper-published.observer.yaml")).expect("observer");
    let gens = vec![
        GeneratorSpec::Uio {
            name: "published".into(),
            params: file.params(&sys).expect("params"),
        },
        GeneratorSpec::Ekf {
            name: "ekf".into(),
            settings: sc.plant.ekf,
        },
    ];
    let s = EvaluationSettings {
        runs: 20,
        calibration_runs: 4,
        ..Default::default()
    };
    let mut g = c.benchmark_group("evaluate");
    g.sample_size(10);
    g.throughput(Throughput::Elements(
        ((s.runs + s.calibration_runs) as f64 * sc.duration) as u64,
    ));
    g.bench_function("paper_uio_ekf_24_runs", |b| {
        b.iter(|| evaluate_scenario(&sc, &gens, &s, &|| {}).expect("evaluation"))
    });
    g.finish();
}

criterion_group!(benches, monte_carlo);
criterion_main!(benches);
