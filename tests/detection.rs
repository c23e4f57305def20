//! Known-answer tests of the change-detection tests and the hypothesis fit:
//! CUSUM run lengths against Siegmund's approximation, GLR delays against
//! Lorden's bound at a threshold set from a false-alarm budget, the trend
//! reference against ramps, and isolation on a linear plant.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use uio_fdi::detection::budget::Gumbel;
use uio_fdi::detection::cusum::{Cusum, siegmund_arl};
use uio_fdi::detection::glr::Glr;
use uio_fdi::detection::{
    AlarmRule, AlarmState, CoreParts, CusumSettings, DetectorCore, Diagnosis, GlrSettings,
    IsolationSettings, Reference, ResidualStats, ResidualTest, Signatures, StandardizeSettings,
    Standardizer, TestCalibration, TestKind, TestSettings,
};

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// The threshold of a one-channel test for a mean of `t_fa` samples
/// between false alarms, from a Gumbel fit of the maxima of blocks of
/// white noise (what calibration does with fault-free runs).
fn budget_threshold(test: &mut dyn ResidualTest, t_fa: f64, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let block = 1000;
    let blocks = (100.0 * t_fa / block as f64).ceil() as usize;
    let mut stat = [0.0];
    // Warm the test up past its reference segment, then record maxima.
    for k in 0..block {
        test.step(k, &[normal(&mut rng)], &mut stat);
    }
    let maxima: Vec<f64> = (0..blocks)
        .map(|b| {
            let mut m = f64::NEG_INFINITY;
            for i in 0..block {
                test.step((b + 1) * block + i, &[normal(&mut rng)], &mut stat);
                m = m.max(stat[0]);
            }
            m
        })
        .collect();
    test.reset();
    Gumbel::fit(&maxima, block as f64)
        .expect("the maxima have a spread")
        .threshold(1.0 / t_fa)
}

#[test]
fn cusum_run_lengths_match_siegmund() {
    // Two-sided CUSUM, drift ν = 0.5, threshold h = 5 on N(0, 1): each side
    // has ARL0 ≈ 938 (Siegmund), the two-sided test 1/(1/938 + 1/938).
    // Under a shift of +1 the lower side is silent: ARL1 ≈ 10.3.
    let (h, drift) = (5.0, 0.5);
    for (shift, runs, seed) in [(0.0, 4000, 1), (1.0, 4000, 2)] {
        let one = siegmund_arl(h, drift, shift);
        let other = siegmund_arl(h, drift, -shift);
        let want = 1.0 / (1.0 / one + 1.0 / other);
        let mut t = Cusum::new(
            Standardizer::unit(1),
            CusumSettings {
                drift,
                release: 0.0,
            },
        );
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut stat = [0.0];
        let mut total = 0u64;
        for _ in 0..runs {
            t.reset();
            let mut k = 0;
            loop {
                t.step(k, &[shift + normal(&mut rng)], &mut stat);
                k += 1;
                if stat[0] > h {
                    break;
                }
            }
            total += k as u64;
        }
        let mean = total as f64 / runs as f64;
        eprintln!("cusum shift {shift}: mean run length {mean:.1}, Siegmund {want:.1}");
        // Run lengths are close to exponential: 4000 of them give the mean
        // to about 1.6 %; Siegmund's approximation is good to a few %.
        assert!(
            (mean / want - 1.0).abs() < 0.10,
            "shift {shift}: mean run length {mean:.1}, Siegmund {want:.1}"
        );
    }
}

