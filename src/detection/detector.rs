//! The streaming detector: residual generators, a test, its thresholds and
//! the hypothesis fit, called once per sample by a control loop or over a
//! recorded log. [`DetectorCore`] is everything after the residual (so that
//! an evaluation can share one generator's residuals among many tests);
//! [`Detector`] adds the generators and the accommodation of diagnosed
//! faults. Neither allocates per sample.

use super::hypothesis::{self, Diagnosis, IsolationSettings, Shape, Signatures};
use super::{
    AlarmRule, AlarmState, Alarms, LevelBank, ResidualTest, Standardizer, TestCalibration,
    TestSettings,
};
use crate::fields::FieldError;
use crate::files;
use crate::files::{FileError, Result};
use crate::observer::{GeneratorConfig, GeneratorRecord, Measurement, ResidualGenerator};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A ring of the last standardised residual vectors (for the hypothesis fit).
#[derive(Debug, Clone)]
struct History {
    buf: Vec<f64>,
    channels: usize,
    cap: usize,
    len: usize,
    head: usize,
}

impl History {
    fn new(channels: usize, cap: usize) -> Self {
        Self {
            buf: vec![0.0; channels * cap.max(1)],
            channels,
            cap: cap.max(1),
            len: 0,
            head: 0,
        }
    }
    fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
    }
    fn push(&mut self, v: &[f64]) {
        let at = self.head * self.channels;
        self.buf[at..at + self.channels].copy_from_slice(v);
        self.head = if self.head + 1 == self.cap {
            0
        } else {
            self.head + 1
        };
        self.len = (self.len + 1).min(self.cap);
    }
    /// Copy the held samples, oldest first, into `out` (no allocation
    /// once `out` has the capacity).
    fn copy_to(&self, out: &mut Vec<f64>) {
        out.clear();
        let start = (self.head + self.cap - self.len) % self.cap;
        for i in 0..self.len {
            let at = ((start + i) % self.cap) * self.channels;
            out.extend_from_slice(&self.buf[at..at + self.channels]);
        }
    }
}

/// Everything the core needs, as calibrated.
#[derive(Debug, Clone, PartialEq)]
pub struct CoreParts {
    /// The test's settings.
    pub test: TestSettings,
    /// The test's calibration.
    pub calibration: TestCalibration,
    /// Standardisation of the residuals (for the hypothesis fit).
    pub standardizer: Standardizer,
    /// Thresholds: one decider each (an evaluation compares budgets on one
    /// run of the test; a running detector has one).
    pub rules: Vec<AlarmRule>,
    /// Further threshold levels, tracked by the first decider for
    /// detection only (ROC curves).
    pub levels: Vec<AlarmRule>,
    /// Signatures of the hypotheses, if any.
    pub signatures: Option<Signatures>,
    /// Isolation settings.
    pub isolation: IsolationSettings,
    /// Samples at the start of a run without alarms (observer start-up).
    pub settle: usize,
    /// Per residual channel: whether it rests on the arm's model (empty:
    /// none does), what `isolation.model_weight` weighs.
    pub model_channels: Vec<bool>,
}

/// One set of thresholds on the test's statistic: alarms and diagnoses.
struct Decider {
    rule: AlarmRule,
    /// The alarm state, which is also what the detector says.
    out: AlarmState,
    pending: Option<usize>,
    /// The last sample in which any channel was in alarm.
    last_alarm: Option<usize>,
    /// The channels that alarmed since the current episode began.
    episode_channels: Vec<bool>,
}

/// A detector after the residual generators: one test, one or more sets
/// of thresholds.
pub struct DetectorCore {
    parts: CoreParts,
    test: Box<dyn ResidualTest>,
    stat: Vec<f64>,
    deciders: Vec<Decider>,
    levels: LevelBank,
    /// The signatures on the scale of the history (whitened when the test
    /// whitens: CUSUM and GLR, whose calibration is a standardiser), what
    /// the fit regresses on.
    responses: hypothesis::Responses,
    history: History,
    scratch: hypothesis::FitScratch,
    scaled: Vec<f64>,
    /// Samples since the start or the last restart: alarms wait for `settle`.
    since_start: usize,
    next_k: usize,
    /// Whether the test's state can be saved and rewound (accommodation
    /// replays it with the generators instead of restarting it).
    rewindable: bool,
}

impl CoreParts {
    /// Whether channel `c` is model-based while some channel is
    /// model-free: the model-free ones then name the sensor (the arm's
    /// real response to a faulty measurement rings in the model-based
    /// ones as model error), so `c` weighs `isolation.model_weight` in the
    /// hypothesis fit and does not judge a verified correction.
    pub(crate) fn discounted(&self, c: usize) -> bool {
        let m = &self.model_channels;
        m.get(c).copied().unwrap_or(false) && m.iter().any(|b| !b)
    }

    /// [`discounted`](Self::discounted), per channel.
    fn discounted_mask(&self) -> Vec<bool> {
        (0..self.model_channels.len())
            .map(|c| self.discounted(c))
            .collect()
    }

    /// The hypothesis fit's weight per channel (empty: all 1).
    pub(crate) fn fit_weights(&self) -> Vec<f64> {
        self.discounted_mask()
            .into_iter()
            .map(|d| if d { self.isolation.model_weight } else { 1.0 })
            .collect()
    }
}

