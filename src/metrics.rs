//! Detection metrics from the scenario's ground truth.
//!
//! Per run, sample by sample (after the settling time), for one detector:
//! - each fault's **window** runs from its onset for `horizon` samples, cut
//!   at the fault's end and at the next fault's onset (any sensor), so that
//!   a detector catching the next fault at once is not scored against the
//!   previous one;
//! - an **alarm episode** begins where a channel starts an alarm after the
//!   detector was quiet for longer than its isolation window (the detector
//!   says so, [`crate::detection::Alarms::episode`]); every episode gets one
//!   diagnosis, and the alarms that follow within the window are part of it;
//! - **every episode is scored**: one that begins inside a fault's window
//!   is matched to that fault (right or wrong sensor); one inside the
//!   `horizon` after a fault ends is the change back (recovery); one inside
//!   the `horizon` after a change of the true robot (a payload picked up)
//!   is matched to that change; every other one is a **false alarm**,
//!   before, between or after the faults;
//! - **detection**: the first alarm start inside a fault's window, on any
//!   residual; the delay is that sample minus the onset. An alarm still on
//!   from before the onset does not count. The episodes matched to the
//!   fault are its alarms (more than one per detected fault is
//!   **fragmentation**);
//! - **isolation**: the diagnosis that the detecting start triggered
//!   (decided `isolation.window` samples later; a start inside an earlier
//!   episode triggers none) names the fault's sensor; the
//!   **confusion** matrix counts, per fault, the sensor declared (or none:
//!   no alarm, no hypothesis fitted, or a model change), and the estimated
//!   sizes of the correct declarations are summed;
//! - a **wrong diagnosis** names a sensor that is not the faulty one (on a
//!   false episode, any sensor; on a change's, any sensor), or calls a
//!   fault a model change; each run's first one is timed;
//! - **whole-run false alarms**: false episodes per hour of the time
//!   outside fault windows, recoveries and changes (fault-free *and*
//!   post-fault time), apart from disturbed time, whose false episodes are
//!   counted per minute;
//! - the **pre-fault figure** (kept as it was): alarm starts per residual
//!   while no fault and no disturbance acts, outside the `horizon` after a
//!   fault ends; alarm starts while a disturbance (and no fault) acts are
//!   counted apart;
//! - **signature**: per fault, the fraction of its active samples in which
//!   each residual is in alarm.
//!
//! Everything is kept as integer counts (and a histogram of delays in
//! samples, exact for quantiles at the sampling resolution) or sums merged
//! in a fixed order, so merging runs gives the same numbers whatever the
//! thread count, in memory that does not grow with the number of runs.

use crate::detection::Diagnosis;
use crate::detection::budget::MeasuredRate;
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

/// The scored windows [from, to) of `windows`, each cut at the next onset.
fn scored_windows(windows: &[FaultWindow], horizon: usize) -> Vec<(usize, usize)> {
    let mut onsets: Vec<usize> = windows.iter().map(|f| f.onset).collect();
    onsets.sort_unstable();
    windows
        .iter()
        .map(|w| {
            let next = onsets.iter().copied().find(|&o| o > w.onset);
            w.scored(horizon, next)
        })
        .collect()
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
    episodes: u64,
}

/// What an alarm episode was scored as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Class {
    /// Inside fault i's window.
    Fault(usize),
    /// Within the horizon after a fault ended.
    Recovery,
    /// Within the horizon after change i of the true robot.
    Change(usize),
    /// A false alarm, during a disturbance or not.
    False { disturbed: bool },
}

/// Where sample k stands for the whole-run scoring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum Place {
    /// Outside every window: false-alarm exposure.
    #[default]
    Exposed,
    Fault(usize),
    Recovery,
    Change(usize),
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
    /// Whole-run false-alarm exposure so far: samples outside fault
    /// windows, recoveries and changes, without a disturbance.
    pub exposed_samples: u64,
    /// The same, with a disturbance acting.
    pub exposed_dist_samples: u64,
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
    windows: Vec<FaultWindow>,
    scored: Vec<(usize, usize)>,
    changes: Vec<usize>,
    horizon: usize,
    place: Place,
}