/// Mean delay (samples) of a one-channel test with threshold `h` to a step
/// of size `f` after `pre` samples of noise, over `trials`; trials with a
/// false alarm before the onset are left out. Also the share of trials
/// with an alarm within `horizon` samples after the onset.
fn delays(
    test: &mut dyn ResidualTest,
    h: f64,
    shape: impl Fn(usize) -> f64,
    pre: usize,
    horizon: usize,
    trials: usize,
    seed: u64,
) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut stat = [0.0];
    let (mut sum, mut detected, mut kept) = (0usize, 0usize, 0usize);
    'trial: for _ in 0..trials {
        test.reset();
        for k in 0..pre {
            test.step(k, &[normal(&mut rng)], &mut stat);
            if stat[0] > h {
                continue 'trial;
            }
        }
        kept += 1;
        for tau in 0..horizon {
            test.step(pre + tau, &[shape(tau) + normal(&mut rng)], &mut stat);
            if stat[0] > h {
                sum += tau + 1;
                detected += 1;
                break;
            }
        }
    }
    assert!(kept > trials / 2, "too many false alarms before the onset");
    (
        sum as f64 / detected.max(1) as f64,
        detected as f64 / kept as f64,
    )
}

#[test]
fn glr_delay_is_within_a_factor_two_of_lorden() {
    // A budget of one false alarm per 10⁴ samples, steps of 1σ and 2σ:
    // Lorden's bound on the mean delay is 2 ln(T) / f².
    let t_fa = 1e4;
    let settings = GlrSettings {
        reference: Reference::Level,
        ..GlrSettings::default()
    };
    let mut g = Glr::new(Standardizer::unit(1), settings);
    let h = budget_threshold(&mut g, t_fa, 11);
    for (f, seed) in [(1.0, 12), (2.0, 13)] {
        let bound = 2.0 * t_fa.ln() / (f * f);
        let (delay, share) = delays(&mut g, h, |_| f, 400, 400, 600, seed);
        eprintln!("glr f = {f}: mean delay {delay:.1} samples, Lorden {bound:.1}, h {h:.2}");
        assert!(share > 0.99, "f = {f}: detected in {share}");
        assert!(
            delay > 0.5 * bound && delay < 2.0 * bound,
            "f = {f}: mean delay {delay:.1} samples, Lorden {bound:.1}, threshold {h:.2}"
        );
    }
}

#[test]
fn glr_threshold_from_the_budget_keeps_the_budget() {
    // Held-out white noise: the number of alarm episodes in 4·10⁶ samples
    // at a budget of one per 2·10⁴ is Poisson(200) if the threshold is
    // right; a factor 1.5 either way is far outside its spread.
    let t_fa = 2e4;
    for reference in [Reference::Level, Reference::Trend, Reference::Extrapolated] {
        let s = GlrSettings {
            reference,
            ..GlrSettings::default()
        };
        let mut g = Glr::new(Standardizer::unit(1), s);
        let h = budget_threshold(&mut g, t_fa, 21);
        let rule = AlarmRule {
            threshold: vec![h],
            release: s.release,
            debounce: 1,
        };
        let mut state = AlarmState::new(1);
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        let mut stat = [0.0];
        let n = 4_000_000;
        let mut starts = 0;
        for k in 0..n {
            g.step(k, &[normal(&mut rng)], &mut stat);
            if k >= 1000 && state.update(&rule, &stat) {
                starts += 1;
            }
        }
        let expected = n as f64 / t_fa;
        let ratio = starts as f64 / expected;
        eprintln!("glr {reference}: {starts} alarms in held-out noise, budget {expected}");
        assert!(
            (1.0 / 1.5..1.5).contains(&ratio),
            "{reference}: {starts} alarms, budget {expected}"
        );
    }
}

/// Shares of trials in which a GLR with `reference`, at a budget of one
/// false alarm per 10⁵ samples, alarms within 500 samples of the onset of
/// a step of f and of a ramp reaching f after 100 samples (1 s at 100 Hz)
/// and going on.
fn step_and_ramp(reference: Reference, f: f64, seed: u64) -> (f64, f64) {
    let mut g = Glr::new(
        Standardizer::unit(1),
        GlrSettings {
            reference,
            ..GlrSettings::default()
        },
    );
    let h = budget_threshold(&mut g, 1e5, 31);
    let step = delays(&mut g, h, |_| f, 300, 500, 300, seed).1;
    let ramp = delays(
        &mut g,
        h,
        |tau| f * tau as f64 / 100.0,
        300,
        500,
        300,
        seed + 1,
    )
    .1;
    (step, ramp)
}

