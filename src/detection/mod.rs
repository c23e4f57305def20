//! Residual evaluation: tests that turn residuals into alarms, thresholds
//! set from a false-alarm budget, isolation by fault hypotheses, and the
//! streaming [`Detector`] a control loop can call every sample.
//!
//! Every test implements [`ResidualTest`]: fed a residual vector per sample,
//! it writes one statistic per residual channel. An [`AlarmRule`] compares
//! each statistic with its channel's threshold: an alarm starts when the
//! statistic exceeds the threshold (for `debounce` consecutive samples) and
//! ends when it falls to `release` × threshold or below.
//!
//! | test       | statistic of channel c                                        |
//! |------------|---------------------------------------------------------------|
//! | `fixed`    | \|r − m\| / s, pooled m, s (eq. 26-27)                          |
//! | `adaptive` | \|r − m(k)\| / s(k), the calibrated time-varying band (eq. 28-29) |
//! | `online`   | \|r − m\| / s from the run's own past window                    |
//! | `cusum`    | two-sided CUSUM max(g⁺, g⁻) of the standardised residual        |
//! | `glr`      | windowed GLR for a jump against a level, trend or extrapolated reference |
//!
//! The band tests are the paper's; with `t_beta` their threshold is t_β,
//! otherwise every test's thresholds come from a false-alarm budget
//! ([`budget`]). CUSUM and GLR run on the standardised, prewhitened
//! residual ([`standardize`]).

pub mod bands;
pub mod budget;
pub mod cusum;
pub mod detector;
pub mod glr;
pub mod hypothesis;
pub mod mixed;
pub mod standardize;

pub use detector::{
    CoreParts, Detector, DetectorCore, DetectorFile, Episode, EpisodeTracker, GeneratorSet,
    Interval, IntervalTracker, Provenance,
};

/// What a detector says after a sample: alarms per channel, starts, and a
/// diagnosis if one was decided.
pub type Alarms = AlarmState;
pub use hypothesis::{Diagnosis, Hypotheses, IsolationSettings, Signatures};
pub use standardize::{ResidualStats, StandardizeSettings, Standardizer};

use serde::{Deserialize, Serialize};

/// A test on a residual vector, one sample at a time.
pub trait ResidualTest: Send {
    /// Number of residual channels.
    fn channels(&self) -> usize;
    /// Back to the state before the first sample of a run.
    fn reset(&mut self);
    /// Feed sample k's residuals `r`; write each channel's statistic into
    /// `stat` (comparable with that channel's threshold). No allocation.
    fn step(&mut self, k: usize, r: &[f64], stat: &mut [f64]);
    /// The whitened, standardised residual of the last sample, for tests
    /// that compute it (CUSUM, GLR).
    fn whitened(&self) -> Option<&[f64]> {
        None
    }
    /// Let the test's state be rewound by up to `samples` samples (see
    /// [`save_state`](Self::save_state)): a test with a ring of past
    /// samples makes it long enough. Called once, before the first sample.
    fn allow_rewind(&mut self, _samples: usize) {}
    /// Append the running state to `out` (no allocation once `out` has the
    /// capacity); false if this test's state cannot be saved (it is then
    /// reset where a detector would rewind it). Loaded back with
    /// [`load_state`](Self::load_state) and fed the same number of samples
    /// again (at most the rewind allowed), the test goes on as if it had
    /// been fed the new samples from the saved one on.
    fn save_state(&self, _out: &mut Vec<f64>) -> bool {
        false
    }
    /// Continue from a state written by [`save_state`](Self::save_state);
    /// the number of values it read.
    fn load_state(&mut self, _state: &[f64]) -> usize {
        0
    }
}

/// Which test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TestKind {
    /// The fixed band of eq. (26)-(27).
    Fixed,
    /// The adaptive band of eq. (28)-(29).
    Adaptive,
    /// The adaptive band computed from the run's own past.
    Online,
    /// Two-sided CUSUM on the standardised residual.
    Cusum,
    /// Windowed GLR for a jump.
    Glr,
}

