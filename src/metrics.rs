//! Detection metrics from the scenario's ground truth.
//!
//! Per run, sample by sample (after the settling time), for one residual
//! generator whose residual k is meant for the fault on sensor k:
//! - **detection** of a fault: its own residual is in alarm within
//!   `horizon` after onset (and before the fault ends); the delay is the
//!   first such sample minus the onset;
//! - **isolation**: within that horizon the first alarm to start is on the
//!   fault's own residual (or it is already in alarm at onset) and no other
//!   residual starts an alarm — a residual still in alarm for an earlier
//!   fault does not count against it;
//! - **false alarms**: alarm starts (rising edges, any residual) while no
//!   fault and no disturbance is active, per minute of that time, and
//!   whether the run had any; alarm starts while a disturbance (and no
//!   fault) is active are counted separately;
//! - **signature**: per fault, the fraction of its active samples in which
//!   each residual is in alarm.
//!
//! Everything is kept as integer counts (and a histogram of delays in
//! samples, exact for quantiles at the sampling resolution), so merging runs
//! is associative and commutative: the same numbers whatever the order or
//! thread count, in memory that does not grow with the number of runs.

use serde::{Deserialize, Serialize};

/// Ground truth of one scenario fault, in samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultWindow {
    /// Residual meant for it (its sensor, 0-based).
    pub residual: usize,
    /// First active sample.
    pub onset: usize,
    /// First inactive sample after onset (n_samples if it lasts).
    pub end: usize,
}

#[derive(Debug, Clone, PartialEq)]
struct FaultRun {
    window: FaultWindow,
    detected_at: Option<usize>,
    first_start: Option<usize>,
    other_start: bool,
    active: u64,
    alarm: Vec<u64>,
}

/// Metrics of one run as it is observed.
#[derive(Debug, Clone, PartialEq)]
pub struct RunAccumulator {
    settle: usize,
    horizon: usize,
    prev: Vec<bool>,
    faults: Vec<FaultRun>,
    ff_samples: u64,
    ff_starts: u64,
    dist_samples: u64,
    dist_starts: u64,
}

impl RunAccumulator {
    /// For `channels` residuals; `settle` and `horizon` in samples.
    pub fn new(channels: usize, faults: &[FaultWindow], settle: usize, horizon: usize) -> Self {
        Self {
            settle,
            horizon,
            prev: vec![false; channels],
            faults: faults
                .iter()
                .map(|w| FaultRun {
                    window: *w,
                    detected_at: None,
                    first_start: None,
                    other_start: false,
                    active: 0,
                    alarm: vec![0; channels],
                })
                .collect(),
            ff_samples: 0,
            ff_starts: 0,
            dist_samples: 0,
            dist_starts: 0,
        }
    }

    /// Observe sample k: which faults are active (by index into the fault
    /// list), whether a disturbance is active, and the alarm states.
    pub fn observe(&mut self, k: usize, fault_active: &[bool], disturbance: bool, alarm: &[bool]) {
        if k < self.settle {
            self.prev.copy_from_slice(alarm);
            return;
        }
        let starts = alarm
            .iter()
            .zip(&self.prev)
            .filter(|(a, p)| **a && !**p)
            .count() as u64;
        let any_fault = fault_active.iter().any(|a| *a);
        if !any_fault {
            if disturbance {
                self.dist_samples += 1;
                self.dist_starts += starts;
            } else {
                self.ff_samples += 1;
                self.ff_starts += starts;
            }
        }
        for (f, active) in self.faults.iter_mut().zip(fault_active) {
            if *active {
                f.active += 1;
                for (c, a) in alarm.iter().enumerate() {
                    f.alarm[c] += u64::from(*a);
                }
            }
            let w = f.window;
            let from = w.onset.max(self.settle);
            let to = (w.onset + self.horizon + 1).min(w.end);
            if k < from || k >= to {
                continue;
            }
            let own = w.residual;
            if f.detected_at.is_none() && alarm.get(own).copied().unwrap_or(false) {
                f.detected_at = Some(k - w.onset);
            }
            for (c, a) in alarm.iter().enumerate() {
                // An alarm "starts" on a rising edge, or — for the fault's
                // own residual — if it is already on at the window's start.
                let started = *a && (!self.prev[c] || (k == from && c == own));
                if started {
                    if f.first_start.is_none() {
                        f.first_start = Some(c);
                    }
                    if c != own {
                        f.other_start = true;
                    }
                }
            }
        }
        self.prev.copy_from_slice(alarm);
    }