impl DetectorCore {
    /// A core from its parts; errors if they do not fit together.
    pub fn new(parts: CoreParts) -> std::result::Result<Self, String> {
        let c = parts.standardizer.len();
        let cal_channels = match &parts.calibration {
            TestCalibration::Band(b) => {
                if !parts.test.kind.is_band() || b.kind != parts.test.kind {
                    return Err(format!(
                        "a band calibration ({}) for a {} test",
                        b.kind, parts.test.kind
                    ));
                }
                b.fixed.centre.len()
            }
            TestCalibration::Standardized(s) => {
                if parts.test.kind.is_band() {
                    return Err(format!(
                        "a {} test needs a band calibration",
                        parts.test.kind
                    ));
                }
                s.len()
            }
        };
        if parts.rules.is_empty() {
            return Err("a detector needs a set of thresholds".into());
        }
        if cal_channels != c
            || parts
                .rules
                .iter()
                .chain(&parts.levels)
                .any(|r| r.threshold.len() != c)
        {
            return Err(format!(
                "{c} residual channels, but the calibration has {cal_channels} and the thresholds {}",
                parts.rules[0].threshold.len()
            ));
        }
        for r in parts.rules.iter().chain(&parts.levels) {
            if !(0.0..=1.0).contains(&r.release) || r.debounce == 0 {
                return Err(format!(
                    "release must be in [0, 1] and debounce at least 1, got {} and {}",
                    r.release, r.debounce
                ));
            }
        }
        if let Some(sig) = &parts.signatures {
            sig.validate()?;
            if sig.channels != c {
                return Err(format!(
                    "the signatures have {} channels, the residuals {c}",
                    sig.channels
                ));
            }
            if sig.length < parts.isolation.signature_length() {
                return Err(format!(
                    "the signatures are {} samples long; the isolation settings need {}",
                    sig.length,
                    parts.isolation.signature_length()
                ));
            }
        }
        parts.isolation.validate()?;
        parts.isolation.check_model_change(&parts.model_channels)?;
        parts.test.validate_channels(c)?;
        let test = super::build_test(&parts.test, &parts.calibration);
        let whitener = match &parts.calibration {
            TestCalibration::Standardized(s) => Some(s),
            TestCalibration::Band(_) => None,
        };
        let responses = parts
            .signatures
            .as_ref()
            .map(|s| {
                let r = s.responses(whitener, &parts.fit_weights());
                if parts.isolation.model_change {
                    r.with_model_channels(parts.discounted_mask())
                } else {
                    r
                }
            })
            .unwrap_or_default();
        let history = History::new(c, parts.isolation.history());
        let mut test = test;
        let rewindable = parts.isolation.verify && {
            test.allow_rewind(parts.isolation.rewind_samples());
            test.save_state(&mut Vec::new())
        };
        let deciders = parts
            .rules
            .iter()
            .map(|rule| Decider {
                rule: rule.clone(),
                out: AlarmState::new(c),
                pending: None,
                last_alarm: None,
                episode_channels: vec![false; c],
            })
            .collect();
        Ok(Self {
            test,
            stat: vec![0.0; c],
            deciders,
            levels: LevelBank::new(&parts.levels, c),
            responses,
            history,
            scratch: hypothesis::FitScratch::new(c, &parts.isolation),
            scaled: vec![0.0; c],
            since_start: 0,
            next_k: 0,
            rewindable,
            parts,
        })
    }

    /// Save the test's running state into `out` (for a rewind); false if
    /// it cannot be rewound.
    fn save_test(&self, out: &mut Vec<f64>) -> bool {
        out.clear();
        self.rewindable && self.test.save_state(out)
    }

    /// Go back to a state saved by [`save_test`](Self::save_test), to be
    /// fed the same samples again by [`replay`](Self::replay); the fit's
    /// history starts over from it.
    fn load_test(&mut self, state: &[f64]) {
        self.test.load_state(state);
        self.history.clear();
    }

    /// Feed a residual vector again after a rewind: the test and the
    /// fit's history see it, the alarms do not.
    fn replay(&mut self, r: &[f64]) {
        self.test.step(self.next_k, r, &mut self.stat);
        match self.test.whitened() {
            Some(z) => self.history.push(z),
            None => self.history.push(r),
        }
    }

    /// Whether the test's statistic is within the first set of thresholds
    /// on every channel `among` takes: after a rewound accommodation,
    /// whether the correction explained the alarm.
    fn quiet_now(&self, among: impl Fn(usize) -> bool) -> bool {
        self.stat
            .iter()
            .zip(&self.deciders[0].rule.threshold)
            .enumerate()
            .all(|(c, (s, h))| !among(c) || s <= h)
    }

    /// The channels that alarmed in the first decider's current episode.
    fn episode_channels(&self) -> &[bool] {
        &self.deciders[0].episode_channels
    }

    /// Replace the diagnosis of the last sample (of the first decider).
    fn amend_diagnosis(&mut self, d: Diagnosis) {
        self.deciders[0].out.diagnosis = Some(d);
    }

    /// After a rewound accommodation: the alarms start quiet and the next
    /// start begins a new episode (the corrected residuals are another
    /// story); the test goes on from its replayed state, without the
    /// settling time a restart waits for.
    fn resume(&mut self) {
        self.quiet_alarms(true);
    }

    /// Every decider quiet, its sample count and last diagnosis kept;
    /// `new_episode`: the next start begins an episode whatever came before.
    fn quiet_alarms(&mut self, new_episode: bool) {
        for d in &mut self.deciders {
            let (k, diagnosis) = (d.out.k, d.out.diagnosis);
            d.out.reset();
            d.out.k = k;
            d.out.diagnosis = diagnosis;
            d.pending = None;
            if new_episode {
                d.last_alarm = None;
            }
        }
        self.levels.reset();
    }

    /// The responses the hypothesis fit regresses on (for the C export,
    /// which carries them as constants).
    pub(crate) fn responses(&self) -> &hypothesis::Responses {
        &self.responses
    }

    /// Whether accommodation replays the test (for the C export).
    pub(crate) fn rewindable(&self) -> bool {
        self.rewindable
    }

    /// The parts it was made of.
    pub fn parts(&self) -> &CoreParts {
        &self.parts
    }

    /// Residual channels.
    pub fn channels(&self) -> usize {
        self.stat.len()
    }

    /// Back to the start of a run.
    pub fn reset(&mut self) {
        self.restart();
        self.next_k = 0;
        for d in &mut self.deciders {
            d.out.k = 0;
            d.out.diagnosis = None;
            d.last_alarm = None;
        }
    }

