//! The scalar type of all user-facing geometry, and the small amount of generic linear algebra
//! that must run on dual numbers.
//!
//! Metrics, maps, tool functions and constraints are written once, generic over `T: Real`. With
//! `T = f64` they evaluate plainly; with a dual number they carry derivatives along
//! (forward-mode automatic differentiation through [`num_dual`]). Nested duals are `Real` too, so
//! a function that itself differentiates (a pullback metric, a gradient field) can be
//! differentiated again.

use nalgebra::{Const, SMatrix, SVector};
use num_dual::{Derivative, Dual64, DualNum, DualSVec};

/// The scalar bound of every generic geometric function: a (possibly nested) dual number over
/// `f64`, or `f64` itself.
///
/// This is a trait alias with a blanket implementation; never implement it by hand.
///
/// # Example
/// ```
/// use covariant_geom::Real;
/// fn sq<T: Real>(x: T) -> T { x * x }
/// let d = sq(num_dual::Dual64::new(3.0, 1.0));
/// assert_eq!((d.re, d.eps), (9.0, 6.0));
/// assert_eq!(sq(3.0), 9.0);
/// ```
pub trait Real: DualNum<Primitive = f64> + Copy {}

impl<T: DualNum<Primitive = f64> + Copy> Real for T {}

/// The constant `x` as a scalar of type `T`.
///
/// # Example
/// ```
/// let half: f64 = covariant_geom::scalar::c(0.5);
/// assert_eq!(half, 0.5);
/// ```
#[inline(always)]
pub fn c<T: Real>(x: f64) -> T {
    T::from(x)
}

/// Lifts an `f64` vector to scalar type `T` (constant, no derivative).
#[inline]
pub fn lift<T: Real, const N: usize>(q: &SVector<f64, N>) -> SVector<T, N> {
    q.map(T::from)
}

/// Real parts (values) of a vector of scalars.
#[inline]
pub fn values<T: Real, const N: usize>(q: &SVector<T, N>) -> SVector<f64, N> {
    q.map(|x| x.re())
}

/// The point `q` moving in direction `v`: `qᵢ + vᵢ ε` as first-order duals, so that any function
/// evaluated at it returns its value and its directional derivative along `v`.
#[inline]
pub fn directional<const N: usize>(q: &SVector<f64, N>, v: &SVector<f64, N>) -> SVector<Dual64, N> {
    SVector::from_fn(|i, _| Dual64::new(q[i], v[i]))
}

/// The point `q` seeded for a full gradient or Jacobian: coordinate `i` carries the unit
/// derivative `eᵢ`. Works for any inner scalar, so it nests.
#[inline]
pub fn seeded<T: Real, const N: usize>(q: &SVector<T, N>) -> SVector<DualSVec<T, N>, N> {
    SVector::from_fn(|i, _| {
        DualSVec::new(
            q[i],
            Derivative::derivative_generic(Const::<N>, nalgebra::U1, i),
        )
    })
}

/// Value and gradient of a scalar returned by a function evaluated at [`seeded`].
#[inline]
pub fn split_gradient<T: Real, const N: usize>(y: DualSVec<T, N>) -> (T, SVector<T, N>) {
    (y.re, y.eps.unwrap_generic(Const::<N>, nalgebra::U1))
}

