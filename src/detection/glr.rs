//! Windowed GLR test for a jump of unknown size at an unknown time
//! (Willsky & Jones 1976; Basseville & Nikiforov, ch. 2.4), on the
//! standardised, prewhitened residual z (white, unit variance under H0).
//!
//! For each candidate post-jump length L (a geometric grid 1, 2, 3, 4, 6,
//! 8, 11, 16, … up to `max_length`), the jump would have happened at
//! j = k − L + 1. A reference is fitted on the P = `reference_length`
//! samples before j and extrapolated over [j, k]; the jump estimate δ̂ is
//! the mean of z over [j, k] minus the reference there, and the statistic
//! is δ̂² / Var(δ̂), a χ²₁ variable under H0 (twice the log-likelihood
//! ratio). The test's statistic is the largest over the grid.
//!
//! - `level`: the reference is the mean m over [j − P, j): Var(δ̂) = 1/L + 1/P.
//! - `trend`: a straight line through the means m_A, m_B of the older and
//!   newer halves of the reference segment, extrapolated to the centre of
//!   [j, k]. A slow drift (a rate disturbance moving q gradually, model
//!   error correlated with the trajectory) is then not taken for a jump;
//!   Var(δ̂) = 1/L + ((1 + c)² + c²)/(P/2) with c the extrapolation
//!   distance in half-segment lengths.
//!
//! Sums come from running prefix sums of z in a ring buffer, so each
//! candidate costs O(1) and a sample O(grid size) per channel.

use super::{GlrSettings, Reference, ResidualTest, Standardizer};

/// The candidate post-jump lengths up to `max`: a geometric grid of ratio
/// about √2, always including 1 and `max`.
pub fn length_grid(max: usize) -> Vec<usize> {
    let mut v = vec![];
    let mut x = 1.0f64;
    while (x.round() as usize) < max {
        let l = x.round() as usize;
        if v.last() != Some(&l) {
            v.push(l);
        }
        x *= std::f64::consts::SQRT_2;
    }
    if v.last() != Some(&max) {
        v.push(max);
    }
    v
}

/// Per channel: prefix sums C(i) = Σ_{m ≤ i} z_m of the last samples.
#[derive(Debug, Clone)]
struct Prefix {
    buf: Vec<f64>,
    total: f64,
}

/// The GLR test during a run.
#[derive(Debug, Clone)]
pub struct Glr {
    standardizer: Standardizer,
    reference: Reference,
    p: usize,
    grid: Vec<usize>,
    /// Per grid entry: 1 / Var(δ̂) (the same for every channel and sample).
    inv_var: Vec<f64>,
    /// Per grid entry (trend): the extrapolation factor c.
    extrapolation: Vec<f64>,
    cap: usize,
    seen: usize,
    prefix: Vec<Prefix>,
    best_length: Vec<usize>,
    z: Vec<f64>,
}

impl Glr {
    /// A fresh test on residuals standardised by `standardizer`.
    pub fn new(standardizer: Standardizer, s: GlrSettings) -> Self {
        let c = standardizer.len();
        let grid = length_grid(s.max_length);
        let p = s.reference_length;
        let half = (p / 2) as f64;
        let extrapolation: Vec<f64> = grid
            .iter()
            .map(|&l| {
                // From the centre of the newer half (j − P/4 − ½) to the
                // centre of the post segment (j + (L − 1)/2), in half lengths.
                ((l as f64 - 1.0) / 2.0 + half / 2.0 + 0.5) / half
            })
            .collect();
        let inv_var = grid
            .iter()
            .zip(&extrapolation)
            .map(|(&l, &cx)| {
                let var = match s.reference {
                    Reference::Level => 1.0 / l as f64 + 1.0 / p as f64,
                    Reference::Trend => 1.0 / l as f64 + ((1.0 + cx).powi(2) + cx * cx) / half,
                };
                1.0 / var
            })
            .collect();
        let cap = p + s.max_length + 1;
        Self {
            standardizer,
            reference: s.reference,
            p,
            cap,
            seen: 0,
            prefix: (0..c)
                .map(|_| Prefix {
                    buf: vec![0.0; cap],
                    total: 0.0,
                })
                .collect(),
            best_length: vec![0; c],
            z: vec![0.0; c],
            grid,
            inv_var,
            extrapolation,
        }
    }

