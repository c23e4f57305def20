//! The paper's bands as tests: fixed (eq. 26-27), adaptive (eq. 28-29)
//! and online.
//!
//! Per residual channel the band is m ± t s:
//! - **fixed**: m and s are the mean and spread of fault-free calibration
//!   runs (pooled over runs and time, after the settling time);
//! - **adaptive**: the paper's eq. (28)-(29) on fault-free calibration runs,
//!   a time-varying band: windowed mean m(t) and spread v(t) (a centred
//!   window of `window` samples — calibration is offline, so the window need
//!   not lag), blended m̄(t) = ξ m(t) + (1 − ξ) m(t − 1) and likewise v̄,
//!   averaged over the calibration runs sample by sample;
//! - **online**: the same blend computed causally from the run's own past
//!   residuals (a trailing window), frozen while the residual is further
//!   than `online_freeze` spreads from its band's centre so that a fault is
//!   not learnt as normal; until the window is full it uses the fixed band.
//!
//! The statistic is |r − m| / s, so that "outside the band m ± t s" is
//! "statistic above t": t is t_β in the paper's setting, or the threshold a
//! false-alarm budget sets.
//!
//! **Spread.** The paper writes the band as m ± t_β v with v the variance.
//! For a Gaussian residual β = P(|r − m| < t_β σ) holds for the standard
//! deviation σ, which has the residual's unit; t_β v mixes units (rad²
//! against rad) and shrinks the band below σ whenever v < 1. The default is
//! therefore `spread: std`; `variance` reproduces the paper's formula.

use super::{BandSettings, ResidualTest, Spread, TestKind};
use serde::{Deserialize, Serialize};

/// Settings a band calibrator needs: which band, and its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandCalibSettings {
    /// fixed, adaptive or online.
    pub kind: TestKind,
    /// The band settings.
    pub band: BandSettings,
}

impl BandSettings {
    /// The spread of a variance, per the `spread` setting, floored.
    pub fn spread_of(&self, var: f64) -> f64 {
        let s = match self.spread {
            Spread::Variance => var,
            Spread::Std => var.max(0.0).sqrt(),
        };
        s.max(self.min_spread)
    }
}

/// A sliding window with running sums (mean and population variance in O(1)).
#[derive(Debug, Clone)]
pub struct Window {
    buf: Vec<f64>,
    head: usize,
    len: usize,
    sum: f64,
    sumsq: f64,
    pushes: usize,
}

impl Window {
    /// An empty window of `capacity` samples.
    pub fn new(capacity: usize) -> Self {
        Self {
            buf: vec![0.0; capacity],
            head: 0,
            len: 0,
            sum: 0.0,
            sumsq: 0.0,
            pushes: 0,
        }
    }
    /// Empty the window, keeping its storage.
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
        self.sum = 0.0;
        self.sumsq = 0.0;
        self.pushes = 0;
    }

    /// Add a sample, dropping the oldest when full.
    pub fn push(&mut self, v: f64) {
        let cap = self.buf.len();
        if self.len == cap {
            let old = self.buf[self.head];
            self.sum -= old;
            self.sumsq -= old * old;
        } else {
            self.len += 1;
        }
        self.buf[self.head] = v;
        self.head += 1;
        if self.head == cap {
            self.head = 0;
        }
        self.sum += v;
        self.sumsq += v * v;
        self.pushes += 1;
        // Running sums drift by rounding: recompute them once per window.
        if self.pushes == cap {
            self.pushes = 0;
            self.sum = self.values().sum();
            self.sumsq = self.values().map(|x| x * x).sum();
        }
    }
    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.buf.iter().take(self.len).copied()
    }
    /// Whether it holds `capacity` samples.
    pub fn is_full(&self) -> bool {
        self.len == self.buf.len()
    }
    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether it is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Mean of the samples held.
    pub fn mean(&self) -> f64 {
        self.sum / self.len.max(1) as f64
    }
    /// Population variance of the samples held.
    pub fn variance(&self) -> f64 {
        let n = self.len.max(1) as f64;
        (self.sumsq / n - (self.sum / n).powi(2)).max(0.0)
    }
}

/// The blend of eq. (29): x̄(t) = ξ x(t) + (1 − ξ) x(t − 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blend {
    xi: f64,
    prev: Option<(f64, f64)>,
}

