//! Design benchmarks: one fitness evaluation, one QP stage (both stages for
//! one F), a whole `hybrid` and a whole `ga` design with the default settings
//! and `hard: none`.

#![allow(non_snake_case)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use std::hint::black_box;
use std::path::Path;
use uio_fdi::conditions::DECOUPLING;
use uio_fdi::conditions::{Condition, System, fitness};
use uio_fdi::design;
use uio_fdi::qp::design_for_f;
use uio_fdi::settings::{HardSpec, Method};
use uio_fdi::spec::DesignSpec;

fn benches(c: &mut Criterion) {
    let spec = DesignSpec::load(Path::new("designs/manipulator-2dof.yaml")).expect("spec");
    let plant = spec.plant;
    let sys = System::of(&plant).expect("system");
    let s = spec.design;
    let F = DMatrix::identity(4, 4) * 0.5;
    let qp = design_for_f(&sys, &F, &[Condition::InputDecoupled], &s.weights, &s.qp).expect("qp");
    c.bench_function("fitness_eval", |b| {
        b.iter(|| {
            fitness(
                black_box(&sys),
                black_box(&qp.params),
                &s.weights,
                s.rho_star,
            )
            .expect("fitness")
        })
    });
    for (name, hard) in [
        ("qp_stage_hard_none", vec![Condition::InputDecoupled]),
        ("qp_stage_hard_17_21", DECOUPLING.to_vec()),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| {
                design_for_f(black_box(&sys), black_box(&F), &hard, &s.weights, &s.qp).expect("qp")
            })
        });
    }
    let mut g = c.benchmark_group("design");
    g.sample_size(10);
    for method in [Method::Hybrid, Method::Ga] {
        let mut st = s.clone();
        st.method = method;
        st.hard = HardSpec::None;
        g.bench_function(format!("{method}_hard_none"), |b| {
            b.iter(|| design::design(&plant, &st, &|_, _| {}).expect("design"))
        });
    }
    g.finish();
}

criterion_group!(design_benches, benches);
criterion_main!(design_benches);
