//! The generalized momentum observer (De Luca & Mattone 2003; Haddadin,
//! De Luca & Albu-Schäffer, *Robot Collisions*, TRO 2017) on any arm whose
//! joint torques are known, with an optional online estimate of the arm's
//! base parameters.
//!
//! The generalized momentum p = M(q) q̇ obeys ṗ = τ − β(q, q̇) with
//! β = g(q) + τ_f(q̇) − Cᵀ(q, q̇) q̇, whatever the inertia's shape, so over a
//! sampling period (torque held, β by the trapezoid)
//!
//!   p(k) − p(k−1) = Δt u(k−1) − Δt (β(k−1) + β(k))/2 + Δt τ_ext.
//!
//! The residual is that equation's error, low-passed at K (1/s):
//! r(k) = H[(p(k) − p(k−1))/Δt + β̄(k)] − H[u(k−1)] with
//! H: y ← a y + (1 − a) x, a = e^{−K Δt}. It is the external torque seen
//! through a first-order lag of time constant 1/K, in N m per joint: zero
//! for the model the observer holds, the torque mismatch of another one,
//! K M(q) Δ at the onset of a step Δ on a rate sensor (p jumps by M Δ),
//! decaying with K; a rate disturbance or a joint's real motion, which the
//! torques explain, leaves nothing.
//!
//! **Online estimation.** The paper's arm is linear in its seven base
//! parameters θ = [p1, p2, p3, f_d1, f_d2, f_s1, f_s2] (Gautier & Khalil):
//! p = Y_p(q, q̇) θ and β = Y_β(q, q̇) θ, so the filtered equation is
//! H[u] = W θ + noise with W = H[(Y_p(k) − Y_p(k−1))/Δt + Ȳ_β]. Recursive
//! least squares with exponential forgetting (memory T: λ = 1 − Δt/T) on
//! those rows tracks the true arm's θ; the residual is then the a-priori
//! error W θ̂ − H[u], against the model as estimated so far. A sensor fault
//! acts in a fraction of a second, an estimate with a memory of tens of
//! seconds barely follows it, and a detector that accommodates a fault
//! replays the estimator from before its onset on corrected measurements
//! (its state is part of [`ResidualGenerator::save_state`]).

#![allow(non_snake_case)]

use super::bound::{StateBound, features};
use super::{Measurement, ResidualGenerator};
use crate::model::{Arm, Coulomb, SerialArm, TwoLinkArm};
use serde::{Deserialize, Serialize};

/// Base parameters of the paper's arm: p1, p2, p3, f_d1, f_d2, f_s1, f_s2.
pub const TWO_LINK_PARAMETERS: usize = 7;

/// Online estimation of the arm's base parameters (recursive least squares
/// with forgetting).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RlsSettings {
    /// Memory T (s) of the exponential forgetting λ = 1 − Δt/T: how long
    /// the estimate takes to follow a change of the arm.
    pub memory_s: f64,
    /// Prior standard deviation of each parameter, relative to its model
    /// value (the initial covariance); 0.5 trusts the model to 50 %.
    pub prior: f64,
    /// Smallest prior standard deviation of a parameter in its own units,
    /// for a model value of zero (no friction modelled, say).
    pub prior_floor: f64,
}

impl Default for RlsSettings {
    fn default() -> Self {
        Self {
            memory_s: 20.0,
            prior: 0.5,
            prior_floor: 0.1,
        }
    }
}

/// Settings of the generalized momentum observer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MomentumSettings {
    /// K (1/s): the residual is the external torque low-passed at K.
    pub gain: f64,
    /// Width ε of the smoothed Coulomb term tanh(q̇/ε) of the model (the
    /// measured rates are noisy: a sign would flip with the noise).
    pub coulomb_smoothing: f64,
    /// Estimate the arm's base parameters online (the paper's arm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapt: Option<RlsSettings>,
    /// Divide each residual by its state-dependent bound (see
    /// [`super::bound`]); empty coefficients ask calibration to fit them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bound: Option<StateBound>,
}

impl Default for MomentumSettings {
    fn default() -> Self {
        Self {
            gain: 2.0,
            coulomb_smoothing: 0.05,
            adapt: None,
            bound: None,
        }
    }
}