/// Lower Cholesky factor `L` of a symmetric matrix `A = L Lᵀ`, generic over the scalar.
///
/// Only the lower triangle of `a` is read. Returns `Err(k)` with the index of the first pivot that
/// is not positive (compared on real parts), or not finite.
///
/// # Example
/// ```
/// use nalgebra::Matrix2;
/// let l = covariant_geom::scalar::cholesky(&Matrix2::new(4.0, 2.0, 2.0, 5.0)).unwrap();
/// assert!((l * l.transpose() - Matrix2::new(4.0, 2.0, 2.0, 5.0)).norm() < 1e-14);
/// assert_eq!(covariant_geom::scalar::cholesky(&Matrix2::new(1.0, 2.0, 2.0, 1.0)), Err(1));
/// ```
pub fn cholesky<T: Real, const N: usize>(a: &SMatrix<T, N, N>) -> Result<SMatrix<T, N, N>, usize> {
    let mut l = SMatrix::<T, N, N>::zeros();
    for j in 0..N {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        let dr = d.re();
        if !(dr > 0.0 && dr.is_finite()) {
            return Err(j);
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        let inv = ljj.recip();
        for i in (j + 1)..N {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s * inv;
        }
    }
    Ok(l)
}

/// Solves `L Lᵀ X = B` for `X`, given the lower Cholesky factor `L` from [`cholesky`].
pub fn cholesky_solve<T: Real, const N: usize, const C: usize>(
    l: &SMatrix<T, N, N>,
    b: &SMatrix<T, N, C>,
) -> SMatrix<T, N, C> {
    let mut x = *b;
    for col in 0..C {
        // forward: L y = b
        for i in 0..N {
            let mut s = x[(i, col)];
            for k in 0..i {
                s -= l[(i, k)] * x[(k, col)];
            }
            x[(i, col)] = s / l[(i, i)];
        }
        // backward: Lᵀ x = y
        for i in (0..N).rev() {
            let mut s = x[(i, col)];
            for k in (i + 1)..N {
                s -= l[(k, i)] * x[(k, col)];
            }
            x[(i, col)] = s / l[(i, i)];
        }
    }
    x
}

/// Inverse of a symmetric positive-definite matrix from its Cholesky factor.
pub fn cholesky_inverse<T: Real, const N: usize>(l: &SMatrix<T, N, N>) -> SMatrix<T, N, N> {
    let id = SMatrix::<T, N, N>::from_fn(|i, j| if i == j { T::one() } else { T::zero() });
    cholesky_solve(l, &id)
}

/// The factorization `A = L D Lᵀ` (`L` unit lower triangular, `D` diagonal and positive) of a
/// symmetric positive-definite `f64` matrix, with the reciprocals of `D` stored.
///
/// This is the factorization the hot paths use (the Levi-Civita connection, forward dynamics):
/// it needs no square roots, and its solves multiply instead of divide, which on small matrices
/// shortens the chain of long-latency instructions to one division per pivot. The Cholesky
/// factor `L D^{1/2}` is available from [`SpdFactor::cholesky`]; [`cholesky`] is the generic
/// factorization that also runs on dual numbers.
///
/// # Example
/// ```
/// use covariant_geom::scalar::SpdFactor;
/// use nalgebra::{Matrix2, Vector2};
/// let a = Matrix2::new(4.0, 2.0, 2.0, 5.0);
/// let f = SpdFactor::new(&a).unwrap();
/// let x = f.solve(&Vector2::new(1.0, 2.0));
/// assert!((a * x - Vector2::new(1.0, 2.0)).norm() < 1e-15);
/// assert!((f.inverse() * a - Matrix2::identity()).norm() < 1e-15);
/// let l = f.cholesky();
/// assert!((l * l.transpose() - a).norm() < 1e-15);
/// assert_eq!(SpdFactor::new(&Matrix2::new(1.0, 2.0, 2.0, 1.0)), Err(1));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpdFactor<const N: usize> {
    /// Unit lower triangular; the diagonal is not stored (it holds zeros).
    l: SMatrix<f64, N, N>,
    /// `1 / Dⱼⱼ`.
    inv_d: SVector<f64, N>,
}

impl<const N: usize> SpdFactor<N> {
    /// Factors `a`, reading only its lower triangle. `Err(k)` names the first pivot that is not
    /// positive and finite.
    ///
    /// At `N = 2` the pivots are `d₀ = a₀₀` and `d₁ = det A / a₀₀` (the Schur complement), and
    /// both reciprocals `1/a₀₀` and `a₀₀/det A` are formed at once instead of one after the
    /// other (two independent divisions: half the latency of the general loop). Given a positive
    /// finite `a₀₀`, `d₁` has the sign of `det A`, so pivot 1 is tested on `det A`.
    #[inline]
    pub fn new(a: &SMatrix<f64, N, N>) -> Result<Self, usize> {
        match Self::new_positive(a) {
            Some((f, evidence)) if evidence < f64::INFINITY => Ok(f),
            _ => Self::new_exact(a),
        }
    }

    /// The factorization with its pivots tested for sign only: `Some((f, evidence))` if every
    /// pivot is positive (a NaN pivot fails `d > 0`), `None` at the first that is not.
    ///
    /// `evidence` is a sum of positive numbers (the pivots; at `N = 2`, `a₀₀ + det A`) that is
    /// finite if and only if every pivot is finite, up to overflow of the sum: a caller that
    /// finds it finite has a valid factor ([`SpdFactor::new`] tests exactly that); one that
    /// does not must decide exactly, pivot by pivot (as [`SpdFactor::new`] then does). Callers
    /// fold their own finiteness tests into the same comparison (the metric checks add the
    /// derivatives' sum times zero: `0 · x` is NaN exactly when `x` is not finite).
    #[inline(always)]
    pub fn new_positive(a: &SMatrix<f64, N, N>) -> Option<(Self, f64)> {
        Self::factor::<false>(a).ok()
    }

