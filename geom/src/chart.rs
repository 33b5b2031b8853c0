//! Charts: coordinate domains, angle wrapping, smooth maps between coordinate spaces and chart
//! changes (transition maps).
//!
//! A chart is described by the kind of each of its coordinates ([`Coordinate`]); the dimension is
//! the const generic `N`. Angle coordinates are periodic and wrap to `(-π, π]`, which is how the
//! circle S¹ and the torus Tⁿ (the configuration space of the paper's arm) are represented.
//!
//! Maps between coordinate spaces ([`SmoothMap`]) are written once, generic over the scalar; their
//! Jacobians come from automatic differentiation. A [`Transition`] is a chart change: it carries
//! points both ways, pushes vectors forward and pulls metrics back.

use crate::error::GeomError;
use crate::scalar::{Real, directional, seeded, split_gradient};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, Dual64};
use std::f64::consts::PI;

/// The kind of one coordinate of a chart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Coordinate {
    /// The whole real line.
    Line,
    /// The open interval `(lo, hi)`; either end may be infinite.
    Interval {
        /// Lower end (excluded).
        lo: f64,
        /// Upper end (excluded).
        hi: f64,
    },
    /// An angle: periodic with period 2π, canonical representative in `(-π, π]`.
    Angle,
}

impl Coordinate {
    /// The open half-line `(0, ∞)` (radii, heights).
    pub const POSITIVE: Coordinate = Coordinate::Interval {
        lo: 0.0,
        hi: f64::INFINITY,
    };

    /// Whether `x` is a valid value of this coordinate.
    pub fn contains(&self, x: f64) -> bool {
        match *self {
            Coordinate::Line | Coordinate::Angle => x.is_finite(),
            Coordinate::Interval { lo, hi } => x.is_finite() && x > lo && x < hi,
        }
    }
}

/// Wraps an angle to `(-π, π]`.
///
/// # Example
/// ```
/// use covariant_geom::chart::wrap_angle;
/// use std::f64::consts::PI;
/// assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
/// assert_eq!(wrap_angle(PI), PI);
/// assert_eq!(wrap_angle(-PI), PI);
/// ```
pub fn wrap_angle(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI; // in [-π, π)
    if y <= -PI { y + 2.0 * PI } else { y }
}

/// A coordinate chart of an `N`-dimensional manifold.
pub trait Chart<const N: usize> {
    /// A short human-readable name, used in errors.
    fn name(&self) -> &'static str;

    /// The kind of each coordinate; together they describe the chart's domain.
    fn coordinates(&self) -> [Coordinate; N];

    /// Whether `q` lies in the chart's domain.
    fn contains(&self, q: &SVector<f64, N>) -> bool {
        self.coordinates()
            .iter()
            .zip(q.iter())
            .all(|(c, &x)| c.contains(x))
    }

    /// `Ok` if `q` lies in the domain, otherwise an error naming the first bad coordinate.
    fn check_point(&self, q: &SVector<f64, N>) -> Result<(), GeomError> {
        for (i, (c, &x)) in self.coordinates().iter().zip(q.iter()).enumerate() {
            if !c.contains(x) {
                return Err(GeomError::OutsideDomain {
                    chart: self.name(),
                    coordinate: i,
                    q: q.iter().copied().collect(),
                });
            }
        }
        Ok(())
    }

    /// The canonical representative of `q`: angle coordinates wrapped to `(-π, π]`.
    fn wrap(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        let kinds = self.coordinates();
        SVector::from_fn(|i, _| match kinds[i] {
            Coordinate::Angle => wrap_angle(q[i]),
            _ => q[i],
        })
    }

    /// The coordinate difference `a - b`, with angle coordinates taken the short way round
    /// (each in `(-π, π]`).
    fn difference(&self, a: &SVector<f64, N>, b: &SVector<f64, N>) -> SVector<f64, N> {
        let kinds = self.coordinates();
        SVector::from_fn(|i, _| match kinds[i] {
            Coordinate::Angle => wrap_angle(a[i] - b[i]),
            _ => a[i] - b[i],
        })
    }
}

/// A smooth map `F: Rᴺ ⊇ U → Rᴹ` between coordinate spaces, written once, generic over the scalar.
///
/// Immersions, chart changes, tool maps and constraint functions are all `SmoothMap`s. The
/// provided methods differentiate [`SmoothMap::eval`] by forward-mode AD.
///
/// # Example
/// ```
/// use covariant_geom::{Real, SmoothMap};
/// use nalgebra::{SVector, Vector2};
/// struct Square;
/// impl SmoothMap<2, 2> for Square {
///     fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 2> {
///         Vector2::new(q[0] * q[0], q[0] * q[1])
///     }
/// }
/// let (y, j) = Square.jacobian(&Vector2::new(2.0, 3.0));
/// assert_eq!(y, Vector2::new(4.0, 6.0));
/// assert_eq!(j, nalgebra::Matrix2::new(4.0, 0.0, 3.0, 2.0));
/// ```
pub trait SmoothMap<const N: usize, const M: usize> {
    /// The map in coordinates.
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> SVector<T, M>;

    /// The value at an `f64` point.
    fn value(&self, q: &SVector<f64, N>) -> SVector<f64, M> {
        self.eval(q)
    }

