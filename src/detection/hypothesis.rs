//! Isolation by fault hypotheses (after Willsky & Jones 1976).
//!
//! A residual generator predicts how its residuals respond to a fault on
//! each sensor: the **signature** s_i(τ), the response of the standardised
//! residuals (r − μ)/σ, channel by channel, to a unit step on sensor i, τ
//! samples after its onset (and its running integral, the response to a
//! unit ramp). After an alarm the detector waits `window` samples, then
//! fits every single-fault hypothesis "sensor i has a step (or ramp) of
//! unknown size ν from time t0" to all residuals at once: for each onset t0
//! within `max_onset_lag` samples before the alarm, the residuals after t0
//! minus a reference fitted before t0 (level or line) are regressed on ν
//! s_i(τ); the hypothesis that explains the most energy, (Σ Δ·s)² / Σ s²,
//! is declared with its estimated size ν̂ = Σ Δ·s / Σ s², or none if even
//! the best explains less than `min_gain` (a χ²₁ level).
//!
//! Where the test prewhitens (CUSUM, GLR), the fit runs on the whitened
//! residuals and the signatures pass through the same filters: a least-
//! squares fit on white errors rather than on the coloured residual of an
//! observer, whose slow components would otherwise swamp a short window
//! (Willsky & Jones fit on the innovations for the same reason).

use super::{Reference, Standardizer};
use serde::{Deserialize, Serialize};

/// Which hypotheses are fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hypotheses {
    /// A step on one sensor.
    #[default]
    Step,
    /// A step or a ramp on one sensor.
    StepAndRamp,
}

/// The shape of a declared fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// A bias from the onset on.
    Step,
    /// A bias growing at a constant rate (size in units per second).
    Ramp,
}

/// Responses of the standardised residuals to unit faults on each sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Signatures {
    /// Samples per signature.
    pub length: usize,
    /// Residual channels.
    pub channels: usize,
    /// Sampling period (s), for the ramp's unit (per second).
    pub dt: f64,
    /// Per sensor: the step response, row-major `length × channels`.
    pub step: Vec<Vec<f64>>,
    /// How they were obtained.
    pub source: String,
}

impl Signatures {
    /// Number of sensors.
    pub fn sensors(&self) -> usize {
        self.step.len()
    }

    /// Check the shapes; the message names the problem.
    pub fn validate(&self) -> Result<(), String> {
        for (i, s) in self.step.iter().enumerate() {
            if s.len() != self.length * self.channels {
                return Err(format!(
                    "signatures.step[{i}] has {} values, expected length × channels = {}",
                    s.len(),
                    self.length * self.channels
                ));
            }
            if s.iter().any(|v| !v.is_finite()) {
                return Err(format!("signatures.step[{i}] has a non-finite value"));
            }
        }
        if !(self.dt > 0.0 && self.dt.is_finite()) {
            return Err(format!("signatures.dt must be positive, got {}", self.dt));
        }
        Ok(())
    }

    /// The ramp signatures: the running integral of the step ones (a unit
    /// ramp is the integral of unit steps; exact for a linear generator).
    pub fn ramps(&self) -> Vec<Vec<f64>> {
        self.step
            .iter()
            .map(|s| {
                let mut out = vec![0.0; s.len()];
                for c in 0..self.channels {
                    let mut acc = 0.0;
                    for tau in 0..self.length {
                        acc += s[tau * self.channels + c] * self.dt;
                        out[tau * self.channels + c] = acc;
                    }
                }
                out
            })
            .collect()
    }

    /// The responses the fit regresses on: the step and ramp signatures,
    /// passed through `whitener`'s prewhitening filters when the fit runs
    /// on whitened residuals. The filters are linear and the responses
    /// start from zero, so a fault's effect on the whitened residual is
    /// the filtered signature.
    pub fn responses(&self, whitener: Option<&Standardizer>, weights: &[f64]) -> Responses {
        let ch = self.channels;
        let whiten = |s: &Vec<f64>| -> Vec<f64> {
            let Some(w) = whitener else {
                return s.clone();
            };
            // The very filters the test runs, on a copy that starts from
            // rest and has no mean to remove: a signature is a change.
            let mut f = w.clone();
            for c in &mut f.channels {
                c.mean = 0.0;
            }
            f.reset();
            let n = f.len();
            let (mut r, mut z) = (vec![0.0; n], vec![0.0; n]);
            let mut out = vec![0.0; s.len()];
            for tau in 0..self.length {
                for c in 0..ch.min(n) {
                    // Back to residual units.
                    r[c] = s[tau * ch + c] * f.channels[c].std;
                }
                f.whiten(&r, &mut z);
                out[tau * ch..tau * ch + ch.min(n)].copy_from_slice(&z[..ch.min(n)]);
            }
            out
        };
        Responses::weighted(
            self.length,
            self.channels,
            self.step.iter().map(whiten).collect(),
            self.ramps().iter().map(whiten).collect(),
            weights,
        )
    }
}