impl MomentumSettings {
    /// Check the settings; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.gain.is_finite() && self.gain > 0.0 && self.gain <= 1e4) {
            return Err(format!(
                "momentum.gain must be in (0, 10000] 1/s, got {}",
                self.gain
            ));
        }
        if !(self.coulomb_smoothing.is_finite() && self.coulomb_smoothing > 0.0) {
            return Err(format!(
                "momentum.coulomb_smoothing must be positive, got {}",
                self.coulomb_smoothing
            ));
        }
        if let Some(a) = &self.adapt {
            if !(a.memory_s.is_finite() && a.memory_s > 0.0 && a.memory_s <= 1e7) {
                return Err(format!(
                    "momentum.adapt.memory_s must be in (0, 1e7] s, got {}",
                    a.memory_s
                ));
            }
            for (name, v) in [("prior", a.prior), ("prior_floor", a.prior_floor)] {
                if !(v.is_finite() && v > 0.0 && v <= 1e6) {
                    return Err(format!(
                        "momentum.adapt.{name} must be in (0, 1e6], got {v}"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The model terms of the momentum equation: p = M(q) q̇ and
/// β = g + τ_f − Cᵀ q̇, at a measured (q, q̇).
enum Model {
    /// The paper's arm, through its regressors (θ is the estimate).
    TwoLink,
    /// A URDF arm by its recursive algorithms (its nominal model).
    Serial(Box<SerialArm>),
}

/// The regressors of the paper's arm at (q, q̇): p = Y_p θ, β = Y_β θ, each
/// 2 × 7 row-major.
fn two_link_regressors(q2: f64, qd: [f64; 2], sigma: [f64; 2], yp: &mut [f64], yb: &mut [f64]) {
    let (s, c) = q2.sin_cos();
    let [d1, d2] = qd;
    let n = TWO_LINK_PARAMETERS;
    yp.fill(0.0);
    yb.fill(0.0);
    // p1 = p1 q̇1 + p2 q̇2 + p3 cos q2 (2 q̇1 + q̇2); p2 = p2 (q̇1 + q̇2) + p3 cos q2 q̇1.
    yp[0] = d1;
    yp[1] = d2;
    yp[2] = c * (2.0 * d1 + d2);
    yp[n + 1] = d1 + d2;
    yp[n + 2] = c * d1;
    // β = τ_f − Cᵀ q̇ with Cᵀ q̇ = −p3 sin q2 [0, q̇1 (q̇1 + q̇2)].
    yb[3] = d1;
    yb[5] = sigma[0];
    yb[n + 2] = s * d1 * (d1 + d2);
    yb[n + 4] = d2;
    yb[n + 6] = sigma[1];
}

/// The complex step of [`SerialArm`]'s Ṁ q̇.
const H: f64 = 1e-20;

impl Model {
    /// p and β of the serial arm at (q, q̇) with friction `coulomb`.
    fn serial_terms(
        arm: &SerialArm,
        q: &[f64],
        qd: &[f64],
        coulomb: Coulomb,
        p: &mut [f64],
        beta: &mut [f64],
    ) {
        let n = arm.dof();
        let zero = vec![0.0; n];
        // M q̇ = RNEA(q, 0, q̇) without gravity.
        let m_qd = arm.rnea_generic(q, &zero, qd, false);
        // C q̇ = RNEA(q, q̇, 0) without gravity; g = RNEA(q, 0, 0).
        let c_qd = arm.rnea_generic(q, qd, &zero, false);
        let g = arm.rnea_generic(q, &zero, &zero, true);
        // Ṁ q̇ = d/dε M(q + ε q̇) q̇, by the complex step.
        let qc: Vec<nalgebra::Complex<f64>> = q
            .iter()
            .zip(qd)
            .map(|(a, b)| nalgebra::Complex::new(*a, H * b))
            .collect();
        let zc = vec![nalgebra::Complex::new(0.0, 0.0); n];
        let qdc: Vec<nalgebra::Complex<f64>> =
            qd.iter().map(|v| nalgebra::Complex::new(*v, 0.0)).collect();
        let mdot_qd = arm.rnea_generic(&qc, &zc, &qdc, false);
        for i in 0..n {
            let (s, _) = coulomb.eval(qd[i]);
            let friction = arm.fd[i] * qd[i] + arm.fs[i] * s;
            // Cᵀ q̇ = Ṁ q̇ − C q̇.
            let ct_qd = mdot_qd[i].im / H - c_qd[i];
            p[i] = m_qd[i];
            beta[i] = g[i] + friction - ct_qd;
        }
    }
}

/// The constants of a [`Momentum`] (see [`Momentum::constants`]).
#[derive(Debug, Clone)]
pub(crate) struct MomentumConstants {
    pub a: f64,
    /// With online estimation: λ.
    pub forgetting: Option<f64>,
    pub theta0: Vec<f64>,
    pub prior_std: Vec<f64>,
    /// A fitted bound the residuals are divided by.
    pub bound: Option<StateBound>,
}

/// The generalized momentum observer during a run.
pub struct Momentum {
    model: Model,
    settings: MomentumSettings,
    dt: f64,
    a: f64,
    n: usize,
    /// Parameters of the regressor model (empty for a serial arm).
    np: usize,
    /// The model's θ (the paper's arm) and its prior standard deviations.
    theta0: Vec<f64>,
    prior_std: Vec<f64>,
    // The running state, laid out in `state` (see `save_state`):
    // [k, u_prev (n), τ_f (n), s (n), p_prev (n), β_prev (n),
    //  Y_p prev (n np), Y_β prev (n np), W (n np), θ̂ (np), P (np²),
    //  H[q̇] (n)].
    state: Vec<f64>,
    // Scratch.
    p: Vec<f64>,
    beta: Vec<f64>,
    yp: Vec<f64>,
    yb: Vec<f64>,
    pw: Vec<f64>,
    rates_before: Vec<f64>,
    /// (‖q̈‖, ‖q̇‖) of the last sample, what a bound divides by.
    features: (f64, f64),
}

/// Offsets of the parts of [`Momentum`]'s state.
struct Layout {
    u: usize,
    tf: usize,
    s: usize,
    p: usize,
    b: usize,
    yp: usize,
    yb: usize,
    w: usize,
    theta: usize,
    cov: usize,
    rates: usize,
    len: usize,
}

impl Layout {
    fn of(n: usize, np: usize) -> Self {
        let u = 1;
        let tf = u + n;
        let s = tf + n;
        let p = s + n;
        let b = p + n;
        let yp = b + n;
        let yb = yp + n * np;
        let w = yb + n * np;
        let theta = w + n * np;
        let cov = theta + np;
        let rates = cov + np * np;
        Self {
            u,
            tf,
            s,
            p,
            b,
            yp,
            yb,
            w,
            theta,
            cov,
            rates,
            len: rates + n,
        }
    }
}

impl Momentum {
    /// An observer of `arm` sampled at `dt`. Online estimation applies to
    /// the paper's closed-form arm ([`crate::observer::GeneratorConfig`]
    /// refuses it on another).
    pub fn new(arm: &Arm, dt: f64, settings: MomentumSettings) -> Self {
        let (model, n, theta0) = match arm {
            Arm::TwoLink(a) => (Model::TwoLink, 2, two_link_theta(a)),
            Arm::Serial(s) => (Model::Serial(Box::new(s.clone())), s.dof(), vec![]),
        };
        let np = theta0.len();
        let prior_std = match &settings.adapt {
            Some(r) => theta0
                .iter()
                .map(|t| (r.prior * t.abs()).max(r.prior_floor))
                .collect(),
            None => vec![0.0; np],
        };
        let mut m = Self {
            model,
            a: (-settings.gain * dt).exp(),
            rates_before: vec![0.0; n],
            features: (0.0, 0.0),
            settings,
            dt,
            n,
            np,
            theta0,
            prior_std,
            state: vec![0.0; Layout::of(n, np).len],
            p: vec![0.0; n],
            beta: vec![0.0; n],
            yp: vec![0.0; n * np],
            yb: vec![0.0; n * np],
            pw: vec![0.0; np],
        };
        m.reset();
        m
    }

    /// What the C export carries of an observer of the paper's arm: the
    /// filter's pole a, the forgetting factor, θ of the model and the
    /// prior standard deviations, as this observer computes them.
    pub(crate) fn constants(&self) -> MomentumConstants {
        MomentumConstants {
            a: self.a,
            forgetting: self.forgetting(),
            theta0: self.theta0.clone(),
            prior_std: self.prior_std.clone(),
            bound: self.fitted_bound().cloned(),
        }
    }

    /// The RLS forgetting factor λ = 1 − Δt/T, with online estimation.
    fn forgetting(&self) -> Option<f64> {
        self.settings.adapt.map(|rls| 1.0 - self.dt / rls.memory_s)
    }

    /// The bound the residuals are divided by, once fitted.
    fn fitted_bound(&self) -> Option<&StateBound> {
        self.settings.bound.as_ref().filter(|b| !b.is_unfitted())
    }

    /// The current parameter estimate θ̂ (the model's θ without online
    /// estimation; empty on a serial arm).
    pub fn estimate(&self) -> &[f64] {
        let l = Layout::of(self.n, self.np);
        &self.state[l.theta..l.theta + self.np]
    }

    /// Start the parameter estimate over from its prior covariance around
    /// the current estimate: after a change of the arm, what the estimate
    /// learnt before it is forgotten at once instead of over its memory.
    pub fn relearn(&mut self) {
        let l = Layout::of(self.n, self.np);
        let np = self.np;
        let cov = &mut self.state[l.cov..l.cov + np * np];
        cov.fill(0.0);
        for i in 0..np {
            cov[i * np + i] = self.prior_std[i] * self.prior_std[i];
        }
    }

    fn coulomb(&self) -> Coulomb {
        Coulomb::Smooth {
            eps: self.settings.coulomb_smoothing,
        }
    }

    /// p, β (and, for the paper's arm, the regressors) at (q, q̇).
    fn terms(&mut self, q: &[f64], qd: &[f64]) {
        let coulomb = self.coulomb();
        match &self.model {
            Model::TwoLink => {
                let sg = [coulomb.eval(qd[0]).0, coulomb.eval(qd[1]).0];
                two_link_regressors(q[1], [qd[0], qd[1]], sg, &mut self.yp, &mut self.yb);
                let l = Layout::of(self.n, self.np);
                let theta = &self.state[l.theta..l.theta + self.np];
                for i in 0..self.n {
                    let row = i * self.np..(i + 1) * self.np;
                    self.p[i] = dot(&self.yp[row.clone()], theta);
                    self.beta[i] = dot(&self.yb[row], theta);
                }
            }
            Model::Serial(arm) => {
                Model::serial_terms(arm, q, qd, coulomb, &mut self.p, &mut self.beta);
            }
        }
    }

    /// Filter the rates `qd` (H, the residual's own low-pass) and, with a
    /// fitted bound, divide the residuals by it (see [`super::bound`]).
    fn bound(&mut self, qd: &[f64], r: &mut [f64]) {
        let l = Layout::of(self.n, self.np);
        let first = self.state[0] == 0.0;
        let h = &mut self.state[l.rates..l.rates + self.n];
        self.rates_before.copy_from_slice(h);
        for (f, v) in h.iter_mut().zip(qd) {
            *f = if first {
                *v
            } else {
                self.a * *f + (1.0 - self.a) * v
            };
        }
        let (acc, vel) = features(&self.rates_before, h, self.dt);
        self.features = (if first { 0.0 } else { acc }, vel);
        let Some(b) = self.fitted_bound() else {
            return;
        };
        for (i, ri) in r.iter_mut().enumerate().take(self.n) {
            *ri /= b.scale(i, self.features.0, self.features.1);
        }
    }

    /// The features (‖q̈‖, ‖q̇‖) of the last sample (for fitting a bound).
    pub fn features(&self) -> (f64, f64) {
        self.features
    }

    /// One RLS step on the observation τ_f = W θ (rows of W in `self.state`).
    fn rls_update(&mut self, forgetting: f64) {
        let (n, np) = (self.n, self.np);
        let l = Layout::of(n, np);
        // Sequentially, one scalar row at a time: exact for RLS, and no
        // matrix inverse.
        for i in 0..n {
            let (head, tail) = self.state.split_at_mut(l.theta);
            let w = &head[l.w + i * np..l.w + (i + 1) * np];
            let y = head[l.tf + i];
            let (theta, cov) = tail.split_at_mut(np);
            // P w
            for (r, pw) in self.pw.iter_mut().enumerate().take(np) {
                *pw = dot(&cov[r * np..(r + 1) * np], w);
            }
            // Forgetting applies once per sample, on the first row.
            let lam = if i == 0 { forgetting } else { 1.0 };
            let denom = lam + dot(w, &self.pw[..np]);
            if !(denom.is_finite() && denom > 0.0) {
                return;
            }
            let err = y - dot(w, theta);
            for (t, pw) in theta.iter_mut().zip(&self.pw) {
                *t += pw * err / denom;
            }
            for r in 0..np {
                for c in 0..np {
                    cov[r * np + c] = (cov[r * np + c] - self.pw[r] * self.pw[c] / denom) / lam;
                }
            }
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// θ of the paper's arm: p1, p2, p3, f_d1, f_d2, f_s1, f_s2.
pub fn two_link_theta(a: &TwoLinkArm) -> Vec<f64> {
    vec![a.p[0], a.p[1], a.p[2], a.fd[0], a.fd[1], a.fs[0], a.fs[1]]
}

impl ResidualGenerator for Momentum {
    fn n_residuals(&self) -> usize {
        self.n
    }

    fn reset(&mut self) {
        let l = Layout::of(self.n, self.np);
        self.state.fill(0.0);
        self.state[l.theta..l.theta + self.np].copy_from_slice(&self.theta0);
        self.relearn();
    }

    fn step(&mut self, m: &Measurement<'_>, r: &mut [f64]) {
        let (n, np) = (self.n, self.np);
        let l = Layout::of(n, np);
        let (q, qd) = m.y.split_at(n);
        self.terms(q, &qd[..n]);
        let k = self.state[0];
        let (a, dt) = (self.a, self.dt);
        if k > 0.0 {
            for i in 0..n {
                let st = &mut self.state;
                // The momentum equation's model side over [k−1, k].
                let model = (self.p[i] - st[l.p + i]) / dt + 0.5 * (self.beta[i] + st[l.b + i]);
                st[l.s + i] = a * st[l.s + i] + (1.0 - a) * model;
                st[l.tf + i] = a * st[l.tf + i] + (1.0 - a) * st[l.u + i];
                for j in 0..np {
                    let at = i * np + j;
                    let v =
                        (self.yp[at] - st[l.yp + at]) / dt + 0.5 * (self.yb[at] + st[l.yb + at]);
                    st[l.w + at] = a * st[l.w + at] + (1.0 - a) * v;
                }
            }
            if let Some(forgetting) = self.forgetting() {
                // The residual is the a-priori error, before this sample
                // updates the estimate.
                for (i, ri) in r.iter_mut().enumerate().take(n) {
                    let w = &self.state[l.w + i * np..l.w + (i + 1) * np];
                    *ri = dot(w, &self.state[l.theta..l.theta + np]) - self.state[l.tf + i];
                }
                self.rls_update(forgetting);
            } else {
                for (i, ri) in r.iter_mut().enumerate().take(n) {
                    *ri = self.state[l.s + i] - self.state[l.tf + i];
                }
            }
        } else {
            r[..n].fill(0.0);
        }
        self.bound(&qd[..n], r);
        let st = &mut self.state;
        st[l.p..l.p + n].copy_from_slice(&self.p);
        st[l.b..l.b + n].copy_from_slice(&self.beta);
        st[l.yp..l.yp + n * np].copy_from_slice(&self.yp);
        st[l.yb..l.yb + n * np].copy_from_slice(&self.yb);
        st[l.u..l.u + n].copy_from_slice(&m.u[..n]);
        st[0] = k + 1.0;
    }

    fn state_len(&self) -> usize {
        self.state.len()
    }

    fn save_state(&self, out: &mut [f64]) {
        out.copy_from_slice(&self.state);
    }

    fn load_state(&mut self, state: &[f64]) {
        self.state.copy_from_slice(state);
    }

    fn model_changed(&mut self) {
        self.relearn();
    }
}
