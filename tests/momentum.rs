//! The generalized momentum observer: zero on the model it holds, the
//! torque mismatch on another, the same on the URDF arm as on the closed
//! form, and its online estimate converging to the true arm's parameters.

use std::path::Path;
use uio_fdi::model::Arm;
use uio_fdi::observer::{
    GeneratorConfig, Measurement, Momentum, MomentumSettings, ResidualGenerator, RlsSettings,
    two_link_theta,
};
use uio_fdi::scenario::{Scenario, Trace, simulate};

fn scenario(name: &str) -> Scenario {
    Scenario::load(Path::new(&format!("designs/scenarios/{name}.yaml"))).unwrap()
}

/// The residuals of `g` over `trace` (measurements and torques as recorded).
fn residuals(g: &mut dyn ResidualGenerator, trace: &Trace) -> Vec<Vec<f64>> {
    let mut r = vec![0.0; g.n_residuals()];
    trace
        .samples
        .iter()
        .map(|s| {
            g.step(
                &Measurement {
                    y: &s.y,
                    u: &s.u,
                    truth: None,
                },
                &mut r,
            );
            r.clone()
        })
        .collect()
}

fn rms(v: &[Vec<f64>], from: usize, ch: usize) -> f64 {
    let n = v.len() - from;
    (v[from..].iter().map(|r| r[ch] * r[ch]).sum::<f64>() / n as f64).sqrt()
}

/// A noise-free, fault-free run of the paper's arm, its true robot scaled.
fn run_with(truth: [f64; 3], duration: f64) -> (Scenario, Trace) {
    let mut sc = scenario("nominal");
    sc.duration = duration;
    let Some(Arm::TwoLink(a)) = &sc.truth_arm else {
        unreachable!()
    };
    let a = uio_fdi::model::TwoLinkArm::new(
        a.p.map(|v| v * truth[0]),
        a.fd.map(|v| v * truth[1]),
        a.fs.map(|v| v * truth[2]),
    );
    sc.truth_arm = Some(Arm::TwoLink(a));
    let t = simulate(&sc, 0).unwrap();
    (sc, t)
}

#[test]
fn the_residual_is_zero_on_its_own_model_and_the_torque_mismatch_on_another() {
    let settings = MomentumSettings::default();
    let (sc, own) = run_with([1.0, 1.0, 1.0], 20.0);
    let (_, heavier) = run_with([1.2, 1.0, 1.0], 20.0);
    let spec = GeneratorConfig::momentum(&sc.plant, settings).unwrap();
    let from = 200;
    let on_own = residuals(spec.build().as_mut(), &own);
    let on_heavier = residuals(spec.build().as_mut(), &heavier);
    for ch in 0..2 {
        let (a, b) = (rms(&on_own, from, ch), rms(&on_heavier, from, ch));
        eprintln!(
            "joint {}: own model {a:.4} N m RMS, 20 % heavier arm {b:.4}",
            ch + 1
        );
        // What is left on its own model: the smoothed Coulomb term against
        // the true sign, and the trapezoid on β.
        assert!(a < 0.05 * b, "joint {}: {a} vs {b}", ch + 1);
    }
    // The payload's torque, mostly on the first joint.
    assert!(rms(&on_heavier, from, 0) > 1.0);
}

#[test]
fn the_urdf_arm_gives_the_closed_form_s_residual() {
    // designs/robots/paper-2dof.urdf is the paper's arm: the recursive
    // algorithms (RNEA, Ṁ q̇ by the complex step) give the same p and β as
    // the closed-form regressors.
    let (sc, heavier) = run_with([1.2, 1.3, 0.7], 10.0);
    let text = std::fs::read_to_string("designs/robots/paper-2dof.urdf").unwrap();
    let arm = uio_fdi::model::SerialArm::try_from_urdf(&text)
        .unwrap()
        .with_friction(vec![1.3, 0.88], vec![1.519, 0.932])
        .unwrap();
    let urdf = Arm::Serial(arm);
    let s = MomentumSettings::default();
    let closed = residuals(
        &mut Momentum::new(sc.plant.arm().unwrap(), sc.plant.dt, s.clone()),
        &heavier,
    );
    let serial = residuals(&mut Momentum::new(&urdf, sc.plant.dt, s), &heavier);
    let worst = closed
        .iter()
        .zip(&serial)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max);
    let scale = rms(&closed, 100, 0);
    eprintln!("closed form vs URDF: {worst:.2e} N m against {scale:.3} RMS");
    assert!(worst < 1e-9 * scale.max(1.0), "{worst}");
}