/// The per-sensor responses a fit regresses on, on the scale of the
/// residuals it sees (standardised, or whitened and standardised). Built
/// by [`Responses::new`] only, so that the running sums always belong to
/// the responses they were summed from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Responses {
    /// Samples per response.
    pub(crate) length: usize,
    /// Residual channels.
    channels: usize,
    /// Per sensor: the response to a unit step, row-major `length × channels`.
    pub(crate) step: Vec<Vec<f64>>,
    /// Per sensor: the response to a unit ramp (per second).
    pub(crate) ramp: Vec<Vec<f64>>,
    /// Per sensor, of `step` and of `ramp`: running sums over the first
    /// samples, what lets a fit subtract a reference line and normalise
    /// without another pass over the response.
    pub(crate) step_sums: Vec<Sums>,
    pub(crate) ramp_sums: Vec<Sums>,
    /// Per channel: whether it is model-based (empty: not known).
    model: Vec<bool>,
    /// Per channel: its weight in the fit (empty: all 1).
    weights: Vec<f64>,
}

/// Running sums of one response v(τ) (row-major `length × channels`),
/// indexed by the number of samples n summed over (0 ..= length).
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Sums {
    /// Σ_{τ<n} v_c(τ), row-major `(length + 1) × channels`.
    pub(crate) s0: Vec<f64>,
    /// Σ_{τ<n} τ v_c(τ), same layout.
    pub(crate) s1: Vec<f64>,
    /// Σ_{τ<n} Σ_c v_c(τ)².
    pub(crate) energy: Vec<f64>,
}

impl Sums {
    /// The sums of `v` weighted per channel by `w` (Σ w v, Σ τ w v and
    /// Σ w v²).
    fn of(v: &[f64], length: usize, ch: usize, w: &dyn Fn(usize) -> f64) -> Self {
        let mut s0 = vec![0.0; (length + 1) * ch];
        let mut s1 = vec![0.0; (length + 1) * ch];
        let mut energy = vec![0.0; length + 1];
        for tau in 0..length {
            let x = &v[tau * ch..(tau + 1) * ch];
            let mut e = energy[tau];
            for c in 0..ch {
                let wx = w(c) * x[c];
                s0[(tau + 1) * ch + c] = s0[tau * ch + c] + wx;
                s1[(tau + 1) * ch + c] = s1[tau * ch + c] + tau as f64 * wx;
                e += wx * x[c];
            }
            energy[tau + 1] = e;
        }
        Self { s0, s1, energy }
    }
}

impl Responses {
    /// Responses of `length` samples × `channels` per sensor, row-major.
    pub fn new(length: usize, channels: usize, step: Vec<Vec<f64>>, ramp: Vec<Vec<f64>>) -> Self {
        Self::weighted(length, channels, step, ramp, &[])
    }

    /// Responses fitted by weighted least squares: channel c's squared
    /// errors count `weights[c]` times (1 where `weights` is short). The
    /// fit's products Σ Δ·v run on v scaled by the weight and its energy
    /// on Σ w v², so that the estimated size is still in sensor units.
    pub fn weighted(
        length: usize,
        channels: usize,
        mut step: Vec<Vec<f64>>,
        mut ramp: Vec<Vec<f64>>,
        weights: &[f64],
    ) -> Self {
        let w = |c: usize| weights.get(c).copied().unwrap_or(1.0);
        let sums = |v: &mut Vec<Vec<f64>>| -> Vec<Sums> {
            v.iter_mut()
                .map(|x| {
                    let s = Sums::of(x, length, channels, &w);
                    for (i, v) in x.iter_mut().enumerate() {
                        *v *= w(i % channels.max(1));
                    }
                    s
                })
                .collect()
        };
        Self {
            length,
            channels,
            step_sums: sums(&mut step),
            ramp_sums: sums(&mut ramp),
            step,
            ramp,
            model: vec![],
            weights: (0..channels).map(w).collect(),
        }
    }