    /// [`SpdFactor::new`] with every pivot tested for sign and finiteness as it is formed: the
    /// exact path, taken when the sum of the pivots is not finite (out of line).
    #[cold]
    #[inline(never)]
    fn new_exact(a: &SMatrix<f64, N, N>) -> Result<Self, usize> {
        Self::factor::<true>(a).map(|(f, _)| f)
    }

    /// The one `L D Lᵀ` recursion: `Err(j)` at the first pivot `d` that is not positive (and,
    /// with `FINITE`, not finite), else the factor and the sum of the pivots (at `N = 2` without
    /// `FINITE`, `a₀₀ + det A`).
    #[inline(always)]
    fn factor<const FINITE: bool>(a: &SMatrix<f64, N, N>) -> Result<(Self, f64), usize> {
        // positive (NaN fails), and finite if asked
        let good = |d: f64| (d > 0.0) & (!FINITE | (d < f64::INFINITY));
        let mut l = SMatrix::<f64, N, N>::zeros();
        let mut inv_d = SVector::<f64, N>::zeros();
        // the 2 × 2 shortcut on the fast path only: `det A` can overflow or underflow where
        // the recursion's pivots do not, so the exact path runs the recursion
        if N == 2 && !FINITE {
            let (a00, a10, a11) = (a[(0, 0)], a[(1, 0)], a[(1, 1)]);
            let det = a00 * a11 - a10 * a10;
            if !(good(a00) & good(det)) {
                return Err(if good(a00) { 1 } else { 0 });
            }
            // independent divisions
            let (r0, r1) = (1.0 / a00, a00 / det);
            inv_d[0] = r0;
            inv_d[1] = r1;
            l[(1, 0)] = a10 * r0;
            return Ok((SpdFactor { l, inv_d }, a00 + det));
        }
        // w[(i, k)] = l_ik d_k for k < i, kept to avoid re-multiplying.
        let mut w = SMatrix::<f64, N, N>::zeros();
        let mut evidence = 0.0;
        for j in 0..N {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= l[(j, k)] * w[(j, k)];
            }
            if !good(d) {
                return Err(j);
            }
            evidence += d;
            let r = 1.0 / d;
            inv_d[j] = r;
            for i in (j + 1)..N {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= l[(i, k)] * w[(j, k)];
                }
                w[(i, j)] = s;
                l[(i, j)] = s * r;
            }
        }
        Ok((SpdFactor { l, inv_d }, evidence))
    }

    /// The lower Cholesky factor `L D^{1/2}` (`A = (L D^{1/2})(L D^{1/2})ᵀ`).
    pub fn cholesky(&self) -> SMatrix<f64, N, N> {
        let sqrt_d = self.inv_d.map(|r| (1.0 / r).sqrt());
        SMatrix::from_fn(|i, j| match i.cmp(&j) {
            std::cmp::Ordering::Less => 0.0,
            std::cmp::Ordering::Equal => sqrt_d[j],
            std::cmp::Ordering::Greater => self.l[(i, j)] * sqrt_d[j],
        })
    }

    /// Solves `A x = b`.
    #[inline]
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let l = &self.l;
        let mut x = *b;
        for i in 0..N {
            let mut s = x[i];
            for k in 0..i {
                s -= l[(i, k)] * x[k];
            }
            x[i] = s;
        }
        for i in 0..N {
            x[i] *= self.inv_d[i];
        }
        for i in (0..N).rev() {
            let mut s = x[i];
            for k in (i + 1)..N {
                s -= l[(k, i)] * x[k];
            }
            x[i] = s;
        }
        x
    }

    /// `A⁻¹ = L⁻ᵀ D⁻¹ L⁻¹`, symmetric.
    #[inline]
    pub fn inverse(&self) -> SMatrix<f64, N, N> {
        let u = unit_lower_inverse(&self.l);
        let mut inv = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            for i in j..N {
                // (L⁻ᵀ D⁻¹ L⁻¹)ᵢⱼ = Σ_{k ≥ i} u_ki d⁻¹_k u_kj
                let mut s = 0.0;
                for k in i..N {
                    s += u[(k, i)] * self.inv_d[k] * u[(k, j)];
                }
                inv[(i, j)] = s;
                inv[(j, i)] = s;
            }
        }
        inv
    }
}

