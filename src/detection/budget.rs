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

/// A generalized extreme-value law G(x) = exp(−(1 + ξ (x − μ)/σ)^(−1/ξ))
/// fitted to block maxima (Coles, *Statistical Modeling of Extreme
/// Values*, ch. 3): the Gumbel law is its ξ = 0 case; ξ > 0 is a heavier
/// tail (a Fréchet type), ξ < 0 a bounded one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gev {
    /// Location μ.
    pub location: f64,
    /// Scale σ (> 0).
    pub scale: f64,
    /// Shape ξ.
    pub shape: f64,
}

/// The smallest |ξ| treated as non-zero (below it, the Gumbel formulas).
const XI_ZERO: f64 = 1e-7;

impl Gev {
    /// The log-likelihood of maxima `x`; −∞ outside the support.
    pub fn log_likelihood(&self, x: &[f64]) -> f64 {
        let (mu, s, xi) = (self.location, self.scale, self.shape);
        if !(s > 0.0 && s.is_finite()) {
            return f64::NEG_INFINITY;
        }
        let mut l = -(x.len() as f64) * s.ln();
        for &v in x {
            let z = (v - mu) / s;
            if xi.abs() < XI_ZERO {
                l -= z + (-z).exp();
            } else {
                let t = 1.0 + xi * z;
                if t <= 0.0 {
                    return f64::NEG_INFINITY;
                }
                l -= (1.0 + 1.0 / xi) * t.ln() + t.powf(-1.0 / xi);
            }
        }
        l
    }

    /// P(M ≤ h).
    pub fn cdf(&self, h: f64) -> f64 {
        let z = (h - self.location) / self.scale;
        if self.shape.abs() < XI_ZERO {
            return (-(-z).exp()).exp();
        }
        let t = 1.0 + self.shape * z;
        if t <= 0.0 {
            return if self.shape > 0.0 { 0.0 } else { 1.0 };
        }
        (-t.powf(-1.0 / self.shape)).exp()
    }

    /// The level a block's maximum exceeds with probability `p`.
    pub fn quantile_exceeded(&self, p: f64) -> f64 {
        // −ln(1 − p), accurate for small p.
        let y = -(-p).ln_1p();
        if self.shape.abs() < XI_ZERO {
            return self.location - self.scale * y.ln();
        }
        self.location + self.scale / self.shape * (y.powf(-self.shape) - 1.0)
    }

    /// Maximum-likelihood fit (Nelder–Mead on μ, ln σ, ξ with ξ in
    /// [−0.5, 1], where the estimator is regular), started from the Gumbel
    /// fit `g`. `None` if it does not improve on or match the start.
    pub fn fit(x: &[f64], g: &Gumbel) -> Option<Gev> {
        let nll = |p: &[f64; 3]| {
            if !(-0.5..=1.0).contains(&p[2]) {
                return f64::INFINITY;
            }
            let g = Gev {
                location: p[0],
                scale: p[1].exp(),
                shape: p[2],
            };
            -g.log_likelihood(x)
        };
        let mut best: Option<([f64; 3], f64)> = None;
        for xi0 in [0.1, -0.1] {
            let start = [g.location, g.scale.ln(), xi0];
            let (p, f) = nelder_mead(&nll, start, [0.2 * g.scale, 0.2, 0.1]);
            if f.is_finite() && best.is_none_or(|(_, b)| f < b) {
                best = Some((p, f));
            }
        }
        let (p, _) = best?;
        Some(Gev {
            location: p[0],
            scale: p[1].exp(),
            shape: p[2],
        })
    }
}

/// Minimise `f` from `start` with initial steps `step` (Nelder–Mead,
/// standard coefficients); the best point and its value.
fn nelder_mead(f: &dyn Fn(&[f64; 3]) -> f64, start: [f64; 3], step: [f64; 3]) -> ([f64; 3], f64) {
    let mut pts: Vec<([f64; 3], f64)> = (0..4)
        .map(|i| {
            let mut p = start;
            if i > 0 {
                p[i - 1] += step[i - 1];
            }
            (p, f(&p))
        })
        .collect();
    for _ in 0..2000 {
        pts.sort_by(|a, b| a.1.total_cmp(&b.1));
        let spread = (pts[3].1 - pts[0].1).abs();
        if spread <= 1e-10 * (1.0 + pts[0].1.abs()) {
            break;
        }
        let mut c = [0.0; 3];
        for (p, _) in &pts[..3] {
            for k in 0..3 {
                c[k] += p[k] / 3.0;
            }
        }
        let along = |t: f64| -> [f64; 3] {
            let mut q = [0.0; 3];
            for k in 0..3 {
                q[k] = c[k] + t * (pts[3].0[k] - c[k]);
            }
            q
        };
        let r = along(-1.0);
        let fr = f(&r);
        if fr < pts[0].1 {
            let e = along(-2.0);
            let fe = f(&e);
            pts[3] = if fe < fr { (e, fe) } else { (r, fr) };
        } else if fr < pts[2].1 {
            pts[3] = (r, fr);
        } else {
            let k = along(if fr < pts[3].1 { -0.5 } else { 0.5 });
            let fk = f(&k);
            if fk < pts[3].1.min(fr) {
                pts[3] = (k, fk);
            } else {
                let best = pts[0].0;
                for (p, v) in pts.iter_mut().skip(1) {
                    for k in 0..3 {
                        p[k] = best[k] + 0.5 * (p[k] - best[k]);
                    }
                    *v = f(p);
                }
            }
        }
    }
    pts.sort_by(|a, b| a.1.total_cmp(&b.1));
    pts[0]
}