    /// The same responses, knowing which channels are model-based.
    pub fn with_model_channels(mut self, model: Vec<bool>) -> Self {
        self.model = model;
        self
    }
}

/// Settings of the isolation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IsolationSettings {
    /// Samples after the alarm before the fit (the isolation delay).
    pub window: usize,
    /// Onsets tried: up to this many samples before the alarm.
    pub max_onset_lag: usize,
    /// Samples before the onset the reference is fitted on.
    pub reference_length: usize,
    /// Reference before the onset.
    pub reference: Reference,
    /// Hypotheses fitted.
    pub hypotheses: Hypotheses,
    /// The best hypothesis must explain at least this energy (else: none).
    pub min_gain: f64,
    /// Remove the estimated fault from the measurements after a diagnosis,
    /// so that a second fault is not masked by the first.
    pub accommodate: bool,
    /// With `accommodate`: replay the test with the generators (no restart
    /// and no settling time after a correction), and keep a correction only
    /// if it explains the alarm: a channel is still in alarm when the
    /// diagnosis is made (a transient is no sensor bias), and the corrected
    /// residuals no longer exceed any threshold (of the model-free
    /// residuals, where there are some: the arm's real response to the
    /// faulty measurement rings in the model-based ones). An alarm no correction
    /// explains is reported as such, as a model change when only
    /// model-based residuals alarmed.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub verify: bool,
    /// The weight of the model-based residuals' squared errors in the fit
    /// (0 < w ≤ 1; the model-free ones weigh 1; where every residual is
    /// model-based all weigh 1). Under model error the arm's real response
    /// to a faulty measurement rings in the model-based residuals far
    /// beyond their calibrated noise and would decide the fit; a low
    /// weight lets the model-free residuals name the sensor and the
    /// model-based ones break the ties those cannot (a rate-sensor step
    /// against a rate disturbance).
    #[serde(skip_serializing_if = "super::is_one")]
    pub model_weight: f64,
    /// Tell a model change from a sensor fault: an alarm of the
    /// model-based residuals alone is a model change when the fault the
    /// fit names does not explain them ([`model_misfit`]: what it leaves
    /// is more than noise). A sensor's fault has the shape its signature
    /// gives (a rate sensor's step is a jump of the momentum residual that
    /// decays with the observer's gain); a change of the arm follows the
    /// motion. Needs model-based and model-free residuals.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub model_change: bool,
    /// With `model_change`: a fault explains the model-based residuals
    /// when what it leaves on n standardised terms is below n + z √(2n).
    /// CHOSEN: 3.09, the χ² law's 99.9 % point in its normal
    /// approximation (training runs: at 6 the pickup named a sensor in 5 %
    /// of runs instead of 1 %, at 12 in 45 %).
    #[serde(
        default = "default_model_change_z",
        skip_serializing_if = "is_default_z"
    )]
    pub model_change_z: f64,
}

/// The default of [`IsolationSettings::model_change_z`].
pub const MODEL_CHANGE_Z: f64 = 3.09;

fn default_model_change_z() -> f64 {
    MODEL_CHANGE_Z
}

fn is_default_z(z: &f64) -> bool {
    *z == MODEL_CHANGE_Z
}

impl Default for IsolationSettings {
    fn default() -> Self {
        Self {
            window: 50,
            max_onset_lag: 60,
            // A line extrapolated over the 111 samples after the reference
            // needs a long base: with 100 samples the size estimate of a
            // 10σ step spreads by 5 %, with 300 by 3 % (tests/detection.rs).
            reference_length: 300,
            reference: Reference::Trend,
            hypotheses: Hypotheses::Step,
            min_gain: 10.83,
            accommodate: false,
            verify: false,
            model_weight: 1.0,
            model_change: false,
            model_change_z: MODEL_CHANGE_Z,
        }
    }
}