/// `L⁻¹` for a unit lower triangular `L` whose diagonal is not stored (read as ones): column `j`
/// solves `L u = e_j` by forward substitution.
#[inline]
fn unit_lower_inverse<const N: usize>(l: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let mut u = SMatrix::<f64, N, N>::identity();
    for j in 0..N {
        for i in (j + 1)..N {
            let mut s = 0.0;
            for k in j..i {
                s -= l[(i, k)] * u[(k, j)];
            }
            u[(i, j)] = s;
        }
    }
    u
}

/// Why a symmetric matrix could not be factored as a metric ([`SymFactor::new`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FactorError {
    /// An entry is NaN or infinite.
    NonFinite,
    /// The matrix is (numerically) singular: the pivot block starting at `pivot` vanished
    /// relative to the largest entry.
    Degenerate {
        /// Index (in the pivoted order) of the pivot that vanished.
        pivot: usize,
    },
}

/// The symmetric indefinite factorization `P A Pᵀ = L D Lᵀ` of a nondegenerate symmetric `f64`
/// matrix (Bunch-Kaufman partial pivoting: `L` unit lower triangular, `D` block diagonal with
/// 1 × 1 and 2 × 2 blocks, `P` a permutation), for metrics of any signature.
///
/// The 2 × 2 pivots make it stable where an unpivoted `L D Lᵀ` breaks down, for example on
/// `[[0, 1], [1, 0]]` (the Minkowski plane in null coordinates) or on the Eddington-Finkelstein
/// metric at the horizon, where `g_vv = 0`. Its inertia (the number of negative eigenvalues,
/// Sylvester's law) is read off `D` and checked against the metric's declared
/// [`Signature`](crate::metric::Signature). Riemannian metrics keep the faster [`SpdFactor`].
///
/// # Example
/// ```
/// use covariant_geom::scalar::SymFactor;
/// use nalgebra::{Matrix2, Vector2};
/// let a = Matrix2::new(0.0, 1.0, 1.0, 0.0); // eigenvalues ±1, zero diagonal
/// let f = SymFactor::new(&a).unwrap();
/// assert_eq!(f.negative(), 1);
/// let x = f.solve(&Vector2::new(2.0, 3.0));
/// assert!((a * x - Vector2::new(2.0, 3.0)).norm() < 1e-15);
/// assert!((f.inverse() * a - Matrix2::identity()).norm() < 1e-15);
/// assert!(SymFactor::new(&Matrix2::new(1.0, 1.0, 1.0, 1.0)).is_err()); // singular
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SymFactor<const N: usize> {
    /// Unit lower triangular factor (diagonal not stored).
    l: SMatrix<f64, N, N>,
    /// `D⁻¹`, block diagonal (1 × 1 and 2 × 2 blocks), stored densely on its band.
    d_inv: SMatrix<f64, N, N>,
    /// `perm[i]`: the original index of the `i`-th pivoted row.
    perm: [usize; N],
    /// Number of negative eigenvalues of `A`.
    negative: usize,
}

