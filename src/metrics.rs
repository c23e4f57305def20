//! Detection metrics from the scenario's ground truth.
//!
//! Per run, sample by sample (after the settling time), for one detector:
//! - each fault's **window** runs from its onset for `horizon` samples, cut
//!   at the fault's end and at the next fault's onset (any sensor), so that
//!   a detector catching the next fault at once is not scored against the
//!   previous one;
//! - **detection**: an alarm starts (a rising edge on any residual) inside
//!   the window; the delay is that sample minus the onset. A residual still
//!   in alarm from before the onset does not count;
//! - **isolation**: the diagnosis that the first alarm in the window
//!   triggered (decided `isolation.window` samples later) names the
//!   fault's sensor; the **confusion** matrix counts, per fault, the sensor
//!   declared (or none: no alarm, or no hypothesis fitted), and the
//!   estimated sizes of the correct declarations are summed;
//! - **false alarms**: alarm starts (per residual) while no fault and no
//!   disturbance acts, outside the `horizon` after a fault ends (the
//!   change back is a real change, not a false alarm); alarm starts while a
//!   disturbance (and no fault) acts are counted apart;
//! - **signature**: per fault, the fraction of its active samples in which
//!   each residual is in alarm.
//!
//! Everything is kept as integer counts (and a histogram of delays in
//! samples, exact for quantiles at the sampling resolution) or sums merged
//! in a fixed order, so merging runs gives the same numbers whatever the
//! thread count, in memory that does not grow with the number of runs.

use crate::detection::Diagnosis;
use serde::{Deserialize, Serialize};

/// Ground truth of one scenario fault, in samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultWindow {
    /// Its sensor (0-based).
    pub sensor: usize,
    /// First active sample.
    pub onset: usize,
    /// First inactive sample after onset (n_samples if it lasts).
    pub end: usize,
    /// Its size (sensor units; the magnitude of the scenario's fault).
    pub magnitude: f64,
}

impl FaultWindow {
    /// The samples in which this fault's detection is scored:
    /// [onset, min(onset + horizon + 1, end, next onset)).
    pub fn scored(&self, horizon: usize, next_onset: Option<usize>) -> (usize, usize) {
        let mut to = (self.onset + horizon + 1).min(self.end);
        if let Some(n) = next_onset {
            to = to.min(n);
        }
        (self.onset, to.max(self.onset))
    }
}

#[derive(Debug, Clone, PartialEq)]
struct FaultRun {
    window: FaultWindow,
    from: usize,
    to: usize,
    detected_at: Option<usize>,
    alarm_k: Option<usize>,
    declared: Option<Option<usize>>,
    size: f64,
    active: u64,
    alarm: Vec<u64>,
}

/// What is true of one sample for every detector: which faults act,
/// whether a disturbance acts, whether a fault has just ended; and the
/// fault-free and disturbed samples of the run so far (the same for every
/// detector, so counted once here).
#[derive(Debug, Clone)]
pub struct SampleContext {
    /// Samples before this raise no alarm and are not counted.
    pub settle: usize,
    /// Fault- and disturbance-free samples so far (after the settling time).
    pub ff_samples: u64,
    /// Disturbed, fault-free samples so far.
    pub dist_samples: u64,
    /// Sample index.
    pub k: usize,
    /// Per scenario fault: active.
    pub active: Vec<bool>,
    /// Any fault active.
    pub any_fault: bool,
    /// A disturbance acts.
    pub disturbed: bool,
    /// Within `horizon` after a fault ended (its change back is not a false alarm).
    pub recovering: bool,
}

impl SampleContext {
    /// An empty context for `faults` faults and a settling time of `settle` samples.
    pub fn new(faults: usize, settle: usize) -> Self {
        Self {
            settle,
            ff_samples: 0,
            dist_samples: 0,
            k: 0,
            active: vec![false; faults],
            any_fault: false,
            disturbed: false,
            recovering: false,
        }
    }

