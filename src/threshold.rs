//! Residual evaluation: fixed (eq. 26-27), adaptive (eq. 28-29) and online
//! thresholds, and alarms.
//!
//! Per residual channel the band is m ± t_β s:
//! - **fixed**: m and s are the mean and spread of fault-free calibration
//!   runs (pooled over runs and time, after the settling time);
//! - **adaptive**: the paper's eq. (28)-(29) on fault-free calibration runs,
//!   a time-varying band: windowed mean m(t) and spread v(t) (a centred
//!   window of `window` samples — calibration is offline, so the window need
//!   not lag), blended m̄(t) = ξ m(t) + (1 − ξ) m(t − 1) and likewise v̄,
//!   averaged over the calibration runs sample by sample;
//! - **online**: the same blend computed causally from the run's own past
//!   residuals (a trailing window), frozen while the residual is outside
//!   its band so that a fault is not learnt as normal; until the window is
//!   full it uses the fixed band.
//!
//! **Spread.** The paper writes the band as m ± t_β v with v the variance.
//! For a Gaussian residual β = P(|r − m| < t_β σ) holds for the standard
//! deviation σ, which has the residual's unit; t_β v mixes units (rad²
//! against rad) and shrinks the band below σ whenever v < 1. The default is
//! therefore `spread: std`; `variance` reproduces the paper's formula.
//!
//! An alarm is raised when the residual has been outside the band for
//! `debounce` consecutive samples and cleared when it is back inside.

use serde::{Deserialize, Serialize};

/// Which band.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ThresholdKind {
    /// m ± t_β s from calibration.
    Fixed,
    /// Time-varying band from calibration, eq. (28)-(29).
    #[default]
    Adaptive,
    /// Causal band from the run's own past.
    Online,
}

impl std::str::FromStr for ThresholdKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fixed" => Ok(Self::Fixed),
            "adaptive" => Ok(Self::Adaptive),
            "online" => Ok(Self::Online),
            other => Err(format!(
                "unknown threshold kind `{other}`: expected fixed, adaptive or online"
            )),
        }
    }
}

impl std::fmt::Display for ThresholdKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Fixed => "fixed",
            Self::Adaptive => "adaptive",
            Self::Online => "online",
        })
    }
}

/// Spread used in the band.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Spread {
    /// Variance, as eq. (26)-(29) are written.
    Variance,
    /// Standard deviation (default; see the module docs).
    #[default]
    Std,
}

/// Threshold settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThresholdSettings {
    /// Band kind.
    pub kind: ThresholdKind,
    /// t_β.
    pub t_beta: f64,
    /// Window length (samples).
    pub window: usize,
    /// Blend weight ξ of eq. (29), in (0, 1].
    pub xi: f64,
    /// Spread.
    pub spread: Spread,
    /// Consecutive samples outside the band before an alarm.
    pub debounce: usize,
    /// Smallest spread used: a residual that is identically zero in
    /// calibration (a channel no fault reaches) would otherwise have a band
    /// of zero width and alarm on rounding errors.
    pub min_spread: f64,
}

impl Default for ThresholdSettings {
    fn default() -> Self {
        Self {
            kind: ThresholdKind::Adaptive,
            t_beta: 3.0,
            window: 100,
            xi: 0.8,
            spread: Spread::Std,
            debounce: 1,
            min_spread: 1e-9,
        }
    }
}