    /// Value and Jacobian `DF(q)` (M × N), by one pass of vector duals.
    fn jacobian(&self, q: &SVector<f64, N>) -> (SVector<f64, M>, SMatrix<f64, M, N>) {
        let (y, j) = jacobian_generic(self, q);
        (y, j)
    }

    /// Value and push-forward `DF(q) v` of a tangent vector, by one directional pass.
    fn push_forward(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> (SVector<f64, M>, SVector<f64, M>) {
        let y = self.eval(&directional(q, v));
        (y.map(|d: Dual64| d.re), y.map(|d: Dual64| d.eps))
    }
}

/// Value and Jacobian of a smooth map at a point of any scalar type (so it nests inside another
/// differentiation, as a pullback metric needs).
pub fn jacobian_generic<F, T, const N: usize, const M: usize>(
    f: &F,
    q: &SVector<T, N>,
) -> (SVector<T, M>, SMatrix<T, M, N>)
where
    F: SmoothMap<N, M> + ?Sized,
    T: Real,
{
    let y = f.eval(&seeded(q));
    let mut j = SMatrix::<T, M, N>::zeros();
    let mut val = SVector::<T, M>::zeros();
    for r in 0..M {
        let (v, g) = split_gradient(y[r]);
        val[r] = v;
        j.set_row(r, &g.transpose());
    }
    (val, j)
}

/// A smooth real function `f: Rᴺ ⊇ U → R` on a chart, written once, generic over the scalar.
///
/// # Example
/// ```
/// use covariant_geom::{Real, ScalarField};
/// use nalgebra::{SVector, Vector2};
/// struct F;
/// impl ScalarField<2> for F {
///     fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T { q[0] * q[0] * q[1] }
/// }
/// let (f, df, h) = F.hessian(&Vector2::new(1.0, 2.0));
/// assert_eq!((f, df), (2.0, Vector2::new(4.0, 1.0)));
/// assert_eq!(h, nalgebra::Matrix2::new(4.0, 2.0, 2.0, 0.0));
/// ```
pub trait ScalarField<const N: usize> {
    /// The function in coordinates.
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T;

    /// The value at an `f64` point.
    fn value(&self, q: &SVector<f64, N>) -> f64 {
        self.eval(q)
    }

    /// Value and differential `df(q)` (components `∂ᵢf`), by one pass of vector duals.
    fn differential(&self, q: &SVector<f64, N>) -> (f64, SVector<f64, N>) {
        split_gradient(self.eval(&seeded(q)))
    }

    /// Value, differential and coordinate Hessian `∂ᵢ∂ⱼf`, by one pass of second-order duals.
    fn hessian(&self, q: &SVector<f64, N>) -> (f64, SVector<f64, N>, SMatrix<f64, N, N>) {
        let x: SVector<Dual2SVec64<N>, N> =
            SVector::from_fn(|i, _| Dual2SVec64::from_re(q[i]).derivative(i));
        let y = self.eval(&x);
        let g = y.v1.unwrap_generic(U1, Const::<N>).transpose();
        let h = y.v2.unwrap_generic(Const::<N>, Const::<N>);
        (y.re, g, h)
    }
}

/// A chart change `φ: A → B` between two charts of the same `N`-manifold, with its inverse.
///
/// The forward map is the [`SmoothMap`]; points are carried back by [`Transition::inverse`].
/// Vectors are pushed forward by the Jacobian, and metrics pulled back by
/// `G_A(q) = Dφ(q)ᵀ G_B(φ(q)) Dφ(q)` (see [`crate::metric::Pullback`] for the pulled-back
/// metric as a metric in its own right).
pub trait Transition<const N: usize>: SmoothMap<N, N> {
    /// The inverse map `φ⁻¹: B → A`.
    fn inverse<T: Real>(&self, p: &SVector<T, N>) -> SVector<T, N>;

    /// Pulls a metric matrix `g_b` given at `φ(q)` back to `q`: `Dφᵀ g_b Dφ`.
    fn pull_back(&self, q: &SVector<f64, N>, g_b: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
        let (_, j) = self.jacobian(q);
        j.transpose() * g_b * j
    }

    /// Carries a tangent vector `w` at `p = φ(q)` in chart B back to chart A: `Dφ(q)⁻¹ w`.
    fn pull_vector(&self, p: &SVector<f64, N>, w: &SVector<f64, N>) -> SVector<f64, N> {
        let y = self.inverse(&directional(p, w));
        y.map(|d: Dual64| d.eps)
    }
}

/// Value, Jacobian and the coordinate Hessians `∂ᵢ∂ⱼFᵃ` of every component of a smooth map,
/// by one pass of second-order vector duals.
pub fn second_jet<F, const N: usize, const M: usize>(
    f: &F,
    q: &SVector<f64, N>,
) -> (SVector<f64, M>, SMatrix<f64, M, N>, [SMatrix<f64, N, N>; M])
where
    F: SmoothMap<N, M> + ?Sized,
{
    let x: SVector<Dual2SVec64<N>, N> =
        SVector::from_fn(|i, _| Dual2SVec64::from_re(q[i]).derivative(i));
    let y = f.eval(&x);
    let val = y.map(|d| d.re);
    let mut jac = SMatrix::<f64, M, N>::zeros();
    let hess = std::array::from_fn(|a| {
        let d = y[a];
        jac.set_row(a, &d.v1.unwrap_generic(U1, Const::<N>));
        d.v2.unwrap_generic(Const::<N>, Const::<N>)
    });
    (val, jac, hess)
}