    /// Set for sample k, with the faults' activity given by `active(i)`.
    pub fn set(
        &mut self,
        k: usize,
        windows: &[FaultWindow],
        horizon: usize,
        disturbed: bool,
        active: impl Fn(usize) -> bool,
    ) {
        self.k = k;
        for (i, a) in self.active.iter_mut().enumerate() {
            *a = active(i);
        }
        self.any_fault = self.active.iter().any(|a| *a);
        self.disturbed = disturbed;
        self.recovering = windows.iter().any(|w| w.end <= k && k < w.end + horizon);
        if k >= self.settle && !self.any_fault && !self.recovering {
            if disturbed {
                self.dist_samples += 1;
            } else {
                self.ff_samples += 1;
            }
        }
    }
}

/// Metrics of one run as it is observed.
#[derive(Debug, Clone, PartialEq)]
pub struct RunAccumulator {
    settle: usize,
    horizon: usize,
    sensors: usize,
    faults: Vec<FaultRun>,
    ff_starts: u64,
    dist_starts: u64,
}

impl RunAccumulator {
    /// For `channels` residuals and `sensors` sensors; `settle` and `horizon`
    /// in samples.
    pub fn new(
        channels: usize,
        sensors: usize,
        faults: &[FaultWindow],
        settle: usize,
        horizon: usize,
    ) -> Self {
        let mut onsets: Vec<usize> = faults.iter().map(|f| f.onset).collect();
        onsets.sort_unstable();
        Self {
            settle,
            horizon,
            sensors,
            faults: faults
                .iter()
                .map(|w| {
                    let next = onsets.iter().copied().find(|&o| o > w.onset);
                    let (from, to) = w.scored(horizon, next);
                    FaultRun {
                        window: *w,
                        from: from.max(settle),
                        to,
                        detected_at: None,
                        alarm_k: None,
                        declared: None,
                        size: 0.0,
                        active: 0,
                        alarm: vec![0; channels],
                    }
                })
                .collect(),
            ff_starts: 0,
            dist_starts: 0,
        }
    }

    /// Observe a sample: its context, how many alarms started at it, the
    /// alarm states (for the signature; `None` to skip it) and a diagnosis
    /// decided at it.
    pub fn observe(
        &mut self,
        ctx: &SampleContext,
        starts: usize,
        alarm: Option<&[bool]>,
        diagnosis: Option<&Diagnosis>,
    ) {
        if let Some(d) = diagnosis {
            for f in &mut self.faults {
                if f.alarm_k == Some(d.alarm_k) && f.declared.is_none() {
                    f.declared = Some(d.sensor);
                    f.size = d.size;
                }
            }
        }
        let k = ctx.k;
        // Nothing to count: the sample counts are the context's.
        if k < self.settle || (starts == 0 && alarm.is_none()) {
            return;
        }
        let starts = starts as u64;
        if !ctx.any_fault && !ctx.recovering {
            if ctx.disturbed {
                self.dist_starts += starts;
            } else {
                self.ff_starts += starts;
            }
        }
        for (f, active) in self.faults.iter_mut().zip(&ctx.active) {
            if *active && let Some(alarm) = alarm {
                f.active += 1;
                for (c, a) in alarm.iter().enumerate() {
                    f.alarm[c] += u64::from(*a);
                }
            }
            if starts > 0 && f.detected_at.is_none() && k >= f.from && k < f.to {
                f.detected_at = Some(k - f.window.onset);
                f.alarm_k = Some(k);
            }
        }
    }