impl IsolationSettings {
    /// Check the settings; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let big = 100_000;
        for (name, v, min) in [
            ("isolation.window", self.window, 1),
            ("isolation.max_onset_lag", self.max_onset_lag, 0),
            ("isolation.reference_length", self.reference_length, 4),
        ] {
            if v < min || v > big {
                return Err(format!(
                    "{name} must be between {min} and {big} samples, got {v}"
                ));
            }
        }
        if !(self.min_gain.is_finite() && self.min_gain >= 0.0) {
            return Err(format!(
                "isolation.min_gain must be non-negative, got {}",
                self.min_gain
            ));
        }
        if !(self.model_weight > 0.0 && self.model_weight <= 1.0) {
            return Err(format!(
                "isolation.model_weight must be in (0, 1], got {}",
                self.model_weight
            ));
        }
        if !(self.model_change_z.is_finite() && self.model_change_z >= 0.0) {
            return Err(format!(
                "isolation.model_change_z must be finite and non-negative, got {}",
                self.model_change_z
            ));
        }
        if self.verify && !self.accommodate {
            return Err(
                "isolation.verify checks accommodation and needs isolation.accommodate".into(),
            );
        }
        if self.reference == Reference::Drift {
            return Err(
                "isolation.reference: drift is a detection reference; the hypothesis fit takes level, trend or extrapolated"
                    .into(),
            );
        }
        Ok(())
    }

    /// With `model_change`: whether the residuals, model-based where
    /// `model_channels` says so, are a mix of both kinds it needs.
    pub fn check_model_change(&self, model_channels: &[bool]) -> Result<(), String> {
        let kind = |m: bool| model_channels.contains(&m);
        if self.model_change && !(kind(true) && kind(false)) {
            return Err(
                "isolation.model_change needs model-based and model-free residuals (a momentum observer or EKF beside a kinematic observer, say)".into(),
            );
        }
        Ok(())
    }

    /// Samples of history the fit needs.
    pub fn history(&self) -> usize {
        self.reference_length + self.max_onset_lag + self.window + 1
    }

    /// Samples a rewound test reads again at most: a rewind goes back two
    /// checkpoint spans of [`signature_length`](Self::signature_length).
    pub fn rewind_samples(&self) -> usize {
        2 * self.signature_length() + 2
    }

    /// Samples of signature the fit needs.
    pub fn signature_length(&self) -> usize {
        self.max_onset_lag + self.window + 1
    }
}

/// A decided hypothesis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Diagnosis {
    /// Sample of the alarm that triggered it.
    pub alarm_k: usize,
    /// Sample at which it was decided.
    pub decided_k: usize,
    /// Declared sensor (0-based), or none.
    pub sensor: Option<usize>,
    /// Shape of the declared fault.
    pub shape: Shape,
    /// Estimated size (sensor units; per second for a ramp).
    pub size: f64,
    /// Estimated onset sample.
    pub onset_k: usize,
    /// Energy the hypothesis explains.
    pub gain: f64,
    /// The alarm is explained by a change of the arm's model (a payload
    /// picked up, a drift of its parameters) rather than by a sensor
    /// fault: `sensor` is then none.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub model_change: bool,
}

/// Scratch space of [`fit`], sized once so that a fit allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct FitScratch {
    /// The history, oldest first, row-major `samples × channels`.
    pub history: Vec<f64>,
    /// Per channel: the reference segment's Σ y and Σ (x − x̄) y.
    sums: Vec<(f64, f64)>,
    /// Per response (sensor × shape): its product with the samples after
    /// the onset tried.
    dots: Vec<f64>,
}

impl FitScratch {
    /// Scratch for `channels` residuals and `s`'s windows.
    pub fn new(channels: usize, s: &IsolationSettings) -> Self {
        Self {
            history: Vec::with_capacity(s.history() * channels),
            sums: vec![(0.0, 0.0); channels],
            dots: Vec::with_capacity(2 * crate::limits::MAX_PLANT_STATES),
        }
    }
}

/// The reference segment of p samples before an onset, x = 0..p−1 oldest
/// first: its sums and the line through them, the same for the fit and
/// for what a fitted fault leaves.
#[derive(Debug, Clone, Copy)]
struct ReferenceLine {
    p: usize,
    pf: f64,
    /// Centre x̄ of x = 0..p−1.
    xm: f64,
    /// Σ (x − x̄)².
    sxx: f64,
}

