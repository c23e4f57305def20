//! The closed-loop simulator: integration accuracy, physics, determinism.

use std::path::Path;
use uio_fdi::model::rk4_step;
use uio_fdi::model::{Arm, Coulomb, Dynamics, Input, State, TwoLinkArm};
use uio_fdi::scenario::SimError;
use uio_fdi::scenario::{DEFAULT_SUBSTEPS, Edges, Scenario, Trace, simulate};

fn load(name: &str) -> Scenario {
    Scenario::load(Path::new(&format!("designs/scenarios/{name}.yaml"))).unwrap()
}

/// Largest deviation (angles, velocities) of `a` from `b` at the samples.
fn max_error(a: &Trace, b: &Trace) -> (f64, f64) {
    a.samples
        .iter()
        .zip(&b.samples)
        .fold((0.0, 0.0), |(eq, edq), (s, r)| {
            let d: Vec<f64> = s.x.iter().zip(r.x.iter()).map(|(a, b)| a - b).collect();
            (
                eq.max(d[0].abs().max(d[1].abs())),
                edq.max(d[2].abs().max(d[3].abs())),
            )
        })
}

/// Tolerances the default substeps must meet against a 1000-substep run:
/// angles to 5e-5 rad (a twentieth of a 1e-3 rad encoder noise) and rates
/// to 5e-3 rad/s. The Coulomb sign makes RK4 first-order where a joint
/// sticks (the sign model chatters with amplitude ~ h f_s / M there), which
/// is what limits the rate error.
const Q_TOL: f64 = 5e-5;
const DQ_TOL: f64 = 5e-3;

#[test]
fn substeps_default_is_converged() {
    for name in ["nominal", "paper"] {
        let mut sc = load(name);
        sc.duration = 20.0;
        sc.substeps = 1000;
        let reference = simulate(&sc, 0).unwrap();
        let mut errors = Vec::new();
        let mut chosen = None;
        for n in [1, 2, 4, 5, 10, 20, 50] {
            sc.substeps = n;
            let (eq, edq) = max_error(&simulate(&sc, 0).unwrap(), &reference);
            errors.push((n, eq, edq));
            if chosen.is_none() && eq <= Q_TOL && edq <= DQ_TOL {
                chosen = Some(n);
            }
        }
        // The default is the coarsest candidate that meets the tolerances on
        // the noise-free run; on the noisy run it meets them too.
        if name == "nominal" {
            assert_eq!(chosen, Some(DEFAULT_SUBSTEPS), "{name}: {errors:?}");
        } else {
            assert!(
                chosen.is_some_and(|n| n <= DEFAULT_SUBSTEPS),
                "{name}: {errors:?}"
            );
        }
        // And the error keeps shrinking with finer steps (convergence).
        let (_, q10, _) = errors.iter().find(|e| e.0 == 10).unwrap();
        let (_, q50, _) = errors.iter().find(|e| e.0 == 50).unwrap();
        assert!(q50 < q10, "{name}: {errors:?}");
    }
}

#[test]
fn rk4_is_fourth_order_on_smooth_dynamics() {
    let arm = TwoLinkArm::new([3.473, 0.193, 0.242], [1.3, 0.88], [1.519, 0.932]);
    let coulomb = Coulomb::Smooth { eps: 0.5 };
    let u = Input::new(2.0, -1.0);
    let x0 = State::new(0.2, -0.4, 1.0, -0.5);
    let run = |n: usize| {
        let h = 1.0 / n as f64;
        (0..n).fold(x0, |x, k| {
            rk4_step(&x, k as f64 * h, h, |_, x| arm.rate(x, &u, coulomb))
        })
    };
    let reference = run(20_000);
    let e1 = (run(100) - reference).norm();
    let e2 = (run(200) - reference).norm();
    let order = (e1 / e2).log2();
    assert!((3.7..4.3).contains(&order), "observed order {order}");
}