#[test]
fn online_estimation_finds_the_true_arm() {
    let truth = [1.2, 1.4, 0.7];
    let (sc, t) = run_with(truth, 60.0);
    let settings = MomentumSettings {
        adapt: Some(RlsSettings::default()),
        ..MomentumSettings::default()
    };
    let mut m = Momentum::new(sc.plant.arm().unwrap(), sc.plant.dt, settings);
    let r = residuals(&mut m, &t);
    let Some(Arm::TwoLink(a)) = sc.plant.arm() else {
        unreachable!()
    };
    let nominal = two_link_theta(a);
    let want: Vec<f64> = nominal
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v * match i {
                0..=2 => truth[0],
                3 | 4 => truth[1],
                _ => truth[2],
            }
        })
        .collect();
    let got = m.estimate();
    eprintln!("estimate {got:?}\ntruth    {want:?}");
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!((g - w).abs() < 0.05 * w.abs(), "θ{}: {g} vs {w}", i + 1);
    }
    // Against the fixed model, the residual of the last 20 s shrinks.
    let fixed = residuals(
        GeneratorConfig::momentum(&sc.plant, MomentumSettings::default())
            .unwrap()
            .build()
            .as_mut(),
        &t,
    );
    for ch in 0..2 {
        let (a, b) = (rms(&r, 4000, ch), rms(&fixed, 4000, ch));
        eprintln!("joint {}: estimated {a:.4}, fixed {b:.4} N m RMS", ch + 1);
        assert!(a < 0.2 * b, "joint {}: {a} vs {b}", ch + 1);
    }
}

#[test]
fn online_estimation_on_noisy_closed_loop_runs_of_a_family() {
    // The paper's noise (σ = 0.1 on every sensor) and its rate
    // disturbances: after 60 s the inertias are within 3 % of the truth and
    // the frictions within 20 % (the Coulomb terms, of 0.5-1 N m, rest on
    // the sign of noisy rates; a 20 % error is 0.1-0.2 N m of torque).
    let mut sc = scenario("fault-free");
    sc.duration = 60.0;
    let truth = [0.85, 1.4, 0.6];
    let Some(Arm::TwoLink(a)) = &sc.truth_arm else {
        unreachable!()
    };
    let nominal = two_link_theta(a);
    sc.truth_arm = Some(Arm::TwoLink(uio_fdi::model::TwoLinkArm::new(
        a.p.map(|v| v * truth[0]),
        a.fd.map(|v| v * truth[1]),
        a.fs.map(|v| v * truth[2]),
    )));
    let t = simulate(&sc, 3).unwrap();
    let settings = MomentumSettings {
        adapt: Some(RlsSettings::default()),
        ..MomentumSettings::default()
    };
    let mut m = Momentum::new(sc.plant.arm().unwrap(), sc.plant.dt, settings);
    residuals(&mut m, &t);
    let got = m.estimate();
    for (i, (g, v)) in got.iter().zip(&nominal).enumerate() {
        let w = v * match i {
            0..=2 => truth[0],
            3 | 4 => truth[1],
            _ => truth[2],
        };
        eprintln!(
            "θ{}: {g:.4} vs {w:.4} ({:+.1} %)",
            i + 1,
            100.0 * (g - w) / w
        );
        let tol = if i < 3 { 0.03 } else { 0.2 };
        assert!((g - w).abs() < tol * w.abs(), "θ{}: {g} vs {w}", i + 1);
    }
}

#[test]
fn a_fitted_state_bound_takes_the_motion_out_of_a_model_error() {
    // A 30 % heavier true arm: the residual is the filtered 0.3 M(q) q̈,
    // large where the arm accelerates.
    let (sc, t) = run_with([1.3, 1.0, 1.0], 30.0);
    let arm = sc.plant.arm().unwrap();
    let mut raw = Momentum::new(arm, sc.plant.dt, MomentumSettings::default());
    let mut fit = uio_fdi::observer::BoundFit::new(2);
    let mut r = vec![0.0; 2];
    let (mut rs, mut acc, mut vel) = (vec![], vec![], vec![]);
    for s in &t.samples {
        raw.step(
            &Measurement {
                y: &s.y,
                u: &s.u,
                truth: None,
            },
            &mut r,
        );
        let (a, v) = raw.features();
        fit.push(&r, a, v);
        rs.push(r.clone());
        acc.push(a);
        vel.push(v);
    }
    let bound = fit.solve().unwrap();
    assert!(bound.acc.iter().all(|a| *a > 0.0), "{bound:?}");
    let settings = MomentumSettings {
        bound: Some(bound.clone()),
        ..MomentumSettings::default()
    };
    let divided = residuals(&mut Momentum::new(arm, sc.plant.dt, settings), &t);
    let from = 200;
    for ch in 0..2 {
        // The division is the one the features say, sample by sample.
        for k in 1..rs.len() {
            let want = rs[k][ch] / bound.scale(ch, acc[k], vel[k]);
            assert!(
                (divided[k][ch] - want).abs() <= 1e-12 * (1.0 + want.abs()),
                "{k}"
            );
        }
        // The error grows with the motion and the bound with it: the raw
        // residual peaks at many times the bound's rest value c, the
        // divided one at a fraction of the raw peak.
        let peak = |v: &[Vec<f64>]| v[from..].iter().map(|r| r[ch].abs()).fold(0.0, f64::max);
        let (before, after) = (peak(&rs), peak(&divided));
        let c = bound.c[ch];
        eprintln!(
            "joint {}: peak |r| {before:.3} -> {after:.3} N m (c = {c:.3})",
            ch + 1
        );
        assert!(before > 4.0 * c, "{before} against c = {c}");
        assert!(after < 0.3 * before, "{before} -> {after}");
    }
}