impl ReferenceLine {
    fn new(p: usize) -> Self {
        let pf = p as f64;
        Self {
            p,
            pf,
            xm: (pf - 1.0) / 2.0,
            sxx: pf * (pf * pf - 1.0) / 12.0,
        }
    }

    /// Σ y and Σ (x − x̄) y of the segment's samples `y(x)`.
    fn sums(&self, y: impl Fn(usize) -> f64) -> (f64, f64) {
        let (mut a, mut b) = (0.0, 0.0);
        for x in 0..self.p {
            let v = y(x);
            a += v;
            b += (x as f64 - self.xm) * v;
        }
        (a, b)
    }

    /// The line's mean and slope from those sums, under `reference`.
    fn line(&self, (sy, sxy): (f64, f64), reference: Reference) -> (f64, f64) {
        let slope = match reference {
            Reference::Level => 0.0,
            Reference::Trend | Reference::Extrapolated | Reference::Drift => sxy / self.sxx,
        };
        (sy / self.pf, slope)
    }
}

/// Fit every hypothesis. `scratch.history` holds the last `have` residual
/// vectors on the scale of `sig` (standardised, or whitened), oldest
/// first, the newest being sample `now`.
///
/// With Δ_c(τ) = y_c(τ) − m_c − b_c (p + τ − x̄) the residual after the
/// onset minus the reference line (mean m_c, slope b_c, centred at x̄ of
/// the p reference samples), Σ Δ·v = Σ y·v − Σ_c [(m_c + b_c (p − x̄))
/// Σ v_c + b_c Σ τ v_c]: the sums over v are the responses' running sums,
/// and the reference's sums slide by one sample per onset tried, so a
/// hypothesis costs one pass over the post-onset samples.
pub fn fit(
    sig: &Responses,
    s: &IsolationSettings,
    scratch: &mut FitScratch,
    alarm_k: usize,
    now: usize,
) -> Diagnosis {
    let ch = sig.channels;
    let have = scratch.history.len() / ch.max(1);
    let p = s.reference_length;
    let shapes: &[Shape] = match s.hypotheses {
        Hypotheses::Step => &[Shape::Step],
        Hypotheses::StepAndRamp => &[Shape::Step, Shape::Ramp],
    };
    let mut best = Diagnosis {
        alarm_k,
        decided_k: now,
        sensor: None,
        shape: Shape::Step,
        size: 0.0,
        onset_k: alarm_k,
        gain: 0.0,
        model_change: false,
    };
    let hist = &scratch.history;
    let sums = &mut scratch.sums;
    let reference = ReferenceLine::new(p);
    let (pf, xm) = (reference.pf, reference.xm);
    let y = |row: usize, c: usize| hist[row * ch + c];
    // The oldest reference row of the previous onset tried.
    let mut prev_first: Option<usize> = None;
    for lag in 0..=s.max_onset_lag {
        let Some(t0) = alarm_k.checked_sub(lag) else {
            break;
        };
        // Samples after t0 up to now, and the reference before t0; both
        // grow with the lag, so once one does not fit neither does any later.
        let len = now - t0 + 1;
        let back_ref = now - t0 + p; // oldest reference sample, in samples ago
        if len > sig.length || back_ref >= have {
            break;
        }
        let first = have - 1 - back_ref;
        match prev_first {
            // The window slides one sample back: row `first` comes in at
            // x = 0, row `first + p` leaves from x = p − 1, and the rows
            // kept move up by one, so Σ (x − x̄) y gains their Σ y, which
            // is the new Σ y less the entering row.
            Some(prev) if prev == first + 1 => {
                for (c, (sy, sxy)) in sums.iter_mut().enumerate() {
                    let (enter, leave) = (y(first, c), y(first + p, c));
                    *sy += enter - leave;
                    *sxy += (-1.0 - xm) * enter - (pf - 1.0 - xm) * leave + *sy;
                }
            }
            _ => {
                for (c, sum) in sums.iter_mut().enumerate() {
                    *sum = reference.sums(|x| y(first + x, c));
                }
            }
        }
        prev_first = Some(first);
        let post = &hist[(first + p) * ch..(first + p + len) * ch];
        // Every response's product with the post-onset samples, four at a
        // time: each sum runs in the same order as alone (the same bits),
        // the four side by side.
        let responses = sig.step.len() * shapes.len();
        let vector = |i: usize| -> &[f64] {
            let (sensor, shape) = (i / shapes.len(), shapes[i % shapes.len()]);
            match shape {
                Shape::Step => &sig.step[sensor][..len * ch],
                Shape::Ramp => &sig.ramp[sensor][..len * ch],
            }
        };
        let dots = &mut scratch.dots;
        dots.clear();
        let mut i = 0;
        while i + 4 <= responses {
            let (v0, v1, v2, v3) = (vector(i), vector(i + 1), vector(i + 2), vector(i + 3));
            let mut acc = [-0.0f64; 4];
            for (j, x) in post.iter().enumerate() {
                acc[0] += x * v0[j];
                acc[1] += x * v1[j];
                acc[2] += x * v2[j];
                acc[3] += x * v3[j];
            }
            dots.extend_from_slice(&acc);
            i += 4;
        }
        for r in i..responses {
            dots.push(post.iter().zip(vector(r)).map(|(x, w)| x * w).sum());
        }
        for sensor in 0..sig.step.len() {
            for (si, &shape) in shapes.iter().enumerate() {
                let vs = match shape {
                    Shape::Step => &sig.step_sums[sensor],
                    Shape::Ramp => &sig.ramp_sums[sensor],
                };
                let b = vs.energy[len];
                if b <= 1e-300 {
                    continue;
                }
                let mut a = dots[sensor * shapes.len() + si];
                for (c, &sum) in sums.iter().enumerate() {
                    let (mean, slope) = reference.line(sum, s.reference);
                    a -= (mean + slope * (pf - xm)) * vs.s0[len * ch + c]
                        + slope * vs.s1[len * ch + c];
                }
                let gain = a * a / b;
                if gain > best.gain {
                    best = Diagnosis {
                        alarm_k,
                        decided_k: now,
                        sensor: Some(sensor),
                        shape,
                        size: a / b,
                        onset_k: t0,
                        gain,
                        model_change: false,
                    };
                }
            }
        }
    }
    if best.gain < s.min_gain {
        best.sensor = None;
    }
    best
}