impl<const N: usize> SymFactor<N> {
    /// Factors the symmetric matrix `a` (both triangles are read; they must agree).
    ///
    /// # Errors
    /// [`FactorError::NonFinite`] for a non-finite entry, [`FactorError::Degenerate`] if a pivot
    /// is below `1e-13` times the largest entry (2 × 2 pivots: their determinant against its
    /// square), i.e. the matrix is singular to working precision.
    pub fn new(a: &SMatrix<f64, N, N>) -> Result<Self, FactorError> {
        if !all_finite_fold(a.as_slice()) {
            return Err(FactorError::NonFinite);
        }
        let alpha = (1.0 + 17f64.sqrt()) / 8.0;
        let scale = a.amax();
        let tiny = 1e-13 * scale;
        if let Some(f) = Self::without_pivoting(a, alpha, tiny) {
            return Ok(f);
        }
        let mut w = *a;
        let mut l = SMatrix::<f64, N, N>::zeros();
        let mut d_inv = SMatrix::<f64, N, N>::zeros();
        let mut perm: [usize; N] = std::array::from_fn(|i| i);
        let mut negative = 0;
        // symmetric swap of rows/columns i and j of the trailing matrix, rows of L's columns < k
        let swap = |w: &mut SMatrix<f64, N, N>,
                    l: &mut SMatrix<f64, N, N>,
                    perm: &mut [usize; N],
                    k: usize,
                    i: usize,
                    j: usize| {
            if i == j {
                return;
            }
            w.swap_rows(i, j);
            w.swap_columns(i, j);
            for c in 0..k {
                l.swap((i, c), (j, c));
            }
            perm.swap(i, j);
        };
        let mut k = 0;
        while k < N {
            let akk = w[(k, k)].abs();
            let (mut imax, mut colmax) = (k, 0.0f64);
            for i in (k + 1)..N {
                if w[(i, k)].abs() > colmax {
                    colmax = w[(i, k)].abs();
                    imax = i;
                }
            }
            if akk.max(colmax) <= tiny {
                return Err(FactorError::Degenerate { pivot: k });
            }
            let two_by_two = if akk >= alpha * colmax {
                false
            } else {
                let mut rowmax = 0.0f64;
                for j in k..N {
                    if j != imax {
                        rowmax = rowmax.max(w[(imax, j)].abs());
                    }
                }
                if akk * rowmax >= alpha * colmax * colmax {
                    false
                } else if w[(imax, imax)].abs() >= alpha * rowmax {
                    swap(&mut w, &mut l, &mut perm, k, k, imax);
                    false
                } else {
                    swap(&mut w, &mut l, &mut perm, k, k + 1, imax);
                    true
                }
            };
            if two_by_two {
                let (a11, a21, a22) = (w[(k, k)], w[(k + 1, k)], w[(k + 1, k + 1)]);
                let det = a11 * a22 - a21 * a21;
                if det.abs() <= tiny * scale {
                    return Err(FactorError::Degenerate { pivot: k });
                }
                negative += if det < 0.0 {
                    1
                } else if a11 + a22 < 0.0 {
                    2
                } else {
                    0
                };
                let (i11, i21, i22) = (a22 / det, -a21 / det, a11 / det);
                d_inv[(k, k)] = i11;
                d_inv[(k + 1, k)] = i21;
                d_inv[(k, k + 1)] = i21;
                d_inv[(k + 1, k + 1)] = i22;
                for i in (k + 2)..N {
                    let (wi1, wi2) = (w[(i, k)], w[(i, k + 1)]);
                    l[(i, k)] = wi1 * i11 + wi2 * i21;
                    l[(i, k + 1)] = wi1 * i21 + wi2 * i22;
                }
                for j in (k + 2)..N {
                    for i in j..N {
                        let s = l[(i, k)] * w[(j, k)] + l[(i, k + 1)] * w[(j, k + 1)];
                        w[(i, j)] -= s;
                        w[(j, i)] = w[(i, j)];
                    }
                }
                k += 2;
            } else {
                let d = w[(k, k)];
                if d.abs() <= tiny {
                    return Err(FactorError::Degenerate { pivot: k });
                }
                if d < 0.0 {
                    negative += 1;
                }
                let r = 1.0 / d;
                d_inv[(k, k)] = r;
                for i in (k + 1)..N {
                    l[(i, k)] = w[(i, k)] * r;
                }
                for j in (k + 1)..N {
                    for i in j..N {
                        w[(i, j)] -= l[(i, k)] * w[(j, k)];
                        w[(j, i)] = w[(i, j)];
                    }
                }
                k += 1;
            }
        }
        Ok(SymFactor {
            l,
            d_inv,
            perm,
            negative,
        })
    }

