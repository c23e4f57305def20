//! The observer of eq. (11) as a residual generator.

#![allow(non_snake_case)]

use super::compensation::NonlinearStep;
use super::{Measurement, ResidualGenerator};
use crate::conditions::UioParams;
use crate::model::{Input, State};
use nalgebra::{DMatrix, DVector};

/// z(k+1) = F z(k) + G y(k) + J u(k) [+ T φ(y, u)], r(k) = L1 z(k) + L2 y(k).
///
/// The state starts at z(0) = T C⁺ y(0), the value that makes the error
/// e(0) = z(0) − T x(0) zero for noise-free y(0) (C⁺ is the pseudo-inverse;
/// here C = I), so no start-up transient is mistaken for a fault. Stepping
/// allocates nothing.
#[derive(Debug, Clone)]
pub struct Uio {
    p: UioParams,
    z0_map: DMatrix<f64>,
    z: DVector<f64>,
    z_next: DVector<f64>,
    y: DVector<f64>,
    u: DVector<f64>,
    started: bool,
    /// With nonlinear compensation: the model error φ.
    compensation: Option<NonlinearStep>,
}

impl Uio {
    /// A generator for `p` with output matrix `C`.
    pub fn new(p: UioParams, C: &DMatrix<f64>) -> Self {
        let n = p.F.nrows();
        Self {
            z0_map: start_map(&p, C),
            z: DVector::zeros(n),
            z_next: DVector::zeros(n),
            y: DVector::zeros(p.G.ncols()),
            u: DVector::zeros(p.J.ncols()),
            started: false,
            compensation: None,
            p,
        }
    }

    /// The same observer with z(k+1) += T φ(y, u) (see
    /// [`NonlinearStep`]); φ needs the 4 measured states and 2 inputs.
    pub fn with_compensation(mut self, step: NonlinearStep) -> Self {
        self.compensation = Some(step);
        self
    }
}

/// T C⁺, the map from the first measurement to the observer's start z(0).
pub(crate) fn start_map(p: &UioParams, C: &DMatrix<f64>) -> DMatrix<f64> {
    let c_pinv = C
        .clone()
        .pseudo_inverse(1e-12)
        .unwrap_or_else(|_| DMatrix::zeros(C.ncols(), C.nrows()));
    &p.T * c_pinv
}

impl ResidualGenerator for Uio {
    fn n_residuals(&self) -> usize {
        self.p.L1.nrows()
    }

    fn reset(&mut self) {
        self.z.fill(0.0);
        self.started = false;
    }

    fn step(&mut self, m: &Measurement<'_>, r: &mut [f64]) {
        self.y.as_mut_slice().copy_from_slice(m.y);
        self.u.as_mut_slice().copy_from_slice(m.u);
        if !self.started {
            self.z.gemv(1.0, &self.z0_map, &self.y, 0.0);
            self.started = true;
        }
        let (z, y, u) = (self.z.as_slice(), self.y.as_slice(), self.u.as_slice());
        mul_add(r, &self.p.L1, z, false);
        mul_add(r, &self.p.L2, y, true);
        let next = self.z_next.as_mut_slice();
        mul_add(next, &self.p.F, z, false);
        mul_add(next, &self.p.G, y, true);
        mul_add(next, &self.p.J, u, true);
        if let Some(step) = &self.compensation {
            let phi = step.phi(
                &State::from_column_slice(m.y),
                &Input::from_column_slice(m.u),
            );
            mul_add(next, &self.p.T, phi.as_slice(), true);
        }
        std::mem::swap(&mut self.z, &mut self.z_next);
    }

    fn state_len(&self) -> usize {
        self.z.len() + 1
    }

    fn save_state(&self, out: &mut [f64]) {
        let n = self.z.len();
        out[..n].copy_from_slice(self.z.as_slice());
        out[n] = if self.started { 1.0 } else { 0.0 };
    }

    fn load_state(&mut self, state: &[f64]) {
        let n = self.z.len();
        self.z.as_mut_slice().copy_from_slice(&state[..n]);
        self.started = state[n] != 0.0;
    }
}

/// out (+)= A x, column by column: the few small products of a step
/// without the general matrix-vector machinery (whose per-call checks cost
/// more than the arithmetic at these sizes). The sums are formed in the
/// order nalgebra's `gemv` forms them, so results are the same to the bit.
#[inline]
fn mul_add(out: &mut [f64], a: &DMatrix<f64>, x: &[f64], accumulate: bool) {
    let n = out.len();
    debug_assert_eq!((a.nrows(), a.ncols()), (n, x.len()));
    if n == 4 {
        // The paper's arm: four rows in registers, the same operations in
        // the same order as the general loop below.
        let o: &mut [f64; 4] = out.try_into().expect("four rows");
        let mut acc = *o;
        for (j, (col, &xj)) in a.as_slice().chunks_exact(4).zip(x).enumerate() {
            let col: &[f64; 4] = col.try_into().expect("four rows");
            if j == 0 && !accumulate {
                for i in 0..4 {
                    acc[i] = col[i] * xj;
                }
            } else {
                for i in 0..4 {
                    acc[i] += col[i] * xj;
                }
            }
        }
        if x.is_empty() && !accumulate {
            acc = [0.0; 4];
        }
        *o = acc;
        return;
    }
    for (j, (col, &xj)) in a.as_slice().chunks_exact(n).zip(x).enumerate() {
        if j == 0 && !accumulate {
            for (o, &aij) in out.iter_mut().zip(col) {
                *o = aij * xj;
            }
        } else {
            for (o, &aij) in out.iter_mut().zip(col) {
                *o += aij * xj;
            }
        }
    }
    if x.is_empty() && !accumulate {
        out.fill(0.0);
    }
}
