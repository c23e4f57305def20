//! Settings of the model-based observers that integrate the plant's
//! nonlinear model (the EKF baseline, the nonlinear compensation of UIOs).
//!
//! They belong to the plant, as its Coulomb smoothing does: they say how
//! its model is integrated, and every generator built for the plant reads
//! them from there.

use crate::fields::FieldError;
use serde::{Deserialize, Serialize};

/// Which difference the EKF reports as its residual.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EkfResidual {
    /// The innovation y(k) − C x̂(k|k−1).
    #[default]
    Innovation,
    /// The a-posteriori difference y(k) − C x̂(k|k).
    Posterior,
    /// The paper's residual (Fig. 9-12): the true state minus the estimate,
    /// x(k) − x̂(k|k). Only a simulation knows x, so this is refused by
    /// anything that runs on recorded data.
    #[serde(rename = "state_error")]
    StateError,
}

impl std::fmt::Display for EkfResidual {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EkfResidual::Innovation => "innovation",
            EkfResidual::Posterior => "posterior",
            EkfResidual::StateError => "state_error",
        })
    }
}

/// EKF settings (the spec's `ekf:` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EkfSettings {
    /// Diagonal of the process-noise covariance Q per sample, one entry
    /// per state.
    pub process_noise: Vec<f64>,
    /// Residual kind.
    pub residual: EkfResidual,
    /// RK4 substeps of the prediction over one sampling period (the smoothed
    /// Coulomb term is stiff: f_s/ε M⁻¹ ≈ 640 1/s for ε = 0.01).
    pub substeps: usize,
    /// Initial covariance P(0) = p0 I.
    pub initial_covariance: f64,
    /// Floor on the measurement-noise variances (keeps R invertible).
    pub min_measurement_variance: f64,
}

impl Default for EkfSettings {
    /// The paper's arm: [`EkfSettings::for_joints`] of 2.
    fn default() -> Self {
        Self::for_joints(2)
    }
}

impl EkfSettings {
    /// The defaults for an arm of `joints` joints: 1e-6 per sample on
    /// every angle and 1e-3 on every rate. On the paper's arm unmodelled
    /// Coulomb torque (up to 1.5 N m) moves the velocity by ~M⁻¹ f_s Δt ≈
    /// 0.07 rad/s per sample at worst: the rate states get most of the
    /// process noise.
    pub fn for_joints(joints: usize) -> Self {
        let mut process_noise = vec![1e-6; joints];
        process_noise.extend(std::iter::repeat_n(1e-3, joints));
        Self {
            process_noise,
            residual: EkfResidual::Innovation,
            substeps: 8,
            initial_covariance: 1e-2,
            min_measurement_variance: 1e-12,
        }
    }

    /// Check every field; the message names it.
    pub fn validate(&self) -> Result<(), String> {
        if self
            .process_noise
            .iter()
            .any(|q| !(q.is_finite() && *q >= 0.0))
        {
            return Err(format!(
                "ekf.process_noise must be non-negative, got {:?}",
                self.process_noise
            ));
        }
        if self.substeps == 0 || self.substeps > crate::limits::MAX_EKF_SUBSTEPS {
            return Err(format!(
                "ekf.substeps must be between 1 and {}, got {}",
                crate::limits::MAX_EKF_SUBSTEPS,
                self.substeps
            ));
        }
        if !(self.initial_covariance.is_finite() && self.initial_covariance > 0.0) {
            return Err(format!(
                "ekf.initial_covariance must be positive, got {}",
                self.initial_covariance
            ));
        }
        if !(self.min_measurement_variance.is_finite() && self.min_measurement_variance > 0.0) {
            return Err("ekf.min_measurement_variance must be positive".into());
        }
        Ok(())
    }
}

/// Settings of the compensation's prediction (spec section `compensation:`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompensationSettings {
    /// RK4 substeps of the one-step prediction.
    pub substeps: usize,
}

impl Default for CompensationSettings {
    fn default() -> Self {
        // 4 substeps keep the prediction's own error (about 4e-4 rad/s on
        // joint 2 over a paper run) well below the encoder noise; the
        // smoothed Coulomb term's stiffness (f_s / (ε M) ≈ 500 /s on
        // joint 2) needs h λ < 2.8 for RK4, which 4 substeps of 10 ms give.
        Self { substeps: 4 }
    }
}

impl CompensationSettings {
    /// Check the settings; `field` names them in messages.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        if self.substeps == 0 || self.substeps > crate::limits::MAX_EKF_SUBSTEPS {
            return Err(FieldError::new(
                format!("{field}.substeps"),
                format!(
                    "must be between 1 and {}, got {}",
                    crate::limits::MAX_EKF_SUBSTEPS,
                    self.substeps
                ),
            ));
        }
        Ok(())
    }
}
