//! The null space of a stage's hard conditions, row block by row block.
//!
//! Every hard condition of a stage is linear in the stage's unknown matrix
//! Θ (p × q; θ = vec Θ): Θ R, or Θ R + F Θ S for (18). Stacked, the hard
//! conditions read Θ R + F Θ S = 0 with R and S of q × c. A dense SVD of
//! that map costs O((pq)³) — 288 unknowns for a 12-state arm, where it is
//! most of a design's time. Here the map is split instead:
//!
//! - without the F term every row of Θ obeys the same θ_i R = 0, so the null
//!   space is N_R ⊗ I_p with N_R the left null space of R (one SVD of q × c);
//! - with it, a real Schur form F = U Σ Uᵀ turns Θ' = Uᵀ Θ into a block
//!   triangular system: rows of a 1×1 or 2×2 diagonal block b obey
//!   x_b K_b = −Σ_{l after b} Σ_{·l} θ'_l S with K_b = R + σ_ii S (or its
//!   2×2 analogue), solved from the last block up. When every K_b has full
//!   column rank the solutions of each block are a particular solution plus
//!   K_b's left null space, and their span is the null space.
//!
//! A K_b that is rank deficient or ill conditioned (its column-normalised
//! form below [`BLOCK_RCOND`]), more constraints per row than unknowns, or a
//! Schur form that does not converge or is not quasi-triangular:
//! [`null_space`] returns `None` and the caller uses the dense SVD, whose
//! rank decision is the reference. So does a reduced solve that fails, for
//! instance on a hard residual above [`super::HARD_TOL`].

#![allow(non_snake_case)]

use crate::conditions::stages::RowForm;
use nalgebra::{DMatrix, QR, SVD, Schur};

/// A diagonal block whose column-normalised K_b has σ_min / σ_max below
/// this is left to the dense SVD: its particular solutions would amplify
/// rounding by 1 / σ_min, and the dense rank decision (at
/// [`crate::linalg::RANK_RTOL`]) is the one to trust there.
pub const BLOCK_RCOND: f64 = 1e-6;

const SVD_MAX_ITER: usize = 10_000;
const SCHUR_MAX_ITER: usize = 10_000;

/// An orthonormal basis (pq × d, in θ = vec Θ order) of the θ with
/// Θ R + F Θ S = 0 for the stacked `hard` forms, or `None` when the row
/// split does not apply (see the module notes). Every form must have `rows`
/// = p and q = n_params / p rows in its R.
pub fn null_space(hard: &[&RowForm], n_params: usize) -> Option<DMatrix<f64>> {
    let first = hard.first()?;
    let p = first.rows;
    if p == 0 || !n_params.is_multiple_of(p) {
        return None;
    }
    let q = n_params / p;
    let mut couplings = hard.iter().filter_map(|f| f.coupling.as_ref());
    let coupling = couplings.next();
    if couplings.next().is_some()
        || hard
            .iter()
            .any(|f| f.rows != p || f.R.nrows() != q || !all_finite(&f.R))
    {
        return None;
    }
    // One column per constraint on a row; a column zero in R and S
    // constrains nothing (the dense path drops its rows likewise).
    let mut columns: Vec<(nalgebra::DVector<f64>, nalgebra::DVector<f64>)> = Vec::new();
    for f in hard {
        let s = match &f.coupling {
            Some((_, s)) if s.shape() != f.R.shape() || !all_finite(s) => return None,
            Some((_, s)) => Some(s),
            None => None,
        };
        for j in 0..f.R.ncols() {
            let r = f.R.column(j).into_owned();
            let s = s.map_or_else(|| nalgebra::DVector::zeros(q), |s| s.column(j).into_owned());
            if r.iter().chain(s.iter()).any(|&v| v != 0.0) {
                columns.push((r, s));
            }
        }
    }
    let c = columns.len();
    let R = DMatrix::from_fn(q, c, |i, j| columns[j].0[i]);
    let S = DMatrix::from_fn(q, c, |i, j| columns[j].1[i]);
    if c == 0 {
        return Some(DMatrix::identity(n_params, n_params));
    }
    match coupling {
        None => uncoupled(&R, p),
        Some((F, _)) if F.shape() == (p, p) && all_finite(F) => coupled(&R, &S, F),
        Some(_) => None,
    }
}

fn all_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

/// Every row obeys θ_i R = 0: N = N_R ⊗ I_p. The rank is decided as the
/// dense SVD decides it, on unit constraints (the map's singular values
/// are R's, each p times).
fn uncoupled(R: &DMatrix<f64>, p: usize) -> Option<DMatrix<f64>> {
    let q = R.nrows();
    let (_, NR) =
        crate::linalg::row_and_null_space(&crate::linalg::normalize_rows(&R.transpose())).ok()?;
    let d = NR.ncols();
    let mut N = DMatrix::zeros(p * q, p * d);
    for j in 0..q {
        for a in 0..d {
            for i in 0..p {
                N[(i + p * j, i + p * a)] = NR[(j, a)];
            }
        }
    }
    Some(N)
}