    /// The factorization when Bunch-Kaufman would not pivot at all: every pivot `dₖ` of the
    /// plain `L D Lᵀ` passes its 1 × 1 test `|dₖ| ≥ α max_{i>k} |a⁽ᵏ⁾ᵢₖ|` (and is above `tiny`),
    /// so the pivoted algorithm makes the same choices; `None` as soon as one fails. It reads
    /// the lower triangle only and keeps `lᵢₖ dₖ` to avoid re-multiplying, as
    /// [`SpdFactor::new`] does (diagonal metrics, e.g. Schwarzschild's, take this path).
    #[inline]
    fn without_pivoting(a: &SMatrix<f64, N, N>, alpha: f64, tiny: f64) -> Option<Self> {
        let mut l = SMatrix::<f64, N, N>::zeros();
        let mut d_inv = SMatrix::<f64, N, N>::zeros();
        let mut w = SMatrix::<f64, N, N>::zeros();
        let mut negative = 0;
        for j in 0..N {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= l[(j, k)] * w[(j, k)];
            }
            let mut colmax = 0.0f64;
            for i in (j + 1)..N {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= l[(i, k)] * w[(j, k)];
                }
                w[(i, j)] = s;
                colmax = colmax.max(s.abs());
            }
            // NaN fails both tests
            if !(d.abs() > tiny && d.abs() >= alpha * colmax) {
                return None;
            }
            if d < 0.0 {
                negative += 1;
            }
            let r = 1.0 / d;
            d_inv[(j, j)] = r;
            for i in (j + 1)..N {
                l[(i, j)] = w[(i, j)] * r;
            }
        }
        Some(SymFactor {
            l,
            d_inv,
            perm: std::array::from_fn(|i| i),
            negative,
        })
    }

    /// The number of negative eigenvalues of `A` (its index; `0` for a Riemannian metric, `1`
    /// for a Lorentzian one).
    pub fn negative(&self) -> usize {
        self.negative
    }

    /// Solves `A x = b`.
    #[inline]
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let l = &self.l;
        let mut y = SVector::<f64, N>::from_fn(|i, _| b[self.perm[i]]);
        for i in 0..N {
            let mut s = y[i];
            for k in 0..i {
                s -= l[(i, k)] * y[k];
            }
            y[i] = s;
        }
        // D⁻¹ is tridiagonal (block diagonal with 1 × 1 and 2 × 2 blocks)
        let z = SVector::<f64, N>::from_fn(|i, _| {
            let mut s = self.d_inv[(i, i)] * y[i];
            if i > 0 {
                s += self.d_inv[(i, i - 1)] * y[i - 1];
            }
            if i + 1 < N {
                s += self.d_inv[(i, i + 1)] * y[i + 1];
            }
            s
        });
        let mut u = z;
        for i in (0..N).rev() {
            let mut s = u[i];
            for k in (i + 1)..N {
                s -= l[(k, i)] * u[k];
            }
            u[i] = s;
        }
        let mut x = SVector::<f64, N>::zeros();
        for i in 0..N {
            x[self.perm[i]] = u[i];
        }
        x
    }

    /// `A⁻¹ = Pᵀ L⁻ᵀ D⁻¹ L⁻¹ P`, symmetric (computed on one triangle and mirrored).
    #[inline]
    pub fn inverse(&self) -> SMatrix<f64, N, N> {
        let u = unit_lower_inverse(&self.l);
        // m = D⁻¹ u (D⁻¹ is tridiagonal)
        let m = SMatrix::<f64, N, N>::from_fn(|i, j| {
            let mut s = self.d_inv[(i, i)] * u[(i, j)];
            if i > 0 {
                s += self.d_inv[(i, i - 1)] * u[(i - 1, j)];
            }
            if i + 1 < N {
                s += self.d_inv[(i, i + 1)] * u[(i + 1, j)];
            }
            s
        });
        let mut inv = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            for i in 0..=j {
                // (uᵀ m)ᵢⱼ = Σ_k u_ki m_kj, u_ki = 0 for k < i
                let mut s = 0.0;
                for k in i..N {
                    s += u[(k, i)] * m[(k, j)];
                }
                let (a, b) = (self.perm[i], self.perm[j]);
                inv[(a, b)] = s;
                inv[(b, a)] = s;
            }
        }
        inv
    }
}

/// The factorization of a metric matrix: [`SpdFactor`] for a Riemannian metric (the fast
/// path), [`SymFactor`] for any other signature.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MetricFactor<const N: usize> {
    /// Positive definite: `A = L D Lᵀ` without pivoting.
    Spd(SpdFactor<N>),
    /// Indefinite: `P A Pᵀ = L D Lᵀ` with Bunch-Kaufman pivoting.
    Sym(SymFactor<N>),
}

