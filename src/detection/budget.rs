//! Thresholds from a false-alarm budget, and rates with confidence bounds.
//!
//! A test's statistic is run without alarms over fault-free calibration
//! data cut into blocks of length L (runs, or pieces of a recorded log);
//! the maximum M of each block is recorded. For a threshold h, alarms are
//! rare and roughly Poisson with rate λ(h), so P(M ≤ h) = exp(−λ(h) L).
//! A Gumbel law P(M ≤ h) = exp(−exp(−(h − μ)/β)), fitted to the maxima by
//! maximum likelihood, then gives λ(h) = exp(−(h − μ)/β) / L, and the
//! threshold for a rate R is h = μ − β ln(R L). With at least 10/R of
//! calibration time the fitted quantile lies inside the data (about ten
//! blocks exceed it); with less it is an extrapolation, and said so.

use serde::{Deserialize, Serialize};

/// A Gumbel law fitted to block maxima.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gumbel {
    /// Location μ.
    pub location: f64,
    /// Scale β (> 0).
    pub scale: f64,
    /// Block length L (s).
    pub block_s: f64,
    /// Number of blocks fitted.
    pub blocks: usize,
}

impl Gumbel {
    /// Maximum-likelihood fit to block maxima `x` of blocks `block_s` long.
    /// `None` when the maxima carry no spread (all equal, fewer than 3, or
    /// not finite).
    pub fn fit(x: &[f64], block_s: f64) -> Option<Gumbel> {
        let n = x.len();
        if n < 3 || x.iter().any(|v| !v.is_finite()) || block_s.is_nan() || block_s <= 0.0 {
            return None;
        }
        let mean = x.iter().sum::<f64>() / n as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let sd = var.sqrt();
        if sd.is_nan() || sd <= 1e-12 * mean.abs().max(1e-300) {
            return None;
        }
        let top = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // The ML equation for β: g(β) = β − x̄ + Σ x e^{−x/β} / Σ e^{−x/β} = 0,
        // increasing in β; shifted by the maximum for stability.
        let g = |b: f64| {
            let (mut sw, mut swx) = (0.0, 0.0);
            for v in x {
                let w = (-(v - top) / b).exp();
                sw += w;
                swx += w * v;
            }
            b - mean + swx / sw
        };
        let (mut lo, mut hi) = (1e-6 * sd, 10.0 * sd);
        if g(lo) > 0.0 || g(hi) < 0.0 {
            return None;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if g(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let beta = 0.5 * (lo + hi);
        let s = x.iter().map(|v| (-(v - top) / beta).exp()).sum::<f64>() / n as f64;
        let location = top - beta * s.ln();
        Some(Gumbel {
            location,
            scale: beta,
            block_s,
            blocks: n,
        })
    }

    /// The threshold whose alarm rate is `rate` (per second).
    pub fn threshold(&self, rate: f64) -> f64 {
        self.location - self.scale * (rate * self.block_s).ln()
    }

    /// The alarm rate (per second) of threshold h.
    pub fn rate(&self, h: f64) -> f64 {
        (-(h - self.location) / self.scale).exp() / self.block_s
    }
}

/// P(N ≤ n) for N ~ Poisson(mu).
pub fn poisson_cdf(n: u64, mu: f64) -> f64 {
    if mu <= 0.0 {
        return 1.0;
    }
    // Sum in log space, term by term.
    let mut total = 0.0;
    let mut ln_term = -mu; // i = 0
    for i in 0..=n {
        if i > 0 {
            ln_term += mu.ln() - (i as f64).ln();
        }
        total += ln_term.exp();
    }
    total.min(1.0)
}

/// The one-sided upper confidence bound on a Poisson rate: the μ with
/// P(N ≤ n; μ) = 1 − `confidence`, divided by the observed time.
pub fn poisson_upper(events: u64, time: f64, confidence: f64) -> f64 {
    if time.is_nan() || time <= 0.0 {
        return f64::INFINITY;
    }
    let alpha = 1.0 - confidence;
    let (mut lo, mut hi) = (
        0.0,
        events as f64 + 10.0 * (events as f64 + 1.0).sqrt() + 10.0,
    );
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if poisson_cdf(events, mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi) / time
}

/// A false-alarm rate measured on held-out runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasuredRate {
    /// Alarm starts counted.
    pub alarms: u64,
    /// Time observed (h).
    pub hours: f64,
    /// Alarms per hour.
    pub per_hour: f64,
    /// One-sided 95 % Poisson upper bound (per hour).
    pub upper_95_per_hour: f64,
}

impl MeasuredRate {
    /// The rate of `alarms` in `seconds`.
    pub fn new(alarms: u64, seconds: f64) -> Self {
        let hours = seconds / 3600.0;
        Self {
            alarms,
            hours,
            per_hour: if hours > 0.0 {
                alarms as f64 / hours
            } else {
                0.0
            },
            upper_95_per_hour: poisson_upper(alarms, hours, 0.95),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn gumbel_fit_recovers_its_parameters() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(3);
        let (mu, beta) = (7.0, 1.3);
        let x: Vec<f64> = (0..20_000)
            .map(|_| {
                let u: f64 = rng.random::<f64>().max(1e-300);
                mu - beta * (-u.ln()).ln()
            })
            .collect();
        let g = Gumbel::fit(&x, 60.0).unwrap();
        assert!((g.location - mu).abs() < 0.03, "{g:?}");
        assert!((g.scale - beta).abs() < 0.03, "{g:?}");
        // Round trip between rate and threshold.
        let h = g.threshold(1.0 / 3600.0);
        assert!((g.rate(h) * 3600.0 - 1.0).abs() < 1e-12);
        assert!(Gumbel::fit(&[1.0, 1.0, 1.0], 1.0).is_none());
    }

    #[test]
    fn poisson_bounds_are_the_textbook_ones() {
        // 0 events: upper 95 % bound ln 20 = 2.996 per observed unit.
        assert!((poisson_upper(0, 1.0, 0.95) - 20f64.ln()).abs() < 1e-6);
        // 10 events: 17.00 (one-sided 95 %, Garwood).
        assert!((poisson_upper(10, 1.0, 0.95) - 16.962).abs() < 0.01);
        assert!((poisson_cdf(3, 2.0) - 0.857_123).abs() < 1e-5);
        let m = MeasuredRate::new(2, 7200.0);
        assert_eq!(m.per_hour, 1.0);
        assert!(m.upper_95_per_hour > 1.0);
    }
}
