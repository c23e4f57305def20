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
//! - `drift`: over the whole window [j − P, k], a least-squares line and a
//!   jump at j, against the line and a drift s·max(0, t − τ) of rate
//!   |s| ≤ b = `max_drift` starting at some τ. The statistic is the
//!   residual sum of squares the jump removes from the line minus the most
//!   any such drift removes, for τ on a grid of ratio about √2 before j
//!   (up to P samples) and after it (up to L − 2). With b = 0 it is the
//!   jump against a line through the window. With `drift_weight` κ > 1
//!   the statistic is min(J, κ (J − D)), J the jump's gain and D the
//!   drift's: the jump must beat noise at the full threshold and the
//!   drift at a κ-times lower one.
//!   A rate disturbance under the paper's B_d is such a drift on the
//!   kinematic residual, and a sensor step that it cannot mimic is one it
//!   could not have made that fast. For a step of δ against drifts of b
//!   per sample (unit-variance z) the separation is bounded by the
//!   best-mimicking drift's; `examples/step_against_drift.rs` computes it.
//!
//! Sums come from running prefix sums of z (and of t·z for the drift) in a
//! ring buffer, so each candidate costs O(1) (O(τ grid) with a drift) and
//! a sample O(grid size) per channel.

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
pub(crate) struct Candidate {
    /// L.
    pub(crate) l: usize,
    /// 1 / L.
    pub(crate) inv_l: f64,
    /// 1 / Var(δ̂) (the same for every channel and sample).
    pub(crate) inv_var: f64,
    /// Extrapolated reference: the factor that carries the reference line
    /// to the centre of the post segment.
    pub(crate) ext: f64,
    /// Trend reference: the post halves' length a = ⌊L/2⌋, its inverse,
    /// and the position u of j − ½ in spacings of the post line.
    pub(crate) a: usize,
    pub(crate) inv_a: f64,
    pub(crate) u: f64,
}

/// The GLR test during a run.
#[derive(Debug, Clone)]
pub struct Glr {
    standardizer: Standardizer,
    pub(crate) reference: Reference,
    pub(crate) p: usize,
    pub(crate) candidates: Vec<Candidate>,
    /// Ring positions are `i & mask` (the ring's length is a power of two).
    pub(crate) mask: usize,
    seen: usize,
    /// Prefix sums, row-major samples × channels: the row at ring position
    /// i holds C(i − 1) = Σ_{m < i} z_m, so that position 0 starts as
    /// C(−1) = 0 and no row needs a special case. A row per sample, so that
    /// the channels of one candidate are computed side by side.
    buf: Vec<f64>,
    /// The running sum per channel.
    total: Vec<f64>,
    z: Vec<f64>,
    /// The drift bound b per channel in whitened units per sample (empty
    /// without `max_drift`).
    pub(crate) drift: Vec<f64>,
    /// Like `buf`, T(i − 1) = Σ_{m < i} m z_m (only with a drift).
    tbuf: Vec<f64>,
    /// The running Σ m z_m per channel.
    ttotal: Vec<f64>,
    /// Drift starts τ = j − m tried, m ≥ 0 (up to P).
    pub(crate) before: Vec<usize>,
    /// Drift starts τ = j + m tried, m ≥ 1 (up to `max_length` − 2).
    pub(crate) after: Vec<usize>,
    /// κ of the drift statistic min(J, κ (J − D)).
    pub(crate) weight: f64,
    /// The longest post-jump segment.
    max_length: usize,
    /// Per channel (drift only): the candidate that gave the statistic at
    /// the last sample, tried first at the next: a high maximum early lets
    /// the others stop sooner. The maximum is the same in any order.
    last_best: Vec<usize>,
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
                    // Not used: the statistic is a difference of sums of squares.
                    Reference::Drift => 1.0,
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
        let drifting = s.reference == Reference::Drift;
        let drift = if drifting {
            standardizer
                .channels
                .iter()
                .map(|ch| s.max_drift * ch.whitened_per_unit().abs())
                .collect()
        } else {
            vec![]
        };
        let (before, after) = if drifting {
            let mut before = vec![0];
            before.extend(length_grid(p));
            let after = if s.max_length > 2 {
                length_grid(s.max_length - 2)
            } else {
                vec![]
            };
            (before, after)
        } else {
            (vec![], vec![])
        };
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
            tbuf: if drifting { vec![0.0; cap * c] } else { vec![] },
            ttotal: if drifting { vec![0.0; c] } else { vec![] },
            drift,
            before,
            after,
            weight: s.drift_weight,
            max_length: s.max_length,
            last_best: vec![0; if drifting { c } else { 0 }],
        }
    }
}

