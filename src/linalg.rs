//! Small dense linear-algebra helpers with fallible decompositions.

#![allow(non_snake_case)]

use nalgebra::{DMatrix, SVD};

/// Why a decomposition failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// The SVD did not converge within its iteration limit.
    #[error("singular value decomposition of a {0}x{1} matrix did not converge")]
    SvdNotConverged(usize, usize),
    /// Input with NaN or infinite entries.
    #[error("matrix with non-finite entries")]
    NonFinite,
}

const SVD_MAX_ITER: usize = 10_000;

/// Relative tolerance below which a singular value counts as zero.
pub const RANK_RTOL: f64 = 1e-10;

/// Singular values and the full right singular basis V (n × n) of `a`.
///
/// nalgebra's SVD is thin (V has min(m, n) columns); padding `a` with zero
/// rows to at least n rows makes it return the whole of V, so that the null
/// space is available.
fn full_svd(a: &DMatrix<f64>) -> Result<(Vec<f64>, DMatrix<f64>), LinalgError> {
    if a.iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    let (m, n) = a.shape();
    let padded = if m < n {
        let mut p = DMatrix::zeros(n, n);
        p.view_mut((0, 0), (m, n)).copy_from(a);
        p
    } else {
        a.clone()
    };
    let svd = SVD::try_new(padded, false, true, f64::EPSILON, SVD_MAX_ITER)
        .ok_or(LinalgError::SvdNotConverged(m, n))?;
    let vt = svd.v_t.ok_or(LinalgError::SvdNotConverged(m, n))?;
    Ok((
        svd.singular_values.iter().copied().collect(),
        vt.transpose(),
    ))
}

fn numerical_rank(sv: &[f64], rtol: f64) -> usize {
    let smax = sv.iter().copied().fold(0.0, f64::max);
    if smax == 0.0 {
        return 0;
    }
    sv.iter().filter(|&&s| s > rtol * smax).count()
}

/// Numerical rank with relative tolerance [`RANK_RTOL`].
pub fn rank(a: &DMatrix<f64>) -> Result<usize, LinalgError> {
    if a.is_empty() {
        return Ok(0);
    }
    let (sv, _) = full_svd(a)?;
    Ok(numerical_rank(&sv, RANK_RTOL))
}