impl TestKind {
    /// Every test, in table order.
    pub const ALL: [TestKind; 5] = [
        TestKind::Fixed,
        TestKind::Adaptive,
        TestKind::Online,
        TestKind::Cusum,
        TestKind::Glr,
    ];

    /// Whether this is one of the paper's bands (a t_β applies).
    pub fn is_band(self) -> bool {
        matches!(
            self,
            TestKind::Fixed | TestKind::Adaptive | TestKind::Online
        )
    }
}

impl std::fmt::Display for TestKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TestKind::Fixed => "fixed",
            TestKind::Adaptive => "adaptive",
            TestKind::Online => "online",
            TestKind::Cusum => "cusum",
            TestKind::Glr => "glr",
        })
    }
}

impl std::str::FromStr for TestKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        TestKind::ALL
            .into_iter()
            .find(|k| k.to_string() == s)
            .ok_or_else(|| {
                format!("unknown test `{s}`: expected fixed, adaptive, online, cusum or glr")
            })
    }
}

/// Spread used in a band.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Spread {
    /// Variance, as eq. (26)-(29) are written.
    Variance,
    /// Standard deviation (default; see [`bands`]).
    #[default]
    Std,
}

/// Settings of the paper's bands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BandSettings {
    /// Window of the adaptive and online bands (samples).
    pub window: usize,
    /// Blend weight ξ of eq. (29), in (0, 1].
    pub xi: f64,
    /// Spread in the band: std (default) or variance (as the paper writes it).
    pub spread: Spread,
    /// Consecutive samples outside the band before an alarm.
    pub debounce: usize,
    /// Smallest spread used (a residual zero by design gets no band of zero width).
    pub min_spread: f64,
    /// The online band stops learning while the residual is further than
    /// this many spreads from its centre (t_β of the paper's online band),
    /// whatever the alarm threshold.
    pub online_freeze: f64,
}

impl Default for BandSettings {
    fn default() -> Self {
        Self {
            window: 100,
            xi: 0.8,
            spread: Spread::Std,
            debounce: 1,
            min_spread: 1e-9,
            online_freeze: 3.0,
        }
    }
}

/// How a residual is modelled around a jump (GLR test, hypothesis fit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reference {
    /// A constant level, fitted on the reference segment.
    Level,
    /// A line on each side of the jump, compared where they meet: a drift,
    /// even one that starts abruptly, bends the line and is not taken for
    /// a jump. (In the hypothesis fit, where the signature models what
    /// follows the onset: a line before it, extrapolated.)
    Trend,
    /// A line fitted before the jump and extrapolated over the segment
    /// after it: a steady drift is not taken for a jump, one that starts
    /// abruptly can be; more power than `trend` for short jumps and
    /// fading responses.
    #[default]
    Extrapolated,
    /// A line through the whole window and a jump at its candidate time,
    /// against the same line and a drift of rate at most `max_drift`
    /// starting at any time: the GLR of a jump against "a disturbance has
    /// just started". For residuals a bounded-rate disturbance moves (the
    /// kinematic residual under the paper's B_d). Not for the hypothesis
    /// fit.
    Drift,
}

impl std::fmt::Display for Reference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Reference::Level => "level",
            Reference::Trend => "trend",
            Reference::Extrapolated => "extrapolated",
            Reference::Drift => "drift",
        })
    }
}

/// Settings of the CUSUM test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CusumSettings {
    /// Drift ν subtracted per sample (in standard deviations of the
    /// standardised residual): half the smallest jump meant to be seen.
    pub drift: f64,
    /// An alarm ends when the statistic falls to this fraction of the threshold.
    pub release: f64,
}

impl Default for CusumSettings {
    fn default() -> Self {
        Self {
            drift: 0.5,
            release: 0.5,
        }
    }
}