    /// Restart the test and the alarm states (the sample count goes on).
    fn restart(&mut self) {
        self.test.reset();
        self.quiet_alarms(false);
        self.history.clear();
        self.since_start = 0;
    }

    /// The test's statistic per channel at the last sample.
    pub fn statistic(&self) -> &[f64] {
        &self.stat
    }

    /// The thresholds of set `i`.
    pub fn threshold(&self, i: usize) -> &[f64] {
        &self.deciders[i].rule.threshold
    }

    /// The output of the last sample (of the first set of thresholds).
    pub fn output(&self) -> &Alarms {
        &self.deciders[0].out
    }

    /// The output of the last sample for thresholds `i`.
    pub fn output_of(&self, i: usize) -> &Alarms {
        &self.deciders[i].out
    }

    /// Number of threshold sets.
    pub fn deciders(&self) -> usize {
        self.deciders.len()
    }

    /// How many channels started an alarm at the last sample, at level `level`.
    pub fn level_starts(&self, level: usize) -> usize {
        self.levels.starts(level)
    }

    /// Feed sample k's residual vector; the output of the first set of thresholds.
    pub fn step(&mut self, r: &[f64]) -> &Alarms {
        let k = self.next_k;
        self.next_k += 1;
        self.test.step(k, r, &mut self.stat);
        // A test that whitens keeps the fit's history on its scale; for the
        // others the raw residual is kept and standardised only when a fit
        // reads it (fits are rare, samples are not).
        match self.test.whitened() {
            Some(z) => self.history.push(z),
            None => self.history.push(r),
        }
        let live = self.since_start >= self.parts.settle;
        self.since_start += 1;
        if live && !self.levels.is_empty() {
            self.levels.update(&self.stat);
        }
        let window = self.parts.isolation.window;
        for d in &mut self.deciders {
            d.out.k = k;
            d.out.diagnosis = None;
            if live {
                let started = d.out.update(&d.rule, &self.stat);
                // One diagnosis per alarm episode: a start begins one only
                // after the detector was quiet for the isolation window (a
                // band chattering around a persistent fault is one episode).
                let quiet = d.last_alarm.is_none_or(|l| k > l + window);
                d.out.episode = started && quiet;
                if d.out.episode && d.pending.is_none() {
                    d.pending = Some(k);
                    d.episode_channels.fill(false);
                }
                for (e, s) in d.episode_channels.iter_mut().zip(&d.out.started) {
                    *e |= *s;
                }
                if d.out.alarm.iter().any(|a| *a) {
                    d.last_alarm = Some(k);
                }
            } else {
                d.out.started.fill(false);
                d.out.starts = 0;
                d.out.episode = false;
            }
            if let Some(alarm_k) = d.pending
                && k >= alarm_k + window
            {
                d.pending = None;
                d.out.diagnosis = Some(match &self.parts.signatures {
                    Some(_) => {
                        self.history.copy_to(&mut self.scratch.history);
                        if self.test.whitened().is_none() {
                            let c = self.scaled.len();
                            for row in self.scratch.history.chunks_exact_mut(c) {
                                self.scaled.copy_from_slice(row);
                                self.parts.standardizer.scaled(&self.scaled, row);
                            }
                        }
                        let fitted = hypothesis::fit(
                            &self.responses,
                            &self.parts.isolation,
                            &mut self.scratch,
                            alarm_k,
                            k,
                        );
                        model_change(
                            fitted,
                            &self.responses,
                            &self.parts,
                            &self.scratch,
                            &d.episode_channels,
                        )
                    }
                    None => Diagnosis {
                        alarm_k,
                        decided_k: k,
                        sensor: None,
                        shape: Shape::Step,
                        size: 0.0,
                        onset_k: alarm_k,
                        gain: 0.0,
                        model_change: false,
                    },
                });
            }
        }
        &self.deciders[0].out
    }
}

/// With `isolation.model_change`: the fit's sensor `d` becomes a model
/// change when only model-based channels alarmed (`alarmed`) and that
/// sensor's fault does not explain them: what it leaves on n standardised
/// terms ([`hypothesis::model_misfit`]) is above n + z √(2n), z =
/// `isolation.model_change_z`.
fn model_change(
    d: Diagnosis,
    sig: &hypothesis::Responses,
    parts: &CoreParts,
    scratch: &hypothesis::FitScratch,
    alarmed: &[bool],
) -> Diagnosis {
    if !parts.isolation.model_change {
        return d;
    }
    let model_only = alarmed.iter().any(|a| *a)
        && alarmed
            .iter()
            .enumerate()
            .all(|(c, a)| !a || parts.discounted(c));
    let Some((rss, n)) =
        hypothesis::model_misfit(sig, &parts.isolation, scratch, &d).filter(|_| model_only)
    else {
        return d;
    };
    let n = n as f64;
    if rss > n + parts.isolation.model_change_z * (2.0 * n).sqrt() {
        Diagnosis {
            sensor: None,
            model_change: true,
            ..d
        }
    } else {
        d
    }
}

/// Several residual generators whose residuals are concatenated.
pub struct GeneratorSet {
    gens: Vec<Box<dyn ResidualGenerator>>,
    sizes: Vec<usize>,
    r: Vec<f64>,
}

impl GeneratorSet {
    /// Fresh generators of `configs`.
    pub fn new(configs: &[GeneratorConfig]) -> Self {
        let gens: Vec<_> = configs.iter().map(GeneratorConfig::build).collect();
        let sizes: Vec<usize> = gens.iter().map(|g| g.n_residuals()).collect();
        let n = sizes.iter().sum();
        Self {
            gens,
            sizes,
            r: vec![0.0; n],
        }
    }

    /// Total residual channels.
    pub fn channels(&self) -> usize {
        self.r.len()
    }

    /// Restarts of every generator.
    pub fn restarts(&self) -> u64 {
        self.gens.iter().map(|g| g.restarts()).sum()
    }

