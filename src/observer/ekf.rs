//! The extended Kalman filter baseline of section 5.1.

#![allow(non_snake_case)]

use super::{Measurement, ResidualGenerator};
use crate::model::{Coulomb, EkfResidual, EkfSettings, State, TwoLinkArm};
use nalgebra::{Matrix4, Vector2, Vector4};

/// A discrete EKF on the nonlinear arm (eq. 4) with the smoothed Coulomb
/// term: the prediction integrates the model over Δt with RK4 substeps and
/// propagates P with Φ = Π (I + h ∂f/∂x) (analytic Jacobians); the update is
/// the Joseph form. Every state is measured (C = I). It knows nothing of the
/// disturbances, which is the paper's point of comparison.
#[derive(Debug, Clone)]
pub struct Ekf {
    arm: TwoLinkArm,
    coulomb: Coulomb,
    dt: f64,
    settings: EkfSettings,
    Q: Matrix4<f64>,
    R: Matrix4<f64>,
    x: State,
    P: Matrix4<f64>,
    started: bool,
    restarts: u64,
}

impl Ekf {
    /// An EKF for `arm` sampled at `dt` with measurement variances `noise_variance`.
    pub fn new(
        arm: TwoLinkArm,
        coulomb: Coulomb,
        dt: f64,
        noise_variance: [f64; 4],
        settings: EkfSettings,
    ) -> Self {
        let R = Matrix4::from_diagonal(&Vector4::from(
            noise_variance.map(|v| v.max(settings.min_measurement_variance)),
        ));
        Self {
            arm,
            coulomb,
            dt,
            Q: Matrix4::from_diagonal(&Vector4::from(settings.process_noise)),
            R,
            x: State::zeros(),
            P: Matrix4::identity() * settings.initial_covariance,
            settings,
            started: false,
            restarts: 0,
        }
    }

    /// The current estimate x̂(k+1|k) (after the last step's prediction).
    pub fn estimate(&self) -> State {
        self.x
    }

    /// Start from the estimate `x0` instead of the first measurement.
    pub fn start_at(&mut self, x0: State) {
        self.x = x0;
        self.started = true;
    }

    fn predict(&mut self, u: &Vector2<f64>) {
        let h = self.dt / self.settings.substeps as f64;
        let mut phi = Matrix4::identity();
        let mut x = self.x;
        for _ in 0..self.settings.substeps {
            let (a, _) = self.arm.rate_jacobians(&x, u, self.coulomb);
            phi = (Matrix4::identity() + a * h) * phi;
            x = crate::model::rk4_step(&x, 0.0, h, |_, x| self.arm.rate(x, u, self.coulomb));
        }
        self.x = x;
        self.P = phi * self.P * phi.transpose() + self.Q;
    }
}

impl ResidualGenerator for Ekf {
    fn n_residuals(&self) -> usize {
        4
    }

    fn reset(&mut self) {
        self.x = State::zeros();
        self.P = Matrix4::identity() * self.settings.initial_covariance;
        self.started = false;
    }

    fn step(&mut self, m: &Measurement<'_>, r: &mut [f64]) {
        let y = &Vector4::from_column_slice(m.y);
        let u = &Vector2::from_column_slice(m.u);
        if !self.started {
            self.x = *y;
            self.started = true;
        }
        let innovation = y - self.x;
        let S = self.P + self.R;
        // S is symmetric positive definite (P ⪰ 0, R ≻ 0); a failed
        // factorisation means P has lost definiteness: restart the filter.
        let K = match S.cholesky() {
            Some(ch) => self.P * ch.inverse(),
            None => {
                self.reset();
                self.restarts += 1;
                self.x = *y;
                self.started = true;
                Matrix4::zeros()
            }
        };
        self.x += K * innovation;
        let ikc = Matrix4::identity() - K;
        self.P = ikc * self.P * ikc.transpose() + K * self.R * K.transpose();
        let res = match self.settings.residual {
            EkfResidual::Innovation => innovation,
            EkfResidual::Posterior => y - self.x,
            EkfResidual::StateError => match m.truth {
                Some(x) => Vector4::from_column_slice(x) - self.x,
                // Refused before any run on recorded data; NaN is caught
                // as a non-finite residual if it ever got here.
                None => Vector4::repeat(f64::NAN),
            },
        };
        r.copy_from_slice(res.as_slice());
        self.predict(u);
        if self.x.iter().any(|v| !v.is_finite()) {
            self.reset();
            self.restarts += 1;
        }
    }

    fn state_len(&self) -> usize {
        4 + 16 + 1
    }

    fn save_state(&self, out: &mut [f64]) {
        out[..4].copy_from_slice(self.x.as_slice());
        out[4..20].copy_from_slice(self.P.as_slice());
        out[20] = if self.started { 1.0 } else { 0.0 };
    }

    fn load_state(&mut self, state: &[f64]) {
        self.x.copy_from_slice(&state[..4]);
        self.P.copy_from_slice(&state[4..20]);
        self.started = state[20] != 0.0;
    }

    fn restarts(&self) -> u64 {
        self.restarts
    }

    fn needs_truth(&self) -> bool {
        self.settings.residual == EkfResidual::StateError
    }
}