#[test]
fn the_trend_reference_sees_a_step_but_not_a_ramp_of_equal_displacement() {
    // Noise alone alarms within 500 samples in 0.5 % of trials. Noise-free,
    // the `trend` statistic peaks at 11.2 f² for the step and 0.5 f² on
    // the ramp, against a threshold near 23: the step is seen for f above
    // about 2.3σ, and the ramp stays near the noise's share up to about
    // 4σ (at 6σ, a rise of 6σ in 100 samples is itself abrupt: 64 %).
    for (f, seed) in [(2.5, 32), (3.0, 34)] {
        let (step, ramp) = step_and_ramp(Reference::Trend, f, seed);
        eprintln!("trend, f = {f}: alarms on the step in {step}, on the ramp in {ramp}");
        assert!(step > 0.99, "f = {f}: sees the step in {step}");
        assert!(ramp < 0.06, "f = {f}: alarms on the ramp in {ramp}");
    }
    // An extrapolated line takes the ramp's start for a jump once the
    // ramp is steep (2.4 f² there), a level takes the whole ramp for one.
    let (_, ramp) = step_and_ramp(Reference::Extrapolated, 3.0, 38);
    eprintln!("extrapolated, f = 3: alarms on the ramp in {ramp}");
    assert!(ramp > 0.5, "extrapolated alarms on the ramp in {ramp}");
    let (_, ramp) = step_and_ramp(Reference::Level, 1.5, 40);
    assert!(ramp > 0.99, "level sees the ramp in {ramp}");
}

/// A linear plant x⁺ = A x + w, y = C x + v + f observed by a slow
/// Luenberger observer, residual r = y − C x̂: four sensors of two states.
struct Linear {
    A: DMatrix<f64>,
    C: DMatrix<f64>,
    L: DMatrix<f64>,
    x: DVector<f64>,
    xh: DVector<f64>,
}

impl Linear {
    fn new() -> Self {
        let A = DMatrix::from_row_slice(2, 2, &[0.99, 0.05, -0.05, 0.98]);
        let C = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, -0.5]);
        let L = 0.02 * (&A * C.transpose());
        let M: DMatrix<f64> = &A - &L * &C;
        let ev = M.complex_eigenvalues();
        assert!(
            ev.iter().all(|e| e.norm() < 0.999),
            "observer unstable: {ev}"
        );
        Self {
            A,
            C,
            L,
            x: DVector::zeros(2),
            xh: DVector::zeros(2),
        }
    }

    /// One sample: the residual, with noise from `rng` (none if `None`)
    /// and fault `f` on the sensors.
    fn step(&mut self, rng: Option<&mut ChaCha8Rng>, f: &[f64]) -> Vec<f64> {
        let (w, v) = match rng {
            Some(rng) => (
                DVector::from_fn(2, |_, _| 0.01 * normal(rng)),
                DVector::from_fn(4, |_, _| 0.1 * normal(rng)),
            ),
            None => (DVector::zeros(2), DVector::zeros(4)),
        };
        let y = &self.C * &self.x + v + DVector::from_column_slice(f);
        let r = &y - &self.C * &self.xh;
        self.xh = &self.A * &self.xh + &self.L * &r;
        self.x = &self.A * &self.x + w;
        r.as_slice().to_vec()
    }
}

