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
    pub fn responses(&self, whitener: Option<&Standardizer>) -> Responses {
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
        Responses {
            length: self.length,
            channels: self.channels,
            step: self.step.iter().map(whiten).collect(),
            ramp: self.ramps().iter().map(whiten).collect(),
        }
    }
}

/// The per-sensor responses a fit regresses on, on the scale of the
/// residuals it sees (standardised, or whitened and standardised).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Responses {
    /// Samples per response.
    pub length: usize,
    /// Residual channels.
    pub channels: usize,
    /// Per sensor: the response to a unit step, row-major `length × channels`.
    pub step: Vec<Vec<f64>>,
    /// Per sensor: the response to a unit ramp (per second).
    pub ramp: Vec<Vec<f64>>,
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
        Ok(())
    }

    /// Samples of history the fit needs.
    pub fn history(&self) -> usize {
        self.reference_length + self.max_onset_lag + self.window + 1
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
}

/// Scratch space of [`fit`], sized once so that a fit allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct FitScratch {
    /// The history, oldest first, row-major `samples × channels`.
    pub history: Vec<f64>,
    delta: Vec<f64>,
}

impl FitScratch {
    /// Scratch for `channels` residuals and `s`'s windows.
    pub fn new(channels: usize, s: &IsolationSettings) -> Self {
        Self {
            history: Vec::with_capacity(s.history() * channels),
            delta: vec![0.0; s.signature_length() * channels],
        }
    }
}

/// Fit every hypothesis. `scratch.history` holds the last `have` residual
/// vectors on the scale of `sig` (standardised, or whitened), oldest
/// first, the newest being sample `now`.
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
    };
    let hist = &scratch.history;
    // Row of the sample `ago` samples before `now`.
    let row = |ago: usize| have - 1 - ago;
    let delta = &mut scratch.delta;
    for lag in 0..=s.max_onset_lag {
        let Some(t0) = alarm_k.checked_sub(lag) else {
            break;
        };
        // Samples after t0 up to now, and the reference before t0.
        let len = now - t0 + 1;
        let back_ref = now - t0 + p; // oldest reference sample, in samples ago
        if len > sig.length || back_ref >= have || len * ch > delta.len() {
            continue;
        }
        let first = row(back_ref);
        let xm = (p as f64 - 1.0) / 2.0; // centre of x = 0..p−1 (oldest first)
        for c in 0..ch {
            let (mut sy, mut sxy) = (0.0, 0.0);
            for x in 0..p {
                let y = hist[(first + x) * ch + c];
                sy += y;
                sxy += (x as f64 - xm) * y;
            }
            let mean = sy / p as f64;
            let slope = match s.reference {
                Reference::Level => 0.0,
                Reference::Trend | Reference::Extrapolated => {
                    sxy / (p as f64 * (p as f64 * p as f64 - 1.0) / 12.0)
                }
            };
            for tau in 0..len {
                let x = (p + tau) as f64; // position after the reference
                let reference = mean + slope * (x - xm);
                delta[tau * ch + c] = hist[(first + p + tau) * ch + c] - reference;
            }
        }
        let d = &delta[..len * ch];
        for sensor in 0..sig.step.len() {
            for &shape in shapes {
                let v = match shape {
                    Shape::Step => &sig.step[sensor][..len * ch],
                    Shape::Ramp => &sig.ramp[sensor][..len * ch],
                };
                let (a, b) = d
                    .iter()
                    .zip(v)
                    .fold((0.0, 0.0), |(a, b), (x, y)| (a + x * y, b + y * y));
                if b <= 1e-300 {
                    continue;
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