impl Blend {
    /// A blend with weight ξ.
    pub fn new(xi: f64) -> Self {
        Self { xi, prev: None }
    }
    /// Blend the current windowed (mean, spread) with the previous ones.
    pub fn apply(&mut self, m: f64, v: f64) -> (f64, f64) {
        let out = match self.prev {
            Some((pm, pv)) => (
                self.xi * m + (1.0 - self.xi) * pm,
                self.xi * v + (1.0 - self.xi) * pv,
            ),
            None => (m, v),
        };
        self.prev = Some((m, v));
        out
    }
}

/// Centre and spread per channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// Centre m.
    pub centre: Vec<f64>,
    /// Spread s (std or variance per the settings).
    pub spread: Vec<f64>,
}

/// What calibration produces for one band test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandCalibration {
    /// Which band (fixed, adaptive or online).
    pub kind: TestKind,
    /// The band settings it was made with.
    pub settings: BandSettings,
    /// Pooled fixed band (also the warm-up band of `online`).
    pub fixed: Band,
    /// Per sample and channel (row-major, samples × channels): the centre
    /// of the time-varying band of `adaptive` (empty otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub adaptive_centre: Vec<f64>,
    /// Its spread, likewise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub adaptive_spread: Vec<f64>,
    /// First sample used (the settling time in samples).
    pub settle: usize,
}

/// Accumulates fault-free runs into a [`BandCalibration`]: each run is streamed
/// through a [`RunCalibrator`], and the runs' statistics are added with
/// [`Calibrator::add`] in run order (which makes the result bit-identical
/// whatever the thread count that produced the runs).
#[derive(Debug, Clone)]
pub struct Calibrator {
    settings: BandCalibSettings,
    settle: usize,
    channels: usize,
    n_samples: usize,
    count: u64,
    sum: Vec<f64>,
    sumsq: Vec<f64>,
    /// Per sample and channel (row-major, `n_samples × channels`), summed over runs.
    adaptive_centre: Vec<f64>,
    adaptive_spread: Vec<f64>,
    runs: usize,
}

/// One run's contribution to a [`Calibrator`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunStats {
    count: u64,
    sum: Vec<f64>,
    sumsq: Vec<f64>,
    adaptive_centre: Vec<f64>,
    adaptive_spread: Vec<f64>,
}

/// Streams one fault-free run, sample by sample, into its [`RunStats`].
///
/// For the `adaptive` band, sample k's statistics are those of the centred
/// window [k − w/2, k − w/2 + w), clipped to the run; they are known once
/// sample k − w/2 + w − 1 has arrived, so the calibrator lags by w − w/2
/// samples and finishes the last ones at the end of the run. Memory is the
/// window plus, for `adaptive`, the per-sample band itself.
#[derive(Debug, Clone)]
pub struct RunCalibrator {
    settings: BandCalibSettings,
    settle: usize,
    channels: usize,
    n_samples: usize,
    k: usize,
    windows: Vec<Window>,
    blends: Vec<Blend>,
    next_done: usize,
    stats: RunStats,
}

impl RunCalibrator {
    fn adaptive(&self) -> bool {
        self.settings.kind == TestKind::Adaptive
    }

    /// Add sample k (samples must come in order 0, 1, 2, …).
    pub fn push(&mut self, r: &[f64]) {
        let k = self.k;
        self.k += 1;
        if k >= self.settle {
            self.stats.count += 1;
            for ((s, q), v) in self.stats.sum.iter_mut().zip(&mut self.stats.sumsq).zip(r) {
                *s += v;
                *q += v * v;
            }
        }
        if !self.adaptive() || k >= self.n_samples {
            return;
        }
        for (w, v) in self.windows.iter_mut().zip(r) {
            w.push(*v);
        }
        // Sample j's window ends (exclusive) at j + w − w/2.
        let lag = self.settings.band.window - self.settings.band.window / 2;
        while self.next_done + lag <= self.k {
            self.record();
        }
    }

    /// Record the band of sample `next_done` from the windows as they are.
    fn record(&mut self) {
        let j = self.next_done;
        for c in 0..self.channels {
            let (m, v) = self.blends[c].apply(
                self.windows[c].mean(),
                self.settings.band.spread_of(self.windows[c].variance()),
            );
            self.stats.adaptive_centre[j * self.channels + c] = m;
            self.stats.adaptive_spread[j * self.channels + c] = v;
        }
        self.next_done += 1;
    }

