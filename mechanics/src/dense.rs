//! Dense linear algebra of run-time-sized mass matrices (`f64`): one entry point,
//! [`spd_solve`], for the factorization of a symmetric positive-definite matrix and the solve
//! against one or many right-hand sides, which picks the faster of nalgebra and faer for the
//! size (measured, see `BENCHMARKS.md`, section "Long chains (mechanics)").
//!
//! Callers: the run-time model's solves against `M` (`M⁻¹ C v` and the contact force's blocks,
//! a few right-hand sides), the raise of a Christoffel tensor `Γᵏᵢⱼ = (G⁻¹)ᵏˡ Γₗᵢⱼ` (an
//! `n × n(n+1)/2` block of right-hand sides, one per symmetric pair `i ≤ j`), and the damped normal equations `(JᵀJ + λI) δ = −Jᵀ r` of the
//! Levenberg–Marquardt steps in control's equilibrium and preimage searches (one right-hand side,
//! `N` or `N + c` unknowns). faer does not take dual-number scalars, so this is for `f64`
//! only; dual-number code keeps nalgebra's generic factorizations.

use nalgebra::DMatrix;
use std::fmt;

/// From this many rows on, faer's factorization and solve beat nalgebra's for a single
/// right-hand side (measured: nalgebra faster at n = 6, 12, 20, 35, 50; faer at 75, 100, 200).
pub const FAER_FROM: usize = 75;

/// From this many rows on, faer beats nalgebra for a block of at least `n` right-hand sides
/// (the Christoffel raise, `n(n+1)/2` columns; measured: faer faster at every n from 6 to 200).
pub const FAER_FROM_BLOCK: usize = 6;

/// Whether [`spd_solve`] uses faer for an `n × n` matrix and `cols` right-hand sides.
///
/// # Example
/// ```
/// use covariant_mechanics::dense::uses_faer;
/// // with the default feature `faer`; without it, always nalgebra
/// assert!(!uses_faer(20, 1));
/// assert_eq!(uses_faer(100, 1), cfg!(feature = "faer"));
/// // the Christoffel raise of a 20-joint chain
/// assert_eq!(uses_faer(20, 210), cfg!(feature = "faer"));
/// ```
pub fn uses_faer(n: usize, cols: usize) -> bool {
    cfg!(feature = "faer") && (n >= FAER_FROM || (n >= FAER_FROM_BLOCK && cols >= n))
}

/// Why [`spd_solve`] failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DenseError {
    /// The matrix is not square or the right-hand side has a different number of rows.
    Shape {
        /// Rows and columns of the matrix.
        matrix: (usize, usize),
        /// Rows of the right-hand side.
        rhs_rows: usize,
    },
    /// The matrix is not positive definite (or not finite): the factorization's pivot `pivot`
    /// (0-based) is not positive.
    NotPositiveDefinite {
        /// The first failing pivot.
        pivot: usize,
    },
}

impl fmt::Display for DenseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DenseError::Shape { matrix, rhs_rows } => write!(
                f,
                "cannot solve with a {} x {} matrix and a right-hand side of {rhs_rows} rows",
                matrix.0, matrix.1
            ),
            DenseError::NotPositiveDefinite { pivot } => {
                write!(f, "matrix is not positive definite (pivot {pivot})")
            }
        }
    }
}

impl std::error::Error for DenseError {}

/// The `L Lᵀ` factorization of `m` by faer (the lower triangle is read), or the first
/// non-positive pivot.
#[cfg(feature = "faer")]
fn faer_factor(m: &DMatrix<f64>) -> Result<faer::linalg::solvers::Llt<f64>, DenseError> {
    let n = m.nrows();
    faer::MatRef::from_column_major_slice(m.as_slice(), n, n)
        .llt(faer::Side::Lower)
        .map_err(|e| match e {
            faer::linalg::solvers::LltError::NonPositivePivot { index } => {
                DenseError::NotPositiveDefinite { pivot: index }
            }
        })
}

/// Solves `M X = B` in place (`rhs` holds `B` on entry and `X` on return) for a symmetric
/// positive-definite `M` (its lower triangle is read), by faer's `L Lᵀ` factorization where
/// it is the faster ([`uses_faer`]) and nalgebra's Cholesky factorization elsewhere.
///
/// # Errors
/// [`DenseError::Shape`] for a non-square `m` or a right-hand side with a different number of
/// rows; [`DenseError::NotPositiveDefinite`] with the first failing pivot if `m` is not positive
/// definite or not finite.
///
/// # Example
/// ```
/// use covariant_mechanics::dense::{spd_solve, DenseError};
/// use nalgebra::{DMatrix, DVector};
/// for n in [3, 80] {
///     // a symmetric positive-definite tridiagonal matrix
///     let m = DMatrix::from_fn(n, n, |i, j| if i == j { 4.0 } else if i.abs_diff(j) == 1 { 1.0 } else { 0.0 });
///     let x = DVector::from_fn(n, |i, _| i as f64 - 1.5);
///     let mut b = DMatrix::from_column_slice(n, 1, (&m * &x).as_slice());
///     spd_solve(&m, &mut b).unwrap();
///     assert!((b.column(0) - &x).amax() < 1e-12);
/// }
/// let bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
/// let mut b = DMatrix::zeros(2, 1);
/// assert_eq!(spd_solve(&bad, &mut b), Err(DenseError::NotPositiveDefinite { pivot: 1 }));
/// ```
pub fn spd_solve(m: &DMatrix<f64>, rhs: &mut DMatrix<f64>) -> Result<(), DenseError> {
    let n = m.nrows();
    if m.ncols() != n || rhs.nrows() != n {
        return Err(DenseError::Shape {
            matrix: m.shape(),
            rhs_rows: rhs.nrows(),
        });
    }
    #[cfg(feature = "faer")]
    if uses_faer(n, rhs.ncols()) {
        return faer_solve(m, rhs);
    }
    match nalgebra::Cholesky::new(m.clone()) {
        Some(chol) => {
            chol.solve_mut(rhs);
            Ok(())
        }
        // nalgebra does not say where it failed
        None => Err(DenseError::NotPositiveDefinite {
            pivot: failing_pivot(m).unwrap_or(n.saturating_sub(1)),
        }),
    }
}