    /// Back to the start.
    pub fn reset(&mut self) {
        for g in &mut self.gens {
            g.reset();
        }
    }

    /// Tell every generator the arm's model changed.
    pub fn model_changed(&mut self) {
        for g in &mut self.gens {
            g.model_changed();
        }
    }

    /// Length of the generators' running state together.
    pub fn state_len(&self) -> usize {
        self.gens.iter().map(|g| g.state_len()).sum()
    }

    /// Write every generator's running state into `out` (length `state_len`).
    pub fn save_state(&self, out: &mut [f64]) {
        let mut at = 0;
        for g in &self.gens {
            let n = g.state_len();
            g.save_state(&mut out[at..at + n]);
            at += n;
        }
    }

    /// Continue from states written by [`save_state`](Self::save_state).
    pub fn load_state(&mut self, state: &[f64]) {
        let mut at = 0;
        for g in &mut self.gens {
            let n = g.state_len();
            g.load_state(&state[at..at + n]);
            at += n;
        }
    }

    /// Feed one sample; the concatenated residuals.
    pub fn step(&mut self, m: &Measurement<'_>) -> &[f64] {
        let mut at = 0;
        for (g, &n) in self.gens.iter_mut().zip(&self.sizes) {
            g.step(m, &mut self.r[at..at + n]);
            at += n;
        }
        &self.r
    }
}

/// One alarm interval of one residual, with the diagnosis that followed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// First sample in alarm.
    pub start: usize,
    /// First sample out of alarm again (none: in alarm at the end).
    pub end: Option<usize>,
    /// Residual channel (0-based).
    pub channel: usize,
    /// The sensor declared by the diagnosis of its alarm episode.
    pub sensor: Option<usize>,
    /// The estimated size.
    pub size: Option<f64>,
    /// Whether a diagnosis was made for it.
    pub diagnosed: bool,
}

/// Turns a detector's per-sample output into alarm intervals.
#[derive(Debug, Clone, Default)]
pub struct IntervalTracker {
    open: Vec<Option<usize>>,
    /// The intervals so far, in order of their start.
    pub done: Vec<Interval>,
}

impl IntervalTracker {
    /// A tracker for `channels` residuals.
    pub fn new(channels: usize) -> Self {
        Self {
            open: vec![None; channels],
            done: vec![],
        }
    }

    /// Observe one sample's output.
    pub fn observe(&mut self, a: &Alarms) {
        for c in 0..a.alarm.len() {
            if let Some(i) = self.open[c]
                && (!a.alarm[c] || a.started[c])
            {
                self.done[i].end = Some(a.k);
                self.open[c] = None;
            }
            if a.started[c] {
                self.open[c] = Some(self.done.len());
                self.done.push(Interval {
                    start: a.k,
                    end: None,
                    channel: c,
                    sensor: None,
                    size: None,
                    diagnosed: false,
                });
            }
        }
        if let Some(d) = &a.diagnosis {
            for iv in self
                .done
                .iter_mut()
                .filter(|iv| !iv.diagnosed && iv.start >= d.alarm_k && iv.start <= d.decided_k)
            {
                iv.diagnosed = true;
                iv.sensor = d.sensor;
                iv.size = d.sensor.map(|_| d.size);
            }
        }
    }
}

/// One alarm episode: the alarm intervals of every channel from the
/// episode's first start until the next episode begins, merged, with the
/// episode's diagnosis. What an operator sees as one alarm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// First sample in alarm.
    pub start: usize,
    /// First sample after the last of its intervals (none: in alarm at the end).
    pub end: Option<usize>,
    /// The channels (0-based) that alarmed in it, in order of their first start.
    pub channels: Vec<usize>,
    /// The sensor its diagnosis declared.
    pub sensor: Option<usize>,
    /// The estimated size.
    pub size: Option<f64>,
    /// Its diagnosis was a model change.
    pub model_change: bool,
    /// Whether a diagnosis was made for it.
    pub diagnosed: bool,
}

/// Turns a detector's per-sample output into alarm episodes.
#[derive(Debug, Clone, Default)]
pub struct EpisodeTracker {
    /// The episodes so far, in order of their start.
    pub done: Vec<Episode>,
    on: bool,
}

impl EpisodeTracker {
    /// No episode yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Observe one sample's output.
    pub fn observe(&mut self, a: &Alarms) {
        let any = a.alarm.iter().any(|x| *x);
        if a.episode {
            self.done.push(Episode {
                start: a.k,
                end: None,
                channels: vec![],
                sensor: None,
                size: None,
                model_change: false,
                diagnosed: false,
            });
        }
        if let Some(e) = self.done.last_mut() {
            for (c, s) in a.started.iter().enumerate() {
                if *s && !e.channels.contains(&c) {
                    e.channels.push(c);
                }
            }
            if any {
                e.end = None;
            } else if self.on {
                e.end = Some(a.k);
            }
        }
        self.on = any;
        if let Some(d) = &a.diagnosis
            && let Some(e) = self
                .done
                .iter_mut()
                .rev()
                .find(|e| e.start == d.alarm_k && !e.diagnosed)
        {
            e.diagnosed = true;
            e.sensor = d.sensor;
            e.size = d.sensor.map(|_| d.size);
            e.model_change = d.model_change;
        }
    }
}