#[test]
fn kinetic_energy_does_not_grow_without_input() {
    let x0 = State::new(0.3, -0.8, 2.0, -3.0);
    let u = Input::zeros();
    let h = 1e-3;
    // Frictionless: the Coriolis forces do no work and energy is conserved.
    let free = TwoLinkArm::new([3.473, 0.193, 0.242], [0.0; 2], [0.0; 2]);
    let e0 = free.kinetic_energy(x0.as_slice());
    let x = (0..5000).fold(x0, |x, k| {
        rk4_step(&x, k as f64 * h, h, |_, x| free.rate(x, &u, Coulomb::Off))
    });
    assert!((free.kinetic_energy(x.as_slice()) - e0).abs() < 1e-8 * e0);

    // With the paper's friction (smoothed, and the exact sign) it only decreases.
    let arm = TwoLinkArm::new([3.473, 0.193, 0.242], [1.3, 0.88], [1.519, 0.932]);
    for (coulomb, slack) in [
        (Coulomb::Smooth { eps: 0.05 }, 1e-12),
        (Coulomb::Sign, 1e-9),
    ] {
        let mut x = x0;
        let mut e = arm.kinetic_energy(x.as_slice());
        let mut peak_after_rise: f64 = 0.0;
        for k in 0..5000 {
            x = rk4_step(&x, k as f64 * h, h, |_, x| arm.rate(x, &u, coulomb));
            let next = arm.kinetic_energy(x.as_slice());
            // The exact sign chatters at dq ≈ 0 with energy ~ (h f_s/M)² p2;
            // away from that the energy is strictly non-increasing.
            if next > e + slack {
                peak_after_rise = peak_after_rise.max(next);
            }
            e = next;
        }
        assert!(
            peak_after_rise < 1e-5,
            "{coulomb:?}: energy rose to {peak_after_rise}"
        );
        assert!(
            e < 1e-5 * arm.kinetic_energy(x0.as_slice()),
            "{coulomb:?}: the arm comes to rest"
        );
    }
}

fn csv_bytes(sc: &Scenario, t: &Trace) -> Vec<u8> {
    let mut v = Vec::new();
    t.write_csv_to(sc, &mut v).unwrap();
    v
}

#[test]
fn same_seed_same_bytes_across_threads() {
    let sc = load("paper");
    let mut short = sc.clone();
    short.duration = 10.0;
    let here = csv_bytes(&short, &simulate(&short, 3).unwrap());
    let there: Vec<Vec<u8>> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..2)
            .map(|_| s.spawn(|| csv_bytes(&short, &simulate(&short, 3).unwrap())))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(there.iter().all(|b| *b == here));
    // Another run index or seed is another noise stream.
    assert_ne!(csv_bytes(&short, &simulate(&short, 4).unwrap()), here);
    let mut other_seed = short.clone();
    other_seed.seed += 1;
    assert_ne!(
        csv_bytes(&other_seed, &simulate(&other_seed, 3).unwrap()),
        here
    );
}

#[test]
fn faults_add_to_measurements_and_in_loop_moves_the_robot() {
    let mut sc = load("paper");
    sc.duration = 20.0;
    sc.noise_std = vec![0.0; 4];
    let in_loop = simulate(&sc, 0).unwrap();
    sc.faults_in_loop = false;
    let open = simulate(&sc, 0).unwrap();
    for (a, b) in in_loop.samples.iter().zip(&open.samples) {
        // Noise-free: y = x + f exactly.
        for i in 0..4 {
            assert_eq!(b.y[i], b.x[i] + b.f[i]);
        }
        if b.t < 15.0 {
            assert_eq!(a.x, b.x, "identical before the first fault");
        }
    }
    let s = in_loop.samples.iter().find(|s| s.t >= 16.0).unwrap();
    assert!((s.f[0] - 0.2).abs() < 1e-15);
    // The controller chases the faulty angle, so the true q1 departs.
    let o = open.samples.iter().find(|o| o.t >= 16.0).unwrap();
    assert!((s.x[0] - o.x[0]).abs() > 0.05, "{} vs {}", s.x[0], o.x[0]);
}

#[test]
fn disturbance_columns_and_entries() {
    let mut sc = load("paper");
    sc.duration = 12.0;
    let tr = simulate(&sc, 0).unwrap();
    let at = |t: f64| tr.samples.iter().find(|s| (s.t - t).abs() < 1e-9).unwrap();
    assert_eq!(at(4.99).d[0], 0.0);
    assert_eq!(at(5.0).d[0], 0.25);
    assert_eq!(at(10.0).d[0], 0.0);
    let torque = load("torque-low-noise");
    let tr = simulate(&torque, 0).unwrap();
    assert_eq!(tr.samples.iter().find(|s| s.t >= 6.0).unwrap().d[0], 2.0);
}

