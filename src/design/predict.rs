//! What is detectable, in numbers: per sensor, the smallest step a test
//! should detect within a given delay at a false-alarm budget, for the
//! best-ratio generator the toolkit can design on a spec.
//!
//! The generator is `hybrid` under `objective: fault_to_noise` with the
//! band the delay asks for: ω from 1/delay to 10/delay (a response that is
//! there within the delay, not only at DC). Its ratio ρ_j (residual gain
//! over σ per unit fault j, [`crate::fault_to_noise`]) turns a step of size
//! f into a per-sample signal-to-noise ratio δ = f ρ_j. For a jump of size
//! δ in white noise, Lorden's bound puts the mean delay of the best
//! sequential test at 2 ln(γ) / δ² samples, with γ the mean number of
//! samples between false alarms (3600 / (R Δt) for R alarms per hour); so
//! a delay of N samples needs f ≥ √(2 ln γ / N) / ρ_j. This is a
//! prediction under those assumptions (white residual, the band's worst
//! gain sustained): `evaluate` measures what a real test achieves.

use super::{Design, DesignError, System, design_system};
use crate::fields::FieldError;
use crate::model::Discretization;
use crate::settings::{DesignSection, Method, Objective};

/// Settings of a prediction.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PredictionSettings {
    /// False alarms per hour.
    pub false_alarm_rate: f64,
    /// Detection within this delay (s).
    pub within_s: f64,
}

impl Default for PredictionSettings {
    fn default() -> Self {
        Self {
            false_alarm_rate: 1.0,
            within_s: 0.2,
        }
    }
}

impl PredictionSettings {
    /// Check the settings for sampling period `dt`.
    pub fn validate(&self, dt: f64) -> Result<(), FieldError> {
        if !(self.false_alarm_rate.is_finite() && self.false_alarm_rate > 0.0) {
            return Err(FieldError::new(
                "false_alarm_rate",
                format!(
                    "must be a positive rate per hour, got {}",
                    self.false_alarm_rate
                ),
            ));
        }
        if !(self.within_s.is_finite() && self.within_s >= dt) {
            return Err(FieldError::new(
                "within_s",
                format!(
                    "must be at least one sampling period ({dt} s), got {} s",
                    self.within_s
                ),
            ));
        }
        Ok(())
    }
}

/// The smallest detectable step per sensor.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Prediction {
    /// The settings predicted for.
    pub settings: PredictionSettings,
    /// Band of the generator's ratio (rad/s).
    pub band: [f64; 2],
    /// The per-sample signal-to-noise ratio the delay needs.
    pub required_snr: f64,
    /// Per fault: the generator's fault-to-noise ratio.
    pub ratio: Vec<f64>,
    /// Per fault: the smallest step detectable within the delay (in the
    /// sensor's unit; infinite when the generator cannot see it).
    pub smallest_step: Vec<f64>,
}

/// Predict for the system `sys` sampled at `dt` (discretised by
/// `discretization`), with the design settings `design` and noise
/// variances from its `noise_variance` (default 0.01 per sensor).
pub fn predict(
    sys: &System,
    dt: f64,
    discretization: Discretization,
    design: &DesignSection,
    s: PredictionSettings,
) -> Result<(Prediction, Design), DesignError> {
    s.validate(dt)
        .map_err(|e| DesignError::Settings(e.to_string()))?;
    let samples = s.within_s / dt;
    let nyquist = std::f64::consts::PI / dt;
    let band = [
        (1.0 / s.within_s).min(nyquist),
        (10.0 / s.within_s).min(nyquist),
    ];
    let settings = DesignSection {
        method: Method::Hybrid,
        objective: Objective::FaultToNoise,
        band,
        ..design.clone()
    };
    let d = design_system(sys, dt, discretization, &settings, &|_, _| {})?;
    let noise = settings.noise(sys.l());
    let r = crate::fault_to_noise::FaultToNoise::of(
        sys,
        &d.params,
        &noise,
        band.map(|w| w * dt),
        super::BAND_POINTS,
    )?;
    // A ratio at rounding level is a fault the decoupling hides (f1, f2 of
    // the paper's structure): not seen, rather than a step of 1e15.
    let top = r.ratio.iter().copied().fold(0.0, f64::max);
    // A fault the hard conditions keep out of every residual (generically,
    // as the analysis decides it) is not seen either, whatever rounding
    // leaves of its ratio on a larger plant.
    let (hard, _) = super::resolve_hard(sys, &settings.hard)?;
    let visible =
        crate::analysis::visible_faults(sys, &crate::analysis::generic_F(sys.n()), &hard)?;
    let ratio: Vec<f64> = r
        .ratio
        .iter()
        .zip(&visible)
        .map(|(q, v)| if *v && *q > 1e-9 * top { *q } else { 0.0 })
        .collect();
    let gamma = 3600.0 / (s.false_alarm_rate * dt);
    let required_snr = (2.0 * gamma.ln() / samples).sqrt();
    let smallest_step = ratio
        .iter()
        .map(|q| {
            if *q > 0.0 {
                required_snr / q
            } else {
                f64::INFINITY
            }
        })
        .collect();
    Ok((
        Prediction {
            settings: s,
            band,
            required_snr,
            ratio,
            smallest_step,
        },
        d,
    ))
}

/// What any UIO can achieve for a spec's structure (the `analyze`
/// command): detectability and isolability, the conditions that can hold,
/// and the prediction, or why it failed (a failed design leaves the
/// structural answers standing).
///
/// ```
/// use uio_fdi::design::predict::{PredictionSettings, StructureReport};
/// let spec = uio_fdi::spec::DesignSpec::load("designs/manipulator-2dof.yaml".as_ref())?;
/// let r = StructureReport::of(&spec, PredictionSettings::default())?;
/// assert_eq!(r.analysis.detectable.len(), 4); // one per sensor fault
/// assert!(r.prediction.is_some());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, serde::Serialize)]
pub struct StructureReport {
    /// Ranks, detectability, isolability.
    #[serde(flatten)]
    pub analysis: crate::analysis::Analysis,
    /// The conditions `hard: feasible` selects.
    pub feasible: crate::analysis::FeasibleSelection,
    /// The prediction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction: Option<Prediction>,
    /// Why there is no prediction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction_failed: Option<String>,
}

impl StructureReport {
    /// The report for `spec` under `settings` (refused when they are
    /// invalid: the error names the field).
    pub fn of(
        spec: &crate::spec::Spec,
        settings: PredictionSettings,
    ) -> Result<Self, super::JobError> {
        let plant = &spec.plant;
        settings
            .validate(plant.dt)
            .map_err(|e| crate::files::FileError::invalid("<prediction settings>".as_ref(), e))?;
        let sys = System::of(plant)?;
        let analysis = crate::analysis::analyze(&sys)?;
        let feasible = crate::analysis::select_feasible(&sys)?;
        let p = predict(&sys, plant.dt, plant.discretization, &spec.design, settings);
        let (prediction, prediction_failed) = match p {
            Ok((p, _)) => (Some(p), None),
            Err(e) => (
                None,
                Some(format!(
                    "no prediction: the fault-to-noise design failed: {e}"
                )),
            ),
        };
        Ok(StructureReport {
            analysis,
            feasible,
            prediction,
            prediction_failed,
        })
    }
}