    /// The integer summary of the run.
    pub fn finish(self) -> Aggregate {
        Aggregate {
            runs: 1,
            ff_samples: self.ff_samples,
            ff_starts: self.ff_starts,
            ff_runs_with_alarm: u64::from(self.ff_starts > 0),
            dist_samples: self.dist_samples,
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
                    FaultAggregate {
                        residual: f.window.residual,
                        detected: u64::from(f.detected_at.is_some()),
                        isolated: u64::from(
                            f.first_start == Some(f.window.residual) && !f.other_start,
                        ),
                        delays,
                        active: f.active,
                        alarm: f.alarm,
                    }
                })
                .collect(),
        }
    }
}

/// Counts of one fault over runs.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultAggregate {
    /// Its residual (sensor, 0-based).
    pub residual: usize,
    /// Runs in which it was detected.
    pub detected: u64,
    /// Runs in which it was isolated.
    pub isolated: u64,
    /// Histogram of detection delays in samples (index = delay).
    pub delays: Vec<u64>,
    /// Active samples.
    pub active: u64,
    /// Per residual: active samples in alarm.
    pub alarm: Vec<u64>,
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
    /// Restarts of the generator after numerical failures (see
    /// [`crate::observer::ResidualGenerator::restarts`]).
    pub restarts: u64,
    /// Per scenario fault.
    pub faults: Vec<FaultAggregate>,
}