impl SampleContext {
    /// An empty context for a run with fault `windows`, changes of the true
    /// robot at samples `changes`, a settling time of `settle` samples and
    /// a detection horizon of `horizon` samples.
    pub fn new(windows: &[FaultWindow], changes: &[usize], settle: usize, horizon: usize) -> Self {
        Self {
            settle,
            ff_samples: 0,
            dist_samples: 0,
            exposed_samples: 0,
            exposed_dist_samples: 0,
            k: 0,
            active: vec![false; windows.len()],
            any_fault: false,
            disturbed: false,
            recovering: false,
            scored: scored_windows(windows, horizon),
            windows: windows.to_vec(),
            changes: changes.to_vec(),
            horizon,
            place: Place::Exposed,
        }
    }

    /// Set for sample k, with the faults' activity given by `active(i)`.
    pub fn set(&mut self, k: usize, disturbed: bool, active: impl Fn(usize) -> bool) {
        self.k = k;
        for (i, a) in self.active.iter_mut().enumerate() {
            *a = active(i);
        }
        self.any_fault = self.active.iter().any(|a| *a);
        self.disturbed = disturbed;
        let h = self.horizon;
        self.recovering = self.windows.iter().any(|w| w.end <= k && k < w.end + h);
        self.place = if let Some(i) = self.scored.iter().position(|&(a, b)| a <= k && k < b) {
            Place::Fault(i)
        } else if self.recovering {
            Place::Recovery
        } else if let Some(i) = self.changes.iter().position(|&c| c <= k && k <= c + h) {
            Place::Change(i)
        } else {
            Place::Exposed
        };
        if k >= self.settle {
            if !self.any_fault && !self.recovering {
                if disturbed {
                    self.dist_samples += 1;
                } else {
                    self.ff_samples += 1;
                }
            }
            if self.place == Place::Exposed {
                if disturbed {
                    self.exposed_dist_samples += 1;
                } else {
                    self.exposed_samples += 1;
                }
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
    /// This run's episodes: first sample and class (diagnoses arrive later).
    episodes: Vec<(usize, Class)>,
    false_episodes: u64,
    false_dist_episodes: u64,
    /// Per change: a sensor was named, a model change was reported.
    changes: Vec<(bool, bool)>,
    wrong: u64,
    first_wrong: Option<usize>,
}

impl RunAccumulator {
    /// For `channels` residuals, `sensors` sensors, the scenario's fault
    /// windows and `changes` changes of the true robot; `settle` and
    /// `horizon` in samples.
    pub fn new(
        channels: usize,
        sensors: usize,
        faults: &[FaultWindow],
        changes: usize,
        settle: usize,
        horizon: usize,
    ) -> Self {
        let scored = scored_windows(faults, horizon);
        Self {
            settle,
            horizon,
            sensors,
            faults: faults
                .iter()
                .zip(scored)
                .map(|(w, (from, to))| FaultRun {
                    window: *w,
                    from: from.max(settle),
                    to,
                    detected_at: None,
                    alarm_k: None,
                    declared: None,
                    size: 0.0,
                    active: 0,
                    alarm: vec![0; channels],
                    episodes: 0,
                })
                .collect(),
            ff_starts: 0,
            dist_starts: 0,
            episodes: Vec::new(),
            false_episodes: 0,
            false_dist_episodes: 0,
            changes: vec![(false, false); changes],
            wrong: 0,
            first_wrong: None,
        }
    }

    /// Observe a sample: its context, how many alarms started at it,
    /// whether an alarm episode began at it, the alarm states (for the
    /// signature; `None` to skip it) and a diagnosis decided at it.
    pub fn observe(
        &mut self,
        ctx: &SampleContext,
        starts: usize,
        episode: bool,
        alarm: Option<&[bool]>,
        diagnosis: Option<&Diagnosis>,
    ) {
        if let Some(d) = diagnosis {
            self.diagnosed(d);
        }
        let k = ctx.k;
        // Nothing to count: the sample counts are the context's.
        if k < self.settle || (starts == 0 && !episode && alarm.is_none()) {
            return;
        }
        if episode {
            self.episode(ctx);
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
            // Detection: the first alarm start in the window, on any
            // residual, whether or not it begins an episode (a fault may
            // start its alarm while an earlier one's still runs; it is then
            // detected, not isolated: that start gets no diagnosis).
            if starts > 0 && f.detected_at.is_none() && k >= f.from && k < f.to {
                f.detected_at = Some(k - f.window.onset);
                f.alarm_k = Some(k);
            }
        }
    }

    /// An episode begins at `ctx.k`: score it.
    fn episode(&mut self, ctx: &SampleContext) {
        let k = ctx.k;
        let class = match ctx.place {
            Place::Fault(i) => {
                self.faults[i].episodes += 1;
                Class::Fault(i)
            }
            Place::Recovery => Class::Recovery,
            Place::Change(i) => Class::Change(i),
            Place::Exposed => {
                if ctx.disturbed {
                    self.false_dist_episodes += 1;
                } else {
                    self.false_episodes += 1;
                }
                Class::False {
                    disturbed: ctx.disturbed,
                }
            }
        };
        self.episodes.push((k, class));
    }

    /// The diagnosis of the episode that began at `d.alarm_k`.
    fn diagnosed(&mut self, d: &Diagnosis) {
        let Some(&(_, class)) = self.episodes.iter().rev().find(|(k, _)| *k == d.alarm_k) else {
            return;
        };
        let wrong = match class {
            Class::Fault(i) => {
                let f = &mut self.faults[i];
                if f.alarm_k == Some(d.alarm_k) && f.declared.is_none() {
                    f.declared = Some(if d.model_change { None } else { d.sensor });
                    f.size = d.size;
                }
                d.model_change || d.sensor.is_some_and(|s| s != f.window.sensor)
            }
            Class::Change(i) => {
                let c = &mut self.changes[i];
                c.0 |= d.sensor.is_some();
                c.1 |= d.model_change;
                d.sensor.is_some()
            }
            Class::Recovery => false,
            Class::False { .. } => d.sensor.is_some() || d.model_change,
        };
        if wrong {
            self.wrong += 1;
            self.first_wrong.get_or_insert(d.decided_k);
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
            exposed_samples: ctx.exposed_samples,
            exposed_dist_samples: ctx.exposed_dist_samples,
            false_episodes: self.false_episodes,
            false_dist_episodes: self.false_dist_episodes,
            wrong_diagnoses: self.wrong,
            wrong_runs: u64::from(self.first_wrong.is_some()),
            first_wrong_sum: self.first_wrong.map_or(0, |k| k as u64),
            changes: self
                .changes
                .iter()
                .map(|&(sensor, model)| ChangeAggregate {
                    sensor_runs: u64::from(sensor),
                    model_change_runs: u64::from(model),
                })
                .collect(),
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
                        episodes: if f.detected_at.is_some() {
                            f.episodes
                        } else {
                            0
                        },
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
    /// Episodes matched to it, in the runs it was detected in.
    pub episodes: u64,
}

/// Counts of one change of the true robot over runs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChangeAggregate {
    /// Runs in which an episode after it named a sensor.
    pub sensor_runs: u64,
    /// Runs in which an episode after it was diagnosed a model change.
    pub model_change_runs: u64,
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
    /// Whole-run exposure without a disturbance (samples).
    pub exposed_samples: u64,
    /// Whole-run exposure with a disturbance (samples).
    pub exposed_dist_samples: u64,
    /// False episodes without a disturbance.
    pub false_episodes: u64,
    /// False episodes during disturbances.
    pub false_dist_episodes: u64,
    /// Wrong diagnoses.
    pub wrong_diagnoses: u64,
    /// Runs with a wrong diagnosis.
    pub wrong_runs: u64,
    /// Sum over those runs of the sample of the first one.
    pub first_wrong_sum: u64,
    /// Per change of the true robot.
    pub changes: Vec<ChangeAggregate>,
    /// Per scenario fault.
    pub faults: Vec<FaultAggregate>,
}

impl Aggregate {
    /// No run yet, for `channels` residuals.
    pub fn empty(channels: usize) -> Aggregate {
        let ctx = SampleContext::new(&[], &[], 0, 0);
        let mut a = RunAccumulator::new(channels, 0, &[], 0, 0, 0).finish(&ctx);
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
        self.exposed_samples += other.exposed_samples;
        self.exposed_dist_samples += other.exposed_dist_samples;
        self.false_episodes += other.false_episodes;
        self.false_dist_episodes += other.false_dist_episodes;
        self.wrong_diagnoses += other.wrong_diagnoses;
        self.wrong_runs += other.wrong_runs;
        self.first_wrong_sum += other.first_wrong_sum;
        for (a, b) in self.changes.iter_mut().zip(other.changes) {
            a.sensor_runs += b.sensor_runs;
            a.model_change_runs += b.model_change_runs;
        }
        for (a, b) in self.faults.iter_mut().zip(other.faults) {
            a.detected += b.detected;
            a.isolated += b.isolated;
            a.active += b.active;
            a.size_sum += b.size_sum;
            a.size_sumsq += b.size_sumsq;
            a.episodes += b.episodes;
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

    /// Rates and delays with sampling period `dt`; `labels` names the
    /// faults and `changes` the changes of the true robot (label, time).
    pub fn summary(&self, dt: f64, labels: &[String], changes: &[(String, f64)]) -> Summary {
        let runs = self.runs.max(1) as f64;
        let per_hour = |starts: u64, samples: u64| {
            if samples == 0 {
                0.0
            } else {
                starts as f64 / (samples as f64 * dt / 3600.0)
            }
        };
        let detected: u64 = self.faults.iter().map(|f| f.detected).sum();
        let matched: u64 = self.faults.iter().map(|f| f.episodes).sum();
        Summary {
            runs: self.runs,
            false_alarms_per_hour: per_hour(self.ff_starts, self.ff_samples),
            false_alarm_run_fraction: self.ff_runs_with_alarm as f64 / runs,
            fault_free_time_s: self.ff_samples as f64 * dt / runs,
            false_alarms: self.ff_starts,
            disturbance_alarms_per_min: per_hour(self.dist_starts, self.dist_samples) / 60.0,
            disturbance_time_s: self.dist_samples as f64 * dt / runs,
            generator_restarts: self.restarts,
            whole_run: WholeRun {
                false_alarms: MeasuredRate::new(
                    self.false_episodes,
                    self.exposed_samples as f64 * dt,
                ),
                disturbance_false_alarms: self.false_dist_episodes,
                disturbance_alarms_per_min: per_hour(
                    self.false_dist_episodes,
                    self.exposed_dist_samples,
                ) / 60.0,
                disturbance_minutes: self.exposed_dist_samples as f64 * dt / 60.0,
                alarms_per_detected_fault: (detected > 0).then(|| matched as f64 / detected as f64),
                wrong_diagnoses: self.wrong_diagnoses,
                wrong_diagnosis_run_fraction: self.wrong_runs as f64 / runs,
                mean_time_to_first_wrong_diagnosis_s: (self.wrong_runs > 0)
                    .then(|| self.first_wrong_sum as f64 * dt / self.wrong_runs as f64),
            },
            changes: self
                .changes
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    let (label, time) = changes
                        .get(i)
                        .cloned()
                        .unwrap_or_else(|| (format!("change {}", i + 1), f64::NAN));
                    ChangeSummary {
                        label,
                        time_s: time,
                        sensor_alarm_run_fraction: c.sensor_runs as f64 / runs,
                        model_change_run_fraction: c.model_change_runs as f64 / runs,
                    }
                })
                .collect(),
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
                        alarms_per_detection: (f.detected > 0)
                            .then(|| f.episodes as f64 / f.detected as f64),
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
    /// Alarm episodes matched to the fault per run it was detected in
    /// (1 when every detection is one episode; more is fragmentation).
    #[serde(default)]
    pub alarms_per_detection: Option<f64>,
    /// Runs per declared sensor (1, 2, …), then "none".
    pub confusion: Vec<u64>,
    /// Mean estimated size of the correct declarations.
    pub mean_estimated_size: Option<f64>,
    /// Their standard deviation.
    pub estimated_size_std: Option<f64>,
}

/// Every alarm episode of the runs scored (see the module's docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WholeRun {
    /// False episodes outside disturbances, over the fault-free and
    /// post-fault time outside fault windows, recoveries and changes.
    pub false_alarms: MeasuredRate,
    /// False episodes during disturbances.
    pub disturbance_false_alarms: u64,
    /// Their rate per minute of disturbed exposure.
    pub disturbance_alarms_per_min: f64,
    /// That disturbed exposure (min, all runs).
    pub disturbance_minutes: f64,
    /// Episodes matched to faults per detected fault (fragmentation).
    pub alarms_per_detected_fault: Option<f64>,
    /// Diagnoses that named a wrong sensor or a model change that was not.
    pub wrong_diagnoses: u64,
    /// Fraction of runs with such a diagnosis.
    pub wrong_diagnosis_run_fraction: f64,
    /// Mean time of each such run's first one, from the run's start (s).
    pub mean_time_to_first_wrong_diagnosis_s: Option<f64>,
}

/// What the detector said after a change of the true robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChangeSummary {
    /// The change (from the scenario).
    pub label: String,
    /// When (s).
    pub time_s: f64,
    /// Fraction of runs in which an episode within the horizon after it
    /// named a sensor (a sensor-fault alarm the change raised).
    pub sensor_alarm_run_fraction: f64,
    /// Fraction of runs in which one was diagnosed a model change.
    pub model_change_run_fraction: f64,
}

/// Metrics of one detector on one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Runs.
    pub runs: u64,
    /// Alarm starts per hour of fault- and disturbance-free time before
    /// the faults (the pre-fault figure; see [`Summary::whole_run`]).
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
    /// Every episode of the whole run scored.
    pub whole_run: WholeRun,
    /// Per change of the true robot.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<ChangeSummary>,
    /// Per scenario fault.
    pub faults: Vec<FaultSummary>,
    /// Fault × residual: fraction of the fault's active time in alarm.
    pub signature: Vec<Vec<f64>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detection::hypothesis::Shape;

    /// Feed alarm patterns, starts counted from rising edges and an
    /// episode beginning at a start after a quiet sample (a detector whose
    /// isolation window is 0); the context, whose counts `finish` needs.
    fn feed(
        acc: &mut RunAccumulator,
        changes: &[usize],
        alarms: &[[bool; 2]],
        fault: &dyn Fn(usize) -> Vec<bool>,
        dist: &dyn Fn(usize) -> bool,
        diag: &dyn Fn(usize) -> Option<Diagnosis>,
    ) -> SampleContext {
        let windows: Vec<FaultWindow> = acc.faults.iter().map(|f| f.window).collect();
        let mut ctx = SampleContext::new(&windows, changes, acc.settle, acc.horizon);
        let mut prev = [false; 2];
        for (k, a) in alarms.iter().enumerate() {
            let act = fault(k);
            ctx.set(k, dist(k), |i| act[i]);
            let starts = a.iter().zip(&prev).filter(|(x, p)| **x && !**p).count();
            let episode = starts > 0 && !prev.iter().any(|p| *p) && k >= acc.settle;
            acc.observe(&ctx, starts, episode, Some(a), diag(k).as_ref());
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
            model_change: false,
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
        let mut acc = RunAccumulator::new(2, 2, &w, 0, 1, 4);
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
        let ctx = feed(
            &mut acc,
            &[],
            &alarms,
            &|k| vec![k >= 5],
            &|_| false,
            &|k| (k == 9).then(|| diagnosis(7, 9, Some(0))),
        );
        let a = acc.finish(&ctx);
        assert_eq!(a.ff_samples, 4);
        assert_eq!(a.ff_starts, 1);
        let s = a.summary(0.5, &[], &[]);
        assert_eq!(s.faults[0].detection_rate, 1.0);
        assert_eq!(s.faults[0].mean_delay_s, Some(1.0));
        assert_eq!(s.faults[0].isolation_rate, 1.0);
        assert_eq!(s.faults[0].confusion, vec![1, 0, 0]);
        assert_eq!(s.faults[0].mean_estimated_size, Some(0.5));
        assert_eq!(s.faults[0].alarms_per_detection, Some(1.0));
        // 1 start in 4 samples of 0.5 s = 2 s: 1800 per hour.
        assert!((s.false_alarms_per_hour - 1800.0).abs() < 1e-9);
        assert!((s.signature[0][1] - 0.6).abs() < 1e-12);
        // Whole run: k1..k4 exposed (the window is k5..k9), one false episode.
        assert_eq!(s.whole_run.false_alarms.alarms, 1);
        assert!((s.whole_run.false_alarms.hours - 4.0 * 0.5 / 3600.0).abs() < 1e-15);
        assert_eq!(s.whole_run.wrong_diagnoses, 0);
    }

    #[test]
    fn alarms_after_the_fault_window_are_false_and_fragmentation_is_counted() {
        // A fault at 2 (window 2..=5 with a horizon of 3); episodes at 3 and
        // 5 (both matched: 2 alarms for 1 detection) and at 9 and 12, after
        // the window while the fault still acts: false, post-fault.
        let w = [window(1, 2, 100)];
        let mut acc = RunAccumulator::new(2, 2, &w, 0, 0, 3);
        let (f, t) = (false, true);
        let mut alarms = [[f, f]; 16];
        for k in [3, 5, 9, 12] {
            alarms[k] = [t, f];
        }
        let ctx = feed(
            &mut acc,
            &[],
            &alarms,
            &|k| vec![k >= 2],
            &|k| k >= 11,
            &|k| match k {
                4 => Some(diagnosis(3, 4, Some(1))),
                10 => Some(diagnosis(9, 10, Some(0))),
                13 => Some(diagnosis(12, 13, None)),
                _ => None,
            },
        );
        let a = acc.finish(&ctx);
        // The pre-fault figure sees none of them: the fault acts.
        assert_eq!(a.ff_starts, 0);
        let s = a.summary(1.0, &[], &[]);
        assert_eq!(s.faults[0].detection_rate, 1.0);
        assert_eq!(s.faults[0].isolation_rate, 1.0);
        assert_eq!(s.faults[0].alarms_per_detection, Some(2.0));
        assert_eq!(s.whole_run.alarms_per_detected_fault, Some(2.0));
        assert_eq!(s.whole_run.false_alarms.alarms, 1, "k9, undisturbed");
        assert_eq!(s.whole_run.disturbance_false_alarms, 1, "k12, disturbed");
        // Exposure: k0, k1 and k6..k10 undisturbed, k11..k15 disturbed.
        assert_eq!(ctx.exposed_samples, 7);
        assert_eq!(ctx.exposed_dist_samples, 5);
        // k9 named sensor 1, which has no fault: a wrong diagnosis at 10.
        assert_eq!(s.whole_run.wrong_diagnoses, 1);
        assert_eq!(s.whole_run.wrong_diagnosis_run_fraction, 1.0);
        assert_eq!(s.whole_run.mean_time_to_first_wrong_diagnosis_s, Some(10.0));
    }

    #[test]
    fn a_change_of_the_robot_is_scored_apart() {
        // A payload picked up at 4 (horizon 3): the episode at 5 that names
        // sensor 2 is a sensor alarm of the change, not a false alarm; the
        // one at 10 is false.
        let mut acc = RunAccumulator::new(2, 2, &[], 1, 0, 3);
        let (f, t) = (false, true);
        let mut alarms = [[f, f]; 12];
        alarms[5] = [f, t];
        alarms[10] = [t, f];
        let ctx = feed(
            &mut acc,
            &[4],
            &alarms,
            &|_| vec![],
            &|_| false,
            &|k| match k {
                6 => Some(diagnosis(5, 6, Some(1))),
                11 => Some(Diagnosis {
                    model_change: true,
                    ..diagnosis(10, 11, None)
                }),
                _ => None,
            },
        );
        let s = acc
            .finish(&ctx)
            .summary(1.0, &[], &[("payload".into(), 4.0)]);
        assert_eq!(s.changes[0].sensor_alarm_run_fraction, 1.0);
        assert_eq!(s.changes[0].model_change_run_fraction, 0.0);
        assert_eq!(s.whole_run.false_alarms.alarms, 1);
        // Both are wrong: a sensor named at the change, a model change
        // claimed where there was none.
        assert_eq!(s.whole_run.wrong_diagnoses, 2);
        assert_eq!(ctx.exposed_samples, 8, "k4..k7 belong to the change");
    }

    #[test]
    fn windows_are_cut_at_the_next_onset_and_a_wrong_declaration_is_confused() {
        // f3 at 2 and f4 at 4: an alarm at 4 belongs to f4, not to f3.
        let w = [window(0, 2, 100), window(1, 4, 100)];
        let (f, t) = (false, true);
        let mut acc = RunAccumulator::new(2, 2, &w, 0, 0, 10);
        let ctx = feed(
            &mut acc,
            &[],
            &[[f, f], [f, f], [f, f], [f, f], [f, t], [f, t]],
            &|k| vec![k >= 2, k >= 4],
            &|_| false,
            &|k| (k == 5).then(|| diagnosis(4, 5, Some(0))),
        );
        let s = acc
            .finish(&ctx)
            .summary(1.0, &["f1".into(), "f2".into()], &[]);
        assert_eq!(s.faults[0].detection_rate, 0.0);
        assert_eq!(s.faults[0].confusion, vec![0, 0, 1], "missed: none");
        assert_eq!(s.faults[1].detection_rate, 1.0);
        assert_eq!(s.faults[1].median_delay_s, Some(0.0));
        assert_eq!(s.faults[1].isolation_rate, 0.0);
        assert_eq!(s.faults[1].confusion, vec![1, 0, 0], "declared sensor 1");
        assert_eq!(s.whole_run.wrong_diagnoses, 1);
    }

    #[test]
    fn an_alarm_already_on_does_not_detect_and_recovery_is_not_false() {
        let w = [window(0, 3, 5)];
        let (f, t) = (false, true);
        let mut acc = RunAccumulator::new(2, 2, &w, 0, 0, 2);
        let ctx = feed(
            &mut acc,
            &[],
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
        // Episodes: k1 (false) and k8 (false); k6 is the recovery.
        assert_eq!(a.false_episodes, 2);
    }

    #[test]
    fn disturbance_alarms_are_counted_apart() {
        let mut acc = RunAccumulator::new(2, 2, &[], 0, 0, 3);
        let (f, t) = (false, true);
        let ctx = feed(
            &mut acc,
            &[],
            &[[f, f], [t, f], [f, f], [t, t]],
            &|_| vec![],
            &|k| k >= 2,
            &|_| None,
        );
        let a = acc.finish(&ctx);
        assert_eq!((a.ff_starts, a.dist_starts, a.dist_samples), (1, 2, 2));
        assert_eq!((a.false_episodes, a.false_dist_episodes), (1, 1));
    }

    #[test]
    fn merge_and_quantiles() {
        let w = [window(0, 1, 100)];
        let one = |d: usize| {
            let mut acc = RunAccumulator::new(1, 1, &w, 0, 0, 10);
            let mut ctx = SampleContext::new(&w, &[], 0, 10);
            for k in 0..12 {
                ctx.set(k, false, |_| k >= 1);
                let start = k == d + 1;
                acc.observe(&ctx, usize::from(start), start, Some(&[k > d]), None);
            }
            acc.finish(&ctx)
        };
        let all = [0, 1, 1, 2, 9]
            .iter()
            .map(|d| one(*d))
            .reduce(Aggregate::merge)
            .unwrap();
        let s = all.summary(1.0, &[], &[]);
        assert_eq!(s.runs, 5);
        assert_eq!(s.faults[0].median_delay_s, Some(1.0));
        assert_eq!(s.faults[0].p95_delay_s, Some(9.0));
        assert_eq!(s.faults[0].max_delay_s, Some(9.0));
        assert!((s.faults[0].mean_delay_s.unwrap() - 13.0 / 5.0).abs() < 1e-12);
        assert_eq!(quantile(&[0, 0], 0.5), None);
    }
}