impl<const N: usize> MetricFactor<N> {
    /// Solves `A x = b`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::scalar::{MetricFactor, SymFactor};
    /// use nalgebra::{Matrix2, Vector2};
    /// let f = MetricFactor::Sym(SymFactor::new(&Matrix2::new(-1.0, 0.0, 0.0, 1.0)).unwrap());
    /// assert_eq!(f.solve(&Vector2::new(2.0, 3.0)), Vector2::new(-2.0, 3.0));
    /// ```
    #[inline]
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        match self {
            MetricFactor::Spd(f) => f.solve(b),
            MetricFactor::Sym(f) => f.solve(b),
        }
    }

    /// `A⁻¹`.
    #[inline]
    pub fn inverse(&self) -> SMatrix<f64, N, N> {
        match self {
            MetricFactor::Spd(f) => f.inverse(),
            MetricFactor::Sym(f) => f.inverse(),
        }
    }

    /// The number of negative eigenvalues (`0` on the positive-definite path).
    pub fn negative(&self) -> usize {
        match self {
            MetricFactor::Spd(_) => 0,
            MetricFactor::Sym(f) => f.negative(),
        }
    }

    /// The lower Cholesky factor, for a positive-definite matrix only (`None` otherwise).
    pub fn cholesky(&self) -> Option<SMatrix<f64, N, N>> {
        match self {
            MetricFactor::Spd(f) => Some(f.cholesky()),
            MetricFactor::Sym(_) => None,
        }
    }

    /// Solves `A X = B` for `C` right-hand sides (the columns of `b`).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::scalar::{MetricFactor, SymFactor};
    /// use nalgebra::{Matrix2, Matrix2x3};
    /// let a = Matrix2::new(0.0, 1.0, 1.0, 0.0);
    /// let f = MetricFactor::Sym(SymFactor::new(&a).unwrap());
    /// let b = Matrix2x3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
    /// assert!((a * f.solve_columns(&b) - b).amax() < 1e-15);
    /// ```
    pub fn solve_columns<const C: usize>(&self, b: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        let mut x = *b;
        for c in 0..C {
            x.set_column(c, &self.solve(&b.column(c).into_owned()));
        }
        x
    }

    /// Solves `A x = b` where `A` and `b` carry derivatives (dual numbers of any order) and
    /// `self` factors the real part of `A`, of any signature: the derivatives of `A⁻¹ b` without
    /// a factorization on dual numbers.
    ///
    /// It is Newton's method on `A x = b` with the real part's inverse,
    /// `x ← x + A₀⁻¹ (b − A x)`, run `T::NDERIV + 1` times: each pass makes one more order of
    /// derivatives exact, because the error `e` maps to `−A₀⁻¹ (A − A₀) e` and `A − A₀` is
    /// nilpotent of that order (the way num-dual's implicit derivatives iterate).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::scalar::{MetricFactor, SymFactor};
    /// use nalgebra::{Matrix2, Vector2};
    /// use num_dual::Dual64;
    /// // A(s) = [[−1, s], [s, 1]], b = (1, 0): x(s) = (−1, s) / (1 + s²), x'(0) = (0, 1)
    /// let a = Matrix2::new(-1.0, 0.0, 0.0, 1.0).map(Dual64::from)
    ///     + Matrix2::new(0.0, 1.0, 1.0, 0.0).map(|x| Dual64::new(0.0, x));
    /// let f = MetricFactor::Sym(SymFactor::new(&a.map(|x| x.re)).unwrap());
    /// let x = f.solve_generic(&a, &Vector2::new(1.0, 0.0).map(Dual64::from));
    /// assert_eq!((x[0].re, x[1].re, x[0].eps, x[1].eps), (-1.0, 0.0, 0.0, 1.0));
    /// ```
    pub fn solve_generic<T: Real>(&self, a: &SMatrix<T, N, N>, b: &SVector<T, N>) -> SVector<T, N> {
        let inv = self.inverse().map(T::from);
        let mut x = SVector::<T, N>::zeros();
        for _ in 0..=T::NDERIV {
            x += inv * (b - a * x);
        }
        x
    }
}

/// The LU factorization with partial pivoting `P A = L U` of a general square `f64` matrix, for
/// any const size (nalgebra's own needs `DimMin` bounds that generic code cannot name): the
/// determinant, solves, and the reciprocal condition estimate used to detect singular Jacobians.
///
/// # Example
/// ```
/// use covariant_geom::scalar::Lu;
/// use nalgebra::{Matrix2, Vector2};
/// let a = Matrix2::new(0.0, 2.0, 1.0, 1.0);
/// let lu = Lu::new(&a);
/// assert!((lu.determinant() + 2.0).abs() < 1e-15);
/// let x = lu.solve(&Vector2::new(2.0, 3.0)).unwrap();
/// assert!((a * x - Vector2::new(2.0, 3.0)).norm() < 1e-15);
/// assert!(Lu::new(&Matrix2::new(1.0, 2.0, 2.0, 4.0)).solve(&Vector2::x()).is_none());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lu<const N: usize> {
    lu: SMatrix<f64, N, N>,
    perm: [usize; N],
    sign: f64,
}

impl<const N: usize> Lu<N> {
    /// Factors `a`.
    pub fn new(a: &SMatrix<f64, N, N>) -> Self {
        let mut lu = *a;
        let mut perm: [usize; N] = std::array::from_fn(|i| i);
        let mut sign = 1.0;
        for k in 0..N {
            let mut p = k;
            for i in (k + 1)..N {
                if lu[(i, k)].abs() > lu[(p, k)].abs() {
                    p = i;
                }
            }
            if p != k {
                lu.swap_rows(p, k);
                perm.swap(p, k);
                sign = -sign;
            }
            let d = lu[(k, k)];
            if d == 0.0 {
                continue;
            }
            for i in (k + 1)..N {
                let f = lu[(i, k)] / d;
                lu[(i, k)] = f;
                for j in (k + 1)..N {
                    lu[(i, j)] -= f * lu[(k, j)];
                }
            }
        }
        Lu { lu, perm, sign }
    }

