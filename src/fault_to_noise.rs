//! Fault-to-noise ratios of a residual generator: how far a unit sensor
//! fault moves each residual, in units of that residual's standard
//! deviation under the measurement noise. The design objective
//! `fault_to_noise` maximises the worst of them (the H₋/H∞-type ratio of
//! the optimal FDI syntheses, Ding ch. 7; Varga), and `analyze` turns the
//! best one into the smallest step a test can detect.
//!
//! With y = C x + D_f f + v, v white with covariance R, and (17)-(19)
//! holding, the error e = z − T x obeys e(k+1) = F e + G v + (G D_f − T B_f) f
//! and r = L1 e + L2 (v + D_f f). The noise part has covariance
//! Σ_r = L1 Σ_e L1ᵀ + L2 R L2ᵀ with Σ_e = F Σ_e Fᵀ + G R Gᵀ (e(k) depends
//! on v only up to k − 1, so there is no cross term). For sensor faults
//! (B_f = 0) the fault's transfer is W(z) D_f with
//! W(z) = L1 (zI − F)⁻¹ G + L2; its gain per residual divided by that
//! residual's σ, at the band's worst frequency (as the H₋ index takes the
//! smallest gain over the band), is the ratio.
//!
//! DC alone is a poor target for a search: an F with eigenvalues close to 1
//! has a large DC gain (I − F)⁻¹ and a noise σ that grows only as
//! (1 − ρ²)^−½, so the DC ratio grows without bound while the response to a
//! step takes 1 / (1 − ρ) samples to build up. A band that starts at the
//! frequencies a test must see within its delay (ω ≈ 1 / delay) rewards a
//! response that is there in time.

#![allow(non_snake_case)]

use crate::conditions::{System, UioParams};
use nalgebra::{Complex, DMatrix};

/// Why the ratios could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultToNoiseError {
    /// F is not stable (the noise covariance does not exist).
    #[error("the discrete Lyapunov equation did not converge (ρ(F) = {0} must be < 1)")]
    NotConverged(f64),
    /// A fault enters the state.
    #[error(
        "fault {0} enters the state (a column of B_f is non-zero): the ratio is defined for sensor faults"
    )]
    StateFault(usize),
    /// Shapes do not fit.
    #[error("noise covariance has {got} entries, the plant has {want} sensors")]
    Noise {
        /// Entries given.
        got: usize,
        /// Sensors.
        want: usize,
    },
    /// (zI − F) is singular on the band.
    #[error("zI − F is singular at ω = {0} rad/sample")]
    Singular(f64),
}

/// The steady-state covariance X = F X Fᵀ + Q of a stable F, by the
/// doubling iteration X ← X + A X Aᵀ, A ← A² (Smith's method), which
/// converges quadratically in ρ(F); `None` when it does not converge.
pub fn discrete_lyapunov(F: &DMatrix<f64>, Q: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let mut X = Q.clone();
    let mut A = F.clone();
    for _ in 0..64 {
        let step = &A * &X * A.transpose();
        X += &step;
        A = &A * &A;
        let scale = X.norm().max(f64::MIN_POSITIVE);
        if !X.iter().all(|v| v.is_finite()) {
            return None;
        }
        if step.norm() <= 1e-15 * scale && A.norm() <= 1e-12 {
            return Some((&X + X.transpose()) * 0.5);
        }
    }
    None
}

/// Ratios of one generator.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FaultToNoise {
    /// Standard deviation of each residual under the noise.
    pub sigma: Vec<f64>,
    /// Per fault: over the band, the smallest of the largest |transfer| / σ
    /// over residuals (at DC, just the largest).
    pub ratio: Vec<f64>,
    /// Per fault: the residual with the largest ratio at the band's worst
    /// frequency.
    pub best_residual: Vec<usize>,
}