/// A GLR detector with the hypothesis fit, calibrated on fault-free runs
/// of [`Linear`], then steps of `size` on each sensor in turn, ten times
/// each: the injected sensor and the diagnosis of each trial.
fn isolation_trials(isolation: IsolationSettings, size: f64) -> Vec<(usize, Diagnosis)> {
    let test = TestSettings::of(TestKind::Glr);
    // Calibration: residual statistics on fault-free runs.
    let mut stats = ResidualStats::new(4, 4);
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut plant = Linear::new();
    for _ in 0..20_000 {
        stats.push(&plant.step(Some(&mut rng), &[0.0; 4]));
    }
    let standardizer = stats.standardizer(&StandardizeSettings::default());
    // Signatures from the generator's transfer: noise-free responses of the
    // standardised residual to a unit step on each sensor.
    let length = isolation.signature_length();
    let step: Vec<Vec<f64>> = (0..4)
        .map(|i| {
            let mut p = Linear::new();
            let mut f = [0.0; 4];
            f[i] = 1.0;
            (0..length)
                .flat_map(|_| {
                    p.step(None, &f)
                        .into_iter()
                        .zip(&standardizer.channels)
                        .map(|(r, ch)| r / ch.std)
                        .collect::<Vec<_>>()
                })
                .collect()
        })
        .collect();
    // Distinct: no two signatures within 30° of each other.
    for i in 0..4 {
        for j in 0..i {
            let dot: f64 = step[i].iter().zip(&step[j]).map(|(a, b)| a * b).sum();
            let ni: f64 = step[i].iter().map(|a| a * a).sum::<f64>().sqrt();
            let nj: f64 = step[j].iter().map(|a| a * a).sum::<f64>().sqrt();
            assert!(
                (dot / (ni * nj)).abs() < 0.87,
                "signatures {i} and {j} align"
            );
        }
    }
    let signatures = Signatures {
        length,
        channels: 4,
        dt: 0.01,
        step,
        source: "noise-free step responses".into(),
    };
    // Thresholds: the GLR statistic's maxima on further fault-free runs.
    let calibration = TestCalibration::Standardized(standardizer.clone());
    let mut glr = Glr::new(standardizer.clone(), test.glr);
    let mut stat = [0.0; 4];
    let block = 2000;
    let mut maxima = vec![vec![]; 4];
    for _ in 0..100 {
        let mut m = [f64::NEG_INFINITY; 4];
        for k in 0..block {
            glr.step(k, &plant.step(Some(&mut rng), &[0.0; 4]), &mut stat);
            if k >= 500 {
                for c in 0..4 {
                    m[c] = m[c].max(stat[c]);
                }
            }
        }
        glr.reset();
        for c in 0..4 {
            maxima[c].push(m[c]);
        }
    }
    let threshold: Vec<f64> = maxima
        .iter()
        .map(|m| Gumbel::fit(m, 1500.0).unwrap().threshold(1e-5))
        .collect();
    let mut core = DetectorCore::new(CoreParts {
        test: test.clone(),
        calibration,
        standardizer,
        rules: vec![AlarmRule {
            threshold,
            release: test.glr.release,
            debounce: 1,
        }],
        levels: vec![],
        signatures: Some(signatures),
        isolation,
        settle: 500,
        model_channels: vec![],
    })
    .unwrap();
    let onset = 1000;
    let mut out = vec![];
    for trial in 0..40 {
        let sensor = trial % 4;
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + trial as u64);
        let mut p = Linear::new();
        core.reset();
        let mut diagnosis = None;
        for k in 0..onset + 300 {
            let mut f = [0.0; 4];
            if k >= onset {
                f[sensor] = size;
            }
            let alarms = core.step(&p.step(Some(&mut rng), &f));
            if let Some(d) = alarms.diagnosis {
                assert!(k > onset, "trial {trial}: a diagnosis before the fault");
                diagnosis.get_or_insert(d);
            }
        }
        let d = diagnosis.unwrap_or_else(|| panic!("trial {trial}: no diagnosis"));
        out.push((sensor, d));
    }
    out
}

