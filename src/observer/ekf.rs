//! The extended Kalman filter baseline of section 5.1, on any arm.

#![allow(non_snake_case)]

use super::{Measurement, ResidualGenerator};
use crate::model::{Arm, ArmWorkspace, Coulomb, Dynamics, EkfResidual, EkfSettings, Rk4};
use nalgebra::{DMatrix, DVector};

/// A discrete EKF on the nonlinear arm (eq. 4) with the smoothed Coulomb
/// term: the prediction integrates the model over Δt with RK4 substeps and
/// propagates P with Φ = Π (I + h ∂f/∂x) (analytic Jacobians on the paper's
/// arm, complex-step ones on a URDF arm); the update is the Joseph form.
/// Every state is measured (C = I). It knows nothing of the disturbances,
/// which is the paper's point of comparison.
///
/// On the paper's arm the arithmetic is that of the 4-state filter it
/// replaced, entry by entry: its results are the same bits.
#[derive(Debug, Clone)]
pub struct Ekf {
    arm: Arm,
    ws: ArmWorkspace,
    rk: Rk4,
    coulomb: Coulomb,
    dt: f64,
    settings: EkfSettings,
    Q: DMatrix<f64>,
    R: DMatrix<f64>,
    x: DVector<f64>,
    P: DMatrix<f64>,
    started: bool,
    restarts: u64,
    /// Work arrays, so that a step allocates nothing on the paper's arm.
    w: Work,
}

/// The EKF's scratch vectors and matrices (n states).
#[derive(Debug, Clone)]
struct Work {
    next: Vec<f64>,
    y: DVector<f64>,
    innovation: DVector<f64>,
    gain_x: DVector<f64>,
    /// P + R, then its Cholesky factor; `None` only after a failed
    /// factorisation gave its buffer away.
    s: Option<DMatrix<f64>>,
    inv: DMatrix<f64>,
    k: DMatrix<f64>,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    phi: DMatrix<f64>,
    step: DMatrix<f64>,
    t1: DMatrix<f64>,
    t2: DMatrix<f64>,
    t3: DMatrix<f64>,
    tt: DMatrix<f64>,
}

impl Work {
    fn new(n: usize, m: usize) -> Self {
        let sq = || DMatrix::zeros(n, n);
        Self {
            next: vec![0.0; n],
            y: DVector::zeros(n),
            innovation: DVector::zeros(n),
            gain_x: DVector::zeros(n),
            s: Some(sq()),
            inv: sq(),
            k: sq(),
            a: sq(),
            b: DMatrix::zeros(n, m),
            phi: sq(),
            step: sq(),
            t1: sq(),
            t2: sq(),
            t3: sq(),
            tt: sq(),
        }
    }
}

/// The RK4 substep of the prediction over a sampling period `dt`.
fn substep(dt: f64, s: &EkfSettings) -> f64 {
    dt / s.substeps as f64
}

/// δ_ij, so that I ± M is formed entry by entry as `I[i][j] ± M[i][j]`
/// (the same bits as adding an identity matrix, signed zeros included).
#[inline]
fn delta(i: usize, j: usize) -> f64 {
    if i == j { 1.0 } else { 0.0 }
}