    /// The summary of the run, whose samples `ctx` counted.
    pub fn finish(self, ctx: &SampleContext) -> Aggregate {
        let sensors = self.sensors;
        Aggregate {
            runs: 1,
            ff_samples: ctx.ff_samples,
            ff_starts: self.ff_starts,
            ff_runs_with_alarm: u64::from(self.ff_starts > 0),
            dist_samples: ctx.dist_samples,
            dist_starts: self.dist_starts,
            restarts: 0,
            faults: self
                .faults
                .into_iter()
                .map(|f| {
                    let mut delays = vec![0; self.horizon + 1];
                    if let Some(d) = f.detected_at {
                        delays[d] += 1;
                    }
                    // Confusion: declared sensor, or "none" (last column).
                    let mut confusion = vec![0; sensors + 1];
                    let col = match f.declared {
                        Some(Some(s)) if s < sensors => s,
                        _ => sensors,
                    };
                    confusion[col] += 1;
                    let correct = f.declared == Some(Some(f.window.sensor));
                    FaultAggregate {
                        sensor: f.window.sensor,
                        magnitude: f.window.magnitude,
                        detected: u64::from(f.detected_at.is_some()),
                        isolated: u64::from(correct),
                        delays,
                        active: f.active,
                        alarm: f.alarm,
                        confusion,
                        size_sum: if correct { f.size } else { 0.0 },
                        size_sumsq: if correct { f.size * f.size } else { 0.0 },
                    }
                })
                .collect(),
        }
    }
}

/// Counts of one fault over runs.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultAggregate {
    /// Its sensor (0-based).
    pub sensor: usize,
    /// Its true size.
    pub magnitude: f64,
    /// Runs in which it was detected.
    pub detected: u64,
    /// Runs in which it was isolated (its sensor declared).
    pub isolated: u64,
    /// Histogram of detection delays in samples (index = delay).
    pub delays: Vec<u64>,
    /// Active samples.
    pub active: u64,
    /// Per residual: active samples in alarm.
    pub alarm: Vec<u64>,
    /// Runs per declared sensor, and "none" last.
    pub confusion: Vec<u64>,
    /// Sum of the estimated sizes of correct declarations.
    pub size_sum: f64,
    /// Sum of their squares.
    pub size_sumsq: f64,
}

/// Counts over runs; merge with [`Aggregate::merge`].
#[derive(Debug, Clone, PartialEq)]
pub struct Aggregate {
    /// Runs.
    pub runs: u64,
    /// Fault- and disturbance-free samples.
    pub ff_samples: u64,
    /// Alarm starts in them.
    pub ff_starts: u64,
    /// Runs with at least one such alarm.
    pub ff_runs_with_alarm: u64,
    /// Disturbed, fault-free samples.
    pub dist_samples: u64,
    /// Alarm starts in them.
    pub dist_starts: u64,
    /// Restarts of the generators after numerical failures.
    pub restarts: u64,
    /// Per scenario fault.
    pub faults: Vec<FaultAggregate>,
}

impl Aggregate {
    /// No run yet, for `channels` residuals.
    pub fn empty(channels: usize) -> Aggregate {
        let mut a = RunAccumulator::new(channels, 0, &[], 0, 0).finish(&SampleContext::new(0, 0));
        a.runs = 0;
        a.ff_runs_with_alarm = 0;
        a
    }

    /// Add another aggregate (of the same scenario and detector), merged
    /// in run order.
    pub fn merge(mut self, other: Aggregate) -> Aggregate {
        self.runs += other.runs;
        self.ff_samples += other.ff_samples;
        self.ff_starts += other.ff_starts;
        self.ff_runs_with_alarm += other.ff_runs_with_alarm;
        self.dist_samples += other.dist_samples;
        self.dist_starts += other.dist_starts;
        self.restarts += other.restarts;
        for (a, b) in self.faults.iter_mut().zip(other.faults) {
            a.detected += b.detected;
            a.isolated += b.isolated;
            a.active += b.active;
            a.size_sum += b.size_sum;
            a.size_sumsq += b.size_sumsq;
            for (x, y) in a.delays.iter_mut().zip(&b.delays) {
                *x += y;
            }
            for (x, y) in a.alarm.iter_mut().zip(&b.alarm) {
                *x += y;
            }
            for (x, y) in a.confusion.iter_mut().zip(&b.confusion) {
                *x += y;
            }
        }
        self
    }