impl Aggregate {
    /// Add another aggregate (of the same scenario and generator).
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
            for (x, y) in a.delays.iter_mut().zip(&b.delays) {
                *x += y;
            }
            for (x, y) in a.alarm.iter_mut().zip(&b.alarm) {
                *x += y;
            }
        }
        self
    }

    /// Rates and delays with sampling period `dt`.
    pub fn summary(&self, dt: f64) -> Summary {
        let runs = self.runs.max(1) as f64;
        let per_min = |starts: u64, samples: u64| {
            if samples == 0 {
                0.0
            } else {
                starts as f64 / (samples as f64 * dt / 60.0)
            }
        };
        Summary {
            runs: self.runs,
            false_alarms_per_min: per_min(self.ff_starts, self.ff_samples),
            false_alarm_run_fraction: self.ff_runs_with_alarm as f64 / runs,
            fault_free_time_s: self.ff_samples as f64 * dt / runs,
            disturbance_alarms_per_min: per_min(self.dist_starts, self.dist_samples),
            disturbance_time_s: self.dist_samples as f64 * dt / runs,
            generator_restarts: self.restarts,
            faults: self
                .faults
                .iter()
                .map(|f| {
                    let q = |p: f64| quantile(&f.delays, p).map(|d| d as f64 * dt);
                    FaultSummary {
                        label: format!("f{}", f.residual + 1),
                        sensor: f.residual + 1,
                        detection_rate: f.detected as f64 / runs,
                        mean_delay_s: mean(&f.delays).map(|d| d * dt),
                        median_delay_s: q(0.5),
                        p95_delay_s: q(0.95),
                        isolation_rate: f.isolated as f64 / runs,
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
    /// Sensor (1-based) = its residual.
    pub sensor: usize,
    /// Fraction of runs detected within the horizon.
    pub detection_rate: f64,
    /// Mean delay of detected runs (s).
    pub mean_delay_s: Option<f64>,
    /// Median delay (s).
    pub median_delay_s: Option<f64>,
    /// 95th percentile delay (s).
    pub p95_delay_s: Option<f64>,
    /// Fraction of runs isolated.
    pub isolation_rate: f64,
}

/// Metrics of one generator on one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Runs.
    pub runs: u64,
    /// Alarm starts per minute of fault- and disturbance-free time.
    pub false_alarms_per_min: f64,
    /// Fraction of runs with any such alarm.
    pub false_alarm_run_fraction: f64,
    /// Fault- and disturbance-free time per run (s).
    pub fault_free_time_s: f64,
    /// Alarm starts per minute of disturbed, fault-free time.
    pub disturbance_alarms_per_min: f64,
    /// Disturbed, fault-free time per run (s).
    pub disturbance_time_s: f64,
    /// Numerical restarts of the generator over all runs (0 for a healthy one).
    pub generator_restarts: u64,
    /// Per scenario fault.
    pub faults: Vec<FaultSummary>,
    /// Fault × residual: fraction of the fault's active time in alarm.
    pub signature: Vec<Vec<f64>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(
        acc: &mut RunAccumulator,
        alarms: &[[bool; 2]],
        fault: &dyn Fn(usize) -> Vec<bool>,
        dist: &dyn Fn(usize) -> bool,
    ) {
        for (k, a) in alarms.iter().enumerate() {
            acc.observe(k, &fault(k), dist(k), a);
        }
    }

    #[test]
    fn delay_isolation_and_false_alarms_by_hand() {
        // Two residuals, one fault on sensor 1 (residual 0) from sample 5.
        let w = [FaultWindow {
            residual: 0,
            onset: 5,
            end: 100,
        }];
        let mut acc = RunAccumulator::new(2, &w, 1, 4);
        let (f, t) = (false, true);
        let alarms = [
            [t, f], // k0: settling, ignored
            [f, f],
            [f, t], // k2: false alarm start (fault-free, no disturbance)
            [f, f],
            [f, f],
            [f, f], // k5 onset
            [f, f],
            [t, f], // k7: own residual, delay 2
            [t, f],
            [t, f],
        ];
        feed(&mut acc, &alarms, &|k| vec![k >= 5], &|_| false);
        let a = acc.finish();
        assert_eq!(a.ff_samples, 4); // k1..k4
        assert_eq!(a.ff_starts, 1);
        assert_eq!(a.ff_runs_with_alarm, 1);
        let s = a.summary(0.5);
        assert_eq!(s.faults[0].detection_rate, 1.0);
        assert_eq!(s.faults[0].mean_delay_s, Some(1.0));
        assert_eq!(s.faults[0].isolation_rate, 1.0);
        // 1 start in 4 samples of 0.5 s = 2 s: 30 per minute.
        assert!((s.false_alarms_per_min - 30.0).abs() < 1e-12);
        // Signature: fault active k5..k9 (5 samples), residual 0 on 3 of them.
        assert!((s.signature[0][0] - 0.6).abs() < 1e-12);
        assert_eq!(s.signature[0][1], 0.0);
    }

    #[test]
    fn other_residual_first_breaks_isolation_and_late_alarm_misses() {
        let w = [FaultWindow {
            residual: 1,
            onset: 2,
            end: 100,
        }];
        let (f, t) = (false, true);
        let mut acc = RunAccumulator::new(2, &w, 0, 3);
        feed(
            &mut acc,
            &[[f, f], [f, f], [t, f], [t, t], [t, t]],
            &|k| vec![k >= 2],
            &|_| false,
        );
        let s = acc.finish().summary(1.0);
        assert_eq!(s.faults[0].detection_rate, 1.0);
        assert_eq!(s.faults[0].mean_delay_s, Some(1.0));
        assert_eq!(s.faults[0].isolation_rate, 0.0);
        // Alarm only after the horizon (onset 2 + 3 = 5): not detected.
        let mut acc = RunAccumulator::new(2, &w, 0, 3);
        feed(
            &mut acc,
            &[[f, f]; 6]
                .iter()
                .copied()
                .chain([[f, t]])
                .collect::<Vec<_>>(),
            &|k| vec![k >= 2],
            &|_| false,
        );
        assert_eq!(acc.finish().summary(1.0).faults[0].detection_rate, 0.0);
    }

    #[test]
    fn persistent_alarm_of_an_earlier_fault_does_not_break_isolation() {
        let w = [
            FaultWindow {
                residual: 0,
                onset: 1,
                end: 100,
            },
            FaultWindow {
                residual: 1,
                onset: 4,
                end: 100,
            },
        ];
        let (f, t) = (false, true);
        let mut acc = RunAccumulator::new(2, &w, 0, 3);
        feed(
            &mut acc,
            &[[f, f], [t, f], [t, f], [t, f], [t, f], [t, t], [t, t]],
            &|k| vec![k >= 1, k >= 4],
            &|_| false,
        );
        let s = acc.finish().summary(1.0);
        assert_eq!(s.faults[1].isolation_rate, 1.0);
        assert_eq!(s.faults[1].median_delay_s, Some(1.0));
    }

    #[test]
    fn disturbance_alarms_are_counted_apart() {
        let mut acc = RunAccumulator::new(2, &[], 0, 3);
        let (f, t) = (false, true);
        feed(
            &mut acc,
            &[[f, f], [t, f], [f, f], [t, t]],
            &|_| vec![],
            &|k| k >= 2,
        );
        let a = acc.finish();
        assert_eq!((a.ff_starts, a.dist_starts, a.dist_samples), (1, 2, 2));
    }

    #[test]
    fn merge_and_quantiles() {
        let w = [FaultWindow {
            residual: 0,
            onset: 0,
            end: 100,
        }];
        let one = |d: usize| {
            let mut acc = RunAccumulator::new(1, &w, 0, 10);
            for k in 0..12 {
                acc.observe(k, &[true], false, &[k >= d]);
            }
            acc.finish()
        };
        let all = [0, 1, 1, 2, 9]
            .iter()
            .map(|d| one(*d))
            .reduce(Aggregate::merge)
            .unwrap();
        let s = all.summary(1.0);
        assert_eq!(s.runs, 5);
        assert_eq!(s.faults[0].median_delay_s, Some(1.0));
        assert_eq!(s.faults[0].p95_delay_s, Some(9.0));
        assert!((s.faults[0].mean_delay_s.unwrap() - 13.0 / 5.0).abs() < 1e-12);
        assert_eq!(quantile(&[0, 0], 0.5), None);
    }
}
