//! How well can *any* test tell a sensor step from a rate disturbance on
//! the kinematic residual?
//!
//! Under the paper's B_d a rate disturbance d moves a joint angle without
//! moving its rate sensor, exactly as a q-sensor step does in one sample:
//! both live only in q − ∫dq, the kinematic residual, which is white with
//! the q sensor's σ. A detector that must stay quiet during such
//! disturbances (the issue's 0.1 alarms per minute) must take "no fault,
//! a rate disturbance has just started" as its null hypothesis, and all it
//! can use is that the disturbance is no faster than some bound b.
//!
//! For a step of δ observed for L samples this prints the noise-free
//! separation λ(L) = min ‖x − (α + s·max(0, t − τ))‖² / σ² over a constant
//! α, any start τ and any rate |s| ≤ b: twice the log-likelihood ratio
//! between the step and the disturbance that mimics it best. The GLR
//! statistic of the step has mean λ + 1 at its best, so where λ(L) is below
//! the threshold a 1-per-hour test needs, most runs are not detected L
//! samples after the onset, by any test. A column with b = 0 (no
//! disturbance: a plain level change) is printed for comparison.
//!
//! It then says what that costs a detector that holds a drift to the same
//! standard as noise (the GLR's `drift` reference with `drift_weight` 1):
//! raising `budget` false alarms per hour with one decision per sample
//! needs a per-sample false-alarm probability p = budget·dt/3600, so at
//! least the threshold h = Φ⁻¹(1 − p/2)² on a χ²₁ statistic, and a step is
//! then still undetected L samples after its onset with probability at
//! least Φ(√h − √λ(L)). The rest is generous to the detector (no slow
//! drift in the residual, one kink, the onset known, no search over
//! candidates), so the detection probability is an upper bound and the
//! mean delay a lower one, for such a detector. A detector may do better
//! by spending part of its budget on disturbances: they act for seconds,
//! noise for hours, so a threshold on the step-against-drift separation
//! can be lower than on the step-against-noise one (`drift_weight` > 1).
//!
//! Usage: `cargo run --release --example step_against_drift -- [step σ
//! max_rate dt [budget]]` (defaults: the paper scenario's f1: 0.2 rad, σ
//! 0.1 rad, its assumed d1 of 0.25 rad/s, 0.01 s, 1 per hour).

use std::process::ExitCode;

/// Post-onset lengths (samples) the table shows.
const SHOWN: [usize; 14] = [2, 4, 6, 8, 12, 16, 20, 24, 32, 48, 64, 96, 128, 192];
/// Samples before the onset in the window; long enough that a longer one
/// changes nothing (the best mimic is local).
const BEFORE: usize = 400;
/// Detection horizon of the evaluation (`evaluate`'s 5 s).
const HORIZON_S: f64 = 5.0;
/// The delay the issue asks f1 to be detected within, on average.
const TARGET_S: f64 = 0.2;

/// min over α and |s| ≤ b of Σ (x_t − α − s h_t)² for one hinge h, from
/// the window's sums.
fn fit(sums: &Sums, b: f64) -> f64 {
    let n = sums.n;
    // With α eliminated, the residual is quadratic in s: the unconstrained
    // minimum, clamped to the bound, is the constrained one.
    let (chh, chx) = (sums.hh - sums.h * sums.h / n, sums.hx - sums.h * sums.x / n);
    let s = if chh > 0.0 {
        (chx / chh).clamp(-b, b)
    } else {
        0.0
    };
    let cxx = sums.xx - sums.x * sums.x / n;
    cxx - 2.0 * s * chx + s * s * chh
}

/// Sums of a window's data x and hinge h.
struct Sums {
    n: f64,
    x: f64,
    xx: f64,
    h: f64,
    hh: f64,
    hx: f64,
}

/// λ(L) for a unit-σ step of `delta` against disturbances of rate ≤ `b`
/// per sample.
fn separation(delta: f64, b: f64, l: usize) -> f64 {
    let n = BEFORE + l;
    let x = |t: usize| if t < BEFORE { 0.0 } else { delta };
    let (sx, sxx) = (delta * l as f64, delta * delta * l as f64);
    let flat = Sums {
        n: n as f64,
        x: sx,
        xx: sxx,
        h: 0.0,
        hh: 0.0,
        hx: 0.0,
    };
    let mut best = fit(&flat, 0.0);
    if b > 0.0 {
        for tau in 0..n - 1 {
            let mut w = Sums {
                h: 0.0,
                hh: 0.0,
                hx: 0.0,
                ..flat
            };
            for t in tau + 1..n {
                let h = (t - tau) as f64;
                w.h += h;
                w.hh += h * h;
                w.hx += h * x(t);
            }
            best = best.min(fit(&w, b));
        }
    }
    best
}

