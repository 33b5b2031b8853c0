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