impl FaultToNoise {
    /// The ratios of `p` on `sys` for noise variances `noise` (per sensor)
    /// over the band `band` (rad/sample, [lo, hi]; [0, 0] is DC), sampled
    /// at `points` frequencies. Residuals with σ = 0 (zero by design) and
    /// faults they would divide by zero for are skipped.
    pub fn of(
        sys: &System,
        p: &UioParams,
        noise: &[f64],
        band: [f64; 2],
        points: usize,
    ) -> Result<Self, FaultToNoiseError> {
        if noise.len() != sys.l() {
            return Err(FaultToNoiseError::Noise {
                got: noise.len(),
                want: sys.l(),
            });
        }
        if let Some(j) = (0..sys.r()).find(|&j| sys.Bf.column(j).amax() > 0.0) {
            return Err(FaultToNoiseError::StateFault(j + 1));
        }
        let R = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(noise));
        let Q = &p.G * &R * p.G.transpose();
        let rho = crate::conditions::eigenvalues(&p.F)
            .map(|e| crate::conditions::spectral_radius(&e))
            .unwrap_or(f64::NAN);
        if rho.is_nan() || rho >= 1.0 {
            return Err(FaultToNoiseError::NotConverged(rho));
        }
        let Se = discrete_lyapunov(&p.F, &Q).ok_or(FaultToNoiseError::NotConverged(rho))?;
        let Sr = &p.L1 * &Se * p.L1.transpose() + &p.L2 * &R * p.L2.transpose();
        let sigma: Vec<f64> = (0..Sr.nrows())
            .map(|i| Sr[(i, i)].max(0.0).sqrt())
            .collect();
        let top = sigma.iter().copied().fold(0.0, f64::max);
        let q = p.F.nrows();
        let cx = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
        let (F, G, L1, L2, Df) = (cx(&p.F), cx(&p.G), cx(&p.L1), cx(&p.L2), cx(&sys.Df));
        let n_pts = if band[0] == band[1] { 1 } else { points.max(2) };
        // Per fault the worst frequency of the band (the H₋ index's min),
        // and there the best residual.
        let mut ratio = vec![f64::INFINITY; sys.r()];
        let mut best_residual = vec![0; sys.r()];
        for k in 0..n_pts {
            let w = if n_pts == 1 {
                band[0]
            } else {
                band[0] + (band[1] - band[0]) * k as f64 / (n_pts - 1) as f64
            };
            let z = Complex::new(w.cos(), w.sin());
            let zi = DMatrix::<Complex<f64>>::identity(q, q) * z - &F;
            let inv = zi.try_inverse().ok_or(FaultToNoiseError::Singular(w))?;
            let tf = (&L1 * inv * &G + &L2) * &Df;
            for j in 0..sys.r() {
                let (mut at_w, mut best) = (0.0, 0);
                for (i, s) in sigma.iter().enumerate() {
                    // A residual that is zero by design carries no ratio.
                    if *s <= 1e-12 * top {
                        continue;
                    }
                    let v = tf[(i, j)].norm() / s;
                    if v > at_w {
                        (at_w, best) = (v, i);
                    }
                }
                if at_w < ratio[j] {
                    ratio[j] = at_w;
                    best_residual[j] = best;
                }
            }
        }
        Ok(Self {
            sigma,
            ratio,
            best_residual,
        })
    }

    /// The worst ratio over the faults marked in `faults` (0 when none is).
    pub fn worst(&self, faults: &[bool]) -> f64 {
        let v = self
            .ratio
            .iter()
            .zip(faults)
            .filter(|(_, on)| **on)
            .map(|(r, _)| *r)
            .fold(f64::INFINITY, f64::min);
        if v.is_finite() { v } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lyapunov_of_a_scalar_is_the_geometric_series() {
        let F = DMatrix::from_element(1, 1, 0.9);
        let Q = DMatrix::from_element(1, 1, 2.0);
        let X = discrete_lyapunov(&F, &Q).unwrap();
        assert!((X[(0, 0)] - 2.0 / (1.0 - 0.81)).abs() < 1e-12);
        assert!(discrete_lyapunov(&DMatrix::from_element(1, 1, 1.5), &Q).is_none());
    }

    #[test]
    fn lyapunov_solves_its_equation_for_a_non_normal_f() {
        let F = DMatrix::from_row_slice(3, 3, &[0.5, 2.0, 0.0, 0.0, 0.5, 2.0, 0.0, 0.0, 0.5]);
        let B = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.3, 1.0, 0.0, 0.2]);
        let Q = &B * B.transpose();
        let X = discrete_lyapunov(&F, &Q).unwrap();
        let res = &F * &X * F.transpose() + &Q - &X;
        assert!(res.norm() < 1e-10 * X.norm(), "{res}");
    }
}
