//! Residual generators: anything fed (y(k), u(k)) sample by sample that
//! returns a residual vector r(k).

/// What a generator is fed at one sample.
#[derive(Debug, Clone, Copy)]
pub struct Measurement<'a> {
    /// Measurements y(k).
    pub y: &'a [f64],
    /// Inputs u(k) applied over [t_k, t_k+1).
    pub u: &'a [f64],
    /// The true state x(k): known in a simulation only, `None` on recorded
    /// data. Only generators with [`ResidualGenerator::needs_truth`] use it.
    pub truth: Option<&'a [f64]>,
}

/// A residual generator, fed one sample at a time.
pub trait ResidualGenerator: Send {
    /// Number of residuals.
    fn n_residuals(&self) -> usize;
    /// Back to the initial state (before the first sample).
    fn reset(&mut self);
    /// Feed one sample; write r(k) into `r` (length `n_residuals`).
    fn step(&mut self, m: &Measurement<'_>, r: &mut [f64]);
    /// Length of the running state [`save_state`](Self::save_state) writes.
    fn state_len(&self) -> usize;
    /// Write the running state (everything `step` and `reset` change, the
    /// restart count aside) into `out`, of length `state_len`. Loaded back
    /// with [`load_state`](Self::load_state), the generator continues as if
    /// it had never left that sample: a checkpoint that accommodation goes
    /// back to, to replay the corrected measurements from before a fault.
    fn save_state(&self, out: &mut [f64]);
    /// Continue from a state written by [`save_state`](Self::save_state).
    fn load_state(&mut self, state: &[f64]);
    /// How often the generator had to restart itself since it was built
    /// (a numerical failure it recovered from; reported in the metrics).
    fn restarts(&self) -> u64 {
        0
    }
    /// Whether the residual needs the true state (simulation only): such a
    /// generator cannot run on recorded data.
    fn needs_truth(&self) -> bool {
        false
    }
    /// The detector diagnosed a change of the arm's model (a payload picked
    /// up): a generator that estimates the model starts its estimate over
    /// (forgets what it learnt before the change at once). Others ignore it.
    fn model_changed(&mut self) {}
}
