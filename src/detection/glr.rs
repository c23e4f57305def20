//! Windowed GLR test for a jump of unknown size at an unknown time
//! (Willsky & Jones 1976; Basseville & Nikiforov, ch. 2.4), on the
//! standardised, prewhitened residual z (white, unit variance under H0).
//!
//! For each candidate post-jump length L (a geometric grid 1, 2, 3, 4, 6,
//! 8, 11, 16, … up to `max_length`), the jump would have happened between
//! samples j − 1 and j, j = k − L + 1. A reference is fitted on the
//! P = `reference_length` samples before j; the jump estimate δ̂ compares
//! the signal just after j with the reference's value there, and the
//! statistic is δ̂² / Var(δ̂), a χ²₁ variable under H0 (twice the
//! log-likelihood ratio). The test's statistic is the largest over the grid.
//!
//! - `level`: the reference is the mean m over [j − P, j) and δ̂ the mean
//!   over [j, k] minus m: Var(δ̂) = 1/L + 1/P.
//! - `extrapolated`: a straight line through the means m_A, m_B of the older and
//!   newer halves of the reference segment, extrapolated to the centre of
//!   [j, k]; δ̂ is the mean over [j, k] minus the line there. A steady
//!   drift (trajectory-correlated model error, a slow disturbance) is not
//!   taken for a jump; Var(δ̂) = 1/L + ((1 + c)² + c²)/(P/2) with c the
//!   extrapolation distance in half-segment lengths. A drift that *starts*
//!   abruptly bends the line, and over long windows the bend looks like a
//!   jump: a ramp reaching f in 100 samples peaks at 2.4 f² against 14 f²
//!   for a step of f.
//! - `trend`: a line on each side of j, and δ̂ the gap between them at
//!   j − ½: the post-jump line's value there minus the reference line's.
//!   A drift, even one that starts abruptly (a rate disturbance setting q
//!   moving), bends the signal but does not break it, so it is not taken
//!   for a jump (that ramp peaks at 0.5 f² against 11 f² for the step).
//!   Each line goes through the means of its segment's two halves (equal
//!   halves; the middle sample of an odd segment is left out): a line's
//!   value u half-spacings past its older half's centre has variance
//!   ((1 − u)² + u²)/a for halves of a samples, which gives
//!   Var(δ̂) = 5/P + ((1 − u′)² + u′²)/a′ with u′ = −a′/(2(L − a′)),
//!   a′ = ⌊L/2⌋ (5/L for even L). A line needs two samples: L = 1 is
//!   skipped. The price is variance: short jumps and responses that fade
//!   (an EKF's innovation after a sensor step) are seen later or not at
//!   all.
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

/// One candidate post-jump length L with everything about it that does
/// not change from sample to sample.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// L.
    l: usize,
    /// 1 / L.
    inv_l: f64,
    /// 1 / Var(δ̂) (the same for every channel and sample).
    inv_var: f64,
    /// Extrapolated reference: the factor that carries the reference line
    /// to the centre of the post segment.
    ext: f64,
    /// Trend reference: the post halves' length a = ⌊L/2⌋, its inverse,
    /// and the position u of j − ½ in spacings of the post line.
    a: usize,
    inv_a: f64,
    u: f64,
}

/// The GLR test during a run.
#[derive(Debug, Clone)]
pub struct Glr {
    standardizer: Standardizer,
    reference: Reference,
    p: usize,
    candidates: Vec<Candidate>,
    /// Ring positions are `i & mask` (the ring's length is a power of two).
    mask: usize,
    seen: usize,
    /// Prefix sums, row-major samples × channels: the row at ring position
    /// i holds C(i − 1) = Σ_{m < i} z_m, so that position 0 starts as
    /// C(−1) = 0 and no row needs a special case. A row per sample, so that
    /// the channels of one candidate are computed side by side.
    buf: Vec<f64>,
    /// The running sum per channel.
    total: Vec<f64>,
    z: Vec<f64>,
}

