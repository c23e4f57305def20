//! One closed-loop run of the 100 s paper scenario at the default substeps,
//! and of the 60 s PUMA 560 scenario (6 joints from URDF, gravity, ABA) at
//! its shipped substeps and at one substep. Throughput is reported in
//! simulated seconds per second (criterion's "elem/s" with one element per
//! simulated second).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use uio_fdi::scenario::{ClosedLoop, Scenario};

fn paper_run(c: &mut Criterion) {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).expect("paper scenario");
    let mut g = c.benchmark_group("simulate");
    g.throughput(Throughput::Elements(sc.duration as u64));
    g.bench_function("paper_100s", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for s in ClosedLoop::new(black_box(&sc), 0) {
                acc += s.expect("finite run").y[0];
            }
            black_box(acc)
        })
    });
    let puma =
        Scenario::load(Path::new("designs/scenarios/plants/puma560.yaml")).expect("PUMA scenario");
    g.throughput(Throughput::Elements(puma.duration as u64));
    for substeps in [puma.substeps, 1] {
        let mut sc = puma.clone();
        sc.substeps = substeps;
        g.bench_function(format!("puma560_60s_{substeps}_substeps"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for s in ClosedLoop::new(black_box(&sc), 0) {
                    acc += s.expect("finite run").y[0];
                }
                black_box(acc)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, paper_run);
criterion_main!(benches);