#[test]
fn noise_free_closed_loop_tracks_the_reference() {
    let sc = load("nominal");
    let tr = simulate(&sc, 0).unwrap();
    assert_eq!(tr.samples.len(), 10_001);
    let [e1, e2] = tr.rms_tracking_error(&sc)[..] else {
        panic!("two joints")
    };
    // Ziegler-Nichols PID on a 1.5 rad, 1.75 rad/s sine: tracked within a
    // tenth of the amplitude (joint 1) and a fortieth (joint 2).
    assert!(e1 < 0.15 && e2 < 0.04, "{e1} {e2}");
}

#[test]
fn divergence_names_the_time() {
    let mut sc = load("nominal");
    sc.plant.control.as_mut().unwrap().pid.kd = nalgebra::DVector::from_element(2, 1e6);
    let err = simulate(&sc, 0).unwrap_err();
    let SimError::NonFinite { time, .. } = err;
    assert!(time > 0.0 && time < 1.0, "{time}");
    assert!(err.to_string().contains(&format!("t = {time} s")));
}

#[test]
fn streamed_csv_is_the_trace_csv() {
    // `simulate` writes sample by sample; the bytes are those of the whole
    // trace written at once.
    let sc =
        uio_fdi::scenario::Scenario::load(std::path::Path::new("designs/scenarios/incipient.yaml"))
            .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let streamed = dir.path().join("streamed.csv");
    let err = uio_fdi::scenario::simulate_to_csv(&sc, 3, &streamed).unwrap();
    let trace = uio_fdi::scenario::simulate(&sc, 3).unwrap();
    let mut whole = Vec::new();
    trace.write_csv_to(&sc, &mut whole).unwrap();
    assert_eq!(std::fs::read(&streamed).unwrap(), whole);
    assert_eq!(err.samples() as usize, trace.samples.len());
    assert_eq!(err.rms(), trace.rms_tracking_error(&sc));
}

#[test]
fn truth_scale_and_reference_change_the_robot_not_the_model() {
    let base = load("torque-paper");
    let payload = load("payload");
    let other = load("other-trajectory");
    // The spec (what observers and the EKF use) is the same; the simulated
    // robot is the spec's arm scaled.
    let spec_arm = base.plant.two_link().unwrap();
    assert_eq!(payload.plant.two_link(), Some(spec_arm));
    assert_eq!(base.truth_arm, Some(Arm::TwoLink(*spec_arm)));
    let Some(Arm::TwoLink(truth)) = &payload.truth_arm else {
        panic!("the payload's truth is the closed-form arm")
    };
    for k in 0..3 {
        assert!((truth.p[k] - 1.2 * spec_arm.p[k]).abs() < 1e-12);
    }
    for k in 0..2 {
        assert!((truth.fs[k] - 1.5 * spec_arm.fs[k]).abs() < 1e-12);
        assert_eq!(truth.fd[k], spec_arm.fd[k]);
    }
    // Same noise stream and faults, another robot: the torques differ.
    let mut same_noise = payload.clone();
    same_noise.seed = base.seed;
    let (a, b) = (
        simulate(&base, 0).unwrap(),
        simulate(&same_noise, 0).unwrap(),
    );
    let du = a
        .samples
        .iter()
        .zip(&b.samples)
        .map(|(s, r)| (s.u[0] - r.u[0]).abs().max((s.u[1] - r.u[1]).abs()))
        .fold(0.0, f64::max);
    assert!(
        du > 0.1,
        "a 20 % payload moves the PID torques by {du} only"
    );
    // The other reference is tracked: q follows 0.8 sin(3 t), not the spec's.
    let reference = other.plant.control.as_ref().unwrap().reference;
    assert_eq!((reference.amplitude, reference.omega), (0.8, 3.0));
    let mut clean = other.clone();
    clean.noise_std = vec![0.0; 4];
    clean.faults.clear();
    clean.disturbances.clear();
    let t = simulate(&clean, 0).unwrap();
    let late = &t.samples[500..];
    let err = late
        .iter()
        .map(|s| (s.x[1] - 0.8 * (3.0 * s.t).sin()).abs())
        .fold(0.0, f64::max);
    let spec_err = late
        .iter()
        .map(|s| (s.x[1] - 1.5 * (1.75 * s.t).sin()).abs())
        .fold(0.0, f64::max);
    assert!(
        err < 0.5 * spec_err,
        "tracking error {err} vs {spec_err} against the spec's reference"
    );
}