/// Settings of the GLR test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GlrSettings {
    /// Model before the jump.
    pub reference: Reference,
    /// Samples of the reference segment before each candidate jump (even).
    pub reference_length: usize,
    /// Longest post-jump segment considered (samples); candidate lengths
    /// form a geometric grid of ratio about √2 up to it.
    pub max_length: usize,
    /// An alarm ends when the statistic falls to this fraction of the threshold.
    pub release: f64,
    /// With the `drift` reference: the fastest change of slope a
    /// disturbance may put on the residual, in residual units per sample
    /// (for the kinematic residual under a rate disturbance: its largest
    /// rate × dt). 0 (the default) leaves only the line: the jump against
    /// a least-squares line through the window.
    #[serde(skip_serializing_if = "is_zero")]
    pub max_drift: f64,
    /// With the `drift` reference: κ ≥ 1 in the statistic
    /// min(J, κ (J − D)), J the jump's gain over the line and D the best
    /// drift's. Under noise alone J − D is about J, and an alarm needs J
    /// above the threshold h as for any jump; near a disturbance's kink J
    /// is large and an alarm needs J − D above h / κ only. A disturbance
    /// lasts a few seconds while noise goes on for hours, so its budget
    /// allows a lower threshold there; the calibration keeps the total
    /// within the budget. 1 (the default): J − D alone.
    #[serde(skip_serializing_if = "is_one")]
    pub drift_weight: f64,
    /// With the `drift` reference: take `max_drift` from the calibration
    /// data (the steepest slope its residuals show, with a margin) instead
    /// of the setting; the calibration records what it measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub auto_drift: Option<AutoDrift>,
}

/// The drift bound of a GLR `drift` test measured on the calibration runs:
/// the largest least-squares slope of any of the test's residuals over a
/// sliding window (disturbances included, faults removed), times a margin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutoDrift {
    /// The bound is the largest slope seen times this (≥ 1).
    pub margin: f64,
    /// The window the slopes are fitted over (s): long enough that the
    /// noise's own slope is small against a disturbance's, short enough to
    /// lie inside one.
    pub window_s: f64,
    /// What the calibration measured: the largest slope (residual units per
    /// sample); none before calibration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measured: Option<f64>,
}

impl Default for AutoDrift {
    fn default() -> Self {
        Self {
            margin: 1.25,
            window_s: 2.0,
            measured: None,
        }
    }
}

/// Fill each of `into` in turn from `s` starting at `at` (a test's saved
/// state, as its `save_state` wrote them); the position after them.
fn read_into<'a>(
    s: &[f64],
    mut at: usize,
    into: impl IntoIterator<Item = &'a mut Vec<f64>>,
) -> usize {
    for v in into {
        let n = v.len();
        v.copy_from_slice(&s[at..at + n]);
        at += n;
    }
    at
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

impl Default for GlrSettings {
    fn default() -> Self {
        Self {
            reference: Reference::Extrapolated,
            reference_length: 100,
            max_length: 128,
            release: 0.5,
            max_drift: 0.0,
            drift_weight: 1.0,
            auto_drift: None,
        }
    }
}

/// Another test on some of a detector's residual channels: where one
/// test does not suit every residual (CUSUM for a slowly accumulating
/// model-based residual, GLR against a trend for a kinematic one), the
/// channels named here are tested by this test and the others by the
/// detector's own. The standardisation is the detector's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelTest {
    /// Residual channels, 1-based (r1, r2, … in the order of the
    /// detector's generators).
    pub channels: Vec<usize>,
    /// The test: `cusum` or `glr`.
    pub kind: TestKind,
    /// CUSUM settings.
    #[serde(default)]
    pub cusum: CusumSettings,
    /// GLR settings.
    #[serde(default)]
    pub glr: GlrSettings,
}

