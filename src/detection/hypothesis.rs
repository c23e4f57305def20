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

use super::Reference;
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

    /// The signature of `shape` on `sensor` at lag τ, channel c.
    #[inline]
    fn value(&self, sensor: usize, shape: Shape, ramp: &[Vec<f64>], tau: usize, c: usize) -> f64 {
        match shape {
            Shape::Step => self.step[sensor][tau * self.channels + c],
            Shape::Ramp => ramp[sensor][tau * self.channels + c],
        }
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
            reference_length: 100,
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

/// Fit every hypothesis. `history(i)` is the standardised residual vector
/// `i` samples ago (0 = now, at sample `now`), available for `i < have`.
#[allow(clippy::too_many_arguments)]
pub fn fit(
    sig: &Signatures,
    ramps: &[Vec<f64>],
    s: &IsolationSettings,
    history: &dyn Fn(usize, usize) -> f64,
    have: usize,
    alarm_k: usize,
    now: usize,
) -> Diagnosis {
    let ch = sig.channels;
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
    let mut delta = vec![0.0; (s.max_onset_lag + s.window + 1) * ch];
    for lag in 0..=s.max_onset_lag {
        let Some(t0) = alarm_k.checked_sub(lag) else {
            break;
        };
        // Samples after t0 up to now, and the reference before t0.
        let len = now - t0 + 1;
        let back_ref = now - t0 + p; // oldest reference sample, in samples ago
        if len > sig.length || back_ref >= have {
            continue;
        }
        for c in 0..ch {
            // Reference on [t0 − p, t0): samples `now − t0 + 1 ..= now − t0 + p` ago.
            let (mut sy, mut sxy) = (0.0, 0.0);
            let xm = (p as f64 - 1.0) / 2.0; // centre of x = 0..p−1 (oldest first)
            for x in 0..p {
                let ago = back_ref - x;
                let y = history(ago, c);
                sy += y;
                sxy += (x as f64 - xm) * y;
            }
            let mean = sy / p as f64;
            let slope = match s.reference {
                Reference::Level => 0.0,
                Reference::Trend => sxy / (p as f64 * (p as f64 * p as f64 - 1.0) / 12.0),
            };
            for tau in 0..len {
                let x = (p + tau) as f64; // position after the reference
                let reference = mean + slope * (x - xm);
                delta[tau * ch + c] = history(now - t0 - tau, c) - reference;
            }
        }
        for sensor in 0..sig.sensors() {
            for &shape in shapes {
                let (mut a, mut b) = (0.0, 0.0);
                for tau in 0..len {
                    for c in 0..ch {
                        let v = sig.value(sensor, shape, ramps, tau, c);
                        a += delta[tau * ch + c] * v;
                        b += v * v;
                    }
                }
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
