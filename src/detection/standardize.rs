//! Standardisation and prewhitening of residuals from calibration runs.
//!
//! Per channel, calibration gives the mean μ, the standard deviation σ and
//! the autocovariances γ(0..p) of the fault-free residual. An AR(p) model
//! fitted by Yule–Walker (Levinson–Durbin) whitens it:
//! e(k) = x(k) − Σ a_i x(k − i) with x = r − μ, and z = e / σ_e is, if the
//! model holds, white with unit variance — what CUSUM and GLR assume.
//! A channel whose σ is negligible against the others' (a residual zero by
//! design, r1 and r2 of the exact decoupling designs) is marked and never
//! tested.

use serde::{Deserialize, Serialize};

/// Settings of the standardisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StandardizeSettings {
    /// Order p of the AR prewhitening filter (0: standardise only).
    pub ar_order: usize,
    /// A channel whose σ is below this fraction of the largest channel's σ
    /// is zero by design.
    pub zero_fraction: f64,
    /// A channel whose AR filter would pass less than this fraction of a
    /// sustained step, relative to standardising alone
    /// ((1 − Σ a_i) σ / σ_e), is standardised only. An AR model close to a
    /// unit root (a residual whose colour comes from slow disturbances, as
    /// the kinematic residual's on the paper's rate disturbances) whitens
    /// by differencing, and turns the very steps a test looks for into
    /// impulses. The default, 1, whitens only where whitening does not
    /// shrink a step against the noise (chosen on the paper-like training
    /// scenario, where it raised every detector's detection or kept it);
    /// 0 always whitens.
    pub min_step_gain: f64,
}

impl Default for StandardizeSettings {
    fn default() -> Self {
        Self {
            ar_order: 2,
            zero_fraction: 1e-9,
            min_step_gain: 1.0,
        }
    }
}

impl StandardizeSettings {
    /// Check the settings.
    pub fn validate(&self) -> Result<(), String> {
        if self.ar_order > 32 {
            return Err(format!(
                "standardize.ar_order must be at most 32, got {}",
                self.ar_order
            ));
        }
        if !(self.min_step_gain.is_finite() && self.min_step_gain >= 0.0) {
            return Err(format!(
                "standardize.min_step_gain must be a non-negative fraction, got {}",
                self.min_step_gain
            ));
        }
        if !(self.zero_fraction.is_finite() && (0.0..1.0).contains(&self.zero_fraction)) {
            return Err(format!(
                "standardize.zero_fraction must be in [0, 1), got {}",
                self.zero_fraction
            ));
        }
        Ok(())
    }
}

/// Sums over fault-free samples of one or more runs, per channel: enough
/// for the mean, variance and autocovariances up to lag `lags`.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualStats {
    lags: usize,
    count: u64,
    sum: Vec<f64>,
    /// `sumlag[c][l]` = Σ r_c(k) r_c(k − l) over the samples where both exist.
    sumlag: Vec<Vec<f64>>,
    countlag: Vec<u64>,
    /// The last `lags` samples of the current run (newest first).
    history: Vec<Vec<f64>>,
    filled: usize,
}

impl ResidualStats {
    /// Empty sums for `channels` residuals and autocovariances up to `lags`.
    pub fn new(channels: usize, lags: usize) -> Self {
        Self {
            lags,
            count: 0,
            sum: vec![0.0; channels],
            sumlag: vec![vec![0.0; lags + 1]; channels],
            countlag: vec![0; lags + 1],
            history: vec![vec![0.0; lags]; channels],
            filled: 0,
        }
    }

    /// Start a new run (lags do not reach across runs).
    pub fn start_run(&mut self) {
        self.filled = 0;
    }

    /// Add one fault-free sample.
    pub fn push(&mut self, r: &[f64]) {
        self.count += 1;
        let have = self.filled.min(self.lags);
        for l in 0..=have {
            self.countlag[l] += 1;
        }
        for (c, &v) in r.iter().enumerate() {
            self.sum[c] += v;
            self.sumlag[c][0] += v * v;
            let h = &mut self.history[c];
            for l in 1..=have {
                self.sumlag[c][l] += v * h[l - 1];
            }
            if self.lags > 0 {
                h.rotate_right(1);
                h[0] = v;
            }
        }
        self.filled += 1;
    }