/// The Anderson–Darling statistic of sample `x` against the law `cdf`,
/// multiplied by Stephens' (1977) small-sample factor 1 + 0.2/√n for a
/// law whose two parameters were estimated from the sample.
pub fn anderson_darling(x: &[f64], cdf: impl Fn(f64) -> f64) -> f64 {
    let n = x.len();
    let mut u: Vec<f64> = x
        .iter()
        .map(|&v| cdf(v).clamp(1e-300, 1.0 - 1e-16))
        .collect();
    u.sort_by(f64::total_cmp);
    let nf = n as f64;
    let s: f64 = (0..n)
        .map(|i| (2.0 * i as f64 + 1.0) * (u[i].ln() + (1.0 - u[n - 1 - i]).ln()))
        .sum();
    (-nf - s / nf) * (1.0 + 0.2 / nf.sqrt())
}

/// Stephens' 5 % critical value of [`anderson_darling`] for the Gumbel
/// (extreme-value) law with both parameters estimated.
pub const AD_CRITICAL_5: f64 = 0.757;

/// The χ²₁ 5 % point: a likelihood-ratio statistic of the GEV against the
/// Gumbel law above it rejects ξ = 0.
pub const LR_CRITICAL_5: f64 = 3.841;

/// How well the Gumbel law describes a channel's block maxima, and what the
/// threshold was then set by.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TailCheck {
    /// Blocks fitted.
    pub blocks: usize,
    /// 2 (ℓ_GEV − ℓ_Gumbel): against χ²₁, [`LR_CRITICAL_5`].
    pub likelihood_ratio: f64,
    /// The fitted GEV's shape ξ.
    pub shape: f64,
    /// The Anderson–Darling statistic of the maxima under the Gumbel fit,
    /// against [`AD_CRITICAL_5`].
    pub anderson_darling: f64,
    /// Both checks pass: the Gumbel threshold is used as it is.
    pub gumbel_holds: bool,
}

/// The tail of one channel's block maxima: the Gumbel fit, the GEV fit
/// that checks it, and the maxima's order statistics, which bound any
/// threshold from below when the Gumbel law does not hold.
#[derive(Debug, Clone, PartialEq)]
pub struct Tail {
    /// The Gumbel fit.
    pub gumbel: Gumbel,
    /// The GEV fit, if it converged.
    pub gev: Option<Gev>,
    /// The check.
    pub check: TailCheck,
    /// The maxima, sorted in decreasing order.
    sorted: Vec<f64>,
}

/// What set a threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThresholdSource {
    /// The Gumbel law of the block maxima, which fits them.
    Gumbel,
    /// The GEV law (the Gumbel law does not fit, and the GEV's heavier tail
    /// gives the higher threshold).
    Gev,
    /// The maxima themselves: the Gumbel law does not fit, and the order
    /// statistic at the aimed rate (or the largest maximum, when the rate
    /// is beyond the data) is above both laws' thresholds.
    Empirical,
}

impl Tail {
    /// Fit and check the maxima `x` of blocks `block_s` long; `None` when
    /// the Gumbel fit is (no spread, too few maxima).
    pub fn fit(x: &[f64], block_s: f64) -> Option<Tail> {
        let gumbel = Gumbel::fit(x, block_s)?;
        let g0 = Gev {
            location: gumbel.location,
            scale: gumbel.scale,
            shape: 0.0,
        };
        let l0 = g0.log_likelihood(x);
        let gev = Gev::fit(x, &gumbel).filter(|g| g.log_likelihood(x) >= l0);
        let lr = gev.map_or(0.0, |g| 2.0 * (g.log_likelihood(x) - l0).max(0.0));
        let ad = anderson_darling(x, |h| g0.cdf(h));
        let mut sorted = x.to_vec();
        sorted.sort_by(|a, b| b.total_cmp(a));
        Some(Tail {
            check: TailCheck {
                blocks: x.len(),
                likelihood_ratio: lr,
                shape: gev.map_or(0.0, |g| g.shape),
                anderson_darling: ad,
                gumbel_holds: lr <= LR_CRITICAL_5 && ad <= AD_CRITICAL_5,
            },
            gumbel,
            gev,
            sorted,
        })
    }

    /// The threshold for an alarm rate of `rate` per second, and what set
    /// it: the Gumbel law where it holds; where it does not, the highest of
    /// the Gumbel law's, the GEV law's and the empirical one (the order
    /// statistic that `rate × time` blocks exceed, at least the largest
    /// maximum when that is under one block).
    pub fn threshold(&self, rate: f64) -> (f64, ThresholdSource) {
        let g = self.gumbel.threshold(rate);
        if self.check.gumbel_holds {
            return (g, ThresholdSource::Gumbel);
        }
        let p = rate * self.gumbel.block_s;
        let mut best = (g, ThresholdSource::Gumbel);
        if let Some(gev) = &self.gev {
            let h = gev.quantile_exceeded(p.min(0.5));
            if h.is_finite() && h > best.0 {
                best = (h, ThresholdSource::Gev);
            }
        }
        let k = (p * self.sorted.len() as f64).floor() as usize;
        let e = self.sorted[k.min(self.sorted.len() - 1)];
        if e > best.0 {
            best = (e, ThresholdSource::Empirical);
        }
        best
    }
}

/// Whether `alarms` counted in `hours` are consistent with a rate of at
/// most `budget` per hour: P(N ≥ alarms) ≥ 5 % for N ~ Poisson(budget ×
/// hours), i.e. the count is not significantly above the budget.
pub fn within_budget(alarms: u64, hours: f64, budget: f64) -> bool {
    if alarms == 0 {
        return true;
    }
    1.0 - poisson_cdf(alarms - 1, budget * hours) >= 0.05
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