/// Φ, the standard normal distribution function (erfc by the Chebyshev
/// fit of Numerical Recipes' `erfcc`, relative error below 1.2e-7).
fn phi(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.26551223
        + t * (1.00002368
            + t * (0.37409196
                + t * (0.09678418
                    + t * (-0.18628806
                        + t * (0.27886807
                            + t * (-1.13520398
                                + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))));
    let erfc = t * poly.exp();
    if x >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// The upper-tail quantile: x with 1 − Φ(x) = q, by bisection.
fn upper_quantile(q: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 40.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if 1.0 - phi(mid) > q {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

fn parse(args: &[String]) -> Result<[f64; 5], String> {
    let mut v = [0.2, 0.1, 0.25, 0.01, 1.0];
    if args.is_empty() {
        return Ok(v);
    }
    if args.len() != 4 && args.len() != 5 {
        return Err(format!(
            "expected 4 or 5 numbers (step σ max_rate dt [budget]), got {}",
            args.len()
        ));
    }
    let names = ["step", "σ", "max_rate", "dt", "budget"];
    for (i, a) in args.iter().enumerate() {
        let x: f64 = a
            .parse()
            .map_err(|_| format!("{}: `{a}` is not a number", names[i]))?;
        let ok = x.is_finite() && if i == 2 { x >= 0.0 } else { x > 0.0 };
        if !ok {
            return Err(format!("{}: {a} is out of range", names[i]));
        }
        v[i] = x;
    }
    if v[3] > 1.0 || v[0] / v[1] > 1e3 {
        return Err("dt above 1 s or a step above 1000 σ: not a case this bound is for".into());
    }
    Ok(v)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [step, sigma, rate, dt, budget] = match parse(&args) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let (delta, b) = (step / sigma, rate * dt / sigma);
    println!(
        "step {step} (δ = {delta:.3} σ), disturbance rate ≤ {rate} per s (b = {b:.4} σ per sample), dt {dt} s"
    );
    let p = budget * dt / 3600.0;
    let h = upper_quantile(p / 2.0).powi(2);
    println!(
        "{budget} false alarms per hour: per-sample probability {p:.2e}, threshold at least {h:.1}"
    );
    // λ only grows as more of the step is seen once taken at its best so
    // far (a detector that has alarmed stays alarmed).
    let horizon = (HORIZON_S / dt).round() as usize;
    let mut lambda = Vec::with_capacity(horizon);
    let mut best = 0.0f64;
    for l in 1..=horizon {
        best = best.max(separation(delta, b, l));
        lambda.push(best);
    }
    println!(
        "{:>6} {:>7} {:>17} {:>10} {:>16}",
        "L", "t (s)", "λ vs disturbance", "λ, b = 0", "P(detected) ≤ *"
    );
    let undetected = |lam: f64| phi(h.sqrt() - lam.sqrt());
    for l in SHOWN.into_iter().filter(|&l| l <= horizon) {
        println!(
            "{l:>6} {:>7.2} {:>17.1} {:>10.1} {:>16.3}",
            l as f64 * dt,
            lambda[l - 1],
            separation(delta, 0.0, l),
            1.0 - undetected(lambda[l - 1])
        );
    }
    // Mean delay over the runs detected within the horizon: Σ_k (P(not
    // by k) − P(not by horizon)) dt / P(by horizon).
    let last = undetected(lambda[horizon - 1]);
    let within = 1.0 - last;
    let mean: f64 = lambda
        .iter()
        .map(|&lam| undetected(lam) - last)
        .sum::<f64>()
        * dt
        / within;
    let target = ((TARGET_S / dt).round() as usize).clamp(1, horizon);
    println!(
        "* holding drifts to the noise threshold: within {HORIZON_S} s detected ≤ {within:.3}, mean delay ≥ {mean:.2} s; within {TARGET_S} s detected ≤ {:.3}",
        1.0 - undetected(lambda[target - 1])
    );
    ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_disturbances_the_separation_is_the_level_test_s() {
        // Constant fitted over the whole window: δ² · P L / (P + L).
        let l = 16;
        let want = 4.0 * (BEFORE * l) as f64 / (BEFORE + l) as f64;
        assert!((separation(2.0, 0.0, l) - want).abs() < 1e-9);
    }

    #[test]
    fn phi_and_its_quantile_agree_with_tabulated_values() {
        assert!((phi(1.959964) - 0.975).abs() < 1e-6);
        assert!((phi(-3.0) - 0.0013499).abs() < 1e-6);
        assert!((upper_quantile(1e-6) - 4.753424).abs() < 1e-4);
    }

    #[test]
    fn a_disturbance_can_only_lower_it_and_more_so_when_faster() {
        for l in [4, 16, 48] {
            let (none, slow, fast) = (
                separation(2.0, 0.0, l),
                separation(2.0, 0.01, l),
                separation(2.0, 0.05, l),
            );
            assert!(fast < slow && slow < none, "L {l}: {fast} {slow} {none}");
        }
    }
}