    /// Add another run's sums (in a fixed order for bit-identical results).
    pub fn merge(&mut self, other: &ResidualStats) {
        self.count += other.count;
        for (a, b) in self.sum.iter_mut().zip(&other.sum) {
            *a += b;
        }
        for (a, b) in self.sumlag.iter_mut().zip(&other.sumlag) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        for (a, b) in self.countlag.iter_mut().zip(&other.countlag) {
            *a += b;
        }
    }

    /// The channels of several accumulators side by side (their samples
    /// counted alike), e.g. the residuals of several generators.
    pub fn concat(parts: &[&ResidualStats]) -> ResidualStats {
        let lags = parts.iter().map(|p| p.lags).min().unwrap_or(0);
        let mut out = ResidualStats::new(0, lags);
        out.count = parts.first().map_or(0, |p| p.count);
        out.countlag = parts
            .first()
            .map_or(vec![0; lags + 1], |p| p.countlag[..=lags].to_vec());
        for p in parts {
            out.sum.extend_from_slice(&p.sum);
            out.sumlag
                .extend(p.sumlag.iter().map(|l| l[..=lags].to_vec()));
            out.history
                .extend(p.history.iter().map(|h| h[..lags].to_vec()));
        }
        out
    }

    /// Samples added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Mean per channel.
    pub fn mean(&self) -> Vec<f64> {
        let n = self.count.max(1) as f64;
        self.sum.iter().map(|s| s / n).collect()
    }

    /// Autocovariance γ_c(l) for l = 0..=lags (about the pooled mean).
    pub fn autocovariance(&self, c: usize) -> Vec<f64> {
        let mu = self.mean()[c];
        (0..=self.lags)
            .map(|l| {
                let n = self.countlag[l].max(1) as f64;
                self.sumlag[c][l] / n - mu * mu
            })
            .collect()
    }

    /// The standardiser of these residuals.
    pub fn standardizer(&self, s: &StandardizeSettings) -> Standardizer {
        let channels = self.sum.len();
        let mean = self.mean();
        let gammas: Vec<Vec<f64>> = (0..channels).map(|c| self.autocovariance(c)).collect();
        let std: Vec<f64> = gammas.iter().map(|g| g[0].max(0.0).sqrt()).collect();
        let top = std.iter().copied().fold(0.0, f64::max);
        let mut ch = Vec::with_capacity(channels);
        for c in 0..channels {
            let zero = std[c].is_nan() || std[c] <= s.zero_fraction * top || std[c] == 0.0;
            let order = s.ar_order.min(self.lags);
            let plain = (vec![], gammas[c][0].max(0.0));
            let (ar, innovation_var) = if zero || order == 0 {
                plain
            } else {
                let (ar, var) = levinson(&gammas[c][..=order]);
                let step_gain = dc_gain(&ar) * std[c] / var.max(0.0).sqrt();
                if step_gain.is_finite() && step_gain >= s.min_step_gain {
                    (ar, var)
                } else {
                    plain
                }
            };
            let g = &gammas[c];
            let lag1_before = if g[0] > 0.0 && g.len() > 1 {
                g[1] / g[0]
            } else {
                0.0
            };
            ch.push(ChannelStandardizer {
                mean: mean[c],
                std: std[c],
                ar,
                innovation_std: innovation_var.max(0.0).sqrt(),
                zero,
                lag1_before,
            });
        }
        Standardizer::new(ch)
    }
}

