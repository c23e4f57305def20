//! Two-sided CUSUM on the standardised, prewhitened residual (Page 1954;
//! Basseville & Nikiforov, ch. 2): per channel
//! g⁺(k) = max(0, g⁺(k−1) + z(k) − ν), g⁻(k) = max(0, g⁻(k−1) − z(k) − ν),
//! statistic max(g⁺, g⁻). ν is the drift: half the jump (in standard
//! deviations of z) the test is tuned to see quickest. The statistic is not
//! reset by an alarm: after a false alarm it falls back to 0 on its own
//! (with drift −ν per sample), during a persistent fault it keeps growing.

use super::{CusumSettings, ResidualTest, Standardizer};

/// The CUSUM test during a run.
#[derive(Debug, Clone)]
pub struct Cusum {
    standardizer: Standardizer,
    drift: f64,
    up: Vec<f64>,
    down: Vec<f64>,
    z: Vec<f64>,
}

impl Cusum {
    /// A fresh test on residuals standardised by `standardizer`.
    pub fn new(standardizer: Standardizer, s: CusumSettings) -> Self {
        let c = standardizer.len();
        Self {
            standardizer,
            drift: s.drift,
            up: vec![0.0; c],
            down: vec![0.0; c],
            z: vec![0.0; c],
        }
    }

    /// One step of the recursion on an already standardised value.
    #[inline]
    pub fn update(g_up: &mut f64, g_down: &mut f64, z: f64, drift: f64) -> f64 {
        *g_up = (*g_up + z - drift).max(0.0);
        *g_down = (*g_down - z - drift).max(0.0);
        g_up.max(*g_down)
    }
}

impl ResidualTest for Cusum {
    fn channels(&self) -> usize {
        self.up.len()
    }

    fn reset(&mut self) {
        self.standardizer.reset();
        self.up.fill(0.0);
        self.down.fill(0.0);
    }

    fn whitened(&self) -> Option<&[f64]> {
        Some(&self.z)
    }

    fn save_state(&self, out: &mut Vec<f64>) -> bool {
        self.standardizer.save_state(out);
        out.extend_from_slice(&self.up);
        out.extend_from_slice(&self.down);
        out.extend_from_slice(&self.z);
        true
    }

    fn load_state(&mut self, s: &[f64]) -> usize {
        let at = self.standardizer.load_state(s);
        super::read_into(s, at, [&mut self.up, &mut self.down, &mut self.z])
    }

    fn step(&mut self, _k: usize, r: &[f64], stat: &mut [f64]) {
        self.standardizer.whiten(r, &mut self.z);
        for (c, s) in stat.iter_mut().enumerate().take(r.len()) {
            *s = if self.standardizer.channels[c].zero {
                0.0
            } else {
                Self::update(&mut self.up[c], &mut self.down[c], self.z[c], self.drift)
            };
        }
    }
}

/// Siegmund's approximation of the mean run length of a one-sided CUSUM
/// with threshold h on N(μ, 1) increments minus drift ν:
/// ARL ≈ (e^{−2Δb} + 2Δb − 1) / (2Δ²), Δ = μ − ν, b = h + 1.166.
pub fn siegmund_arl(h: f64, drift: f64, mean: f64) -> f64 {
    let d = mean - drift;
    let b = h + 1.166;
    if d.abs() < 1e-12 {
        return b * b;
    }
    ((-2.0 * d * b).exp() + 2.0 * d * b - 1.0) / (2.0 * d * d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recursion_by_hand() {
        let (mut u, mut d) = (0.0, 0.0);
        assert_eq!(Cusum::update(&mut u, &mut d, 2.0, 0.5), 1.5);
        assert_eq!(Cusum::update(&mut u, &mut d, 1.0, 0.5), 2.0);
        assert_eq!(Cusum::update(&mut u, &mut d, -3.0, 0.5), 2.5);
        assert_eq!((u, d), (0.0, 2.5));
    }

    #[test]
    fn siegmund_matches_known_values() {
        // Zero-drift limit and a textbook value (h = 4, ν = 0.5: ARL0 ≈ 336).
        assert!((siegmund_arl(4.0, 0.0, 0.0) - (5.166f64).powi(2)).abs() < 1e-9);
        let a = siegmund_arl(4.0, 0.5, 0.0);
        assert!((a - 336.0).abs() < 10.0, "{a}");
    }
}