    /// `det A`.
    pub fn determinant(&self) -> f64 {
        (0..N).fold(self.sign, |d, i| d * self.lu[(i, i)])
    }

    /// The smallest `|Uᵢᵢ|` over the largest: a cheap reciprocal condition estimate (`0` for a
    /// singular matrix).
    pub fn pivot_ratio(&self) -> f64 {
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for i in 0..N {
            lo = lo.min(self.lu[(i, i)].abs());
            hi = hi.max(self.lu[(i, i)].abs());
        }
        if hi > 0.0 { lo / hi } else { 0.0 }
    }

    /// Solves `A x = b`, or `None` if a pivot is zero or the result is not finite.
    pub fn solve(&self, b: &SVector<f64, N>) -> Option<SVector<f64, N>> {
        let mut x = SVector::<f64, N>::from_fn(|i, _| b[self.perm[i]]);
        for i in 0..N {
            for k in 0..i {
                x[i] -= self.lu[(i, k)] * x[k];
            }
        }
        for i in (0..N).rev() {
            for k in (i + 1)..N {
                x[i] -= self.lu[(i, k)] * x[k];
            }
            if self.lu[(i, i)] == 0.0 {
                return None;
            }
            x[i] /= self.lu[(i, i)];
        }
        all_finite_fold(x.as_slice()).then_some(x)
    }
}

/// The singular values of an `R × C` matrix (`C` of them, largest first), by one-sided Jacobi
/// (Hestenes) rotations of its columns until they are orthogonal to working precision; the
/// singular values are then the column norms. Small singular values come out to high relative
/// accuracy (unlike the square roots of the eigenvalues of `AᵀA`), which the detection of
/// conjugate points relies on.
///
/// # Example
/// ```
/// use covariant_geom::scalar::singular_values;
/// use nalgebra::Matrix2;
/// // AᵀA = [[25, 20], [20, 25]] has eigenvalues 45 and 5
/// let s = singular_values(&Matrix2::new(3.0, 0.0, 4.0, 5.0));
/// assert!((s[0] - 45f64.sqrt()).abs() < 1e-14 && (s[1] - 5f64.sqrt()).abs() < 1e-14);
/// ```
pub fn singular_values<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> SVector<f64, C> {
    let mut u = *a;
    for _sweep in 0..64 {
        let mut rotated = false;
        for p in 0..C {
            for q in (p + 1)..C {
                let (cp, cq) = (u.column(p), u.column(q));
                let (alpha, beta, gamma) = (cp.norm_squared(), cq.norm_squared(), cp.dot(&cq));
                if gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() || gamma == 0.0 {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + 1f64.hypot(zeta));
                let c = 1.0 / 1f64.hypot(t);
                let s = c * t;
                for i in 0..R {
                    let (x, y) = (u[(i, p)], u[(i, q)]);
                    u[(i, p)] = c * x - s * y;
                    u[(i, q)] = s * x + c * y;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let mut s = SVector::<f64, C>::from_fn(|j, _| u.column(j).norm());
    s.as_mut_slice()
        .sort_unstable_by(|x, y| y.partial_cmp(x).unwrap_or(std::cmp::Ordering::Equal));
    s
}

/// Whether every entry of a matrix is finite, without early exit (so that it vectorizes).
#[inline]
pub fn all_finite_fold(values: &[f64]) -> bool {
    values.iter().fold(true, |ok, x| ok & x.is_finite())
}

/// Whether every entry of a matrix is finite.
#[inline]
pub fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|x| x.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn cholesky_solves_and_differentiates() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let l = cholesky(&a).unwrap();
        let b = SVector::<f64, 3>::new(1.0, -2.0, 0.5);
        let x = cholesky_solve(&l, &b);
        assert!((a * x - b).norm() < 1e-14);
        // d/ds (A + s I)^{-1} b = -(A)^{-2} b at s = 0
        let ad = a.map(Dual64::from) + Matrix3::from_diagonal_element(Dual64::new(0.0, 1.0));
        let xd = cholesky_solve(&cholesky(&ad).unwrap(), &b.map(Dual64::from));
        let ainv = a.try_inverse().unwrap();
        let expect = -(ainv * ainv * b);
        for i in 0..3 {
            assert!((xd[i].eps - expect[i]).abs() < 1e-13);
        }
    }
}