/// Yule–Walker by Levinson–Durbin: AR coefficients a_1..a_p and the
/// innovation variance from γ(0..=p). Stops early (lower order) if the
/// recursion loses positive definiteness.
pub fn levinson(gamma: &[f64]) -> (Vec<f64>, f64) {
    let p = gamma.len() - 1;
    let mut a: Vec<f64> = Vec::with_capacity(p);
    let mut err = gamma[0];
    if err.is_nan() || err <= 0.0 {
        return (vec![], err.max(0.0));
    }
    for m in 1..=p {
        let acc: f64 = gamma[m] - (1..m).map(|i| a[i - 1] * gamma[m - i]).sum::<f64>();
        let k = acc / err;
        if !k.is_finite() || k.abs() >= 1.0 {
            break;
        }
        let prev = a.clone();
        for i in 1..m {
            a[i - 1] = prev[i - 1] - k * prev[m - i - 1];
        }
        a.push(k);
        err *= 1.0 - k * k;
        if err.is_nan() || err <= 0.0 {
            break;
        }
    }
    (a, err)
}

/// The prewhitening filter's gain at DC, 1 − Σ a: what a sustained
/// change of the residual leaves in the filtered one.
fn dc_gain(ar: &[f64]) -> f64 {
    1.0 - ar.iter().sum::<f64>()
}

impl ChannelStandardizer {
    #[inline]
    fn inv_innovation_std(&self) -> f64 {
        1.0 / self.innovation_std
    }

    /// What a sustained change of one residual unit (a level, or a slope
    /// per sample) becomes on the whitened z: (1 − Σ a) / σ_e, 0 for a
    /// channel that is not tested.
    pub fn whitened_per_unit(&self) -> f64 {
        if self.zero || self.innovation_std <= 0.0 {
            0.0
        } else {
            dc_gain(&self.ar) / self.innovation_std
        }
    }
}

/// One channel's standardisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelStandardizer {
    /// Mean μ of the fault-free residual.
    pub mean: f64,
    /// Its standard deviation σ.
    pub std: f64,
    /// AR coefficients a_1..a_p of the prewhitening filter.
    pub ar: Vec<f64>,
    /// Standard deviation σ_e of the whitened residual e.
    pub innovation_std: f64,
    /// Zero by design: never tested.
    pub zero: bool,
    /// Lag-1 autocorrelation of the residual before prewhitening.
    pub lag1_before: f64,
}

/// Per-channel standardisation with its running prewhitening state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Standardizer {
    /// Per channel.
    pub channels: Vec<ChannelStandardizer>,
    #[serde(skip)]
    past: Vec<Vec<f64>>,
    #[serde(skip)]
    head: usize,
    #[serde(skip)]
    seen: usize,
}

impl Standardizer {
    /// Each channel's lag-1 autocorrelation before whitening.
    pub fn lag1_before(&self) -> Vec<f64> {
        self.channels.iter().map(|c| c.lag1_before).collect()
    }

    /// Which channels are zero by design (no signal to test).
    pub fn zero_by_design(&self) -> Vec<bool> {
        self.channels.iter().map(|c| c.zero).collect()
    }

    /// The identity on `channels` residuals that are already white with
    /// zero mean and unit variance (no filter).
    pub fn unit(channels: usize) -> Self {
        Self::new(
            (0..channels)
                .map(|_| ChannelStandardizer {
                    mean: 0.0,
                    std: 1.0,
                    ar: vec![],
                    innovation_std: 1.0,
                    zero: false,
                    lag1_before: 0.0,
                })
                .collect(),
        )
    }

    /// A standardiser from its channels.
    pub fn new(channels: Vec<ChannelStandardizer>) -> Self {
        // One ring length for all channels (the longest filter), so that
        // they share the ring's head.
        let p = channels.iter().map(|c| c.ar.len()).max().unwrap_or(0);
        let past = channels.iter().map(|_| vec![0.0; p]).collect();
        Self {
            channels,
            past,
            head: 0,
            seen: 0,
        }
    }

    /// Restore the running state after deserialisation.
    pub fn restored(self) -> Self {
        Self::new(self.channels)
    }

    /// Number of channels.
    pub fn len(&self) -> usize {
        self.channels.len()
    }

    /// Whether it has no channel.
    pub fn is_empty(&self) -> bool {
        self.channels.is_empty()
    }