impl Ekf {
    /// An EKF for `arm` sampled at `dt` with measurement variances
    /// `noise_variance` (one per state: every state is measured).
    ///
    /// # Panics
    /// If `noise_variance` or the settings' process noise do not have one
    /// entry per state ([`crate::observer::GeneratorConfig::ekf`] checks).
    pub fn new(
        arm: Arm,
        coulomb: Coulomb,
        dt: f64,
        noise_variance: &[f64],
        settings: EkfSettings,
    ) -> Self {
        let joints = arm.joints();
        let n = 2 * joints;
        assert!(
            noise_variance.len() == n && settings.process_noise.len() == n,
            "the EKF of a {n}-state arm takes {n} noise variances and process noises"
        );
        let R = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            noise_variance
                .iter()
                .map(|v| v.max(settings.min_measurement_variance)),
        ));
        Self {
            ws: arm.workspace(),
            arm,
            rk: Rk4::new(n),
            coulomb,
            dt,
            Q: DMatrix::from_diagonal(&DVector::from_column_slice(&settings.process_noise)),
            R,
            x: DVector::zeros(n),
            P: DMatrix::identity(n, n) * settings.initial_covariance,
            settings,
            started: false,
            restarts: 0,
            w: Work::new(n, joints),
        }
    }

    /// The current estimate x̂(k+1|k) (after the last step's prediction).
    pub fn estimate(&self) -> DVector<f64> {
        self.x.clone()
    }

    /// Start from the estimate `x0` instead of the first measurement.
    pub fn start_at(&mut self, x0: &[f64]) {
        self.x.copy_from_slice(x0);
        self.started = true;
    }

    fn n(&self) -> usize {
        self.x.len()
    }

    /// x̂ over one sampling period by RK4 substeps, and P by
    /// Φ = Π (I + h ∂f/∂x): P ← Φ P Φᵀ + Q.
    fn predict(&mut self, u: &[f64]) {
        let n = self.n();
        let h = substep(self.dt, &self.settings);
        let Self {
            arm,
            ws,
            rk,
            coulomb,
            x,
            P,
            Q,
            w,
            ..
        } = self;
        w.phi.fill_with_identity();
        for _ in 0..self.settings.substeps {
            arm.jacobians_into(x.as_slice(), u, *coulomb, &mut w.a, &mut w.b);
            for j in 0..n {
                for i in 0..n {
                    w.step[(i, j)] = delta(i, j) + w.a[(i, j)] * h;
                }
            }
            w.t1.gemm(1.0, &w.step, &w.phi, 0.0);
            std::mem::swap(&mut w.phi, &mut w.t1);
            rk.step(x.as_slice(), 0.0, h, &mut w.next, |_, x, dx| {
                arm.derivative(ws, x, u, *coulomb, dx)
            });
            x.copy_from_slice(&w.next);
        }
        w.t1.gemm(1.0, &w.phi, P, 0.0);
        w.phi.transpose_to(&mut w.tt);
        w.t2.gemm(1.0, &w.t1, &w.tt, 0.0);
        for (p, (a, q)) in P.iter_mut().zip(w.t2.iter().zip(Q.iter())) {
            *p = a + q;
        }
    }

    fn restart(&mut self) {
        self.x.fill(0.0);
        self.P.fill_with_identity();
        self.P *= self.settings.initial_covariance;
        self.started = false;
    }

    /// The update: K = P S⁻¹ with S = P + R by Cholesky, x̂ += K ν, and P
    /// in the Joseph form (I − K) P (I − K)ᵀ + K R Kᵀ.
    fn update(&mut self) {
        let n = self.n();
        let mut s = self.w.s.take().unwrap_or_else(|| DMatrix::zeros(n, n));
        for (s, (p, r)) in s.iter_mut().zip(self.P.iter().zip(self.R.iter())) {
            *s = p + r;
        }
        // S is symmetric positive definite (P ⪰ 0, R ≻ 0); a failed
        // factorisation means P has lost definiteness: restart the filter.
        match s.cholesky() {
            Some(ch) => {
                let w = &mut self.w;
                w.inv.fill_with_identity();
                ch.solve_mut(&mut w.inv);
                w.k.gemm(1.0, &self.P, &w.inv, 0.0);
                w.s = Some(ch.unpack_dirty());
            }
            None => {
                self.restart();
                self.restarts += 1;
                self.x.copy_from(&self.w.y);
                self.started = true;
                self.w.k.fill(0.0);
            }
        }
        let w = &mut self.w;
        w.gain_x.gemv(1.0, &w.k, &w.innovation, 0.0);
        self.x += &w.gain_x;
        for j in 0..n {
            for i in 0..n {
                w.step[(i, j)] = delta(i, j) - w.k[(i, j)];
            }
        }
        w.t1.gemm(1.0, &w.step, &self.P, 0.0);
        w.step.transpose_to(&mut w.tt);
        w.t2.gemm(1.0, &w.t1, &w.tt, 0.0);
        w.t1.gemm(1.0, &w.k, &self.R, 0.0);
        w.k.transpose_to(&mut w.tt);
        w.t3.gemm(1.0, &w.t1, &w.tt, 0.0);
        for (p, (a, b)) in self.P.iter_mut().zip(w.t2.iter().zip(w.t3.iter())) {
            *p = a + b;
        }
    }
}

impl ResidualGenerator for Ekf {
    fn n_residuals(&self) -> usize {
        self.n()
    }

    fn reset(&mut self) {
        self.restart();
    }