    /// Rates and delays with sampling period `dt`; `labels` names the faults.
    pub fn summary(&self, dt: f64, labels: &[String]) -> Summary {
        let runs = self.runs.max(1) as f64;
        let per_hour = |starts: u64, samples: u64| {
            if samples == 0 {
                0.0
            } else {
                starts as f64 / (samples as f64 * dt / 3600.0)
            }
        };
        Summary {
            runs: self.runs,
            false_alarms_per_hour: per_hour(self.ff_starts, self.ff_samples),
            false_alarm_run_fraction: self.ff_runs_with_alarm as f64 / runs,
            fault_free_time_s: self.ff_samples as f64 * dt / runs,
            false_alarms: self.ff_starts,
            disturbance_alarms_per_min: per_hour(self.dist_starts, self.dist_samples) / 60.0,
            disturbance_time_s: self.dist_samples as f64 * dt / runs,
            generator_restarts: self.restarts,
            faults: self
                .faults
                .iter()
                .enumerate()
                .map(|(i, f)| {
                    let q = |p: f64| quantile(&f.delays, p).map(|d| d as f64 * dt);
                    let n = f.isolated as f64;
                    FaultSummary {
                        label: labels
                            .get(i)
                            .cloned()
                            .unwrap_or_else(|| format!("f{}", f.sensor + 1)),
                        sensor: f.sensor + 1,
                        magnitude: f.magnitude,
                        detection_rate: f.detected as f64 / runs,
                        mean_delay_s: mean(&f.delays).map(|d| d * dt),
                        median_delay_s: q(0.5),
                        p95_delay_s: q(0.95),
                        max_delay_s: q(1.0),
                        isolation_rate: f.isolated as f64 / runs,
                        confusion: f.confusion.clone(),
                        mean_estimated_size: (n > 0.0).then(|| f.size_sum / n),
                        estimated_size_std: (n > 1.0).then(|| {
                            ((f.size_sumsq - f.size_sum * f.size_sum / n) / (n - 1.0))
                                .max(0.0)
                                .sqrt()
                        }),
                    }
                })
                .collect(),
            signature: self
                .faults
                .iter()
                .map(|f| {
                    f.alarm
                        .iter()
                        .map(|a| {
                            if f.active == 0 {
                                0.0
                            } else {
                                *a as f64 / f.active as f64
                            }
                        })
                        .collect()
                })
                .collect(),
        }
    }
}

fn mean(hist: &[u64]) -> Option<f64> {
    let n: u64 = hist.iter().sum();
    (n > 0).then(|| {
        hist.iter()
            .enumerate()
            .map(|(d, c)| d as f64 * *c as f64)
            .sum::<f64>()
            / n as f64
    })
}

/// Nearest-rank quantile of a histogram: the smallest d whose cumulative
/// count reaches ⌈p n⌉.
pub fn quantile(hist: &[u64], p: f64) -> Option<usize> {
    let n: u64 = hist.iter().sum();
    if n == 0 {
        return None;
    }
    let rank = ((p * n as f64).ceil() as u64).max(1);
    let mut cum = 0;
    for (d, c) in hist.iter().enumerate() {
        cum += c;
        if cum >= rank {
            return Some(d);
        }
    }
    None
}

/// Metrics of one fault over the runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultSummary {
    /// The fault's label: `f<sensor>`, or `f<sensor>@<onset>s` when the
    /// scenario has several faults on that sensor.
    pub label: String,
    /// Sensor (1-based).
    pub sensor: usize,
    /// True size.
    pub magnitude: f64,
    /// Fraction of runs detected within the horizon.
    pub detection_rate: f64,
    /// Mean delay of detected runs (s).
    pub mean_delay_s: Option<f64>,
    /// Median delay (s).
    pub median_delay_s: Option<f64>,
    /// 95th percentile delay (s).
    pub p95_delay_s: Option<f64>,
    /// Longest delay of a detected run (s).
    #[serde(default)]
    pub max_delay_s: Option<f64>,
    /// Fraction of runs in which the fault's sensor was declared.
    pub isolation_rate: f64,
    /// Runs per declared sensor (1, 2, …), then "none".
    pub confusion: Vec<u64>,
    /// Mean estimated size of the correct declarations.
    pub mean_estimated_size: Option<f64>,
    /// Their standard deviation.
    pub estimated_size_std: Option<f64>,
}