/// What accommodation needs to go back before a fault's onset: the
/// generators' state at checkpoints every `span` samples (the longest a
/// diagnosis can reach back: onset lag + isolation window + 1), and the
/// measurements fed since the older of the two kept.
///
/// When a fault is diagnosed, the generators go back to the newest
/// checkpoint before its estimated onset and are fed the measurements from
/// there on again, corrected by the estimated fault from its onset. Their
/// state is then what it would have been had the fault been removed from
/// the start: an observer's slowly fading memory of the fault (a slow
/// kinematic observer forgets in seconds) and an EKF's disturbed estimate
/// are gone, and no new start-up transient replaces them, as restarting
/// the generators from the current measurement would.
struct Replay {
    span: usize,
    /// Per checkpoint: the test's state, and whether it could be saved.
    tests: [(Vec<f64>, bool); 2],
    /// Values per fed sample: corrected y, u, and the true state if known.
    row: usize,
    ny: usize,
    nu: usize,
    /// Length of the true state in a row (0 on recorded data).
    nt: usize,
    /// Rows of the samples `base..k`.
    rows: Vec<f64>,
    base: usize,
    /// The two checkpoints: sample index (state before it is fed) and state.
    checkpoints: [(Option<usize>, Vec<f64>); 2],
}

impl Replay {
    fn new(span: usize, state_len: usize) -> Self {
        Self {
            span: span.max(1),
            tests: [(Vec::new(), false), (Vec::new(), false)],
            row: 0,
            ny: 0,
            nu: 0,
            nt: 0,
            rows: Vec::new(),
            base: 0,
            checkpoints: [(None, vec![0.0; state_len]), (None, vec![0.0; state_len])],
        }
    }

    fn reset(&mut self) {
        self.rows.clear();
        self.base = 0;
        for c in &mut self.checkpoints {
            c.0 = None;
        }
    }

    /// Before sample `k` is fed: a checkpoint if one is due.
    fn checkpoint(&mut self, k: usize, gens: &GeneratorSet, core: Option<&DetectorCore>) {
        if !k.is_multiple_of(self.span) {
            return;
        }
        let slot = (k / self.span) % 2;
        gens.save_state(&mut self.checkpoints[slot].1);
        let (state, ok) = &mut self.tests[slot];
        *ok = core.is_some_and(|c| c.save_test(state));
        self.checkpoints[slot].0 = Some(k);
        // Keep the rows from the older checkpoint on.
        let oldest = self
            .checkpoints
            .iter()
            .filter_map(|c| c.0)
            .min()
            .unwrap_or(k);
        if oldest > self.base {
            let drop = ((oldest - self.base) * self.row).min(self.rows.len());
            self.rows.drain(..drop);
            self.base = oldest;
        }
    }

    /// Record the measurement of sample `k` as it was fed.
    fn record(&mut self, m: &Measurement<'_>) {
        if self.rows.is_empty() {
            (self.ny, self.nu) = (m.y.len(), m.u.len());
            self.nt = m.truth.map_or(0, <[f64]>::len);
            self.row = self.ny + self.nu + self.nt;
        }
        self.rows.extend_from_slice(m.y);
        self.rows.extend_from_slice(m.u);
        if self.nt > 0 {
            match m.truth {
                Some(t) => self.rows.extend_from_slice(t),
                None => self.rows.extend(std::iter::repeat_n(f64::NAN, self.nt)),
            }
        }
    }

    /// Go back to the last checkpoint at or before `onset` and feed the
    /// samples up to `k` (exclusive) again, with `correction(j)` removed
    /// from sensor `sensor` from the onset on: through the generators, and
    /// through the core's test where its state was saved (`Some(true)`;
    /// `Some(false)`: the generators alone). `None` if no checkpoint
    /// reaches back that far (both are then left as they are).
    fn rewind(
        &mut self,
        gens: &mut GeneratorSet,
        mut core: Option<&mut DetectorCore>,
        k: usize,
        sensor: usize,
        onset: usize,
        correction: impl Fn(usize) -> f64,
    ) -> Option<bool> {
        let slot = (0..2)
            .filter(|&i| self.checkpoints[i].0.is_some_and(|c| c <= onset))
            .max_by_key(|&i| self.checkpoints[i].0)?;
        let from = self.checkpoints[slot].0.unwrap_or(0);
        gens.load_state(&self.checkpoints[slot].1);
        let test = self.tests[slot].1 && core.is_some();
        if test && let Some(c) = core.as_deref_mut() {
            c.load_test(&self.tests[slot].0);
        }
        let (ny, nu, nt, row) = (self.ny, self.nu, self.nt, self.row);
        for j in from..k {
            if j > from && j.is_multiple_of(self.span) {
                let s = (j / self.span) % 2;
                gens.save_state(&mut self.checkpoints[s].1);
                let (state, ok) = &mut self.tests[s];
                *ok = test && core.as_deref().is_some_and(|c| c.save_test(state));
                self.checkpoints[s].0 = Some(j);
            }
            let at = (j - self.base) * row;
            if j >= onset {
                self.rows[at + sensor] -= correction(j);
            }
            let r = &self.rows[at..at + row];
            let res = gens.step(&Measurement {
                y: &r[..ny],
                u: &r[ny..ny + nu],
                truth: (nt > 0).then_some(&r[ny + nu..]),
            });
            if test && let Some(c) = core.as_deref_mut() {
                c.replay(res);
            }
        }
        Some(test)
    }
}

/// A complete detector: generators, core and accommodation.
///
/// Fed one sample at a time, as on the robot:
///
/// ```
/// use uio_fdi::detection::DetectorFile;
/// use uio_fdi::observer::Measurement;
/// let file = DetectorFile::load("designs/detectors/paper.detector.yaml".as_ref())?;
/// let mut det = file.detector()?;
/// let (y, u) = ([0.0; 4], [0.0; 2]); // at rest: q, dq and the torques
/// for _ in 0..100 {
///     let alarms = det.step(&Measurement { y: &y, u: &u, truth: None });
///     assert_eq!(alarms.starts, 0); // no alarm started
/// }
/// assert_eq!(det.residuals().len(), det.statistic().len());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Detector {
    gens: GeneratorSet,
    core: DetectorCore,
    /// Per sensor: the estimated fault removed from the measurements
    /// (step size, ramp slope per second, ramp onset sample).
    bias: Vec<(f64, f64, usize)>,
    dt: f64,
    y: Vec<f64>,
    k: usize,
    /// With accommodation: the checkpoints to replay from.
    replay: Option<Replay>,
}