    fn step(&mut self, m: &Measurement<'_>, r: &mut [f64]) {
        let n = self.n();
        self.w.y.copy_from_slice(m.y);
        if !self.started {
            self.x.copy_from(&self.w.y);
            self.started = true;
        }
        for i in 0..n {
            self.w.innovation[i] = self.w.y[i] - self.x[i];
        }
        self.update();
        match self.settings.residual {
            EkfResidual::Innovation => r.copy_from_slice(self.w.innovation.as_slice()),
            EkfResidual::Posterior => {
                for ((r, y), x) in r.iter_mut().zip(self.w.y.iter()).zip(self.x.iter()) {
                    *r = y - x;
                }
            }
            EkfResidual::StateError => match m.truth {
                Some(truth) => {
                    for ((r, t), x) in r.iter_mut().zip(truth).zip(self.x.iter()) {
                        *r = t - x;
                    }
                }
                // Refused before any run on recorded data; NaN is caught
                // as a non-finite residual if it ever got here.
                None => r.fill(f64::NAN),
            },
        }
        self.predict(m.u);
        if self.x.iter().any(|v| !v.is_finite()) {
            self.restart();
            self.restarts += 1;
        }
    }

    fn state_len(&self) -> usize {
        let n = self.n();
        n + n * n + 1
    }

    fn save_state(&self, out: &mut [f64]) {
        let n = self.n();
        out[..n].copy_from_slice(self.x.as_slice());
        out[n..n + n * n].copy_from_slice(self.P.as_slice());
        out[n + n * n] = if self.started { 1.0 } else { 0.0 };
    }

    fn load_state(&mut self, state: &[f64]) {
        let n = self.n();
        self.x.copy_from_slice(&state[..n]);
        self.P.copy_from_slice(&state[n..n + n * n]);
        self.started = state[n + n * n] != 0.0;
    }

    fn restarts(&self) -> u64 {
        self.restarts
    }

    fn needs_truth(&self) -> bool {
        self.settings.residual == EkfResidual::StateError
    }
}

/// The EKF of [`Ekf`] on the paper's closed-form arm, in fixed-size 4 × 4
/// arithmetic: the same operations in the same order (the general filter
/// was written to give the 4-state filter's bits, and a test checks that
/// this one gives the general one's), without the general filter's
/// dynamic sizes and dispatch: the Monte Carlo runs' hot loop.
#[derive(Debug, Clone)]
pub struct TwoLinkEkf {
    arm: crate::model::TwoLinkArm,
    coulomb: Coulomb,
    dt: f64,
    settings: EkfSettings,
    Q: nalgebra::Matrix4<f64>,
    R: nalgebra::Matrix4<f64>,
    x: crate::model::State,
    P: nalgebra::Matrix4<f64>,
    started: bool,
    restarts: u64,
}

/// The constants of a [`TwoLinkEkf`] (see [`TwoLinkEkf::constants`]);
/// Q and R column-major, as the filter holds them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TwoLinkEkfConstants {
    pub arm: crate::model::TwoLinkArm,
    pub h: f64,
    pub substeps: usize,
    pub q: [f64; 16],
    pub r: [f64; 16],
    pub p0: f64,
    pub residual: EkfResidual,
}

impl TwoLinkEkf {
    /// As [`Ekf::new`] on the closed-form arm.
    ///
    /// # Panics
    /// If `noise_variance` or the settings' process noise do not have four
    /// entries.
    pub fn new(
        arm: crate::model::TwoLinkArm,
        coulomb: Coulomb,
        dt: f64,
        noise_variance: &[f64],
        settings: EkfSettings,
    ) -> Self {
        use nalgebra::{Matrix4, Vector4};
        assert!(
            noise_variance.len() == 4 && settings.process_noise.len() == 4,
            "the paper's arm's EKF takes 4 noise variances and process noises"
        );
        let R = Matrix4::from_diagonal(&Vector4::from_iterator(
            noise_variance
                .iter()
                .map(|v| v.max(settings.min_measurement_variance)),
        ));
        Self {
            arm,
            coulomb,
            dt,
            Q: Matrix4::from_diagonal(&Vector4::from_column_slice(&settings.process_noise)),
            R,
            x: crate::model::State::zeros(),
            P: Matrix4::identity() * settings.initial_covariance,
            settings,
            started: false,
            restarts: 0,
        }
    }