/// Metrics of one detector on one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Runs.
    pub runs: u64,
    /// Alarm starts per hour of fault- and disturbance-free time.
    pub false_alarms_per_hour: f64,
    /// Those alarm starts.
    pub false_alarms: u64,
    /// Fraction of runs with any such alarm.
    pub false_alarm_run_fraction: f64,
    /// Fault- and disturbance-free time per run (s).
    pub fault_free_time_s: f64,
    /// Alarm starts per minute of disturbed, fault-free time.
    pub disturbance_alarms_per_min: f64,
    /// Disturbed, fault-free time per run (s).
    pub disturbance_time_s: f64,
    /// Numerical restarts of the generators over all runs (0 for a healthy one).
    pub generator_restarts: u64,
    /// Per scenario fault.
    pub faults: Vec<FaultSummary>,
    /// Fault × residual: fraction of the fault's active time in alarm.
    pub signature: Vec<Vec<f64>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detection::hypothesis::Shape;

    /// Feed alarm patterns, starts counted from rising edges; the
    /// context, whose sample counts `finish` needs.
    fn feed(
        acc: &mut RunAccumulator,
        alarms: &[[bool; 2]],
        fault: &dyn Fn(usize) -> Vec<bool>,
        dist: &dyn Fn(usize) -> bool,
        diag: &dyn Fn(usize) -> Option<Diagnosis>,
    ) -> SampleContext {
        let n = fault(0).len();
        let mut ctx = SampleContext::new(n, acc.settle);
        let windows: Vec<FaultWindow> = acc.faults.iter().map(|f| f.window).collect();
        let mut prev = [false; 2];
        for (k, a) in alarms.iter().enumerate() {
            let act = fault(k);
            ctx.set(k, &windows, acc.horizon, dist(k), |i| act[i]);
            let starts = a.iter().zip(&prev).filter(|(x, p)| **x && !**p).count();
            acc.observe(&ctx, starts, Some(a), diag(k).as_ref());
            prev = *a;
        }
        ctx
    }

    fn diagnosis(alarm_k: usize, decided_k: usize, sensor: Option<usize>) -> Diagnosis {
        Diagnosis {
            alarm_k,
            decided_k,
            sensor,
            shape: Shape::Step,
            size: 0.5,
            onset_k: alarm_k,
            gain: 100.0,
        }
    }

    fn window(sensor: usize, onset: usize, end: usize) -> FaultWindow {
        FaultWindow {
            sensor,
            onset,
            end,
            magnitude: 0.4,
        }
    }

    #[test]
    fn delay_isolation_and_false_alarms_by_hand() {
        let w = [window(0, 5, 100)];
        let mut acc = RunAccumulator::new(2, 2, &w, 1, 4);
        let (f, t) = (false, true);
        let alarms = [
            [t, f], // k0: settling, ignored
            [f, f],
            [f, t], // k2: false alarm start
            [f, f],
            [f, f],
            [f, f], // k5 onset
            [f, f],
            [f, t], // k7: an alarm starts (on the other residual): delay 2
            [f, t],
            [f, t],
        ];
        let ctx = feed(&mut acc, &alarms, &|k| vec![k >= 5], &|_| false, &|k| {
            (k == 9).then(|| diagnosis(7, 9, Some(0)))
        });
        let a = acc.finish(&ctx);
        assert_eq!(a.ff_samples, 4);
        assert_eq!(a.ff_starts, 1);
        let s = a.summary(0.5, &[]);
        assert_eq!(s.faults[0].detection_rate, 1.0);
        assert_eq!(s.faults[0].mean_delay_s, Some(1.0));
        assert_eq!(s.faults[0].isolation_rate, 1.0);
        assert_eq!(s.faults[0].confusion, vec![1, 0, 0]);
        assert_eq!(s.faults[0].mean_estimated_size, Some(0.5));
        // 1 start in 4 samples of 0.5 s = 2 s: 1800 per hour.
        assert!((s.false_alarms_per_hour - 1800.0).abs() < 1e-9);
        assert!((s.signature[0][1] - 0.6).abs() < 1e-12);
    }

    #[test]
    fn windows_are_cut_at_the_next_onset_and_a_wrong_declaration_is_confused() {
        // f3 at 2 and f4 at 4: an alarm at 4 belongs to f4, not to f3.
        let w = [window(0, 2, 100), window(1, 4, 100)];
        let (f, t) = (false, true);
        let mut acc = RunAccumulator::new(2, 2, &w, 0, 10);
        let ctx = feed(
            &mut acc,
            &[[f, f], [f, f], [f, f], [f, f], [f, t], [f, t]],
            &|k| vec![k >= 2, k >= 4],
            &|_| false,
            &|k| (k == 5).then(|| diagnosis(4, 5, Some(0))),
        );
        let s = acc.finish(&ctx).summary(1.0, &["f1".into(), "f2".into()]);
        assert_eq!(s.faults[0].detection_rate, 0.0);
        assert_eq!(s.faults[0].confusion, vec![0, 0, 1], "missed: none");
        assert_eq!(s.faults[1].detection_rate, 1.0);
        assert_eq!(s.faults[1].median_delay_s, Some(0.0));
        assert_eq!(s.faults[1].isolation_rate, 0.0);
        assert_eq!(s.faults[1].confusion, vec![1, 0, 0], "declared sensor 1");
    }

    #[test]
    fn an_alarm_already_on_does_not_detect_and_recovery_is_not_false() {
        let w = [window(0, 3, 5)];
        let (f, t) = (false, true);
        let mut acc = RunAccumulator::new(2, 2, &w, 0, 2);
        let ctx = feed(
            &mut acc,
            // On since k1 (a false alarm), still on at the onset: not a detection.
            &[
                [f, f],
                [t, f],
                [t, f],
                [t, f],
                [t, f],
                [f, f],
                [f, t],
                [f, f],
                [f, t],
            ],
            &|k| vec![(3..5).contains(&k)],
            &|_| false,
            &|_| None,
        );
        let a = acc.finish(&ctx);
        // k6 is within 2 samples of the end (5): recovery, not counted; k8 is.
        assert_eq!(a.ff_starts, 2);
        assert_eq!(a.faults[0].detected, 0);
    }

    #[test]
    fn disturbance_alarms_are_counted_apart() {
        let mut acc = RunAccumulator::new(2, 2, &[], 0, 3);
        let (f, t) = (false, true);
        let ctx = feed(
            &mut acc,
            &[[f, f], [t, f], [f, f], [t, t]],
            &|_| vec![],
            &|k| k >= 2,
            &|_| None,
        );
        let a = acc.finish(&ctx);
        assert_eq!((a.ff_starts, a.dist_starts, a.dist_samples), (1, 2, 2));
    }

    #[test]
    fn merge_and_quantiles() {
        let w = [window(0, 1, 100)];
        let one = |d: usize| {
            let mut acc = RunAccumulator::new(1, 1, &w, 0, 10);
            let mut ctx = SampleContext::new(1, 0);
            for k in 0..12 {
                ctx.set(k, &w, 10, false, |_| k >= 1);
                acc.observe(&ctx, usize::from(k == d + 1), Some(&[k > d]), None);
            }
            acc.finish(&ctx)
        };
        let all = [0, 1, 1, 2, 9]
            .iter()
            .map(|d| one(*d))
            .reduce(Aggregate::merge)
            .unwrap();
        let s = all.summary(1.0, &[]);
        assert_eq!(s.runs, 5);
        assert_eq!(s.faults[0].median_delay_s, Some(1.0));
        assert_eq!(s.faults[0].p95_delay_s, Some(9.0));
        assert_eq!(s.faults[0].max_delay_s, Some(9.0));
        assert!((s.faults[0].mean_delay_s.unwrap() - 13.0 / 5.0).abs() < 1e-12);
        assert_eq!(quantile(&[0, 0], 0.5), None);
    }
}