impl Glr {
    /// A fresh test on residuals standardised by `standardizer`.
    pub fn new(standardizer: Standardizer, s: GlrSettings) -> Self {
        let c = standardizer.len();
        let p = s.reference_length;
        let half = (p / 2) as f64;
        let candidates = length_grid(s.max_length)
            .into_iter()
            .filter(|&l| s.reference != Reference::Trend || l >= 2)
            .map(|l| {
                // From the centre of the newer half (j − P/4 − ½) to the
                // centre of the post segment (j + (L − 1)/2), in half lengths.
                let ext = ((l as f64 - 1.0) / 2.0 + half / 2.0 + 0.5) / half;
                let a = l / 2;
                let u = -(a as f64) / (2.0 * (l - a) as f64);
                let var = match s.reference {
                    Reference::Level => 1.0 / l as f64 + 1.0 / p as f64,
                    Reference::Extrapolated => {
                        1.0 / l as f64 + ((1.0 + ext).powi(2) + ext * ext) / half
                    }
                    Reference::Trend => 5.0 / p as f64 + ((1.0 - u).powi(2) + u * u) / a as f64,
                };
                Candidate {
                    l,
                    inv_l: 1.0 / l as f64,
                    inv_var: 1.0 / var,
                    ext,
                    a,
                    inv_a: 1.0 / a as f64,
                    u,
                }
            })
            .collect();
        // A power of two, so that ring positions are a mask, not a division;
        // one more row than the oldest sum a candidate reads, so that the
        // row of C(−1) is overwritten only once no candidate needs it.
        let cap = (p + s.max_length + 1).next_power_of_two();
        Self {
            standardizer,
            reference: s.reference,
            p,
            candidates,
            mask: cap - 1,
            seen: 0,
            buf: vec![0.0; cap * c],
            total: vec![0.0; c],
            z: vec![0.0; c],
        }
    }
}

/// Channels computed side by side by [`Glr::chunk`].
const LANES: usize = 4;

impl Glr {
    /// The statistic of channels `c0 .. c0 + N` at ring position `i` (the
    /// newest sum's): the largest over the candidates of δ̂² / Var(δ̂).
    #[inline(always)]
    fn chunk<const N: usize>(&self, i: usize, c0: usize) -> [f64; N] {
        let nc = self.total.len();
        let (buf, mask, p) = (&self.buf, self.mask, self.p);
        let h = p / 2;
        let (inv_p, inv_h) = (1.0 / p as f64, 1.0 / h as f64);
        // C(i − 1 − back) of these channels: the row `back` positions
        // before the newest.
        let row = |back: usize| -> &[f64; N] {
            let at = ((i - back) & mask) * nc + c0;
            buf[at..at + N].try_into().expect("a chunk of N channels")
        };
        let now = row(0);
        let mut stat = [0.0f64; N];
        // The larger of the two, NaN left out as `f64::max` would (a
        // select the compiler turns into one max instruction).
        let mut keep = |c: usize, delta: f64, inv_var: f64| {
            let v = delta * delta * inv_var;
            stat[c] = if v > stat[c] { v } else { stat[c] };
        };
        // The candidates that have their history: the grid is increasing,
        // so once one lacks it no longer one has it. Jump at j = k − l + 1;
        // the reference needs j − p ≥ 0.
        let have = self.candidates.iter().take_while(|c| i >= c.l + p);
        match self.reference {
            Reference::Level => {
                for cand in have {
                    let l = cand.l;
                    let (aj, aj0) = (row(l), row(l + p));
                    for c in 0..N {
                        let delta = (now[c] - aj[c]) * cand.inv_l - (aj[c] - aj0[c]) * inv_p;
                        keep(c, delta, cand.inv_var);
                    }
                }
            }
            Reference::Extrapolated => {
                for cand in have {
                    let l = cand.l;
                    let (aj, aj0, ajh) = (row(l), row(l + p), row(l + h));
                    for c in 0..N {
                        let post = (now[c] - aj[c]) * cand.inv_l;
                        let mb = (aj[c] - ajh[c]) * inv_h;
                        let ma = (ajh[c] - aj0[c]) * inv_h;
                        let delta = post - mb - (mb - ma) * cand.ext;
                        keep(c, delta, cand.inv_var);
                    }
                }
            }
            Reference::Trend => {
                // Reference halves [j − p, j − h), [j − h, j): the line
                // through their means at j − ½ is 1.5 m_B − 0.5 m_A. Post
                // halves [j, j + a), (k − a, k]: with spacing D = l − a, the
                // line at j − ½ lies u = −a / (2D) spacings before the older
                // half's centre.
                for cand in have {
                    let (l, a) = (cand.l, cand.a);
                    let (aj, aj0, ajh) = (row(l), row(l + p), row(l + h));
                    let (aja, ajb) = (row(l - a), row(a));
                    for c in 0..N {
                        let ma = (ajh[c] - aj0[c]) * inv_h;
                        let mb = (aj[c] - ajh[c]) * inv_h;
                        let m1 = (aja[c] - aj[c]) * cand.inv_a;
                        let m2 = (now[c] - ajb[c]) * cand.inv_a;
                        let post = m1 + (m2 - m1) * cand.u;
                        let delta = post - (1.5 * mb - 0.5 * ma);
                        keep(c, delta, cand.inv_var);
                    }
                }
            }
        }
        stat
    }
}