impl ThresholdSettings {
    /// Check the settings against a run of `n_samples`.
    pub fn validate(&self, n_samples: usize) -> Result<(), String> {
        if !(self.t_beta.is_finite() && self.t_beta > 0.0) {
            return Err(format!("t_beta must be positive, got {}", self.t_beta));
        }
        if self.window < 2 {
            return Err(format!(
                "window must be at least 2 samples, got {}",
                self.window
            ));
        }
        if self.window > crate::limits::MAX_WINDOW {
            return Err(format!(
                "window must be at most {} samples, got {}",
                crate::limits::MAX_WINDOW,
                self.window
            ));
        }
        if self.window > n_samples {
            return Err(format!(
                "window of {} samples is longer than the run ({n_samples} samples)",
                self.window
            ));
        }
        if !(self.xi > 0.0 && self.xi <= 1.0) {
            return Err(format!("xi must be in (0, 1], got {}", self.xi));
        }
        if self.debounce == 0 {
            return Err("debounce must be at least 1 sample".into());
        }
        if !(self.min_spread.is_finite() && self.min_spread >= 0.0) {
            return Err(format!(
                "min_spread must be non-negative, got {}",
                self.min_spread
            ));
        }
        Ok(())
    }

    fn spread_of(&self, var: f64) -> f64 {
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
        self.head = (self.head + 1) % cap;
        self.sum += v;
        self.sumsq += v * v;
        self.pushes += 1;
        // Running sums drift by rounding: recompute them once per window.
        if self.pushes.is_multiple_of(cap) {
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

/// What calibration produces for one residual generator.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The settings it was made with.
    pub settings: ThresholdSettings,
    /// Pooled fixed band (also the warm-up band of `online`).
    pub fixed: Band,
    /// Per sample: the time-varying band of `adaptive` (empty otherwise).
    pub adaptive: Vec<Band>,
    /// First sample used (the settling time in samples).
    pub settle: usize,
}

impl Calibration {
    /// The same calibration with another t_β (the band is centre ± t_β ·
    /// spread, so calibrating again would give the same centre and spread).
    pub fn with_t_beta(&self, t_beta: f64) -> Calibration {
        Calibration {
            settings: ThresholdSettings {
                t_beta,
                ..self.settings
            },
            ..self.clone()
        }
    }
}

/// Accumulates fault-free runs into a [`Calibration`]: each run is streamed
/// through a [`RunCalibrator`], and the runs' statistics are added with
/// [`Calibrator::add`] in run order (which makes the result bit-identical
/// whatever the thread count that produced the runs).
#[derive(Debug, Clone)]
pub struct Calibrator {
    settings: ThresholdSettings,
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

/// One run's contribution to a [`Calibration`].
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
    settings: ThresholdSettings,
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
        self.settings.kind == ThresholdKind::Adaptive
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
        let lag = self.settings.window - self.settings.window / 2;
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
                self.settings.spread_of(self.windows[c].variance()),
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
        settings: ThresholdSettings,
        channels: usize,
        n_samples: usize,
        settle: usize,
    ) -> Self {
        let per_sample = if settings.kind == ThresholdKind::Adaptive {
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
        let adaptive = self.settings.kind == ThresholdKind::Adaptive;
        let per_sample = self.adaptive_centre.len();
        RunCalibrator {
            settings: self.settings,
            settle: self.settle,
            channels: self.channels,
            n_samples: self.n_samples,
            k: 0,
            windows: if adaptive {
                (0..self.channels)
                    .map(|_| Window::new(self.settings.window))
                    .collect()
            } else {
                vec![]
            },
            blends: vec![Blend::new(self.settings.xi); self.channels],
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
    pub fn finish(self) -> Calibration {
        let n = self.count.max(1) as f64;
        let centre: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let spread = self
            .sumsq
            .iter()
            .zip(&centre)
            .map(|(q, m)| self.settings.spread_of((q / n - m * m).max(0.0)))
            .collect();
        let runs = self.runs.max(1) as f64;
        let c = self.channels.max(1);
        let adaptive = self
            .adaptive_centre
            .chunks(c)
            .zip(self.adaptive_spread.chunks(c))
            .map(|(m, v)| Band {
                centre: m.iter().map(|x| x / runs).collect(),
                spread: v.iter().map(|x| x / runs).collect(),
            })
            .collect();
        Calibration {
            settings: self.settings,
            fixed: Band { centre, spread },
            adaptive,
            settle: self.settle,
        }
    }
}

/// The band and alarm state of one run, sample by sample.
#[derive(Debug, Clone)]
pub struct Evaluator<'a> {
    cal: &'a Calibration,
    windows: Vec<Window>,
    blends: Vec<Blend>,
    online: Vec<Option<(f64, f64)>>,
    outside_run: Vec<usize>,
    alarm: Vec<bool>,
}

impl<'a> Evaluator<'a> {
    /// A fresh evaluator for one run.
    pub fn new(cal: &'a Calibration) -> Self {
        let c = cal.fixed.centre.len();
        let w = cal.settings.window;
        Self {
            cal,
            windows: (0..c).map(|_| Window::new(w)).collect(),
            blends: vec![Blend::new(cal.settings.xi); c],
            online: vec![None; c],
            outside_run: vec![0; c],
            alarm: vec![false; c],
        }
    }

    /// Evaluate sample `k` with residuals `r`: writes the band (lo, hi) and
    /// returns nothing; `alarms()` then holds the alarm states.
    pub fn step(&mut self, k: usize, r: &[f64], lo: &mut [f64], hi: &mut [f64]) {
        let s = &self.cal.settings;
        for c in 0..r.len() {
            let (m, sp) = match s.kind {
                ThresholdKind::Fixed => (self.cal.fixed.centre[c], self.cal.fixed.spread[c]),
                ThresholdKind::Adaptive => match self.cal.adaptive.get(k) {
                    Some(b) => (b.centre[c], b.spread[c]),
                    None => (self.cal.fixed.centre[c], self.cal.fixed.spread[c]),
                },
                ThresholdKind::Online => {
                    self.online[c].unwrap_or((self.cal.fixed.centre[c], self.cal.fixed.spread[c]))
                }
            };
            lo[c] = m - s.t_beta * sp;
            hi[c] = m + s.t_beta * sp;
            let outside = r[c] < lo[c] || r[c] > hi[c];
            self.outside_run[c] = if outside { self.outside_run[c] + 1 } else { 0 };
            self.alarm[c] = self.outside_run[c] >= s.debounce;
            if s.kind == ThresholdKind::Online && !outside && k >= self.cal.settle {
                let w = &mut self.windows[c];
                w.push(r[c]);
                let blended = self.blends[c].apply(w.mean(), s.spread_of(w.variance()));
                if w.is_full() {
                    self.online[c] = Some(blended);
                }
            }
        }
    }

    /// Alarm state per channel after the last `step`.
    pub fn alarms(&self) -> &[bool] {
        &self.alarm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_mean_and_variance_by_hand() {
        let mut w = Window::new(3);
        for v in [1.0, 2.0, 6.0] {
            w.push(v);
        }
        assert_eq!(w.mean(), 3.0);
        // (4 + 1 + 9) / 3
        assert!((w.variance() - 14.0 / 3.0).abs() < 1e-12);
        w.push(4.0); // window now 2, 6, 4
        assert_eq!(w.mean(), 4.0);
        assert!((w.variance() - 8.0 / 3.0).abs() < 1e-12);
        // Many pushes: the periodic recomputation keeps the sums exact.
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
        // It blends with the previous *windowed* value, not the previous blend.
        let (m, _) = b.apply(5.0, 0.0);
        assert!((m - (0.8 * 5.0 + 0.2 * 3.0)).abs() < 1e-15);
    }

    fn settings(kind: ThresholdKind) -> ThresholdSettings {
        ThresholdSettings {
            kind,
            window: 4,
            t_beta: 2.0,
            ..Default::default()
        }
    }

    #[test]
    fn fixed_band_from_pooled_calibration() {
        let mut cal = Calibrator::new(settings(ThresholdKind::Fixed), 1, 4, 1);
        cal.add_run(&[vec![100.0], vec![1.0], vec![3.0], vec![1.0]]);
        cal.add_run(&[vec![-100.0], vec![3.0], vec![1.0], vec![3.0]]);
        let c = cal.finish();
        // Sample 0 skipped (settling); pooled {1, 3, 1, 3, 1, 3}: mean 2, std 1.
        assert_eq!(c.fixed.centre, vec![2.0]);
        assert!((c.fixed.spread[0] - 1.0).abs() < 1e-12);
        let mut e = Evaluator::new(&c);
        let (mut lo, mut hi) = ([0.0], [0.0]);
        e.step(5, &[3.9], &mut lo, &mut hi);
        assert_eq!((lo[0], hi[0]), (0.0, 4.0));
        assert_eq!(e.alarms(), &[false]);
        e.step(6, &[4.1], &mut lo, &mut hi);
        assert_eq!(e.alarms(), &[true]);
        // Variance spread: 1 as well here, std 1 → same; check with spread 2.
        let s = ThresholdSettings {
            spread: Spread::Variance,
            ..settings(ThresholdKind::Fixed)
        };
        let mut cal = Calibrator::new(s, 1, 3, 0);
        cal.add_run(&[vec![0.0], vec![4.0], vec![2.0]]);
        let c = cal.finish();
        assert!((c.fixed.spread[0] - 8.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn adaptive_band_follows_a_centred_window() {
        let mut cal = Calibrator::new(
            ThresholdSettings {
                xi: 1.0,
                ..settings(ThresholdKind::Adaptive)
            },
            1,
            8,
            0,
        );
        let trace: Vec<Vec<f64>> = [0.0, 0.0, 0.0, 0.0, 4.0, 4.0, 4.0, 4.0]
            .iter()
            .map(|v| vec![*v])
            .collect();
        cal.add_run(&trace);
        let c = cal.finish();
        // k = 4: window [2, 6) = {0, 0, 4, 4}: mean 2, std 2.
        assert_eq!(c.adaptive[4].centre[0], 2.0);
        assert!((c.adaptive[4].spread[0] - 2.0).abs() < 1e-12);
        // k = 0: window [0, 2) = {0, 0}.
        assert_eq!(c.adaptive[0].centre[0], 0.0);
        // k = 7: window [5, 8) = {4, 4, 4}.
        assert_eq!(c.adaptive[7].centre[0], 4.0);
    }

    #[test]
    fn online_band_freezes_during_alarm_and_debounce_waits() {
        let mut cal = Calibrator::new(settings(ThresholdKind::Online), 1, 10, 0);
        cal.add_run(&[vec![-1.0], vec![1.0]]);
        let c = cal.finish();
        let s = ThresholdSettings {
            debounce: 2,
            ..c.settings
        };
        let c = Calibration { settings: s, ..c };
        let mut e = Evaluator::new(&c);
        let (mut lo, mut hi) = ([0.0], [0.0]);
        for (k, v) in [0.5, -0.5, 0.5, -0.5].iter().enumerate() {
            e.step(k, &[*v], &mut lo, &mut hi);
        }
        // Window full of ±0.5: online band 0 ± 2 · 0.5.
        e.step(4, &[0.0], &mut lo, &mut hi);
        assert!((hi[0] - 1.0).abs() < 0.3, "{}", hi[0]);
        e.step(5, &[9.0], &mut lo, &mut hi);
        let before = hi[0];
        assert_eq!(
            e.alarms(),
            &[false],
            "debounce 2: one sample outside is not an alarm"
        );
        e.step(6, &[9.0], &mut lo, &mut hi);
        assert_eq!(e.alarms(), &[true]);
        e.step(7, &[9.0], &mut lo, &mut hi);
        assert_eq!(hi[0], before, "the band does not learn the fault");
    }

    #[test]
    fn bad_settings_are_named() {
        let s = ThresholdSettings::default();
        assert!(s.validate(50).unwrap_err().contains("longer than the run"));
        assert!(
            "sometimes"
                .parse::<ThresholdKind>()
                .unwrap_err()
                .contains("unknown threshold kind")
        );
        assert!(
            ThresholdSettings { xi: 0.0, ..s }
                .validate(1000)
                .unwrap_err()
                .contains("xi")
        );
    }
}
