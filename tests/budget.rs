//! Thresholds that keep their budget when the tail of the statistic is not
//! Gumbel: a heavy-tailed residual injected into a CUSUM test, its
//! thresholds fitted as calibration fits them, and the alarm rate they give
//! measured on fresh blocks.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use uio_fdi::detection::budget::{
    AD_CRITICAL_5, Gev, Gumbel, LR_CRITICAL_5, Tail, ThresholdSource, within_budget,
};
use uio_fdi::detection::cusum::Cusum;
use uio_fdi::detection::{AlarmRule, AlarmState, CusumSettings, ResidualTest, Standardizer};

/// Samples per block (a 100 s run at 0.01 s, as a calibration run).
const BLOCK: usize = 10_000;
const DT: f64 = 0.01;

/// A unit-variance residual: Student's t with 3 degrees of freedom
/// (P(|x| > a) ~ a⁻³: block maxima of Fréchet type, ξ = 1/3), or Gaussian.
fn draw(rng: &mut ChaCha8Rng, heavy: bool) -> f64 {
    let z: f64 = StandardNormal.sample(rng);
    if !heavy {
        return z;
    }
    let chi2: f64 = (0..3)
        .map(|_| {
            let g: f64 = StandardNormal.sample(rng);
            g * g
        })
        .sum();
    z / (chi2 / 3.0).sqrt() / 3f64.sqrt()
}

fn cusum() -> Cusum {
    Cusum::new(Standardizer::unit(1), CusumSettings::default())
}

/// Block maxima of the CUSUM statistic over `blocks` blocks.
fn maxima(rng: &mut ChaCha8Rng, heavy: bool, blocks: usize) -> Vec<f64> {
    let mut t = cusum();
    let mut stat = [0.0];
    (0..blocks)
        .map(|_| {
            t.reset();
            let mut m = f64::NEG_INFINITY;
            for k in 0..BLOCK {
                t.step(k, &[draw(rng, heavy)], &mut stat);
                m = m.max(stat[0]);
            }
            m
        })
        .collect()
}

/// Alarms the threshold `h` raises over `blocks` fresh blocks.
fn alarms(rng: &mut ChaCha8Rng, heavy: bool, blocks: usize, h: f64) -> u64 {
    let mut t = cusum();
    let rule = AlarmRule {
        threshold: vec![h],
        release: 0.5,
        debounce: 1,
    };
    let mut stat = [0.0];
    let mut n = 0;
    for _ in 0..blocks {
        t.reset();
        let mut a = AlarmState::new(1);
        for k in 0..BLOCK {
            t.step(k, &[draw(rng, heavy)], &mut stat);
            a.update(&rule, &stat);
            n += a.starts as u64;
        }
    }
    n
}

#[test]
fn a_heavy_tailed_residual_breaks_the_gumbel_threshold_and_the_fallback_keeps_the_budget() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let block_s = BLOCK as f64 * DT;
    // A budget of one alarm per 50 blocks (3.6 per hour), calibrated on 200
    // blocks (4 / budget: short of the 10 / budget calibration asks for, so
    // the tail is extrapolated, as with short logs) at half the budget.
    let budget = 1.0 / (50.0 * block_s);
    let m = maxima(&mut rng, true, 200);
    let tail = Tail::fit(&m, block_s).unwrap();
    assert!(
        !tail.check.gumbel_holds,
        "the Gumbel law should not fit: {:?}",
        tail.check
    );
    assert!(tail.check.shape > 0.1, "a heavy tail: {:?}", tail.check);
    let gumbel = tail.gumbel.threshold(0.5 * budget);
    let (fallback, source) = tail.threshold(0.5 * budget);
    assert_ne!(source, ThresholdSource::Gumbel);
    assert!(fallback > gumbel);
    // Held out: 5,000 fresh blocks, 100 alarms at the budget. (Over seeds
    // 1-7 the Gumbel threshold raised 171-263 of them, the fallback 23-94.)
    let held = 5000;
    let hours = held as f64 * block_s / 3600.0;
    let per_hour = budget * 3600.0;
    let naive = alarms(&mut rng, true, held, gumbel);
    let kept = alarms(&mut rng, true, held, fallback);
    assert!(
        !within_budget(naive, hours, per_hour),
        "the Gumbel threshold {gumbel:.2} raised {naive} alarms in {hours:.1} h at a budget of {per_hour:.1} per hour"
    );
    assert!(
        within_budget(kept, hours, per_hour),
        "the fallback {fallback:.2} ({source:?}) raised {kept} alarms in {hours:.1} h at a budget of {per_hour:.1} per hour"
    );
}

#[test]
fn a_gaussian_residual_keeps_the_gumbel_threshold() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let block_s = BLOCK as f64 * DT;
    let m = maxima(&mut rng, false, 200);
    let tail = Tail::fit(&m, block_s).unwrap();
    assert!(tail.check.gumbel_holds, "{:?}", tail.check);
    assert!(tail.check.likelihood_ratio <= LR_CRITICAL_5);
    assert!(tail.check.anderson_darling <= AD_CRITICAL_5);
    let rate = 0.5 / (20.0 * block_s);
    assert_eq!(
        tail.threshold(rate),
        (tail.gumbel.threshold(rate), ThresholdSource::Gumbel)
    );
}

#[test]
fn the_gev_fit_recovers_its_shape_and_quantiles() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let truth = Gev {
        location: 3.0,
        scale: 0.7,
        shape: 0.25,
    };
    // Inverse transform: x = μ + σ/ξ ((−ln u)^(−ξ) − 1).
    let x: Vec<f64> = (0..20_000)
        .map(|_| {
            let u: f64 = rand::RngExt::random::<f64>(&mut rng).max(1e-300);
            truth.location + truth.scale / truth.shape * ((-u.ln()).powf(-truth.shape) - 1.0)
        })
        .collect();
    let g = Gumbel::fit(&x, 60.0).unwrap();
    let fit = Gev::fit(&x, &g).unwrap();
    assert!((fit.shape - 0.25).abs() < 0.03, "{fit:?}");
    assert!((fit.location - 3.0).abs() < 0.03, "{fit:?}");
    assert!((fit.scale - 0.7).abs() < 0.03, "{fit:?}");
    // The quantile a block exceeds with probability p inverts the law.
    for p in [0.5, 0.01, 1e-4] {
        let h = fit.quantile_exceeded(p);
        assert!((1.0 - fit.cdf(h) - p).abs() < 1e-9 * p.max(1e-3), "{p}");
    }
    // Counts against a budget: 10 alarms in 1 h are within 8 per hour, 20
    // are not; none are within any budget.
    assert!(within_budget(10, 1.0, 8.0));
    assert!(!within_budget(20, 1.0, 8.0));
    assert!(within_budget(0, 100.0, 1e-6));
}