    /// What the C export carries of the filter: the arm, the substep h, Q
    /// and R (R floored as the filter holds it), P(0)'s scale and the
    /// residual. The Coulomb width is the caller's (it built the filter).
    pub(crate) fn constants(&self) -> TwoLinkEkfConstants {
        TwoLinkEkfConstants {
            arm: self.arm,
            h: substep(self.dt, &self.settings),
            substeps: self.settings.substeps,
            q: std::array::from_fn(|i| self.Q.as_slice()[i]),
            r: std::array::from_fn(|i| self.R.as_slice()[i]),
            p0: self.settings.initial_covariance,
            residual: self.settings.residual,
        }
    }

    fn restart(&mut self) {
        self.x = crate::model::State::zeros();
        self.P = nalgebra::Matrix4::identity() * self.settings.initial_covariance;
        self.started = false;
    }

    fn predict(&mut self, u: &crate::model::Input) {
        let h = substep(self.dt, &self.settings);
        let mut phi = nalgebra::Matrix4::identity();
        let mut x = self.x;
        let (arm, coulomb) = (self.arm, self.coulomb);
        for _ in 0..self.settings.substeps {
            // The Jacobians and RK4's first stage are at the same point:
            // their trigonometry and friction are computed once.
            let (k1, a, _) = arm.rate_with_jacobians(&x, u, coulomb);
            let mut step = nalgebra::Matrix4::zeros();
            for j in 0..4 {
                for i in 0..4 {
                    step[(i, j)] = delta(i, j) + a[(i, j)] * h;
                }
            }
            phi = step * phi;
            // `rk4_step`'s arithmetic with its first stage given.
            let k2 = arm.rate(&(x + k1 * (0.5 * h)), u, coulomb);
            let k3 = arm.rate(&(x + k2 * (0.5 * h)), u, coulomb);
            let k4 = arm.rate(&(x + k3 * h), u, coulomb);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        self.x = x;
        let t1 = phi * self.P;
        let t2 = t1 * phi.transpose();
        for (p, (a, q)) in self.P.iter_mut().zip(t2.iter().zip(self.Q.iter())) {
            *p = a + q;
        }
    }
}

impl ResidualGenerator for TwoLinkEkf {
    fn n_residuals(&self) -> usize {
        4
    }

    fn reset(&mut self) {
        self.restart();
    }

    fn step(&mut self, m: &Measurement<'_>, r: &mut [f64]) {
        use nalgebra::Matrix4;
        let y = crate::model::State::from_column_slice(m.y);
        if !self.started {
            self.x = y;
            self.started = true;
        }
        let innovation = y - self.x;
        let mut s = Matrix4::zeros();
        for (s, (p, r)) in s.iter_mut().zip(self.P.iter().zip(self.R.iter())) {
            *s = p + r;
        }
        let k = match s.cholesky() {
            Some(ch) => {
                let mut inv = Matrix4::identity();
                ch.solve_mut(&mut inv);
                self.P * inv
            }
            None => {
                self.restart();
                self.restarts += 1;
                self.x = y;
                self.started = true;
                Matrix4::zeros()
            }
        };
        self.x += k * innovation;
        let mut step = Matrix4::zeros();
        for j in 0..4 {
            for i in 0..4 {
                step[(i, j)] = delta(i, j) - k[(i, j)];
            }
        }
        let t2 = step * self.P * step.transpose();
        let t3 = k * self.R * k.transpose();
        for (p, (a, b)) in self.P.iter_mut().zip(t2.iter().zip(t3.iter())) {
            *p = a + b;
        }
        match self.settings.residual {
            EkfResidual::Innovation => r.copy_from_slice(innovation.as_slice()),
            EkfResidual::Posterior => {
                for ((r, y), x) in r.iter_mut().zip(y.iter()).zip(self.x.iter()) {
                    *r = y - x;
                }
            }
            EkfResidual::StateError => match m.truth {
                Some(truth) => {
                    for ((r, t), x) in r.iter_mut().zip(truth).zip(self.x.iter()) {
                        *r = t - x;
                    }
                }
                None => r.fill(f64::NAN),
            },
        }
        self.predict(&crate::model::Input::from_column_slice(m.u));
        if self.x.iter().any(|v| !v.is_finite()) {
            self.restart();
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