/// Per residual channel of `generators`: whether it is model-based.
pub fn model_channels<'a>(generators: impl IntoIterator<Item = &'a GeneratorConfig>) -> Vec<bool> {
    generators
        .into_iter()
        .flat_map(|g| std::iter::repeat_n(g.model_based(), g.n_residuals()))
        .collect()
}

impl Detector {
    /// A detector of `generators` and a core; `dt` for ramp accommodation.
    pub fn new(generators: &[GeneratorConfig], core: DetectorCore, dt: f64) -> Self {
        let gens = GeneratorSet::new(generators);
        let l = generators.first().map_or(0, GeneratorConfig::n_outputs);
        let iso = &core.parts.isolation;
        let replay = iso
            .accommodate
            .then(|| Replay::new(iso.signature_length(), gens.state_len()));
        Self {
            gens,
            core,
            bias: vec![(0.0, 0.0, 0); l],
            dt,
            y: vec![0.0; l],
            k: 0,
            replay,
        }
    }

    /// The core.
    pub fn core(&self) -> &DetectorCore {
        &self.core
    }

    /// Restarts of its generators.
    pub fn restarts(&self) -> u64 {
        self.gens.restarts()
    }

    /// The residuals of the last sample.
    pub fn residuals(&self) -> &[f64] {
        &self.gens.r
    }

    /// The test's statistic at the last sample.
    pub fn statistic(&self) -> &[f64] {
        self.core.statistic()
    }

    /// Back to the start of a run.
    pub fn reset(&mut self) {
        self.gens.reset();
        self.core.reset();
        self.bias.fill((0.0, 0.0, 0));
        self.k = 0;
        if let Some(r) = &mut self.replay {
            r.reset();
        }
    }

    /// Feed one sample.
    pub fn step(&mut self, m: &Measurement<'_>) -> &Alarms {
        for (i, (yc, y)) in self.y.iter_mut().zip(m.y).enumerate() {
            let (step, slope, from) = self.bias[i];
            let ramp = if slope != 0.0 && self.k >= from {
                slope * (self.k - from) as f64 * self.dt
            } else {
                0.0
            };
            *yc = y - step - ramp;
        }
        let corrected = Measurement {
            y: &self.y,
            u: m.u,
            truth: m.truth,
        };
        if let Some(rp) = &mut self.replay {
            rp.checkpoint(self.k, &self.gens, Some(&self.core));
            rp.record(&corrected);
        }
        let r = self.gens.step(&corrected);
        self.k += 1;
        let d = self.core.step(r).diagnosis;
        if let Some(d) = d
            && self.replay.is_some()
        {
            self.accommodate(d);
        }
        self.core.output()
    }
}

impl Detector {
    /// Remove diagnosed fault `d` from the measurements: replay the
    /// generators (and the test, where its state was saved) from the last
    /// checkpoint before its onset on corrected measurements. Where the
    /// test can be replayed, a sensor fault must persist and the correction
    /// must explain it: a channel is still in alarm when the diagnosis is
    /// made (a transient that ended by itself is no sensor bias), and the
    /// statistic is below every threshold once corrected (of the channels
    /// not [discounted](CoreParts::discounted)). Otherwise the correction
    /// is withdrawn (replayed back) and the diagnosis says so: a model
    /// change when only the model-based channels alarmed (the generators
    /// that estimate the model then start their estimate over), no sensor
    /// otherwise.
    fn accommodate(&mut self, d: Diagnosis) {
        let Some(rp) = &mut self.replay else {
            return;
        };
        let persists = self.core.output().alarm.iter().any(|a| *a);

        let Some(s) = d
            .sensor
            .filter(|&s| s < self.bias.len() && (persists || !self.core.rewindable))
        else {
            self.unexplained(d);
            return;
        };
        let (dt, t0) = (self.dt, d.onset_k);
        let correction = move |j: usize| match d.shape {
            Shape::Step => d.size,
            Shape::Ramp => d.size * (j - t0) as f64 * dt,
        };
        let core = Some(&mut self.core);
        let rewound = rp.rewind(&mut self.gens, core, self.k, s, t0, correction);
        let parts = &self.core.parts;
        if rewound == Some(true) && !self.core.quiet_now(|c| !parts.discounted(c)) {
            // The correction does not explain the alarm: back to the
            // measurements as they were.
            let back = move |j: usize| -correction(j);
            let core = Some(&mut self.core);
            rp.rewind(&mut self.gens, core, self.k, s, t0, back);
            self.unexplained(d);
            return;
        }
        if rewound.is_none() {
            // No checkpoint before the onset (a diagnosis reaching further
            // back than the isolation settings allow): start the
            // generators again on the corrected measurements.
            self.gens.reset();
        }
        match d.shape {
            Shape::Step => self.bias[s].0 += d.size,
            Shape::Ramp => {
                // The ramp so far, up to the new onset, becomes a step;
                // from the onset on both slopes go on together.
                let (_, slope, from) = self.bias[s];
                if slope != 0.0 {
                    self.bias[s].0 += slope * (t0 as f64 - from as f64) * self.dt;
                }
                self.bias[s].1 += d.size;
                self.bias[s].2 = t0;
            }
        }
        // The test goes on from its replayed state, or, where it could not
        // be saved, starts again on the corrected residuals; the diagnosis
        // stays in this sample's output.
        if rewound == Some(true) {
            self.core.resume();
        } else {
            self.core.restart();
        }
    }

    /// An alarm no sensor correction explains: a model change when only
    /// model-based channels alarmed, else an alarm of no known sensor.
    fn unexplained(&mut self, d: Diagnosis) {
        if !self.core.rewindable {
            // Without verification a diagnosis stands as the fit made it.
            return;
        }
        let chans = self.core.episode_channels();
        let any = chans.iter().any(|c| *c);
        let model = d.model_change
            || any
                && chans
                    .iter()
                    .zip(&self.core.parts.model_channels)
                    .all(|(alarmed, model)| !alarmed || *model);
        if model {
            self.gens.model_changed();
        }
        self.core.amend_diagnosis(Diagnosis {
            sensor: None,
            model_change: model,
            ..d
        });
    }
}

