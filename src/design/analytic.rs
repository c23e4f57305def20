//! The classical Chen–Patton unknown input observer, written in the form
//! (11) so that it is checked and evaluated like any other design.
//!
//! H = B_d ((C B_d)ᵀ C B_d)⁻¹ (C B_d)ᵀ, T = I − H C, A1 = T A,
//! F = A1 − K1 C with the requested poles, K = K1 + F H; the observer
//! z(k+1) = F z + T B u + K y, x̂ = z + H y, r = y − C x̂ is eq. (11) with
//! G = K, J = T B, L1 = −C, L2 = I − C H (and e = z − T x = −(x − x̂)).

#![allow(non_snake_case)]

use super::DesignError;
use crate::conditions::{System, UioParams};
use crate::linalg;
use nalgebra::DMatrix;

/// Build the Chen–Patton UIO with F having the real `poles`.
///
/// Requires D_d = 0 (the classical form has no disturbance in y), rank(C B_d)
/// = rank(B_d) = j (the existence condition, with independent disturbance
/// directions), an invertible C (pole placement is then exact: K1 = (A1 − F)
/// C⁻¹ with F = diag(poles)), and as many residuals as sensors (r = l).
pub fn chen_patton(sys: &System, poles: &[f64]) -> Result<UioParams, DesignError> {
    let (n, l, j) = (sys.n(), sys.l(), sys.j());
    let fail = |m: String| Err(DesignError::Analytic(m));
    if sys.Dd.iter().any(|v| *v != 0.0) {
        return fail("the Chen–Patton UIO assumes D_d = 0 (no disturbance in the outputs); use hybrid, ga or qp".into());
    }
    let CBd = &sys.C * &sys.Bd;
    let rank_cbd = linalg::rank(&CBd)?;
    let rank_bd = linalg::rank(&sys.Bd)?;
    if rank_cbd != rank_bd {
        return fail(format!(
            "the existence condition rank(C B_d) = rank(B_d) fails: rank(C B_d) = {rank_cbd}, rank(B_d) = {rank_bd}"
        ));
    }
    if rank_bd < j {
        return fail(format!(
            "(C B_d)ᵀ C B_d is singular: B_d has rank {rank_bd} < {j} columns (repeated or zero disturbance directions)"
        ));
    }
    if l != n || linalg::rank(&sys.C)? < n {
        return fail("pole placement here needs an invertible C (one sensor per state)".into());
    }
    if sys.r() != l {
        return fail(format!(
            "the Chen–Patton residual y − C x̂ has l = {l} entries, but the spec has r = {} faults",
            sys.r()
        ));
    }
    if poles.len() != n || poles.iter().any(|p| p.is_nan() || p.abs() >= 1.0) {
        return fail(format!(
            "needs {n} real poles inside the unit circle, got {poles:?}"
        ));
    }
    let gram = CBd.tr_mul(&CBd);
    let gram_inv = gram
        .try_inverse()
        .ok_or_else(|| DesignError::Analytic("(C B_d)ᵀ C B_d is not invertible".into()))?;
    let H = &sys.Bd * gram_inv * CBd.transpose();
    let T = DMatrix::identity(n, n) - &H * &sys.C;
    let A1 = &T * &sys.A;
    let F = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(poles));
    let C_inv = sys
        .C
        .clone()
        .try_inverse()
        .ok_or_else(|| DesignError::Analytic("C is not invertible".into()))?;
    let K1 = (&A1 - &F) * C_inv;
    let K = &K1 + &F * &H;
    Ok(UioParams {
        J: &T * &sys.B,
        G: K,
        L1: -sys.C.clone(),
        L2: DMatrix::identity(l, l) - &sys.C * &H,
        T,
        F,
    })
}
