//! State-dependent bounds of a model-based residual: the paper's adaptive
//! threshold idea on the arm's state rather than on the residual itself.
//!
//! A model error shows in the momentum residual of joint i as
//! ΔM(q) q̈ + ΔC(q, q̇) q̇ + Δτ_f(q̇), so its size grows with the motion:
//! |Δ_i| ≲ c_i + a_i ‖q̈‖ + b_i ‖q̇‖ (Mamedov & Mikhel 2020 bound the
//! collision threshold the same way). The residual is divided by
//! s_i = (c_i + a_i ‖q̈‖ + b_i ‖q̇‖) / c_i: 1 at rest, larger in hard motion,
//! and the test downstream, standardized and calibrated on the divided
//! residual, keeps one threshold.
//!
//! The features come from the measured rates, low-passed by the observer's
//! own filter (the residual sees the model error through it too):
//! ‖q̇‖ = ‖H\[q̇\]‖, ‖q̈‖ = ‖(H\[q̇\](k) − H\[q̇\](k−1)) / Δt‖.
//!
//! The coefficients are fitted on fault-free calibration runs by least
//! squares of |r_i| on [1, ‖q̈‖, ‖q̇‖] with a_i, b_i ≥ 0 (the best of the
//! non-negative subsets). CHOSEN: c_i is kept at least a fifth of the mean
//! |r_i|, so a fit that puts everything on the motion cannot make the
//! division blow up at rest.

use serde::{Deserialize, Serialize};

/// The bound of each joint's residual: c + acc ‖q̈‖ + vel ‖q̇‖. Empty
/// vectors ask calibration to fit it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateBound {
    /// c_i, the bound at rest (N m).
    #[serde(default)]
    pub c: Vec<f64>,
    /// a_i, per rad/s² of ‖q̈‖.
    #[serde(default)]
    pub acc: Vec<f64>,
    /// b_i, per rad/s of ‖q̇‖.
    #[serde(default)]
    pub vel: Vec<f64>,
}

/// Smallest c_i relative to the mean |r_i| (the module's CHOSEN).
pub const MIN_REST_FRACTION: f64 = 0.2;

impl StateBound {
    /// Whether the coefficients are still to be fitted.
    pub fn is_unfitted(&self) -> bool {
        self.c.is_empty() && self.acc.is_empty() && self.vel.is_empty()
    }

    /// Check the bound of `joints` joints: unfitted, or every coefficient
    /// there, finite, c positive and the slopes non-negative. The message
    /// names the field.
    pub fn validate(&self, joints: usize) -> Result<(), String> {
        if self.is_unfitted() {
            return Ok(());
        }
        for (name, v) in [("c", &self.c), ("acc", &self.acc), ("vel", &self.vel)] {
            if v.len() != joints {
                return Err(format!(
                    "momentum.bound.{name} needs one value per joint ({joints}), got {}",
                    v.len()
                ));
            }
            for (i, x) in v.iter().enumerate() {
                let ok = x.is_finite() && if name == "c" { *x > 0.0 } else { *x >= 0.0 };
                if !ok || *x > 1e9 {
                    return Err(format!(
                        "momentum.bound.{name}[{i}] must be {} and at most 1e9, got {x}",
                        if name == "c" {
                            "positive"
                        } else {
                            "non-negative"
                        }
                    ));
                }
            }
        }
        Ok(())
    }

    /// The divisor s_i of joint i's residual at features (‖q̈‖, ‖q̇‖);
    /// 1 when unfitted.
    pub fn scale(&self, i: usize, acc: f64, vel: f64) -> f64 {
        if self.is_unfitted() {
            return 1.0;
        }
        1.0 + (self.acc[i] * acc + self.vel[i] * vel) / self.c[i]
    }
}

/// The features (‖q̈‖, ‖q̇‖) from the filtered rates `f` before and after
/// this sample.
pub fn features(before: &[f64], after: &[f64], dt: f64) -> (f64, f64) {
    let (mut acc, mut vel) = (0.0, 0.0);
    for (b, a) in before.iter().zip(after) {
        acc += ((a - b) / dt).powi(2);
        vel += a * a;
    }
    (acc.sqrt(), vel.sqrt())
}

/// Least-squares sums of |r_i| on [1, ‖q̈‖, ‖q̇‖], per joint; merged
/// across runs.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundFit {
    /// Per joint: Σ x xᵀ (row-major 3 × 3) and Σ x |r|.
    xx: Vec<[f64; 9]>,
    xr: Vec<[f64; 3]>,
}

impl BoundFit {
    /// Empty sums for `joints` joints.
    pub fn new(joints: usize) -> Self {
        Self {
            xx: vec![[0.0; 9]; joints],
            xr: vec![[0.0; 3]; joints],
        }
    }