/// Channels computed side by side by [`Glr::chunk`].
const LANES: usize = 4;

impl Glr {
    /// The statistic of channels `c0 .. c0 + N` at ring position `i` (the
    /// newest sum's): the largest over the candidates of δ̂² / Var(δ̂).
    #[inline(always)]
    fn chunk<const N: usize>(&mut self, i: usize, c0: usize) -> [f64; N] {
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
            Reference::Drift => {
                let n = have.count();
                for (c, st) in stat.iter_mut().enumerate() {
                    if n == 0 {
                        break;
                    }
                    let first = self.last_best[c0 + c].min(n - 1);
                    let order = std::iter::once(first).chain((0..n).filter(|&j| j != first));
                    let mut best = first;
                    for j in order {
                        let v = self.drift_stat(i, c0 + c, self.candidates[j].l, *st);
                        if v > *st {
                            *st = v;
                            best = j;
                        }
                    }
                    self.last_best[c0 + c] = best;
                }
            }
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

    /// The `drift` statistic of channel `c` for the candidate with `l`
    /// post samples, the newest sample k = i − 1 at ring position i.
    ///
    /// Every column is made orthogonal to the window's constant and line
    /// (times counted from k, so that the sums stay small), and a column v
    /// then removes ⟨v, x⟩² / ⟨v, v⟩ from the residual sum of squares, or
    /// 2 s ⟨v, x⟩ − s² ⟨v, v⟩ with its coefficient s clamped to the bound.
    ///
    /// Only the largest statistic over the candidates matters: one that
    /// cannot exceed `floor` (the largest so far) returns as soon as that
    /// is certain, with a value at most `floor` (its jump's gain is below
    /// it, or a drift already explains enough of it), which leaves the
    /// maximum, and so the statistic, as it is, at a fraction of the work.
    #[inline(always)]
    fn drift_stat(&self, i: usize, c: usize, l: usize, floor: f64) -> f64 {
        let (nc, mask) = (self.total.len(), self.mask);
        let rows = |back: usize| {
            let at = ((i - back) & mask) * nc + c;
            (self.buf[at], self.tbuf[at])
        };
        let (cnow, tnow) = (self.total[c], self.ttotal[c]);
        let k = (i - 1) as f64;
        let nn = self.p + l;
        let n = nn as f64;
        let (c0, t0) = rows(nn);
        let sx = cnow - c0;
        // Σ (t − k) x over the window, and the centred time's moments.
        let stx = (tnow - t0) - k * sx;
        let tbar = -(n - 1.0) / 2.0;
        let stt = n * (n * n - 1.0) / 12.0;
        let xt = stx - tbar * sx;
        // A column with ⟨v,1⟩ = s1, ⟨v,t − k⟩ = st, ⟨v,v⟩ = vv, ⟨v,x⟩ = vx.
        let centred = |s1: f64, st: f64, vv: f64, vx: f64| {
            let vt = st - tbar * s1;
            (
                vx - s1 * sx / n - vt * xt / stt,
                vv - s1 * s1 / n - vt * vt / stt,
            )
        };
        // The jump: ones on the l newest samples.
        let lf = l as f64;
        let (cl, _) = rows(l);
        let (ux, uu) = centred(lf, -lf * (lf - 1.0) / 2.0, lf, cnow - cl);
        if uu <= 1e-12 * lf {
            return 0.0;
        }
        let jump = ux * ux / uu;
        let b = self.drift[c];
        if b <= 0.0 || jump <= floor {
            return jump;
        }
        // The drift gain above which min(J, κ (J − D)) ≤ floor.
        let enough = jump - floor / self.weight;
        // A drift starting at τ = k − m has the values 1..=m on the m
        // newest samples: Σ h = m(m+1)/2, Σ h² = m(m+1)(2m+1)/6,
        // Σ h (t − k) = Σ h² − m Σ h, and Σ h x = Σ_{t>τ} t x_t − τ Σ_{t>τ} x_t.
        let mut best = 0.0f64;
        // τ = j − m before the jump (k − τ = l − 1 + m), and τ = j + m
        // inside the post segment (k − τ = l − 1 − m).
        let starts = self.before.iter().map(|&m| l - 1 + m).chain(
            self.after
                .iter()
                .take_while(|&&m| m + 2 <= l)
                .map(|&m| l - 1 - m),
        );
        for m in starts {
            let (cm, tm) = rows(m);
            let mf = m as f64;
            let h = mf * (mf + 1.0) / 2.0;
            let hh = h * (2.0 * mf + 1.0) / 3.0;
            let hx = (tnow - tm) - (k - mf) * (cnow - cm);
            let (vx, vv) = centred(h, hh - mf * h, hh, hx);
            if vv > 1e-12 * hh {
                let s = (vx / vv).clamp(-b, b);
                let gain = 2.0 * s * vx - s * s * vv;
                best = if gain > best { gain } else { best };
                if best >= enough {
                    // At most `floor`: this candidate cannot win.
                    break;
                }
            }
        }
        jump.min(self.weight * (jump - best))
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
        self.tbuf.fill(0.0);
        self.ttotal.fill(0.0);
    }

    fn step(&mut self, _k: usize, r: &[f64], stat: &mut [f64]) {
        self.standardizer.whiten(r, &mut self.z);
        let nc = self.total.len();
        for (t, z) in self.total.iter_mut().zip(&self.z) {
            *t += z;
        }
        let k = self.seen as f64;
        for (t, z) in self.ttotal.iter_mut().zip(&self.z) {
            *t += k * z;
        }
        // The newest sample is k = seen − 1; its sum C(k) goes to position k + 1.
        self.seen += 1;
        let i = self.seen;
        let mask = self.mask;
        let at = (i & mask) * nc;
        self.buf[at..at + nc].copy_from_slice(&self.total);
        if !self.ttotal.is_empty() {
            self.tbuf[at..at + nc].copy_from_slice(&self.ttotal);
        }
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

    fn allow_rewind(&mut self, samples: usize) {
        // The rows a rewound test reads again must survive the samples fed
        // since its state was saved: the ring holds both.
        let c = self.total.len();
        let cap = (self.p + self.max_length + 1 + samples).next_power_of_two();
        if cap > self.mask + 1 {
            self.mask = cap - 1;
            self.buf = vec![0.0; cap * c];
            if !self.tbuf.is_empty() {
                self.tbuf = vec![0.0; cap * c];
            }
            self.seen = 0;
            self.total.fill(0.0);
            self.ttotal.fill(0.0);
        }
    }

    fn save_state(&self, out: &mut Vec<f64>) -> bool {
        self.standardizer.save_state(out);
        out.push(self.seen as f64);
        out.extend_from_slice(&self.total);
        out.extend_from_slice(&self.ttotal);
        out.extend_from_slice(&self.z);
        true
    }

    fn load_state(&mut self, s: &[f64]) -> usize {
        let mut at = self.standardizer.load_state(s);
        self.seen = s[at] as usize;
        at += 1;
        super::read_into(s, at, [&mut self.total, &mut self.ttotal, &mut self.z])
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
        for reference in [
            Reference::Level,
            Reference::Extrapolated,
            Reference::Trend,
            Reference::Drift,
        ] {
            let s = GlrSettings {
                reference,
                max_drift: if reference == Reference::Drift {
                    0.01
                } else {
                    0.0
                },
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
            max_drift: 0.0,
            drift_weight: 1.0,
            auto_drift: None,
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

    /// The drift statistic of the newest sample of `x` computed directly:
    /// least squares on the explicit window of every candidate.
    fn direct_drift(x: &[f64], s: &GlrSettings) -> f64 {
        use nalgebra::{DMatrix, DVector};
        let k = x.len() - 1;
        let p = s.reference_length;
        // Residual sum of squares of y on the columns (and the coefficients).
        let rss = |cols: &[Vec<f64>], y: &[f64]| -> (f64, Vec<f64>) {
            let a = DMatrix::from_fn(y.len(), cols.len(), |r, c| cols[c][r]);
            let yv = DVector::from_column_slice(y);
            let th = a
                .clone()
                .svd(true, true)
                .solve(&yv, 1e-12)
                .expect("an SVD with both factors");
            (
                (&yv - &a * &th).norm_squared(),
                th.iter().copied().collect(),
            )
        };
        let mut best = 0.0f64;
        for l in length_grid(s.max_length) {
            if k + 1 < l + p + 1 {
                break;
            }
            let (j, w0) = (k + 1 - l, k + 1 - l - p);
            let y = &x[w0..=k];
            let one = vec![1.0; y.len()];
            let t: Vec<f64> = (w0..=k).map(|t| t as f64 - k as f64).collect();
            let u: Vec<f64> = (w0..=k).map(|t| if t >= j { 1.0 } else { 0.0 }).collect();
            let line = rss(&[one.clone(), t.clone()], y).0;
            let jump = line - rss(&[one.clone(), t.clone(), u], y).0;
            let mut taus: Vec<usize> = std::iter::once(0)
                .chain(length_grid(p))
                .map(|m| j - m)
                .collect();
            taus.extend(
                length_grid(s.max_length - 2)
                    .into_iter()
                    .filter(|&m| m + 2 <= l)
                    .map(|m| j + m),
            );
            let mut drift = 0.0f64;
            for tau in taus {
                if tau <= w0 {
                    continue; // a line: nothing the line leaves
                }
                let h: Vec<f64> = (w0..=k).map(|t| t.saturating_sub(tau) as f64).collect();
                let (r, th) = rss(&[one.clone(), t.clone(), h.clone()], y);
                let r = if th[2].abs() <= s.max_drift {
                    r
                } else {
                    let sl = s.max_drift.copysign(th[2]);
                    let yr: Vec<f64> = y.iter().zip(&h).map(|(a, b)| a - sl * b).collect();
                    rss(&[one.clone(), t.clone()], &yr).0
                };
                drift = drift.max(line - r);
            }
            best = best.max(jump.min(s.drift_weight * (jump - drift)));
        }
        best
    }

    #[test]
    fn the_drift_statistic_equals_the_direct_least_squares_fit() {
        // Noise with a step, a fast ramp and a slow one: the sliding sums
        // against explicit least squares on each candidate's window.
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(5);
        let s = GlrSettings {
            reference: Reference::Drift,
            reference_length: 40,
            max_length: 24,
            release: 0.5,
            max_drift: 0.05,
            drift_weight: 1.5,
            auto_drift: None,
        };
        let mut g = Glr::new(Standardizer::unit(1), s);
        let (mut x, mut stat) = (vec![], [0.0]);
        let mut checked = 0;
        for k in 0..400usize {
            let e: f64 = StandardNormal.sample(&mut rng);
            let v = e
                + if k >= 120 { 2.0 } else { 0.0 }
                + 0.2 * k.saturating_sub(200) as f64
                + 0.03 * k.saturating_sub(300) as f64;
            x.push(v);
            g.step(k, &[v], &mut stat);
            if k >= 64 && k % 7 == 0 {
                let want = direct_drift(&x, &s);
                assert!(
                    (stat[0] - want).abs() <= 1e-7 * (1.0 + want.abs()),
                    "sample {k}: {} vs {want}",
                    stat[0]
                );
                checked += 1;
            }
        }
        assert!(checked > 40);
    }

    #[test]
    fn a_drift_within_the_bound_is_not_taken_for_a_jump_one_beyond_it_is() {
        // Noise-free kinks of slope 0.5 b and 5 b, and a jump of 3: the
        // drift reference's peak against the level one's.
        let b = 0.02;
        let peak = |reference: Reference, signal: &dyn Fn(usize) -> f64| {
            let mut g = Glr::new(
                Standardizer::unit(1),
                GlrSettings {
                    reference,
                    reference_length: 200,
                    max_drift: if reference == Reference::Drift {
                        b
                    } else {
                        0.0
                    },
                    ..GlrSettings::default()
                },
            );
            let (mut stat, mut peak) = ([0.0], 0.0f64);
            for k in 0..900 {
                g.step(k, &[signal(k)], &mut stat);
                peak = peak.max(stat[0]);
            }
            peak
        };
        let slow = |k: usize| 0.5 * b * k.saturating_sub(400) as f64;
        let fast = |k: usize| 5.0 * b * k.saturating_sub(400) as f64;
        let jump = |k: usize| if k >= 400 { 3.0 } else { 0.0 };
        assert!(
            peak(Reference::Drift, &slow) < 1e-6,
            "{}",
            peak(Reference::Drift, &slow)
        );
        assert!(peak(Reference::Level, &slow) > 25.0);
        assert!(peak(Reference::Drift, &fast) > 25.0);
        assert!(peak(Reference::Drift, &jump) > 100.0);
    }
}