/// Singular values of `a`, largest first.
pub fn singular_values(a: &DMatrix<f64>) -> Result<Vec<f64>, LinalgError> {
    if a.is_empty() {
        return Ok(vec![]);
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    let (m, n) = a.shape();
    let svd = SVD::try_new(a.clone(), false, false, f64::EPSILON, SVD_MAX_ITER)
        .ok_or(LinalgError::SvdNotConverged(m, n))?;
    let mut sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    sv.sort_by(|x, y| y.total_cmp(x));
    Ok(sv)
}

/// Each non-zero row scaled to unit Euclidean norm (zero rows dropped).
///
/// Rank decisions with a tolerance relative to the largest singular value
/// are not invariant to the scale of individual rows: a block of equations
/// written in large units would push a block in small units below the
/// tolerance. Normalising each row first makes the decision independent of
/// how each equation is scaled.
pub fn normalize_rows(a: &DMatrix<f64>) -> DMatrix<f64> {
    let keep: Vec<(usize, f64)> = (0..a.nrows())
        .map(|i| (i, a.row(i).norm()))
        .filter(|(_, n)| *n > 0.0)
        .collect();
    DMatrix::from_fn(keep.len(), a.ncols(), |r, j| {
        let (i, n) = keep[r];
        a[(i, j)] / n
    })
}

/// `a` with each non-zero column, then each non-zero row, scaled to unit
/// Euclidean norm: the same rank, decided independently of the units of
/// the columns (faults, disturbances) and of the equations.
pub fn equilibrate(a: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = a.clone();
    for mut c in m.column_iter_mut() {
        let n = c.norm();
        if n > 0.0 {
            c /= n;
        }
    }
    for mut r in m.row_iter_mut() {
        let n = r.norm();
        if n > 0.0 {
            r /= n;
        }
    }
    m
}

/// Orthonormal bases of the row space (as rows) and of the null space (as
/// columns) of `a`.
pub fn row_and_null_space(a: &DMatrix<f64>) -> Result<(DMatrix<f64>, DMatrix<f64>), LinalgError> {
    let n = a.ncols();
    if a.nrows() == 0 {
        return Ok((DMatrix::zeros(0, n), DMatrix::identity(n, n)));
    }
    let (sv, v) = full_svd(a)?;
    // Singular values come unsorted from nalgebra: pair them with V's columns.
    let mut order: Vec<usize> = (0..n).collect();
    let s_of = |i: usize| sv.get(i).copied().unwrap_or(0.0);
    order.sort_by(|&i, &j| s_of(j).total_cmp(&s_of(i)));
    let r = numerical_rank(&sv, RANK_RTOL);
    let row = DMatrix::from_fn(r, n, |i, k| v[(k, order[i])]);
    let null = DMatrix::from_fn(n, n - r, |k, i| v[(k, order[r + i])]);
    Ok((row, null))
}

/// An affine map θ ↦ M θ + c from a parameter vector to the entries of a
/// matrix expression (column-major), built by probing a closure.
#[derive(Debug, Clone, PartialEq)]
pub struct Affine {
    /// Linear part (entries × parameters).
    pub M: DMatrix<f64>,
    /// Constant part.
    pub c: Vec<f64>,
}

impl Affine {
    /// Probe `f` at 0 and at each unit vector. `f` must be affine in θ.
    pub fn probe(n_params: usize, f: impl Fn(&[f64]) -> DMatrix<f64>) -> Self {
        let mut theta = vec![0.0; n_params];
        let c0 = f(&theta);
        let c: Vec<f64> = c0.iter().copied().collect();
        let mut M = DMatrix::zeros(c.len(), n_params);
        for v in 0..n_params {
            theta[v] = 1.0;
            let fv = f(&theta);
            for (i, (a, b)) in fv.iter().zip(&c).enumerate() {
                M[(i, v)] = a - b;
            }
            theta[v] = 0.0;
        }
        Self { M, c }
    }

    /// Stack several maps over the same parameters.
    pub fn stack<'a>(n_params: usize, parts: impl IntoIterator<Item = &'a Affine>) -> Affine {
        let parts: Vec<&Affine> = parts.into_iter().collect();
        let rows: usize = parts.iter().map(|a| a.c.len()).sum();
        let mut M = DMatrix::zeros(rows, n_params);
        let mut c = Vec::with_capacity(rows);
        let mut at = 0;
        for p in parts {
            M.view_mut((at, 0), (p.c.len(), n_params)).copy_from(&p.M);
            c.extend_from_slice(&p.c);
            at += p.c.len();
        }
        Affine { M, c }
    }

    /// Evaluate M θ + c.
    pub fn eval(&self, theta: &[f64]) -> Vec<f64> {
        let t = DMatrix::from_column_slice(theta.len(), 1, theta);
        (&self.M * t)
            .iter()
            .zip(&self.c)
            .map(|(a, b)| a + b)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn null_space_of_wide_matrix() {
        let a = DMatrix::from_row_slice(2, 4, &[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let (row, null) = row_and_null_space(&a).unwrap();
        assert_eq!((row.nrows(), null.ncols()), (2, 2));
        assert!((&a * &null).norm() < 1e-14);
        assert!((null.transpose() * &null - DMatrix::identity(2, 2)).norm() < 1e-14);
        assert_eq!(rank(&a).unwrap(), 2);
        let dup = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, -1.0, -2.0]);
        assert_eq!(rank(&dup).unwrap(), 1);
    }

    #[test]
    fn equilibrated_rank_ignores_column_and_row_units() {
        // Column 2 in huge units, row 3 in tiny ones: rank 3 either way.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 1e20, 0.0, 0.0, 2e20, 1.0, 1e-15, 0.0, 0.0]);
        assert_eq!(rank(&a).unwrap(), 1, "the unscaled test misses two ranks");
        assert_eq!(rank(&equilibrate(&a)).unwrap(), 3);
        let sv = singular_values(&equilibrate(&a)).unwrap();
        assert!(sv.windows(2).all(|w| w[0] >= w[1]));
        assert!(sv[2] / sv[0] > 1e-3, "{sv:?}");
        let n = normalize_rows(&DMatrix::from_row_slice(
            3,
            2,
            &[3.0, 4.0, 0.0, 0.0, 0.0, 1e-30],
        ));
        assert_eq!(n.nrows(), 2);
        assert!((n[(0, 1)] - 0.8).abs() < 1e-15 && (n[(1, 1)] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn probe_recovers_affine_map() {
        let a = Affine::probe(2, |t| {
            DMatrix::from_row_slice(2, 1, &[2.0 * t[0] - 1.0, t[1] + t[0]])
        });
        assert_eq!(a.M, DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 1.0, 1.0]));
        assert_eq!(a.c, vec![-1.0, 0.0]);
        assert_eq!(a.eval(&[1.0, 1.0]), vec![1.0, 2.0]);
    }
}
