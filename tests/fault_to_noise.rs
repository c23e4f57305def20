//! The fault-to-noise ratio against a long simulation of the observer's
//! error recursion, and the objective against the fitness (24).

#![allow(non_snake_case)]

use nalgebra::DVector;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::path::Path;
use uio_fdi::conditions::System;
use uio_fdi::design::ObserverFile;
use uio_fdi::fault_to_noise::FaultToNoise;
use uio_fdi::spec::DesignSpec;

#[test]
fn the_ratio_matches_a_long_simulation() {
    // e(k+1) = F e + G (v + D_f f), r = L1 e + L2 (v + D_f f): what any
    // observer satisfying (17)-(19) leaves of the plant. σ of each residual
    // from 400,000 noise samples; the response to a unit step of each fault
    // after it has settled (DC); their ratio against the formula.
    let plant = DesignSpec::load(Path::new("designs/manipulator-2dof.yaml"))
        .unwrap()
        .plant;
    let sys = System::of(&plant).unwrap();
    let p = ObserverFile::load(Path::new("designs/observers/ga.observer.yaml"))
        .unwrap()
        .params(&sys)
        .unwrap();
    let noise = [0.01, 0.02, 0.005, 0.01];
    let f2n = FaultToNoise::of(&sys, &p, &noise, [0.0, 0.0], 1).unwrap();
    let q = p.F.nrows();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut e, mut v) = (DVector::zeros(q), DVector::zeros(4));
    let n = 400_000;
    let mut sum2 = DVector::<f64>::zeros(p.L1.nrows());
    for k in 0..n + 1000 {
        for (i, x) in v.iter_mut().enumerate() {
            let z: f64 = StandardNormal.sample(&mut rng);
            *x = z * noise[i].sqrt();
        }
        let r = &p.L1 * &e + &p.L2 * &v;
        if k >= 1000 {
            sum2 += r.component_mul(&r);
        }
        e = &p.F * &e + &p.G * &v;
    }
    let sigma: Vec<f64> = sum2.iter().map(|s| (s / n as f64).sqrt()).collect();
    for (s, t) in sigma.iter().zip(&f2n.sigma) {
        // The residuals are coloured (ρ(F) ≈ 0.5): a few hundred thousand
        // samples give σ to well under 1 %.
        assert!((s - t).abs() < 0.01 * t, "σ simulated {s} against {t}");
    }
    for j in 0..4 {
        let mut e = DVector::<f64>::zeros(q);
        let mut f = DVector::<f64>::zeros(4);
        f[j] = 1.0;
        let y = &sys.Df * &f;
        let mut r = DVector::zeros(p.L1.nrows());
        for _ in 0..2000 {
            r = &p.L1 * &e + &p.L2 * &y;
            e = &p.F * &e + &p.G * &y;
        }
        let best = r
            .iter()
            .zip(&sigma)
            .map(|(a, s)| a.abs() / s)
            .fold(0.0, f64::max);
        assert!(
            (best - f2n.ratio[j]).abs() < 0.02 * f2n.ratio[j],
            "f{}: simulated {best} against {}",
            j + 1,
            f2n.ratio[j]
        );
    }
    // At one frequency ω (a band [ω, ω]): the amplitude of the residual's
    // steady response to f = sin(ω k), over σ.
    let w = 0.3;
    let at_w = FaultToNoise::of(&sys, &p, &noise, [w, w], 1).unwrap();
    for j in 0..4 {
        let mut e = DVector::<f64>::zeros(q);
        let mut peak = DVector::<f64>::zeros(p.L1.nrows());
        for k in 0..4000 {
            let mut f = DVector::<f64>::zeros(4);
            f[j] = (w * k as f64).sin();
            let y = &sys.Df * &f;
            let r = &p.L1 * &e + &p.L2 * &y;
            if k >= 2000 {
                peak = peak.zip_map(&r, |a, b| a.max(b.abs()));
            }
            e = &p.F * &e + &p.G * &y;
        }
        let best = peak
            .iter()
            .zip(&at_w.sigma)
            .map(|(a, s)| a / s)
            .fold(0.0, f64::max);
        // Sampling a sinusoid of period 21 samples misses its peak by at
        // most 1 − cos(π / 21) ≈ 1 %.
        assert!(
            best <= at_w.ratio[j] * 1.001 && best > 0.98 * at_w.ratio[j],
            "f{} at ω = {w}: simulated {best} against {}",
            j + 1,
            at_w.ratio[j]
        );
    }
}