#[test]
fn the_hypothesis_fit_isolates_and_sizes_a_step_on_a_linear_plant() {
    // Steps of 1.0, ten times the sensor noise, fitted over the default
    // 50-sample window: the size estimate's spread is about 2.5 % with a
    // level reference before the onset, so 10 % is a wide margin. A trend
    // reference extrapolates a fitted line over the window, which costs
    // variance; with the default 300-sample reference it does as well.
    let level = IsolationSettings {
        reference: Reference::Level,
        ..IsolationSettings::default()
    };
    // The default: a trend reference of 300 samples.
    let trend = IsolationSettings::default();
    let size = 1.0;
    for isolation in [level, trend] {
        let trials = isolation_trials(isolation, size);
        let mut sq = 0.0;
        for (trial, (sensor, d)) in trials.iter().enumerate() {
            assert_eq!(d.sensor, Some(*sensor), "trial {trial}: {d:?}");
            let e = d.size / size - 1.0;
            assert!(e.abs() < 0.10, "trial {trial}: size {} for {size}", d.size);
            sq += e * e;
        }
        let rms = (sq / trials.len() as f64).sqrt();
        eprintln!("isolation {}: rms size error {rms:.3}", isolation.reference);
        assert!(
            rms < 0.05,
            "{}: rms size error {rms:.3}",
            isolation.reference
        );
    }
}

#[test]
fn a_test_rewound_to_a_saved_state_and_fed_the_same_samples_gives_the_same_bits() {
    // What accommodation with verification relies on: GLR (every
    // reference), CUSUM and several tests side by side, on coloured
    // residuals through a prewhitening filter.
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let channels = 3;
    let std = Standardizer::new(
        (0..channels)
            .map(|c| uio_fdi::detection::standardize::ChannelStandardizer {
                mean: 0.1 * c as f64,
                std: 1.0 + c as f64,
                ar: vec![0.5, -0.2],
                innovation_std: 0.9,
                zero: false,
                lag1_before: 0.4,
            })
            .collect(),
    );
    let mut kinds: Vec<TestSettings> = [
        Reference::Level,
        Reference::Trend,
        Reference::Extrapolated,
        Reference::Drift,
    ]
    .iter()
    .map(|&reference| TestSettings {
        glr: GlrSettings {
            reference,
            reference_length: 40,
            max_length: 24,
            max_drift: if reference == Reference::Drift {
                0.05
            } else {
                0.0
            },
            ..GlrSettings::default()
        },
        ..TestSettings::of(TestKind::Glr)
    })
    .collect();
    kinds.push(TestSettings::of(TestKind::Cusum));
    kinds.push(TestSettings {
        channels: vec![uio_fdi::detection::ChannelTest {
            channels: vec![2],
            kind: TestKind::Cusum,
            cusum: CusumSettings::default(),
            glr: GlrSettings::default(),
        }],
        ..kinds[0].clone()
    });
    let samples: Vec<Vec<f64>> = (0..900)
        .map(|k| {
            (0..channels)
                .map(|c| normal(&mut rng) + if k > 500 { 0.8 * c as f64 } else { 0.0 })
                .collect()
        })
        .collect();
    for settings in &kinds {
        let cal = TestCalibration::Standardized(std.clone());
        let mut t = uio_fdi::detection::build_test(settings, &cal);
        let rewind = 200;
        t.allow_rewind(rewind);
        let mut stat = vec![0.0; channels];
        let (mut saved, saved_at) = (Vec::new(), 450);
        let mut first = Vec::new();
        for (k, r) in samples.iter().enumerate() {
            if k == saved_at {
                assert!(t.save_state(&mut saved), "{}", settings.label());
            }
            t.step(k, r, &mut stat);
            if k >= saved_at && k < saved_at + rewind {
                first.push(stat.clone());
            }
            if k + 1 == saved_at + rewind {
                // Back to the saved state, and the same samples again.
                let read = t.load_state(&saved);
                assert_eq!(read, saved.len(), "{}", settings.label());
                for (j, r) in samples[saved_at..=k].iter().enumerate() {
                    t.step(saved_at + j, r, &mut stat);
                    assert_eq!(stat, first[j], "{} at {}", settings.label(), saved_at + j);
                }
            }
        }
    }
}