/// Where a detector's calibration came from, and what it measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The calibration data: a scenario file, or recorded logs.
    pub source: String,
    /// False-alarm budget (per hour), or none for a t_β band.
    pub false_alarm_rate_per_hour: Option<f64>,
    /// The band's t_β, when set instead of a budget.
    pub t_beta: Option<f64>,
    /// Fault-free time the thresholds were fitted on (h).
    pub calibration_hours: f64,
    /// The fraction of the budget the thresholds aimed at, when not the
    /// default 0.5 (`--safety`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<f64>,
    /// Whether that was less than 10 / budget (the thresholds then
    /// extrapolate the fitted tail).
    pub extrapolated: bool,
    /// Per channel: the Gumbel law of the block maxima (none for a channel
    /// zero by design or a t_β band).
    pub fits: Vec<Option<super::budget::Gumbel>>,
    /// Per channel: how well the Gumbel law fits the maxima (a likelihood
    /// ratio against a GEV and an Anderson-Darling test); where it does
    /// not, the threshold is the most conservative of the Gumbel, GEV and
    /// empirical ones.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tail_checks: Vec<Option<super::budget::TailCheck>>,
    /// Whether the held-out rate is consistent with the budget (not
    /// significantly above it at 5 %).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget_held: Option<bool>,
    /// The false-alarm rate measured on held-out fault-free runs, if any.
    pub held_out: Option<super::budget::MeasuredRate>,
    /// Lag-1 autocorrelation per channel before and after prewhitening.
    pub lag1_before: Vec<f64>,
    /// Lag-1 autocorrelation of the whitened residual.
    pub lag1_after: Vec<f64>,
    /// The family of true robots and conditions the calibration drew its
    /// runs from (what the detector claims to cover), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<crate::scenario::FamilySpec>,
    /// The changes of the true robot during the calibration's runs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<crate::scenario::ChangeSpec>,
    /// Free text.
    pub notes: Vec<String>,
}

/// A calibrated detector as a file (`*.detector.yaml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorFile {
    /// Name in results.
    pub name: String,
    /// Sampling period (s) the detector expects.
    pub dt: f64,
    /// Sensors (measurement columns y1..yl) and inputs (u1..um) it reads.
    pub sensors: usize,
    /// Inputs it reads.
    pub inputs: usize,
    /// Residual generators, residuals concatenated in this order.
    pub generators: Vec<GeneratorRecord>,
    /// The test.
    pub test: TestSettings,
    /// The test's calibration.
    pub calibration: TestCalibration,
    /// Standardisation of the residuals.
    pub standardizer: Standardizer,
    /// Thresholds and hysteresis.
    pub rule: AlarmRule,
    /// Hypothesis signatures.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signatures: Option<Signatures>,
    /// Isolation settings.
    pub isolation: IsolationSettings,
    /// Samples without alarms at the start.
    pub settle: usize,
    /// Where it came from.
    pub provenance: Provenance,
}

impl DetectorFile {
    /// Read and check a detector file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = files::read_to_string(path)?;
        let f: DetectorFile = files::parse_yaml(&text, path)?;
        f.check().map_err(|source| FileError::Invalid {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(f)
    }

    /// Write atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = self.to_yaml(path)?;
        files::write_atomic(path, |w| w.write_all(text.as_bytes()))
    }