impl ChannelTest {
    /// The settings of this test as a whole test (the standardisation
    /// taken from `main`).
    pub fn settings(&self, main: &TestSettings) -> TestSettings {
        TestSettings {
            kind: self.kind,
            cusum: self.cusum,
            glr: self.glr,
            standardize: main.standardize,
            band: main.band,
            channels: vec![],
        }
    }

    /// `cusum on r5, r6`.
    pub fn label(&self, main: &TestSettings) -> String {
        let chans: Vec<String> = self.channels.iter().map(|c| format!("r{c}")).collect();
        format!("{} on {}", self.settings(main).label(), chans.join(", "))
    }
}

/// A channel test written as text, `CHANNELS=TEST[:REFERENCE]`: `5,6=cusum`,
/// `5-8=glr:extrapolated` (channels 1-based; a reference for GLR only).
///
/// ```
/// use uio_fdi::detection::{ChannelAssignment, Reference, TestKind, TestSettings};
/// let a: ChannelAssignment = "5-7,9=glr:trend".parse()?;
/// assert_eq!(a.channels, [5, 6, 7, 9]);
/// let t = a.test(TestSettings::of(a.kind));
/// assert_eq!((t.kind, t.glr.reference), (TestKind::Glr, Reference::Trend));
/// # Ok::<(), String>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelAssignment {
    /// Residual channels, 1-based.
    pub channels: Vec<usize>,
    /// `cusum` or `glr`.
    pub kind: TestKind,
    /// The GLR reference, if given.
    pub reference: Option<Reference>,
}

impl ChannelAssignment {
    /// The channel test with `settings` (those of its kind), its reference
    /// laid over.
    pub fn test(&self, settings: TestSettings) -> ChannelTest {
        let mut glr = settings.glr;
        glr.reference = self.reference.unwrap_or(glr.reference);
        ChannelTest {
            channels: self.channels.clone(),
            kind: self.kind,
            cusum: settings.cusum,
            glr,
        }
    }
}

impl std::str::FromStr for ChannelAssignment {
    type Err = String;

    fn from_str(v: &str) -> Result<Self, String> {
        let (chans, test) = v
            .split_once('=')
            .ok_or_else(|| format!("`{v}`: expected CHANNELS=TEST, e.g. 5,6=cusum"))?;
        let channels = channel_list(chans).map_err(|e| format!("`{v}`: {e}"))?;
        let (kind, reference) = match test.split_once(':') {
            Some((k, r)) => (k, Some(r)),
            None => (test, None),
        };
        let kind: TestKind = kind.parse().map_err(|e| format!("`{v}`: {e}"))?;
        if kind.is_band() {
            return Err(format!("`{v}`: a channel test must be cusum or glr"));
        }
        let reference = match reference {
            None => None,
            Some(_) if kind != TestKind::Glr => {
                return Err(format!("`{v}`: only glr takes a reference"));
            }
            Some(r) => Some(crate::fields::named::<Reference>(r).map_err(|_| {
                format!("`{v}`: unknown reference `{r}` (level, trend, extrapolated or drift)")
            })?),
        };
        Ok(ChannelAssignment {
            channels,
            kind,
            reference,
        })
    }
}