/// One diagonal block's solve: x K = rhs for x of `size` rows of Θ'.
struct Block {
    /// First row of Θ' in the block.
    start: usize,
    /// 1 or 2.
    size: usize,
    /// pinv(K̂) with K̂ = K D⁻¹ column-normalised: x = (rhs D⁻¹) pinv.
    pinv: DMatrix<f64>,
    /// 1 / column norms of K (D⁻¹).
    inv_norms: Vec<f64>,
    /// K's left null space (size·q × d_b, orthonormal).
    null: DMatrix<f64>,
}

fn block(
    R: &DMatrix<f64>,
    S: &DMatrix<f64>,
    sigma: &DMatrix<f64>,
    start: usize,
    size: usize,
) -> Option<Block> {
    let (q, c) = R.shape();
    let mut K = DMatrix::zeros(size * q, size * c);
    for a in 0..size {
        for b in 0..size {
            // Column block b holds row start+b's equation; row block a
            // holds the unknowns of row start+a, coupled by Σ[b, a].
            let mut blk = S * sigma[(start + b, start + a)];
            if a == b {
                blk += R;
            }
            K.view_mut((a * q, b * c), (q, c)).copy_from(&blk);
        }
    }
    let mut inv_norms = Vec::with_capacity(K.ncols());
    for mut col in K.column_iter_mut() {
        let n = col.norm();
        if n == 0.0 {
            return None;
        }
        col /= n;
        inv_norms.push(1.0 / n);
    }
    let svd = SVD::try_new(K.clone(), true, true, f64::EPSILON, SVD_MAX_ITER)?;
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if !(smax > 0.0 && smin > BLOCK_RCOND * smax) {
        return None;
    }
    let pinv = svd.pseudo_inverse(0.0).ok()?;
    let (_, null) = crate::linalg::row_and_null_space(&K.transpose()).ok()?;
    if null.ncols() != size * (q - c) {
        return None;
    }
    Some(Block {
        start,
        size,
        pinv,
        inv_norms,
        null,
    })
}

/// Θ R + F Θ S = 0 by blocks of the real Schur form of F.
fn coupled(R: &DMatrix<f64>, S: &DMatrix<f64>, F: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let (q, c) = R.shape();
    let p = F.nrows();
    if c > q {
        return None;
    }
    let (U, sigma) = Schur::try_new(F.clone(), f64::EPSILON, SCHUR_MAX_ITER)?.unpack();
    // The split reads Σ as quasi-upper-triangular: anything below its
    // subdiagonal beyond rounding would be dropped, so such a form is left
    // to the SVD.
    let tiny = 16.0 * f64::EPSILON * sigma.amax();
    if (0..p).any(|j| (j + 2..p).any(|i| sigma[(i, j)].abs() > tiny)) {
        return None;
    }
    let mut blocks = Vec::new();
    let mut i = 0;
    while i < p {
        let size = if i + 1 < p && sigma[(i + 1, i)] != 0.0 {
            2
        } else {
            1
        };
        if size == 2 && i + 2 < p && sigma[(i + 2, i + 1)] != 0.0 {
            return None;
        }
        blocks.push(block(R, S, &sigma, i, size)?);
        i += size;
    }
    let d: usize = blocks.iter().map(|b| b.null.ncols()).sum();
    // X[i] (d × q): row i of Θ' for each of the d basis vectors; Y[i] = X[i] S.
    let mut X = vec![DMatrix::zeros(d, q); p];
    let mut Y = vec![DMatrix::zeros(d, c); p];
    let mut offset = d;
    for b in blocks.iter().rev() {
        let end = b.start + b.size;
        let mut rhs = DMatrix::zeros(d, b.size * c);
        for a in 0..b.size {
            let mut r = rhs.view_mut((0, a * c), (d, c));
            for l in end..p {
                let s = sigma[(b.start + a, l)];
                if s != 0.0 {
                    r -= &Y[l] * s;
                }
            }
        }
        for (mut col, w) in rhs.column_iter_mut().zip(&b.inv_norms) {
            col *= *w;
        }
        let mut x = &rhs * &b.pinv;
        offset -= b.null.ncols();
        for k in 0..b.null.ncols() {
            for j in 0..b.size * q {
                x[(offset + k, j)] += b.null[(j, k)];
            }
        }
        for a in 0..b.size {
            let xa = x.columns(a * q, q).into_owned();
            Y[b.start + a] = &xa * S;
            X[b.start + a] = xa;
        }
    }
    // Θ = U Θ': entry (r, j) of basis vector k is Σ_i U[r, i] X[i][k, j].
    let mut N = DMatrix::zeros(p * q, d);
    for j in 0..q {
        for k in 0..d {
            for (i, Xi) in X.iter().enumerate() {
                let v = Xi[(k, j)];
                if v != 0.0 {
                    for r in 0..p {
                        N[(r + p * j, k)] += U[(r, i)] * v;
                    }
                }
            }
        }
    }
    if !all_finite(&N) {
        return None;
    }
    Some(QR::new(N).q())
}