impl ResidualTest for Glr {
    fn channels(&self) -> usize {
        self.total.len()
    }

    fn reset(&mut self) {
        self.standardizer.reset();
        self.seen = 0;
        self.buf.fill(0.0);
        self.total.fill(0.0);
    }

    fn step(&mut self, _k: usize, r: &[f64], stat: &mut [f64]) {
        self.standardizer.whiten(r, &mut self.z);
        let nc = self.total.len();
        for (t, z) in self.total.iter_mut().zip(&self.z) {
            *t += z;
        }
        // The newest sample is k = seen − 1; its sum C(k) goes to position k + 1.
        self.seen += 1;
        let i = self.seen;
        let mask = self.mask;
        let at = (i & mask) * nc;
        self.buf[at..at + nc].copy_from_slice(&self.total);
        let stat = &mut stat[..nc];
        // Channels in chunks of LANES, each chunk's maxima kept in
        // registers across the candidates; the arithmetic is the same for
        // every width, so the chunking does not change a bit.
        let mut c0 = 0;
        while c0 + LANES <= nc {
            stat[c0..c0 + LANES].copy_from_slice(&self.chunk::<LANES>(i, c0));
            c0 += LANES;
        }
        for (c, s) in stat.iter_mut().enumerate().skip(c0) {
            *s = self.chunk::<1>(i, c)[0];
        }
        for (s, ch) in stat.iter_mut().zip(&self.standardizer.channels) {
            if ch.zero {
                *s = 0.0;
            }
        }
    }

    fn whitened(&self) -> Option<&[f64]> {
        Some(&self.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detection::standardize::Standardizer;

    #[test]
    fn channels_side_by_side_give_each_channel_its_own_statistic() {
        // Five channels (a chunk of four and one left over) against five
        // one-channel tests on the same data: the same bits, every sample,
        // for every reference.
        for reference in [Reference::Level, Reference::Extrapolated, Reference::Trend] {
            let s = GlrSettings {
                reference,
                ..GlrSettings::default()
            };
            let mut all = Glr::new(Standardizer::unit(5), s);
            let mut single: Vec<Glr> = (0..5).map(|_| Glr::new(Standardizer::unit(1), s)).collect();
            let (mut stat, mut one, mut peak) = ([0.0; 5], [0.0], 0.0f64);
            let mut x = 0.3f64;
            for k in 0..1500 {
                let r: Vec<f64> = (0..5)
                    .map(|c| {
                        // A deterministic scramble with a step on channel 4.
                        x = (x * 3.7 + 0.1 * c as f64).fract();
                        x - 0.5 + if c == 4 && k > 900 { 3.0 } else { 0.0 }
                    })
                    .collect();
                all.step(k, &r, &mut stat);
                peak = peak.max(stat[4]);
                for (c, g) in single.iter_mut().enumerate() {
                    g.step(k, &r[c..=c], &mut one);
                    assert_eq!(
                        stat[c].to_bits(),
                        one[0].to_bits(),
                        "{reference}, sample {k}, channel {c}"
                    );
                }
            }
            assert!(
                peak > 50.0,
                "{reference}: the step's statistic peaks at {peak}"
            );
        }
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
        let mut g = Glr::new(Standardizer::unit(1), s);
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
    }

    #[test]
    fn the_trend_statistic_of_a_clean_step_is_the_gap_over_its_variance() {
        // z = 0 then 2 from sample 300: with 128 post samples the two lines
        // are flat at 0 and 2, δ̂ = 2, Var(δ̂) = 5/P + 5/L.
        let mut g = Glr::new(
            Standardizer::unit(1),
            GlrSettings {
                reference: Reference::Trend,
                ..GlrSettings::default()
            },
        );
        let mut stat = [0.0];
        for k in 0..300 {
            g.step(k, &[0.0], &mut stat);
        }
        for k in 300..428 {
            g.step(k, &[2.0], &mut stat);
        }
        let want = 4.0 / (5.0 / 100.0 + 5.0 / 128.0);
        assert!((stat[0] - want).abs() < 1e-9, "{} vs {want}", stat[0]);
    }

    #[test]
    fn the_trend_reference_ignores_a_ramp_the_level_reference_sees() {
        for (reference, alarms) in [(Reference::Level, true), (Reference::Extrapolated, false)] {
            let mut g = Glr::new(
                Standardizer::unit(1),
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