#[test]
fn puma_substeps_are_converged() {
    // The PUMA scenario's `substeps` is the coarsest that meets the same
    // tolerances as the 2-DOF default against a 100-substep run, over its
    // first 40 s (the shoulder disturbance acts over [28, 32) s). RK4 is
    // fourth-order on the smooth arm, and with `edges: split` (the default)
    // on the piecewise-constant forcing too: one substep is within 1e-3 of
    // the tolerances, as without the disturbance. With `edges: sampled` the
    // disturbance's edges, where the forcing jumps at a step's end point,
    // make RK4 first-order and one substep is not enough.
    let mut sc = Scenario::load(Path::new("designs/scenarios/plants/puma560.yaml")).unwrap();
    assert_eq!(sc.edges, Edges::Split);
    let shipped = sc.substeps;
    sc.duration = 40.0;
    let err = |sc: &Scenario, n: usize| {
        let mut fine = sc.clone();
        fine.substeps = 100;
        let reference = simulate(&fine, 0).unwrap();
        let mut coarse = sc.clone();
        coarse.substeps = n;
        let tr = simulate(&coarse, 0).unwrap();
        tr.samples
            .iter()
            .zip(&reference.samples)
            .fold((0.0f64, 0.0f64), |(eq, edq), (s, r)| {
                let d = |i: usize| (s.x[i] - r.x[i]).abs();
                (
                    (0..6).map(d).fold(eq, f64::max),
                    (6..12).map(d).fold(edq, f64::max),
                )
            })
    };
    let coarsest = |sc: &Scenario| {
        let errors: Vec<(usize, f64, f64)> = [1, 2, 4, 10]
            .into_iter()
            .map(|n| {
                let (eq, edq) = err(sc, n);
                (n, eq, edq)
            })
            .collect();
        let chosen = errors
            .iter()
            .find(|(_, eq, edq)| *eq <= Q_TOL && *edq <= DQ_TOL)
            .map(|e| e.0);
        (chosen, errors)
    };
    let (chosen, errors) = coarsest(&sc);
    assert_eq!(chosen, Some(shipped), "{errors:?}");
    let (eq, edq) = (errors[0].1, errors[0].2);
    assert!(eq < 1e-3 * Q_TOL && edq < 1e-3 * DQ_TOL, "{eq} {edq}");
    let mut sampled = sc.clone();
    sampled.edges = Edges::Sampled;
    let (chosen, errors) = coarsest(&sampled);
    assert!(chosen.is_some_and(|n| n > 1), "{errors:?}");
    // Edges strictly inside a step are split there.
    let mut inside = sc.clone();
    inside.duration = 33.0;
    inside.disturbances[0].start = 28.0037;
    inside.disturbances[0].end = 31.9961;
    let (eq, edq) = err(&inside, 1);
    assert!(eq < 1e-3 * Q_TOL && edq < 1e-3 * DQ_TOL, "{eq} {edq}");
}

/// The closed-form arm behind the general [`Dynamics`] interface only, so
/// that the closed loop takes its general path.
struct Hidden(TwoLinkArm);

impl Dynamics for Hidden {
    type Workspace = ();
    fn workspace(&self) {}
    fn joints(&self) -> usize {
        2
    }
    fn derivative(&self, _: &mut (), x: &[f64], u: &[f64], coulomb: Coulomb, dx: &mut [f64]) {
        self.0.derivative(&mut (), x, u, coulomb, dx)
    }
    fn jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        coulomb: Coulomb,
    ) -> (nalgebra::DMatrix<f64>, nalgebra::DMatrix<f64>) {
        self.0.jacobians(x, u, coulomb)
    }
    fn kinetic_energy(&self, x: &[f64]) -> f64 {
        self.0.kinetic_energy(x)
    }
}

#[test]
fn the_fixed_size_loop_of_the_closed_form_arm_gives_the_general_loop_s_bits() {
    // Sampled edges (the 2-DOF study's), load torques, and split edges
    // with an edge strictly inside a substep.
    for (name, split) in [("paper", false), ("torque-paper", false), ("paper", true)] {
        let mut sc = load(name);
        sc.duration = 30.0;
        if split {
            sc.edges = Edges::Split;
            sc.disturbances[0].start = 5.0037;
        }
        let Some(Arm::TwoLink(arm)) = sc.truth_arm.clone() else {
            unreachable!()
        };
        let fast: Vec<_> = uio_fdi::scenario::ClosedLoop::new(&sc, 2)
            .map(|s| s.unwrap())
            .collect();
        let general: Vec<_> = uio_fdi::scenario::ClosedLoop::with_truth(&sc, 2, Hidden(arm))
            .map(|s| s.unwrap())
            .collect();
        assert_eq!(fast, general, "{name}, split {split}");
    }
}