    /// The statistic of one channel after its prefix sums were updated.
    fn channel_stat(&self, c: usize) -> (f64, usize) {
        let pre = &self.prefix[c];
        let k = self.seen - 1; // index of the newest sample
        // C(i) for absolute index i (i ≥ k + 1 − cap); C(−1) = 0.
        let at = |i: isize| -> f64 {
            if i < 0 {
                0.0
            } else {
                pre.buf[i as usize % self.cap]
            }
        };
        let kk = k as isize;
        let mut best = (0.0, 0);
        for (g, &l) in self.grid.iter().enumerate() {
            let j = kk - l as isize + 1;
            if j - (self.p as isize) < 0 {
                break;
            }
            let post = (at(kk) - at(j - 1)) / l as f64;
            let delta = match self.reference {
                Reference::Level => {
                    post - (at(j - 1) - at(j - 1 - self.p as isize)) / self.p as f64
                }
                Reference::Trend => {
                    let h = (self.p / 2) as isize;
                    let mb = (at(j - 1) - at(j - 1 - h)) / h as f64;
                    let ma = (at(j - 1 - h) - at(j - 1 - 2 * h)) / h as f64;
                    post - mb - (mb - ma) * self.extrapolation[g]
                }
            };
            let s = delta * delta * self.inv_var[g];
            if s > best.0 {
                best = (s, l);
            }
        }
        best
    }
}

impl ResidualTest for Glr {
    fn channels(&self) -> usize {
        self.prefix.len()
    }

    fn reset(&mut self) {
        self.standardizer.reset();
        self.seen = 0;
        for p in &mut self.prefix {
            p.buf.fill(0.0);
            p.total = 0.0;
        }
        self.best_length.fill(0);
    }

    fn step(&mut self, _k: usize, r: &[f64], stat: &mut [f64]) {
        self.standardizer.whiten(r, &mut self.z);
        let slot = self.seen % self.cap;
        self.seen += 1;
        #[allow(clippy::needless_range_loop)] // c indexes prefix, z, stat and the standardiser
        for c in 0..r.len() {
            let p = &mut self.prefix[c];
            p.total += self.z[c];
            p.buf[slot] = p.total;
            if self.standardizer.channels[c].zero {
                stat[c] = 0.0;
                continue;
            }
            let (s, l) = self.channel_stat(c);
            stat[c] = s;
            self.best_length[c] = l;
        }
    }

    fn change_age(&self, c: usize) -> Option<usize> {
        let l = self.best_length[c];
        (l > 0).then(|| l - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detection::standardize::{ChannelStandardizer, Standardizer};

    pub(crate) fn unit() -> Standardizer {
        Standardizer::new(vec![ChannelStandardizer {
            mean: 0.0,
            std: 1.0,
            ar: vec![],
            innovation_std: 1.0,
            zero: false,
            lag1_before: 0.0,
        }])
    }

    #[test]
    fn the_grid_is_geometric() {
        assert_eq!(length_grid(16), vec![1, 2, 3, 4, 6, 8, 11, 16]);
        assert_eq!(length_grid(1), vec![1]);
        assert_eq!(*length_grid(128).last().unwrap(), 128);
    }

    #[test]
    fn a_noise_free_step_gives_its_exact_statistic() {
        // z = 0 then 2 from sample 200: at L post samples (on the grid),
        // level reference, δ̂ = 2 and the statistic is 4 / (1/L + 1/P).
        let s = GlrSettings {
            reference: Reference::Level,
            reference_length: 100,
            max_length: 64,
            release: 0.5,
        };
        let mut g = Glr::new(unit(), s);
        let mut stat = [0.0];
        for k in 0..200 {
            g.step(k, &[0.0], &mut stat);
            assert_eq!(stat[0], 0.0);
        }
        for k in 200..216 {
            g.step(k, &[2.0], &mut stat);
        }
        // 16 post samples: the best candidate is the true onset.
        let want = 4.0 / (1.0 / 16.0 + 1.0 / 100.0);
        assert!((stat[0] - want).abs() < 1e-9, "{} vs {want}", stat[0]);
        assert_eq!(g.change_age(0), Some(15));
    }

    #[test]
    fn the_trend_reference_ignores_a_ramp_the_level_reference_sees() {
        for (reference, alarms) in [(Reference::Level, true), (Reference::Trend, false)] {
            let mut g = Glr::new(
                unit(),
                GlrSettings {
                    reference,
                    ..GlrSettings::default()
                },
            );
            let mut stat = [0.0];
            let mut peak = 0.0f64;
            for k in 0..600 {
                let z = if k < 300 {
                    0.0
                } else {
                    0.02 * (k - 300) as f64
                };
                g.step(k, &[z], &mut stat);
                peak = peak.max(stat[0]);
            }
            assert_eq!(peak > 25.0, alarms, "{reference}: peak {peak}");
        }
    }
}