/// `5,6` or `1-3,7`: channel numbers and ranges (of at most 10,000).
fn channel_list(text: &str) -> Result<Vec<usize>, String> {
    let number = |t: &str| {
        t.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{t}` is not a channel number"))
    };
    let mut channels = Vec::new();
    for part in text.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (number(a)?, number(b)?);
                if a > b || b - a > 10_000 {
                    return Err(format!("`{part}` is not a range of channels"));
                }
                channels.extend(a..=b);
            }
            None => channels.push(number(part)?),
        }
    }
    Ok(channels)
}

/// Everything about one test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TestSettings {
    /// Which test.
    pub kind: TestKind,
    /// The bands' settings.
    pub band: BandSettings,
    /// CUSUM settings.
    pub cusum: CusumSettings,
    /// GLR settings.
    pub glr: GlrSettings,
    /// Standardisation and prewhitening (CUSUM, GLR and the hypothesis fit).
    pub standardize: StandardizeSettings,
    /// Other tests on some of the channels (CUSUM and GLR only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub channels: Vec<ChannelTest>,
}

impl Default for TestSettings {
    fn default() -> Self {
        Self {
            kind: TestKind::Glr,
            band: BandSettings::default(),
            cusum: CusumSettings::default(),
            glr: GlrSettings::default(),
            standardize: StandardizeSettings::default(),
            channels: vec![],
        }
    }
}

impl TestSettings {
    /// The defaults for `kind`.
    pub fn of(kind: TestKind) -> Self {
        Self {
            kind,
            ..Self::default()
        }
    }

    /// Check every field against runs of `n_samples`; the message names it.
    pub fn validate(&self, n_samples: usize) -> Result<(), String> {
        let b = &self.band;
        if b.window < 2 || b.window > crate::limits::MAX_WINDOW {
            return Err(format!(
                "band.window must be between 2 and {} samples, got {}",
                crate::limits::MAX_WINDOW,
                b.window
            ));
        }
        if self.kind.is_band() && self.kind != TestKind::Fixed && b.window > n_samples {
            return Err(format!(
                "window of {} samples is longer than the run ({n_samples} samples)",
                b.window
            ));
        }
        if !(b.xi > 0.0 && b.xi <= 1.0) {
            return Err(format!("band.xi must be in (0, 1], got {}", b.xi));
        }
        if b.debounce == 0 || b.debounce > n_samples.max(1) {
            return Err(format!(
                "band.debounce must be between 1 and the run's {n_samples} samples, got {}",
                b.debounce
            ));
        }
        if !(b.min_spread.is_finite() && b.min_spread >= 0.0) {
            return Err(format!(
                "band.min_spread must be non-negative, got {}",
                b.min_spread
            ));
        }
        if !(b.online_freeze.is_finite() && b.online_freeze > 0.0) {
            return Err(format!(
                "band.online_freeze must be positive, got {}",
                b.online_freeze
            ));
        }
        let c = &self.cusum;
        if !(c.drift.is_finite() && c.drift >= 0.0) {
            return Err(format!("cusum.drift must be non-negative, got {}", c.drift));
        }
        for (name, r) in [
            ("cusum.release", c.release),
            ("glr.release", self.glr.release),
        ] {
            if !(0.0..=1.0).contains(&r) {
                return Err(format!("{name} must be in [0, 1], got {r}"));
            }
        }
        let g = &self.glr;
        if g.reference_length < 4
            || !g.reference_length.is_multiple_of(2)
            || g.reference_length > 100_000
        {
            return Err(format!(
                "glr.reference_length must be even, between 4 and 100000 samples, got {}",
                g.reference_length
            ));
        }
        if g.max_length == 0 || g.max_length > 100_000 {
            return Err(format!(
                "glr.max_length must be between 1 and 100000 samples, got {}",
                g.max_length
            ));
        }
        if !(g.max_drift.is_finite() && g.max_drift >= 0.0) {
            return Err(format!(
                "glr.max_drift must be a non-negative number (residual units per sample), got {}",
                g.max_drift
            ));
        }
        if !(g.drift_weight.is_finite() && (1.0..=1e6).contains(&g.drift_weight)) {
            return Err(format!(
                "glr.drift_weight must be between 1 and 1e6, got {}",
                g.drift_weight
            ));
        }
        if g.drift_weight != 1.0 && g.reference != Reference::Drift {
            return Err(format!(
                "glr.drift_weight needs reference: drift, got reference: {}",
                g.reference
            ));
        }
        if let Some(a) = &g.auto_drift {
            if g.reference != Reference::Drift {
                return Err(format!(
                    "glr.auto_drift needs reference: drift, got reference: {}",
                    g.reference
                ));
            }
            if !(a.margin.is_finite() && (1.0..=100.0).contains(&a.margin)) {
                return Err(format!(
                    "glr.auto_drift.margin must be between 1 and 100, got {}",
                    a.margin
                ));
            }
            if !(a.window_s.is_finite() && a.window_s > 0.0 && a.window_s <= 3600.0) {
                return Err(format!(
                    "glr.auto_drift.window_s must be in (0, 3600] s, got {}",
                    a.window_s
                ));
            }
        }
        if g.max_drift > 0.0 && g.reference != Reference::Drift {
            return Err(format!(
                "glr.max_drift needs reference: drift, got reference: {}",
                g.reference
            ));
        }
        self.standardize.validate()
    }

    /// Check the per-channel tests against a detector of `channels`
    /// residual channels; the message names the problem.
    pub fn validate_channels(&self, channels: usize) -> Result<(), String> {
        if self.channels.is_empty() {
            return Ok(());
        }
        if self.kind.is_band() {
            return Err(format!(
                "test.channels: per-channel tests need a cusum or glr main test, not {}",
                self.kind
            ));
        }
        let mut seen = vec![false; channels];
        for (i, t) in self.channels.iter().enumerate() {
            if t.kind.is_band() {
                return Err(format!(
                    "test.channels[{i}].kind: must be cusum or glr, got {}",
                    t.kind
                ));
            }
            if t.channels.is_empty() {
                return Err(format!("test.channels[{i}].channels: names no channel"));
            }
            for &c in &t.channels {
                if c == 0 || c > channels {
                    return Err(format!(
                        "test.channels[{i}].channels: channel {c} does not exist (the residuals are r1..r{channels})"
                    ));
                }
                if std::mem::replace(&mut seen[c - 1], true) {
                    return Err(format!(
                        "test.channels[{i}].channels: channel {c} is given more than one test"
                    ));
                }
            }
            let s = t.settings(self);
            s.validate(usize::MAX)
                .map_err(|e| format!("test.channels[{i}]: {e}"))?;
        }
        Ok(())
    }

    /// The test of each channel (0-based) of a detector of `channels`
    /// residual channels: the index of its entry in [`Self::channels`], or
    /// `None` for the main test.
    pub fn channel_owner(&self, channels: usize) -> Vec<Option<usize>> {
        let mut owner = vec![None; channels];
        for (i, t) in self.channels.iter().enumerate() {
            for &c in &t.channels {
                if (1..=channels).contains(&c) {
                    owner[c - 1] = Some(i);
                }
            }
        }
        owner
    }

    /// A short description for tables and titles: `glr (extrapolated)`,
    /// `adaptive`, `glr (trend) + cusum on r5, r6`.
    pub fn label(&self) -> String {
        let main = match self.kind {
            TestKind::Glr => format!("glr ({})", self.glr.reference),
            k => k.to_string(),
        };
        self.channels
            .iter()
            .fold(main, |acc, t| format!("{acc} + {}", t.label(self)))
    }

    /// The fraction of the threshold at which an alarm ends.
    pub fn release(&self) -> f64 {
        match self.kind {
            TestKind::Cusum => self.cusum.release,
            TestKind::Glr => self.glr.release,
            // The paper's bands: the alarm ends once back inside the band.
            _ => 1.0,
        }
    }

    /// Consecutive samples above the threshold before an alarm.
    pub fn debounce(&self) -> usize {
        if self.kind.is_band() {
            self.band.debounce
        } else {
            1
        }
    }
}

/// Thresholds and hysteresis: when a statistic raises and ends an alarm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlarmRule {
    /// Per channel (+∞: the channel never alarms, e.g. zero by design).
    pub threshold: Vec<f64>,
    /// An alarm ends when the statistic falls to this fraction of the threshold.
    pub release: f64,
    /// Consecutive samples above the threshold before an alarm.
    pub debounce: usize,
}

/// The alarm state of one [`AlarmRule`] during a run: what a detector
/// says after each sample.
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmState {
    above: Vec<usize>,
    /// Index of the last sample (0 = the first sample fed).
    pub k: usize,
    /// A diagnosis decided at the last sample.
    pub diagnosis: Option<hypothesis::Diagnosis>,
    /// Per channel: in alarm after the last update.
    pub alarm: Vec<bool>,
    /// Per channel: the alarm started at the last update.
    pub started: Vec<bool>,
    /// How many channels started an alarm at the last update.
    pub starts: usize,
    /// An alarm episode began at the last sample: a channel started an
    /// alarm after the detector had been quiet (no channel in alarm) for
    /// longer than the isolation window. Every episode gets one diagnosis;
    /// the alarms that follow within the window belong to it.
    pub episode: bool,
}

impl AlarmState {
    /// All quiet, for `channels` channels.
    pub fn new(channels: usize) -> Self {
        Self {
            above: vec![0; channels],
            k: 0,
            diagnosis: None,
            alarm: vec![false; channels],
            started: vec![false; channels],
            starts: 0,
            episode: false,
        }
    }

    /// Back to quiet.
    pub fn reset(&mut self) {
        self.above.fill(0);
        self.alarm.fill(false);
        self.started.fill(false);
        self.starts = 0;
        self.episode = false;
        self.diagnosis = None;
    }

    /// Apply `rule` to this sample's statistics. Returns whether any alarm started.
    pub fn update(&mut self, rule: &AlarmRule, stat: &[f64]) -> bool {
        let mut starts = 0;
        #[allow(clippy::needless_range_loop)] // c indexes the rule and four state vectors
        for c in 0..stat.len() {
            let h = rule.threshold[c];
            self.started[c] = false;
            if self.alarm[c] {
                if stat[c] <= rule.release * h {
                    self.alarm[c] = false;
                    self.above[c] = 0;
                }
            } else if stat[c] > h {
                self.above[c] += 1;
                if self.above[c] >= rule.debounce {
                    self.alarm[c] = true;
                    self.started[c] = true;
                    starts += 1;
                }
            } else {
                self.above[c] = 0;
            }
        }
        self.starts = starts;
        starts > 0
    }
}

/// Several thresholds on one statistic, tracked for detection only (the
/// levels of a ROC curve): one tight update per sample for all of them.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelBank {
    channels: usize,
    /// Per level and channel (row-major levels × channels).
    thresholds: Vec<f64>,
    release: f64,
    debounce: usize,
    alarm: Vec<bool>,
    above: Vec<usize>,
    starts: Vec<usize>,
    /// Per channel: the lowest threshold of any level.
    floor: Vec<f64>,
    /// Per channel: whether some level is in alarm or counting samples above.
    busy: Vec<bool>,
}

impl LevelBank {
    /// A bank of `rules` (which share release and debounce: those of the
    /// first) on `channels` channels.
    pub fn new(rules: &[AlarmRule], channels: usize) -> Self {
        let n = rules.len() * channels;
        let floor = (0..channels)
            .map(|c| {
                rules
                    .iter()
                    .map(|r| r.threshold[c])
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        Self {
            channels,
            thresholds: rules
                .iter()
                .flat_map(|r| r.threshold.iter().copied())
                .collect(),
            release: rules.first().map_or(1.0, |r| r.release),
            debounce: rules.first().map_or(1, |r| r.debounce),
            alarm: vec![false; n],
            above: vec![0; n],
            starts: vec![0; rules.len()],
            floor,
            busy: vec![false; channels],
        }
    }

    /// All quiet.
    pub fn reset(&mut self) {
        self.alarm.fill(false);
        self.above.fill(0);
        self.starts.fill(0);
        self.busy.fill(false);
    }

    /// Apply every level to this sample's statistics.
    pub fn update(&mut self, stat: &[f64]) {
        let c = self.channels;
        self.starts.fill(0);
        for (ch, &s) in stat.iter().enumerate().take(c) {
            // Most samples are quiet: below every level on a channel no
            // level is in alarm or counting, and none changes.
            if !self.busy[ch] && s <= self.floor[ch] {
                continue;
            }
            let mut busy = false;
            for (l, starts) in self.starts.iter_mut().enumerate() {
                let at = l * c + ch;
                let (h, alarm, above) = (
                    self.thresholds[at],
                    &mut self.alarm[at],
                    &mut self.above[at],
                );
                if *alarm {
                    if s <= self.release * h {
                        *alarm = false;
                        *above = 0;
                    }
                } else if s > h {
                    *above += 1;
                    if *above >= self.debounce {
                        *alarm = true;
                        *starts += 1;
                    }
                } else {
                    *above = 0;
                }
                busy |= *alarm || *above > 0;
            }
            self.busy[ch] = busy;
        }
    }

    /// Alarms started at the last update, at level `l`.
    pub fn starts(&self, l: usize) -> usize {
        self.starts[l]
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        self.starts.len()
    }

    /// Whether there is no level.
    pub fn is_empty(&self) -> bool {
        self.starts.is_empty()
    }
}

/// Build the test of `settings` from its calibration (their agreement is
/// checked by [`DetectorCore::new`]).
pub fn build_test(settings: &TestSettings, cal: &TestCalibration) -> Box<dyn ResidualTest> {
    if let (TestCalibration::Standardized(s), false) = (cal, settings.channels.is_empty()) {
        return Box::new(mixed::Mixed::new(settings, s));
    }
    match cal {
        TestCalibration::Band(b) => Box::new(bands::BandTest::new(b.clone())),
        TestCalibration::Standardized(s) => match settings.kind {
            TestKind::Glr => Box::new(glr::Glr::new(s.clone(), settings.glr)),
            _ => Box::new(cusum::Cusum::new(s.clone(), settings.cusum)),
        },
    }
}

/// What a test needs from calibration. Written with its kind as a field
/// (`method: band | standardized`) rather than a YAML tag, which the YAML
/// emitter does not place correctly before a mapping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "method")]
pub enum TestCalibration {
    /// A band's centre and spread (per sample for `adaptive`), shared.
    Band(std::sync::Arc<bands::BandCalibration>),
    /// The standardiser of the residual (CUSUM, GLR).
    Standardized(Standardizer),
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn a_level_bank_says_what_separate_alarm_states_say() {
        // Levels on a statistic that wanders in and out of alarm: the
        // bank's quiet-channel shortcut must not change a single start.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let channels = 3;
        let rules: Vec<AlarmRule> = [2.0, 3.0, 4.5, f64::INFINITY]
            .iter()
            .map(|&h| AlarmRule {
                threshold: (0..channels).map(|c| h * (1.0 + 0.3 * c as f64)).collect(),
                release: 0.6,
                debounce: 2,
            })
            .collect();
        let mut bank = LevelBank::new(&rules, channels);
        let mut states: Vec<AlarmState> = rules.iter().map(|_| AlarmState::new(channels)).collect();
        let (mut x, mut total) = (vec![0.0; channels], 0);
        for k in 0..50_000 {
            for v in &mut x {
                let e: f64 = StandardNormal.sample(&mut rng);
                *v = 0.97 * *v + 0.5 * e;
            }
            let stat: Vec<f64> = x.iter().map(|v| v * v).collect();
            if k == 30_000 {
                bank.reset();
                states.iter_mut().for_each(AlarmState::reset);
            }
            bank.update(&stat);
            for (l, (st, rule)) in states.iter_mut().zip(&rules).enumerate() {
                st.update(rule, &stat);
                assert_eq!(bank.starts(l), st.starts, "sample {k}, level {l}");
                total += st.starts;
            }
        }
        assert!(
            total > 100,
            "the statistic crossed the levels {total} times"
        );
    }
}
