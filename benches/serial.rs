//! The recursive algorithms on the 6-DOF PUMA 560 (designs/robots): one
//! call each of forward dynamics (ABA), inverse dynamics (RNEA), the mass
//! matrix (CRBA) and the complex-step Jacobians of ẋ = f(x, τ). Whether the
//! 6-DOF closed loop can reach 1,000 simulated seconds per CPU second
//! follows from the first: at Δt = 10 ms with s RK4 substeps a simulated
//! second costs 400 s forward-dynamics calls.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DVector, Vector3};
use std::hint::black_box;
use uio_fdi::model::{Coulomb, SerialArm};

fn puma(c: &mut Criterion) {
    let text = std::fs::read_to_string("designs/robots/puma560-akb.urdf").expect("PUMA URDF");
    let arm = SerialArm::try_from_urdf(&text)
        .expect("valid URDF")
        .with_gravity(Vector3::new(0.0, 0.0, -9.81));
    let q = DVector::from_vec(vec![0.1, -0.7, 0.4, 1.0, -0.5, 0.3]);
    let qd = DVector::from_vec(vec![0.8, -0.6, 1.1, 2.0, -1.5, 3.0]);
    let tau = DVector::from_vec(vec![1.0, 20.0, 5.0, 0.1, 0.2, 0.05]);
    let mut g = c.benchmark_group("puma560");
    g.bench_function("aba", |b| {
        b.iter(|| arm.forward_dynamics(black_box(&q), black_box(&qd), black_box(&tau)))
    });
    let mut ws = uio_fdi::model::AbaWorkspace::new(6);
    let mut qdd = vec![0.0; 6];
    g.bench_function("aba_in_workspace", |b| {
        b.iter(|| {
            arm.forward_dynamics_in(
                &mut ws,
                black_box(q.as_slice()),
                black_box(qd.as_slice()),
                black_box(tau.as_slice()),
                &mut qdd,
            );
            black_box(qdd[0])
        })
    });
    g.bench_function("rnea", |b| {
        b.iter(|| arm.inverse_dynamics(black_box(&q), black_box(&qd), black_box(&tau)))
    });
    g.bench_function("crba", |b| b.iter(|| arm.mass_matrix(black_box(&q))));
    let mut mass = nalgebra::DMatrix::zeros(6, 6);
    g.bench_function("crba_into", |b| {
        b.iter(|| {
            arm.mass_matrix_into(black_box(q.as_slice()), &mut mass);
            black_box(mass[(0, 0)])
        })
    });
    // Pinocchio's input for the PUMA's `continuous` joints: (sin, cos)
    // given, no trigonometry (scripts/pinocchio_bench.cpp times both).
    let sin_cos: Vec<(f64, f64)> = q.iter().map(|a| a.sin_cos()).collect();
    g.bench_function("crba_sin_cos_into", |b| {
        b.iter(|| {
            arm.mass_matrix_sin_cos_into(black_box(q.as_slice()), black_box(&sin_cos), &mut mass);
            black_box(mass[(0, 0)])
        })
    });
    g.bench_function("state_jacobians", |b| {
        b.iter(|| {
            arm.state_jacobians(
                black_box(&q),
                black_box(&qd),
                &tau,
                Coulomb::Smooth { eps: 0.01 },
            )
        })
    });
    g.finish();
}

criterion_group!(benches, puma);
criterion_main!(benches);