    /// The run's statistics (the last samples' windows end at the run's end).
    pub fn finish(mut self) -> RunStats {
        if self.adaptive() {
            let n = self.k.min(self.n_samples);
            while self.next_done < n {
                self.record();
            }
        }
        self.stats
    }
}

impl Calibrator {
    /// For `channels` residuals over runs of `n_samples`, ignoring the first `settle`.
    pub fn new(
        settings: BandCalibSettings,
        channels: usize,
        n_samples: usize,
        settle: usize,
    ) -> Self {
        let per_sample = if settings.kind == TestKind::Adaptive {
            n_samples * channels
        } else {
            0
        };
        Self {
            settings,
            settle,
            channels,
            n_samples,
            count: 0,
            sum: vec![0.0; channels],
            sumsq: vec![0.0; channels],
            adaptive_centre: vec![0.0; per_sample],
            adaptive_spread: vec![0.0; per_sample],
            runs: 0,
        }
    }

    /// A streaming accumulator for one more run.
    pub fn run(&self) -> RunCalibrator {
        let adaptive = self.settings.kind == TestKind::Adaptive;
        let per_sample = self.adaptive_centre.len();
        RunCalibrator {
            settings: self.settings,
            settle: self.settle,
            channels: self.channels,
            n_samples: self.n_samples,
            k: 0,
            windows: if adaptive {
                (0..self.channels)
                    .map(|_| Window::new(self.settings.band.window))
                    .collect()
            } else {
                vec![]
            },
            blends: vec![Blend::new(self.settings.band.xi); self.channels],
            next_done: 0,
            stats: RunStats {
                count: 0,
                sum: vec![0.0; self.channels],
                sumsq: vec![0.0; self.channels],
                adaptive_centre: vec![0.0; per_sample],
                adaptive_spread: vec![0.0; per_sample],
            },
        }
    }

    /// Add one run's statistics. Runs must be added in a fixed order for
    /// bit-identical results.
    pub fn add(&mut self, run: RunStats) {
        self.runs += 1;
        self.count += run.count;
        for (a, b) in self.sum.iter_mut().zip(&run.sum) {
            *a += b;
        }
        for (a, b) in self.sumsq.iter_mut().zip(&run.sumsq) {
            *a += b;
        }
        for (a, b) in self.adaptive_centre.iter_mut().zip(&run.adaptive_centre) {
            *a += b;
        }
        for (a, b) in self.adaptive_spread.iter_mut().zip(&run.adaptive_spread) {
            *a += b;
        }
    }

    /// Add one whole fault-free run: `trace[k][c]` is residual c at sample k.
    pub fn add_run(&mut self, trace: &[Vec<f64>]) {
        let mut run = self.run();
        for row in trace {
            run.push(row);
        }
        self.add(run.finish());
    }

    /// The calibration.
    pub fn finish(self) -> BandCalibration {
        let n = self.count.max(1) as f64;
        let centre: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let spread = self
            .sumsq
            .iter()
            .zip(&centre)
            .map(|(q, m)| self.settings.band.spread_of((q / n - m * m).max(0.0)))
            .collect();
        let runs = self.runs.max(1) as f64;
        BandCalibration {
            kind: self.settings.kind,
            settings: self.settings.band,
            fixed: Band { centre, spread },
            adaptive_centre: self.adaptive_centre.iter().map(|x| x / runs).collect(),
            adaptive_spread: self.adaptive_spread.iter().map(|x| x / runs).collect(),
            settle: self.settle,
        }
    }
}

/// A band test during a run (its calibration shared, not copied, between
/// the runs of an evaluation).
#[derive(Debug, Clone)]
pub struct BandTest {
    cal: std::sync::Arc<BandCalibration>,
    windows: Vec<Window>,
    blends: Vec<Blend>,
    online: Vec<Option<(f64, f64)>>,
}

impl BandTest {
    /// A fresh test for one run.
    pub fn new(cal: std::sync::Arc<BandCalibration>) -> Self {
        let c = cal.fixed.centre.len();
        let w = cal.settings.window;
        let online = cal.kind == TestKind::Online;
        Self {
            windows: (0..if online { c } else { 0 })
                .map(|_| Window::new(w))
                .collect(),
            blends: vec![Blend::new(cal.settings.xi); c],
            online: vec![None; c],
            cal,
        }
    }

