//! One closed-loop run of the 100 s paper scenario at the default substeps,
//! and of the 60 s PUMA 560 scenario (6 joints from URDF, gravity, ABA) as
//! shipped (edges split, one substep) and with its disturbance's edges
//! sampled at the 4 substeps that then take to converge. Throughput is reported in
//! simulated seconds per second (criterion's "elem/s" with one element per
//! simulated second).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use uio_fdi::scenario::{ClosedLoop, Edges, Scenario};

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
    let mut sampled = puma.clone();
    sampled.edges = Edges::Sampled;
    sampled.substeps = 4;
    for (name, sc) in [("shipped", puma), ("sampled_edges", sampled)] {
        g.bench_function(
            format!("puma560_60s_{name}_{}_substeps", sc.substeps),
            |b| {
                b.iter(|| {
                    let mut acc = 0.0;
                    for s in ClosedLoop::new(black_box(&sc), 0) {
                        acc += s.expect("finite run").y[0];
                    }
                    black_box(acc)
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, paper_run);
criterion_main!(benches);