    /// Forget the past (a new run).
    pub fn reset(&mut self) {
        for p in &mut self.past {
            p.fill(0.0);
        }
        self.head = 0;
        self.seen = 0;
    }

    /// Append the prewhitening filters' state to `out`.
    pub fn save_state(&self, out: &mut Vec<f64>) {
        out.push(self.head as f64);
        out.push(self.seen as f64);
        for p in &self.past {
            out.extend_from_slice(p);
        }
    }

    /// Continue from a state written by [`save_state`](Self::save_state);
    /// the number of values read.
    pub fn load_state(&mut self, s: &[f64]) -> usize {
        self.head = s[0] as usize;
        self.seen = s[1] as usize;
        super::read_into(s, 2, &mut self.past)
    }

    /// (r − μ) / σ per channel, not prewhitened (0 for channels zero by design).
    pub fn scaled(&self, r: &[f64], out: &mut [f64]) {
        for ((o, ch), v) in out.iter_mut().zip(&self.channels).zip(r) {
            *o = if ch.zero { 0.0 } else { (v - ch.mean) / ch.std };
        }
    }

    /// The whitened, standardised residual z of this sample. Until p
    /// samples have been seen the filter uses the ones it has (the first
    /// few z are not white; tests ignore the settling time anyway).
    pub fn whiten(&mut self, r: &[f64], z: &mut [f64]) {
        for (c, ch) in self.channels.iter().enumerate() {
            if ch.zero || ch.innovation_std <= 0.0 {
                z[c] = 0.0;
                continue;
            }
            let x = r[c] - ch.mean;
            let past = &mut self.past[c];
            let p = past.len();
            let have = self.seen.min(ch.ar.len());
            // `past` is a ring whose newest value sits at `head`: the value
            // i + 1 samples ago is at head − i (wrapping).
            let mut e = x;
            let mut at = self.head;
            for a in ch.ar.iter().take(have) {
                e -= a * past[at];
                at = if at == 0 { p - 1 } else { at - 1 };
            }
            z[c] = e * ch.inv_innovation_std();
            if p > 0 {
                let next = if self.head + 1 == p { 0 } else { self.head + 1 };
                past[if self.seen == 0 { 0 } else { next }] = x;
            }
        }
        if let Some(p) = self.past.first().map(Vec::len)
            && p > 0
            && self.seen > 0
        {
            self.head = if self.head + 1 == p { 0 } else { self.head + 1 };
        }
        self.seen += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn levinson_recovers_an_ar2_process() {
        // x(k) = 0.6 x(k−1) − 0.2 x(k−2) + e, Var(e) = 1.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut stats = ResidualStats::new(1, 3);
        let (mut x1, mut x2) = (0.0, 0.0);
        for _ in 0..400_000 {
            let e: f64 = StandardNormal.sample(&mut rng);
            let x = 0.6 * x1 - 0.2 * x2 + e + 3.0;
            stats.push(&[x]);
            x2 = x1;
            x1 = x - 3.0;
        }
        let s = stats.standardizer(&StandardizeSettings {
            ar_order: 3,
            min_step_gain: 0.0,
            ..Default::default()
        });
        let ch = &s.channels[0];
        assert!((ch.mean - 3.0).abs() < 0.02, "{}", ch.mean);
        assert!((ch.ar[0] - 0.6).abs() < 0.01, "{:?}", ch.ar);
        assert!((ch.ar[1] + 0.2).abs() < 0.01, "{:?}", ch.ar);
        assert!(ch.ar[2].abs() < 0.01, "{:?}", ch.ar);
        assert!((ch.innovation_std - 1.0).abs() < 0.01);
        // ρ(1) = a1 / (1 − a2) = 0.5.
        assert!((ch.lag1_before - 0.5).abs() < 0.01, "{}", ch.lag1_before);
    }

    #[test]
    fn channels_with_different_filters_whiten_as_they_would_alone() {
        let a = ChannelStandardizer {
            mean: 1.0,
            std: 2.0,
            ar: vec![0.5, -0.25, 0.1],
            innovation_std: 1.5,
            zero: false,
            lag1_before: 0.0,
        };
        let b = ChannelStandardizer {
            ar: vec![0.8],
            innovation_std: 0.7,
            mean: -2.0,
            ..a.clone()
        };
        let mut both = Standardizer::new(vec![a.clone(), b.clone()]);
        let (mut sa, mut sb) = (Standardizer::new(vec![a]), Standardizer::new(vec![b]));
        let (mut z2, mut za, mut zb) = ([0.0; 2], [0.0], [0.0]);
        for k in 0..50 {
            let (x, y) = ((k as f64 * 0.7).sin() * 3.0, (k as f64 * 0.3).cos());
            both.whiten(&[x, y], &mut z2);
            sa.whiten(&[x], &mut za);
            sb.whiten(&[y], &mut zb);
            assert!(
                (z2[0] - za[0]).abs() < 1e-15 && (z2[1] - zb[0]).abs() < 1e-15,
                "k {k}"
            );
            // By hand at k = 5 for channel b: (y5 − μ − 0.8 (y4 − μ)) / σ_e.
            if k == 5 {
                let want = ((1.5f64).cos() + 2.0 - 0.8 * ((1.2f64).cos() + 2.0)) / 0.7;
                assert!((zb[0] - want).abs() < 1e-12, "{} vs {want}", zb[0]);
            }
        }
    }

    #[test]
    fn whitening_makes_the_lag1_correlation_vanish_and_zero_channels_are_marked() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut stats = ResidualStats::new(2, 2);
        let mut x1 = 0.0;
        let mut xs = Vec::new();
        for _ in 0..200_000 {
            let e: f64 = StandardNormal.sample(&mut rng);
            let x = 0.8 * x1 + e;
            x1 = x;
            xs.push(x);
            stats.push(&[x, 1e-17 * e]);
        }
        let always = StandardizeSettings {
            min_step_gain: 0.0,
            ..Default::default()
        };
        let mut s = stats.standardizer(&always);
        assert!(!s.channels[0].zero && s.channels[1].zero);
        let mut z = [0.0; 2];
        let (mut s01, mut s00, mut prev) = (0.0, 0.0, 0.0);
        for (k, x) in xs.iter().enumerate() {
            s.whiten(&[*x, 1e-17], &mut z);
            assert_eq!(z[1], 0.0);
            if k > 2 {
                s01 += z[0] * prev;
                s00 += z[0] * z[0];
            }
            prev = z[0];
        }
        assert!(
            (s01 / s00).abs() < 0.01,
            "lag-1 after whitening {}",
            s01 / s00
        );
        assert!((s00 / xs.len() as f64 - 1.0).abs() < 0.02);
    }

    #[test]
    fn whitening_that_would_shrink_a_step_is_left_out() {
        // AR(1) x(k) = a x(k − 1) + e: whitening passes (1 − a) of a step,
        // against σ_e = σ √(1 − a²). For a = 0.8 that is 0.33 of what
        // standardising alone gives: left out by default. For a = −0.5 it
        // is 1.73: kept.
        for (a, kept) in [(0.8, false), (-0.5, true)] {
            let mut rng = ChaCha8Rng::seed_from_u64(6);
            let mut stats = ResidualStats::new(1, 2);
            let mut x1 = 0.0;
            for _ in 0..100_000 {
                let e: f64 = StandardNormal.sample(&mut rng);
                let x = a * x1 + e;
                x1 = x;
                stats.push(&[x]);
            }
            let s = stats.standardizer(&StandardizeSettings::default());
            assert_eq!(
                !s.channels[0].ar.is_empty(),
                kept,
                "a = {a}: {:?}",
                s.channels[0].ar
            );
            let forced = stats.standardizer(&StandardizeSettings {
                min_step_gain: 0.0,
                ..Default::default()
            });
            assert!((forced.channels[0].ar[0] - a).abs() < 0.02);
        }
    }
}