/// How far diagnosis `d`'s fault is from explaining the model-based
/// channels, on the history `scratch` holds from its fit: the sum of
/// squares of those residuals about their reference line less the fault's
/// response, and the number of terms in it (samples × channels). On
/// standardised residuals a fault that explains them leaves noise, about
/// one per term. None without a sensor, model channels or enough history.
pub fn model_misfit(
    sig: &Responses,
    s: &IsolationSettings,
    scratch: &FitScratch,
    d: &Diagnosis,
) -> Option<(f64, usize)> {
    let sensor = d.sensor?;
    if sig.model.is_empty() {
        return None;
    }
    let ch = sig.channels;
    let hist = &scratch.history;
    let have = hist.len() / ch.max(1);
    let p = s.reference_length;
    let len = d.decided_k.checked_sub(d.onset_k)? + 1;
    let back_ref = len - 1 + p;
    if len > sig.length || back_ref >= have {
        return None;
    }
    let first = have - 1 - back_ref;
    let v = match d.shape {
        Shape::Step => &sig.step[sensor],
        Shape::Ramp => &sig.ramp[sensor],
    };
    let reference = ReferenceLine::new(p);
    let (mut rss, mut terms) = (0.0, 0);
    for c in (0..ch).filter(|&c| sig.model.get(c).copied().unwrap_or(false)) {
        let y = |row: usize| hist[row * ch + c];
        let sums = reference.sums(|x| y(first + x));
        let (mean, slope) = reference.line(sums, s.reference);
        // The stored responses are scaled by the channel's fit weight.
        let w = sig.weights.get(c).copied().unwrap_or(1.0);
        for tau in 0..len {
            let line = mean + slope * (reference.pf + tau as f64 - reference.xm);
            let e = y(first + p + tau) - line - d.size * v[tau * ch + c] / w;
            rss += e * e;
            terms += 1;
        }
    }
    Some((rss, terms))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// The fit written out directly: for each onset, the residual minus
    /// the reference line, regressed on each response.
    fn direct(
        sig: &Responses,
        s: &IsolationSettings,
        hist: &[f64],
        alarm_k: usize,
        now: usize,
        weights: &[f64],
    ) -> Diagnosis {
        let ch = sig.channels;
        let w = |i: usize| weights.get(i % ch).copied().unwrap_or(1.0);
        let have = hist.len() / ch;
        let p = s.reference_length;
        let mut best = (0.0, None, 0.0, alarm_k, Shape::Step);
        for lag in 0..=s.max_onset_lag.min(alarm_k) {
            let t0 = alarm_k - lag;
            let len = now - t0 + 1;
            if len > sig.length || now - t0 + p >= have {
                break;
            }
            let first = have - 1 - (now - t0 + p);
            let mut delta = vec![0.0; len * ch];
            for c in 0..ch {
                let ys: Vec<f64> = (0..p).map(|x| hist[(first + x) * ch + c]).collect();
                let mean = ys.iter().sum::<f64>() / p as f64;
                let xm = (p as f64 - 1.0) / 2.0;
                let sxy: f64 = ys
                    .iter()
                    .enumerate()
                    .map(|(x, y)| (x as f64 - xm) * (y - mean))
                    .sum();
                let sxx: f64 = (0..p).map(|x| (x as f64 - xm).powi(2)).sum();
                let slope = if s.reference == Reference::Level {
                    0.0
                } else {
                    sxy / sxx
                };
                for tau in 0..len {
                    let x = (p + tau) as f64;
                    delta[tau * ch + c] =
                        hist[(first + p + tau) * ch + c] - mean - slope * (x - xm);
                }
            }
            for (sensor, (st, ra)) in sig.step.iter().zip(&sig.ramp).enumerate() {
                for (shape, v) in [(Shape::Step, st), (Shape::Ramp, ra)] {
                    if shape == Shape::Ramp && s.hypotheses == Hypotheses::Step {
                        continue;
                    }
                    let a: f64 = delta
                        .iter()
                        .zip(v)
                        .enumerate()
                        .map(|(i, (d, v))| w(i) * d * v)
                        .sum();
                    let b: f64 = v[..len * ch]
                        .iter()
                        .enumerate()
                        .map(|(i, v)| w(i) * v * v)
                        .sum();
                    if a * a / b > best.0 {
                        best = (a * a / b, Some(sensor), a / b, t0, shape);
                    }
                }
            }
        }
        Diagnosis {
            alarm_k,
            decided_k: now,
            sensor: best.1,
            shape: best.4,
            size: best.2,
            onset_k: best.3,
            gain: best.0,
            model_change: false,
        }
    }

    #[test]
    fn a_fault_leaves_noise_on_the_model_channels_a_model_change_does_not() {
        // Channel 0 model-free, 1 model-based (weight 0.1). Sensor 0's
        // fault: a step on channel 0 and a jump decaying on channel 1.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let (ch, s) = (
            2,
            IsolationSettings {
                window: 30,
                max_onset_lag: 20,
                reference_length: 60,
                reference: Reference::Level,
                min_gain: 0.0,
                ..IsolationSettings::default()
            },
        );
        let length = s.signature_length();
        let step = vec![
            (0..length)
                .flat_map(|t| [1.0, 8.0 * (-(t as f64) / 20.0).exp()])
                .collect::<Vec<f64>>(),
        ];
        let sig = Signatures {
            length,
            channels: ch,
            dt: 0.01,
            step,
            source: "made up".into(),
        };
        let responses = sig
            .responses(None, &[1.0, 0.1])
            .with_model_channels(vec![false, true]);
        let (now, alarm_k, onset) = (1000, 1000 - s.window, 1000 - s.window - 5);
        let misfit = |model_change: bool, normal: &mut dyn FnMut() -> f64| {
            let have = s.history();
            let mut scratch = FitScratch::new(ch, &s);
            for row in 0..have {
                let k = now + 1 + row - have;
                let (mut a, mut b) = (normal(), normal());
                if k >= onset {
                    let tau = k - onset;
                    if model_change {
                        // A slow rise on the model channel alone.
                        b += 0.2 * tau as f64;
                    } else {
                        a += 1.5 * sig.step[0][tau * ch];
                        b += 1.5 * sig.step[0][tau * ch + 1];
                    }
                }
                scratch.history.extend_from_slice(&[a, b]);
            }
            let d = fit(&responses, &s, &mut scratch, alarm_k, now);
            assert_eq!(d.sensor, Some(0));
            let (rss, n) = model_misfit(&responses, &s, &scratch, &d).unwrap();
            (rss, n as f64)
        };
        let limit = |n: f64| n + MODEL_CHANGE_Z * (2.0 * n).sqrt();
        let (fault, n) = misfit(false, &mut normal);
        assert!(fault < limit(n), "a fault's misfit {fault} on {n} terms");
        let (change, n) = misfit(true, &mut normal);
        assert!(
            change > 3.0 * limit(n),
            "a model change's misfit {change} on {n} terms"
        );
    }

    #[test]
    fn the_sliding_fit_equals_the_direct_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let (ch, sensors) = (3, 4);
        for (reference, hypotheses) in [
            (Reference::Trend, Hypotheses::StepAndRamp),
            (Reference::Level, Hypotheses::Step),
        ] {
            let s = IsolationSettings {
                window: 20,
                max_onset_lag: 25,
                reference_length: 40,
                reference,
                hypotheses,
                min_gain: 0.0,
                ..IsolationSettings::default()
            };
            let length = s.signature_length();
            let step: Vec<Vec<f64>> = (0..sensors)
                .map(|_| (0..length * ch).map(|_| normal()).collect())
                .collect();
            let sig = Signatures {
                length,
                channels: ch,
                dt: 0.01,
                step,
                source: "random".into(),
            };
            let responses = sig.responses(None, &[]);
            // A drifting history with a step on sensor 2's signature from
            // sample `onset`; `now` is the newest sample.
            let have = s.history();
            let (now, alarm_k, onset) = (1000, 1000 - s.window, 1000 - s.window - 7);
            let mut hist = vec![0.0; have * ch];
            for row in 0..have {
                let k = now + 1 + row - have;
                for c in 0..ch {
                    let mut v = 0.3 * normal() + 0.002 * k as f64 + 5.0;
                    if k >= onset {
                        v += 2.0 * sig.step[2][(k - onset) * ch + c];
                    }
                    hist[row * ch + c] = v;
                }
            }
            let mut scratch = FitScratch::new(ch, &s);
            scratch.history.extend_from_slice(&hist);
            let fast = fit(&responses, &s, &mut scratch, alarm_k, now);
            let slow = direct(&responses, &s, &hist, alarm_k, now, &[]);
            // Weighted least squares: the sliding fit on weighted
            // responses is the direct one with the weights; unit weights
            // are the unweighted fit, bit for bit.
            let weights = [1.0, 0.2, 0.05];
            let heavy = sig.responses(None, &weights);
            let mut scratch_w = FitScratch::new(ch, &s);
            scratch_w.history.extend_from_slice(&hist);
            let fast_w = fit(&heavy, &s, &mut scratch_w, alarm_k, now);
            let slow_w = direct(&responses, &s, &hist, alarm_k, now, &weights);
            assert_eq!(
                (fast_w.sensor, fast_w.onset_k),
                (slow_w.sensor, slow_w.onset_k)
            );
            assert!((fast_w.gain - slow_w.gain).abs() < 1e-9 * slow_w.gain);
            assert!((fast_w.size - slow_w.size).abs() < 1e-9 * slow_w.size.abs());
            assert_ne!(fast_w.gain, fast.gain);
            assert_eq!(sig.responses(None, &[1.0; 3]), responses);
            assert_eq!(
                (fast.sensor, fast.shape, fast.onset_k),
                (slow.sensor, slow.shape, slow.onset_k),
                "{reference}"
            );
            assert!(
                (fast.gain - slow.gain).abs() < 1e-9 * slow.gain,
                "{fast:?} vs {slow:?}"
            );
            assert!((fast.size - slow.size).abs() < 1e-9 * slow.size.abs());
            assert_eq!((fast.sensor, fast.onset_k), (Some(2), onset), "{reference}");
            assert!(
                (fast.size - 2.0).abs() < 0.1,
                "{reference}: size {}",
                fast.size
            );
        }
    }
}
