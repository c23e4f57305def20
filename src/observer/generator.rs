//! Residual generators: anything fed (y(k), u(k)) sample by sample that
//! returns a residual vector r(k).

use nalgebra::{Vector2, Vector4};

/// A residual generator, fed one sample at a time.
pub trait ResidualGenerator: Send {
    /// Number of residuals.
    fn n_residuals(&self) -> usize;
    /// Back to the initial state (before the first sample).
    fn reset(&mut self);
    /// Feed y(k) and u(k); write r(k) into `r` (length `n_residuals`).
    fn step(&mut self, y: &Vector4<f64>, u: &Vector2<f64>, r: &mut [f64]);
    /// How often the generator had to restart itself since it was built
    /// (a numerical failure it recovered from; reported in the metrics).
    fn restarts(&self) -> u64 {
        0
    }
}
