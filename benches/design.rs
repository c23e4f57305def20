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
use uio_fdi::model::Discretization;
use uio_fdi::qp::design_for_f;
use uio_fdi::settings::{HardConditions, Method};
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
        st.hard = HardConditions::None;
        g.bench_function(format!("{method}_hard_none"), |b| {
            b.iter(|| design::design(&plant, &st, &|_, _| {}).expect("design"))
        });
    }
    g.finish();
}

/// The hybrid design for the 6-DOF PUMA 560 (12 states, 12 sensors) at
/// its default settings: one fault per sensor, one disturbance per joint
/// entering its angle as the paper's B_d does. One design takes minutes
/// (the QP stages grow with n⁴), so ten samples take a while.
fn puma(c: &mut Criterion) {
    let text = std::fs::read_to_string("designs/robots/puma560-akb.urdf").expect("PUMA URDF");
    let arm = uio_fdi::model::SerialArm::try_from_urdf(&text)
        .expect("valid URDF")
        .with_gravity(nalgebra::Vector3::new(0.0, 0.0, -9.81));
    let q_e = nalgebra::DVector::from_vec(vec![0.0, -0.5, 0.8, 0.0, 0.6, 0.0]);
    let cont = arm.linearize(&q_e).expect("linear model");
    let disc = uio_fdi::model::discretize(&cont, 0.01, Discretization::Euler).expect("discrete");
    let mut bd = DMatrix::zeros(12, 6);
    bd.view_mut((0, 0), (6, 6)).fill_with_identity();
    let structure = uio_fdi::model::Structure {
        Bf: DMatrix::zeros(12, 12),
        Df: DMatrix::identity(12, 12),
        Bd: bd,
        Dd: DMatrix::zeros(12, 6),
    };
    let sys = System::new(&disc, &structure);
    let s = uio_fdi::settings::DesignSection::default();
    let mut g = c.benchmark_group("design_puma560");
    g.sample_size(10);
    g.bench_function("hybrid_12_states", |b| {
        b.iter(|| {
            design::design_system(black_box(&sys), 0.01, Discretization::Euler, &s, &|_, _| {})
                .expect("design")
        })
    });
    g.finish();
}

criterion_group!(design_benches, benches, puma);
criterion_main!(design_benches);