    /// The YAML text (errors name `path`).
    pub fn to_yaml(&self, path: &Path) -> Result<String> {
        files::to_yaml(self).map_err(|source| FileError::Yaml {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The generators.
    pub fn generator_configs(&self) -> std::result::Result<Vec<GeneratorConfig>, FieldError> {
        self.generators
            .iter()
            .enumerate()
            .map(|(i, g)| g.config(&format!("generators[{i}]")))
            .collect()
    }

    /// The core's parts.
    pub fn parts(&self) -> CoreParts {
        CoreParts {
            test: self.test.clone(),
            calibration: match &self.calibration {
                TestCalibration::Standardized(s) => {
                    TestCalibration::Standardized(s.clone().restored())
                }
                b => b.clone(),
            },
            standardizer: self.standardizer.clone().restored(),
            rules: vec![self.rule.clone()],
            levels: vec![],
            signatures: self.signatures.clone(),
            isolation: self.isolation,
            settle: self.settle,
            // Generators that do not parse have no channels to weigh;
            // `check` names what is wrong with them.
            model_channels: self
                .generator_configs()
                .map(|g| model_channels(&g))
                .unwrap_or_default(),
        }
    }

    /// Check that everything fits together; the error names the field.
    pub fn check(&self) -> std::result::Result<(), FieldError> {
        if !(self.dt > 0.0 && self.dt.is_finite()) {
            return Err(FieldError::new(
                "dt",
                format!("must be positive, got {}", self.dt),
            ));
        }
        let configs = self.generator_configs()?;
        if configs.is_empty() {
            return Err(FieldError::new(
                "generators",
                "a detector needs at least one",
            ));
        }
        for (i, g) in configs.iter().enumerate() {
            if g.n_outputs() != self.sensors {
                return Err(FieldError::new(
                    format!("generators[{i}]"),
                    format!(
                        "reads {} measurements, the detector {}",
                        g.n_outputs(),
                        self.sensors
                    ),
                ));
            }
            if let GeneratorConfig::Uio { params, .. } = g
                && params.J.ncols() != self.inputs
            {
                return Err(FieldError::new(
                    format!("generators[{i}].J"),
                    format!(
                        "has {} columns, the detector reads {} inputs",
                        params.J.ncols(),
                        self.inputs
                    ),
                ));
            }
        }
        self.test
            .validate(usize::MAX)
            .map_err(|m| FieldError::new("test", m))?;
        let channels: usize = configs.iter().map(GeneratorConfig::n_residuals).sum();
        if self.standardizer.len() != channels {
            return Err(FieldError::new(
                "standardizer",
                format!(
                    "has {} channels, the generators {channels} residuals",
                    self.standardizer.len()
                ),
            ));
        }
        if self.rule.threshold.iter().any(|h| h.is_nan()) {
            return Err(FieldError::new("rule.threshold", "has a NaN"));
        }
        DetectorCore::new(self.parts()).map_err(|m| FieldError::new("detector", m))?;
        Ok(())
    }

    /// A running detector.
    pub fn detector(&self) -> std::result::Result<Detector, FieldError> {
        let configs = self.generator_configs()?;
        let core = DetectorCore::new(self.parts()).map_err(|m| FieldError::new("detector", m))?;
        Ok(Detector::new(&configs, core, self.dt))
    }

    /// Whether it can run on recorded data (no generator needs the true state).
    pub fn runs_on_recorded_data(&self) -> std::result::Result<(), FieldError> {
        for (i, g) in self.generator_configs()?.iter().enumerate() {
            if g.needs_truth() {
                return Err(FieldError::new(
                    format!("generators[{i}]"),
                    format!(
                        "`{}` needs the true state (ekf.residual: state_error), which only a simulation knows",
                        g.name()
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(non_snake_case)]
    use super::*;
    use crate::conditions::UioParams;
    use nalgebra::DMatrix;

    /// A kinematic-type observer on 2 joints (slow poles: it remembers a
    /// fault for hundreds of samples, which is what the replay must undo).
    fn generators() -> GeneratorSet {
        let (dt, rho) = (0.01, [0.995, 0.99]);
        let mut F = DMatrix::zeros(2, 2);
        let mut G = DMatrix::zeros(2, 4);
        let mut T = DMatrix::zeros(2, 4);
        for i in 0..2 {
            F[(i, i)] = rho[i];
            G[(i, i)] = 1.0 - rho[i];
            G[(i, 2 + i)] = (1.0 + rho[i]) * dt / 2.0;
            T[(i, i)] = 1.0;
            T[(i, 2 + i)] = -dt / 2.0;
        }
        let spec = GeneratorConfig::Uio {
            name: "k".into(),
            params: UioParams {
                F,
                G,
                J: DMatrix::zeros(2, 2),
                L1: -DMatrix::identity(2, 2),
                L2: T.clone(),
                T,
            },
            C: DMatrix::identity(4, 4),
            compensation: None,
        };
        GeneratorSet::new(&[spec])
    }

    fn clean(k: usize) -> [f64; 4] {
        let t = k as f64 * 0.01;
        // A motion with a deterministic, noise-like wiggle on top.
        let w = |a: f64| 0.01 * (a * k as f64).sin();
        [
            t.sin() + w(1.3),
            0.5 * (2.0 * t).cos() + w(2.9),
            t.cos() + w(0.7),
            -(2.0 * t).sin() + w(3.7),
        ]
    }

    fn state(g: &GeneratorSet) -> Vec<f64> {
        let mut s = vec![0.0; g.state_len()];
        g.save_state(&mut s);
        s
    }

    #[test]
    fn a_rewind_leaves_the_generators_as_if_the_fault_had_been_removed_from_its_onset() {
        let span = 37;
        let dt = 0.01;
        // A step of 0.3 on sensor 1 from 950, decided at 991; a ramp of
        // 0.5 per second on sensor 3 from 1500, decided at 1530.
        let fault = |k: usize, y: &mut [f64; 4]| {
            if k >= 950 {
                y[0] += 0.3;
            }
            if k >= 1500 {
                y[2] += 0.5 * (k - 1500) as f64 * dt;
            }
        };
        let mut a = generators();
        let mut b = generators();
        let mut rp = Replay::new(span, a.state_len());
        let mut bias = (0.0, 0.0);
        for k in 0..2000 {
            let mut y = clean(k);
            fault(k, &mut y);
            y[0] -= bias.0;
            if k >= 1500 {
                y[2] -= bias.1 * (k - 1500) as f64 * dt;
            }
            let m = Measurement {
                y: &y,
                u: &[0.0, 0.0],
                truth: None,
            };
            rp.checkpoint(k, &a, None);
            rp.record(&m);
            a.step(&m);
            let c = clean(k);
            b.step(&Measurement {
                y: &c,
                u: &[0.0, 0.0],
                truth: None,
            });
            let done = k + 1;
            if done == 991 {
                // Too far back: before the older checkpoint kept.
                let far = rp.rewind(
                    &mut a.clone_for_test(),
                    None,
                    done,
                    0,
                    done - 3 * span,
                    |_| 0.3,
                );
                assert!(far.is_none());
                assert!(rp.rewind(&mut a, None, done, 0, 950, |_| 0.3).is_some());
                bias.0 = 0.3;
            }
            if done == 1530 {
                let ramp = |j: usize| 0.5 * (j - 1500) as f64 * dt;
                assert!(rp.rewind(&mut a, None, done, 2, 1500, ramp).is_some());
                bias.1 = 0.5;
            }
            let (sa, sb) = (state(&a), state(&b));
            // The state after `done` samples has seen the step from sample
            // 950 on and the ramp (zero at its onset) from 1501 on.
            let faulty = (951..991).contains(&done) || (1502..1530).contains(&done);
            let gap = sa
                .iter()
                .zip(&sb)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            if faulty {
                assert!(
                    gap > 1e-6,
                    "sample {done}: the fault should show, gap {gap}"
                );
            } else {
                assert!(gap < 1e-12, "sample {done}: gap {gap}");
            }
        }
    }

    impl GeneratorSet {
        /// A copy with the same state, for the refused rewind above.
        fn clone_for_test(&self) -> GeneratorSet {
            let mut g = generators();
            g.load_state(&state(self));
            g
        }
    }
}
