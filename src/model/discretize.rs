//! Discretisation of the linear model, eq. (7)-(9).

#![allow(non_snake_case)]

use super::ContinuousModel;
use super::ModelError;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// How the continuous linear model is discretised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Discretization {
    /// Forward Euler, eq. (7)-(8): A = I + A_c Δt, B = B_c Δt.
    Euler,
    /// Exact zero-order hold through the exponential of [[A_c, B_c], [0, 0]] Δt.
    Zoh,
}

impl std::fmt::Display for Discretization {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Discretization::Euler => "euler",
            Discretization::Zoh => "zoh",
        })
    }
}

/// The discrete model x(k+1) = A x(k) + B u(k), y(k) = C x(k) of eq. (9).
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteModel {
    /// n × n.
    pub A: DMatrix<f64>,
    /// n × m.
    pub B: DMatrix<f64>,
    /// l × n (the identity: every state is measured).
    pub C: DMatrix<f64>,
    /// Sampling period (s).
    pub dt: f64,
    /// How A and B were obtained.
    pub method: Discretization,
}

/// Discretise `model` at period `dt` with `method`.
///
/// `Euler` is eq. (8): A = I + A_c Δt, B = B_c Δt, accurate to O(Δt²) per
/// step. `Zoh` is exact for a piecewise-constant input: the top blocks of
/// exp([[A_c, B_c], [0, 0]] Δt).
pub fn discretize(
    model: &ContinuousModel,
    dt: f64,
    method: Discretization,
) -> Result<DiscreteModel, ModelError> {
    let n = model.Ac.nrows();
    let m = model.Bc.ncols();
    let (A, B) = match method {
        Discretization::Euler => (DMatrix::identity(n, n) + &model.Ac * dt, &model.Bc * dt),
        Discretization::Zoh => {
            let mut aug = DMatrix::zeros(n + m, n + m);
            aug.view_mut((0, 0), (n, n)).copy_from(&(&model.Ac * dt));
            aug.view_mut((0, n), (n, m)).copy_from(&(&model.Bc * dt));
            let e = expm(&aug)?;
            (
                e.view((0, 0), (n, n)).into_owned(),
                e.view((0, n), (n, m)).into_owned(),
            )
        }
    };
    Ok(DiscreteModel {
        A,
        B,
        C: DMatrix::identity(n, n),
        dt,
        method,
    })
}

/// Matrix exponential by scaling and squaring with a Taylor series.
///
/// The matrix is scaled by 2⁻ˢ until its 1-norm is at most ½; a degree-18
/// Taylor polynomial then has a truncation error below 1e-22 relative, and s
/// squarings undo the scaling. Returns an error for non-finite input instead
/// of the unwraps inside nalgebra's Padé version.
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>, ModelError> {
    if a.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite {
            what: "matrix exponential input",
        });
    }
    let n = a.nrows();
    let norm1 = (0..a.ncols())
        .map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let s = if norm1 > 0.5 {
        (norm1 / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = a / 2f64.powi(s);
    let mut result = DMatrix::identity(n, n);
    let mut term = DMatrix::identity(n, n);
    for k in 1..=18 {
        term = &term * &scaled / k as f64;
        result += &term;
    }
    for _ in 0..s {
        result = &result * &result;
    }
    if result.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite {
            what: "matrix exponential",
        });
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_of_rotation_generator() {
        let t = 2.7;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, -t, t, 0.0]);
        let e = expm(&a).unwrap();
        let want = DMatrix::from_row_slice(2, 2, &[t.cos(), -t.sin(), t.sin(), t.cos()]);
        assert!((e - want).norm() < 1e-13);
    }

    #[test]
    fn expm_of_nilpotent_is_polynomial() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let e = expm(&(a.clone() * 3.0)).unwrap();
        let want = DMatrix::identity(3, 3) + &a * 3.0 + &a * &a * 4.5;
        assert!((e - want).norm() < 1e-12);
    }

    #[test]
    fn expm_rejects_nan() {
        let a = DMatrix::from_element(2, 2, f64::NAN);
        assert!(expm(&a).is_err());
    }
}