    /// The band's centre and spread of channel c at sample k.
    pub fn band(&self, k: usize, c: usize) -> (f64, f64) {
        let fixed = (self.cal.fixed.centre[c], self.cal.fixed.spread[c]);
        match self.cal.kind {
            TestKind::Adaptive => {
                let at = k * self.cal.fixed.centre.len() + c;
                match (
                    self.cal.adaptive_centre.get(at),
                    self.cal.adaptive_spread.get(at),
                ) {
                    (Some(m), Some(s)) => (*m, *s),
                    _ => fixed,
                }
            }
            TestKind::Online => self.online[c].unwrap_or(fixed),
            _ => fixed,
        }
    }
}

impl ResidualTest for BandTest {
    fn channels(&self) -> usize {
        self.cal.fixed.centre.len()
    }

    fn reset(&mut self) {
        for win in &mut self.windows {
            win.clear();
        }
        for b in &mut self.blends {
            *b = Blend::new(self.cal.settings.xi);
        }
        self.online.fill(None);
    }

    fn step(&mut self, k: usize, r: &[f64], stat: &mut [f64]) {
        for c in 0..r.len() {
            let (m, sp) = self.band(k, c);
            stat[c] = (r[c] - m).abs() / sp;
            if self.cal.kind == TestKind::Online
                && k >= self.cal.settle
                && stat[c] <= self.cal.settings.online_freeze
            {
                let w = &mut self.windows[c];
                w.push(r[c]);
                let blended =
                    self.blends[c].apply(w.mean(), self.cal.settings.spread_of(w.variance()));
                if w.is_full() {
                    self.online[c] = Some(blended);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detection::{AlarmRule, AlarmState};

    fn settings(kind: TestKind) -> BandCalibSettings {
        BandCalibSettings {
            kind,
            band: BandSettings {
                window: 4,
                ..Default::default()
            },
        }
    }

    #[test]
    fn window_mean_and_variance_by_hand() {
        let mut w = Window::new(3);
        for v in [1.0, 2.0, 6.0] {
            w.push(v);
        }
        assert_eq!(w.mean(), 3.0);
        assert!((w.variance() - 14.0 / 3.0).abs() < 1e-12);
        w.push(4.0);
        assert_eq!(w.mean(), 4.0);
        assert!((w.variance() - 8.0 / 3.0).abs() < 1e-12);
        for k in 0..10_000 {
            w.push(1e6 + (k % 3) as f64);
        }
        assert!((w.mean() - (1e6 + 1.0)).abs() < 1e-6);
        assert!((w.variance() - 2.0 / 3.0).abs() < 1e-4);
    }

    #[test]
    fn blend_is_eq_29() {
        let mut b = Blend::new(0.8);
        assert_eq!(b.apply(1.0, 2.0), (1.0, 2.0));
        let (m, v) = b.apply(3.0, 4.0);
        assert!((m - (0.8 * 3.0 + 0.2 * 1.0)).abs() < 1e-15);
        assert!((v - (0.8 * 4.0 + 0.2 * 2.0)).abs() < 1e-15);
        let (m, _) = b.apply(5.0, 0.0);
        assert!((m - (0.8 * 5.0 + 0.2 * 3.0)).abs() < 1e-15);
    }

    #[test]
    fn fixed_band_from_pooled_calibration() {
        let mut cal = Calibrator::new(settings(TestKind::Fixed), 1, 4, 1);
        cal.add_run(&[vec![100.0], vec![1.0], vec![3.0], vec![1.0]]);
        cal.add_run(&[vec![-100.0], vec![3.0], vec![1.0], vec![3.0]]);
        let c = cal.finish();
        assert_eq!(c.fixed.centre, vec![2.0]);
        assert!((c.fixed.spread[0] - 1.0).abs() < 1e-12);
        let mut t = BandTest::new(std::sync::Arc::new(c));
        let rule = AlarmRule {
            threshold: vec![2.0],
            release: 1.0,
            debounce: 1,
        };
        let mut a = AlarmState::new(1);
        let mut stat = [0.0];
        t.step(5, &[3.9], &mut stat);
        a.update(&rule, &stat);
        assert!(!a.alarm[0]);
        t.step(6, &[4.1], &mut stat);
        a.update(&rule, &stat);
        assert!(a.alarm[0] && a.started[0]);
        let s = BandCalibSettings {
            kind: TestKind::Fixed,
            band: BandSettings {
                spread: Spread::Variance,
                ..settings(TestKind::Fixed).band
            },
        };
        let mut cal = Calibrator::new(s, 1, 3, 0);
        cal.add_run(&[vec![0.0], vec![4.0], vec![2.0]]);
        assert!((cal.finish().fixed.spread[0] - 8.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn adaptive_band_follows_a_centred_window() {
        let mut s = settings(TestKind::Adaptive);
        s.band.xi = 1.0;
        let mut cal = Calibrator::new(s, 1, 8, 0);
        let trace: Vec<Vec<f64>> = [0.0, 0.0, 0.0, 0.0, 4.0, 4.0, 4.0, 4.0]
            .iter()
            .map(|v| vec![*v])
            .collect();
        cal.add_run(&trace);
        let c = cal.finish();
        assert_eq!(c.adaptive_centre[4], 2.0);
        assert!((c.adaptive_spread[4] - 2.0).abs() < 1e-12);
        assert_eq!(c.adaptive_centre[0], 0.0);
        assert_eq!(c.adaptive_centre[7], 4.0);
    }

    #[test]
    fn online_band_freezes_during_alarm_and_debounce_waits() {
        let mut cal = Calibrator::new(settings(TestKind::Online), 1, 10, 0);
        cal.add_run(&[vec![-1.0], vec![1.0]]);
        let c = cal.finish();
        let mut t = BandTest::new(std::sync::Arc::new(BandCalibration {
            settings: BandSettings {
                online_freeze: 2.0,
                ..c.settings
            },
            ..c
        }));
        let rule = AlarmRule {
            threshold: vec![2.0],
            release: 1.0,
            debounce: 2,
        };
        let mut a = AlarmState::new(1);
        let mut stat = [0.0];
        for (k, v) in [0.5, -0.5, 0.5, -0.5].iter().enumerate() {
            t.step(k, &[*v], &mut stat);
            a.update(&rule, &stat);
        }
        // Window full of ±0.5: online band 0 ± 0.5.
        t.step(4, &[0.0], &mut stat);
        assert!((t.band(4, 0).1 - 0.5).abs() < 0.2, "{:?}", t.band(4, 0));
        t.step(5, &[9.0], &mut stat);
        a.update(&rule, &stat);
        let before = t.band(5, 0);
        assert!(
            !a.alarm[0],
            "debounce 2: one sample outside is not an alarm"
        );
        t.step(6, &[9.0], &mut stat);
        a.update(&rule, &stat);
        assert!(a.alarm[0]);
        t.step(7, &[9.0], &mut stat);
        assert_eq!(t.band(7, 0), before, "the band does not learn the fault");
    }

    #[test]
    fn the_statistic_is_the_old_band_test() {
        // Alarms of |r − m| / s > t are those of r outside [m − t s, m + t s]
        // (the band test as it was), on many random residuals.
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(9);
        let mut cal = Calibrator::new(settings(TestKind::Adaptive), 2, 500, 10);
        for _ in 0..3 {
            let run: Vec<Vec<f64>> = (0..500)
                .map(|_| {
                    let a: f64 = StandardNormal.sample(&mut rng);
                    let b: f64 = StandardNormal.sample(&mut rng);
                    vec![0.1 * a + 0.3, 2.0 * b]
                })
                .collect();
            cal.add_run(&run);
        }
        let c = cal.finish();
        let mut t = BandTest::new(std::sync::Arc::new(c.clone()));
        let mut stat = [0.0; 2];
        let t_beta = 2.5;
        let mut alarms = 0;
        for k in 0..500 {
            let (a, b): (f64, f64) = (
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
            );
            let r = [0.3 + 0.12 * a, 2.4 * b];
            t.step(k, &r, &mut stat);
            for ch in 0..2 {
                let (m, sp) = (c.adaptive_centre[k * 2 + ch], c.adaptive_spread[k * 2 + ch]);
                let (lo, hi) = (m - t_beta * sp, m + t_beta * sp);
                let old = r[ch] < lo || r[ch] > hi;
                assert_eq!(stat[ch] > t_beta, old, "k {k} channel {ch}");
                alarms += usize::from(old);
            }
        }
        assert!(alarms > 5, "the comparison saw alarms: {alarms}");
    }
}