    /// One sample: residuals `r` (one per joint) at features (acc, vel).
    pub fn push(&mut self, r: &[f64], acc: f64, vel: f64) {
        let x = [1.0, acc, vel];
        for ((xx, xr), ri) in self.xx.iter_mut().zip(&mut self.xr).zip(r) {
            for a in 0..3 {
                xr[a] += x[a] * ri.abs();
                for b in 0..3 {
                    xx[a * 3 + b] += x[a] * x[b];
                }
            }
        }
    }

    /// Add another run's sums.
    pub fn merge(&mut self, o: &BoundFit) {
        for (a, b) in self.xx.iter_mut().zip(&o.xx) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
        for (a, b) in self.xr.iter_mut().zip(&o.xr) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
    }

    /// The fitted bound, or why there is none (no samples, a residual
    /// that is zero throughout).
    pub fn solve(&self) -> Result<StateBound, String> {
        let mut out = StateBound::default();
        for (i, (xx, xr)) in self.xx.iter().zip(&self.xr).enumerate() {
            let n = xx[0];
            if n < 1.0 {
                return Err("no samples to fit the momentum bound on".into());
            }
            let mean = xr[0] / n;
            if !(mean.is_finite() && mean > 0.0) {
                return Err(format!(
                    "the momentum residual of joint {} is zero throughout: no bound to fit",
                    i + 1
                ));
            }
            let [c, a, b] = best_subset(xx, xr);
            let floor = MIN_REST_FRACTION * mean;
            out.c.push(c.max(floor));
            out.acc.push(a);
            out.vel.push(b);
        }
        Ok(out)
    }
}

/// The least-squares [c, a, b] with a, b ≥ 0: the subset of {a, b} whose
/// solution is feasible and leaves the smallest squared error.
fn best_subset(xx: &[f64; 9], xr: &[f64; 3]) -> [f64; 3] {
    let mut best = ([xr[0] / xx[0], 0.0, 0.0], f64::INFINITY);
    for keep in [[true, true], [true, false], [false, true], [false, false]] {
        let idx: Vec<usize> = std::iter::once(0)
            .chain((1..3).filter(|&j| keep[j - 1]))
            .collect();
        let m = idx.len();
        let a = nalgebra::DMatrix::from_fn(m, m, |r, c| xx[idx[r] * 3 + idx[c]]);
        let v = nalgebra::DVector::from_fn(m, |r, _| xr[idx[r]]);
        let Some(sol) = a.clone().cholesky().map(|ch| ch.solve(&v)) else {
            continue;
        };
        if sol.iter().skip(1).any(|x| *x < 0.0) || sol.iter().any(|x| !x.is_finite()) {
            continue;
        }
        // Σ(|r| − xᵀβ)² up to the constant Σ r²: βᵀ A β − 2 βᵀ v.
        let err = (sol.transpose() * &a * &sol)[0] - 2.0 * sol.dot(&v);
        if err < best.1 {
            let mut full = [0.0; 3];
            for (k, &j) in idx.iter().enumerate() {
                full[j] = sol[k];
            }
            best = (full, err);
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_finds_a_linear_envelope_and_drops_a_negative_slope() {
        // |r| = 0.5 + 0.2 acc exactly, vel unrelated: b comes out 0 (its
        // unconstrained value would be fitted noise) and c, a as built.
        let mut f = BoundFit::new(1);
        for k in 0..2000 {
            let acc = (k % 37) as f64 * 0.1;
            let vel = ((k * 7) % 23) as f64 * 0.2;
            f.push(&[0.5 + 0.2 * acc], acc, vel);
        }
        let b = f.solve().unwrap();
        assert!((b.c[0] - 0.5).abs() < 1e-9, "{b:?}");
        assert!((b.acc[0] - 0.2).abs() < 1e-9, "{b:?}");
        assert!(b.vel[0].abs() < 1e-9, "{b:?}");
        // A residual that shrinks with speed: no negative slope is kept.
        let mut g = BoundFit::new(1);
        for k in 0..500 {
            let vel = (k % 10) as f64;
            g.push(&[2.0 - 0.1 * vel], 0.0, vel);
        }
        let b = g.solve().unwrap();
        assert_eq!(b.vel[0], 0.0);
        assert!((b.scale(0, 3.0, 9.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_rest_value_has_a_floor_and_bad_bounds_are_named() {
        let mut f = BoundFit::new(1);
        for k in 1..100 {
            let acc = k as f64;
            f.push(&[0.3 * acc], acc, 0.0);
        }
        let b = f.solve().unwrap();
        let mean = (1..100).map(|k| 0.3 * k as f64).sum::<f64>() / 99.0;
        assert!((b.c[0] - MIN_REST_FRACTION * mean).abs() < 1e-9, "{b:?}");
        let bad = StateBound {
            c: vec![1.0, 0.0],
            acc: vec![0.0, 0.0],
            vel: vec![0.0, 0.0],
        };
        assert!(bad.validate(2).unwrap_err().contains("bound.c[1]"));
        assert!(bad.validate(3).unwrap_err().contains("one value per joint"));
        assert!(StateBound::default().validate(2).is_ok());
        assert!(BoundFit::new(2).solve().is_err());
    }
}