#[cfg(feature = "faer")]
fn faer_solve(m: &DMatrix<f64>, rhs: &mut DMatrix<f64>) -> Result<(), DenseError> {
    use faer::linalg::solvers::Solve;
    let (n, cols) = (m.nrows(), rhs.ncols());
    faer_factor(m)?.solve_in_place(faer::MatMut::from_column_major_slice_mut(
        rhs.as_mut_slice(),
        n,
        cols,
    ));
    Ok(())
}

/// `X = M⁻¹ B` into `out` (same shape as `b`) for a symmetric positive-definite `M` (its lower
/// triangle is read): one factorization, the explicit inverse (`n³` flops) and one matrix
/// product (`2 n² k` flops for `k` columns), by faer where [`uses_faer`] says so and by
/// nalgebra elsewhere. For a wide block (`k ≥ n`, the Christoffel raise's `n(n+1)/2` columns)
/// the product is faster than the two triangular solves of [`spd_solve`] with the same flops,
/// because it runs as one matrix-multiply kernel; the fixed-size raise
/// (`covariant_geom::connection::raise_index`) multiplies by the inverse as well.
///
/// # Errors
/// As [`spd_solve`], and [`DenseError::Shape`] if `out` does not have the shape of `b`.
///
/// # Example
/// ```
/// use covariant_mechanics::dense::spd_inverse_times;
/// use nalgebra::DMatrix;
/// let m = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
/// let b = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 2.0, 0.0, 1.0, -1.0]);
/// let mut x = DMatrix::zeros(2, 3);
/// spd_inverse_times(&m, &b, &mut x).unwrap();
/// assert!((&m * &x - &b).amax() < 1e-14);
/// ```
pub fn spd_inverse_times(
    m: &DMatrix<f64>,
    b: &DMatrix<f64>,
    out: &mut DMatrix<f64>,
) -> Result<(), DenseError> {
    let n = m.nrows();
    if m.ncols() != n || b.nrows() != n || out.shape() != b.shape() {
        return Err(DenseError::Shape {
            matrix: m.shape(),
            rhs_rows: if b.nrows() != n {
                b.nrows()
            } else {
                out.nrows()
            },
        });
    }
    #[cfg(feature = "faer")]
    if uses_faer(n, b.ncols()) {
        let cols = b.ncols();
        use faer::linalg::solvers::DenseSolveCore;
        // faer's `Mat` pads each column to a multiple of the SIMD width and leaves the padding
        // uninitialized; its matrix-multiply kernels load whole vectors of the left factor's
        // columns, padding included, and discard the extra lanes. With the inverse used in
        // place, the product ran 5-10x slower at random (the Christoffel tensor of spatial20 at
        // 30 µs or 280 µs depending on the heap's history, all of it in faer's multiply
        // kernel), most likely subnormal garbage in the padding: each multiply-add on one takes
        // a microcode assist. A compact copy (`n²` doubles) has no padding, and the slowdown is
        // gone.
        let inverse = faer_factor(m)?.inverse();
        let inverse = DMatrix::from_fn(n, n, |i, j| inverse[(i, j)]);
        faer::linalg::matmul::matmul(
            faer::MatMut::from_column_major_slice_mut(out.as_mut_slice(), n, cols),
            faer::Accum::Replace,
            faer::MatRef::from_column_major_slice(inverse.as_slice(), n, n),
            faer::MatRef::from_column_major_slice(b.as_slice(), n, cols),
            1.0,
            faer::Par::Seq,
        );
        return Ok(());
    }
    match nalgebra::Cholesky::new(m.clone()) {
        Some(chol) => {
            out.gemm(1.0, &chol.inverse(), b, 0.0);
            Ok(())
        }
        None => Err(DenseError::NotPositiveDefinite {
            pivot: failing_pivot(m).unwrap_or(n.saturating_sub(1)),
        }),
    }
}

/// The first pivot (row) at which the Cholesky factorization of the symmetric `m` (lower
/// triangle read) meets a non-positive or NaN value, or `None` if `m` is positive definite.
pub(crate) fn failing_pivot(m: &DMatrix<f64>) -> Option<usize> {
    let n = m.nrows();
    let mut l = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        let d = m[(j, j)] - (0..j).map(|k| l[(j, k)] * l[(j, k)]).sum::<f64>();
        if d.is_nan() || d <= 0.0 {
            return Some(j);
        }
        l[(j, j)] = d.sqrt();
        for i in j + 1..n {
            l[(i, j)] =
                (m[(i, j)] - (0..j).map(|k| l[(i, k)] * l[(j, k)]).sum::<f64>()) / l[(j, j)];
        }
    }
    None
}
