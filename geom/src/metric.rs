//! Riemannian metrics in a chart.
//!
//! A metric is one function, `q ↦ G(q)`, the symmetric positive-definite matrix `gᵢⱼ(q)` of the
//! metric in the chart's coordinate basis, written once, generic over the scalar. Every derived
//! quantity (Christoffel symbols, curvature, gradients, geodesics) differentiates it by AD.

use crate::chart::{SmoothMap, jacobian_generic};
use crate::error::GeomError;
use crate::scalar::{Real, SpdFactor, all_finite_fold};
use nalgebra::{SMatrix, SVector};

/// A Riemannian metric in a chart of an `N`-manifold.
///
/// Implement [`Metric::matrix`] generically over `T: Real`; use `scalar::c::<T>(x)` or
/// `T::from(x)` for constants. The provided methods evaluate it at `f64` points with checks.
///
/// # Example
/// ```
/// use covariant_geom::{Metric, Real};
/// use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
/// /// The round sphere of radius 1 in (colatitude, longitude).
/// struct Round;
/// impl Metric<2> for Round {
///     fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
///         let s = q[0].sin();
///         Matrix2::new(T::one(), T::zero(), T::zero(), s * s)
///     }
/// }
/// let g = Round.at(&Vector2::new(0.5, 0.0)).unwrap();
/// assert!((g[(1, 1)] - 0.5f64.sin().powi(2)).abs() < 1e-15);
/// // At the pole the matrix is singular: a typed error that names the point.
/// assert!(Round.at(&Vector2::new(0.0, 0.0)).is_err());
/// ```
pub trait Metric<const N: usize> {
    /// The metric matrix `G(q) = (gᵢⱼ(q))` in the chart's coordinate basis.
    fn matrix<T: Real>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N>;

    /// `G(q)` at an `f64` point, checked: finite, symmetric and positive definite, or an error
    /// naming `q`.
    fn at(&self, q: &SVector<f64, N>) -> Result<SMatrix<f64, N, N>, GeomError> {
        let g = self.matrix(q);
        check_spd(&g, q)?;
        Ok(g)
    }

    /// `G(q)` and its coordinate partial derivatives `∂ₗG(q)` (`partials[l] = ∂ₗG`), the first
    /// jet from which the Levi-Civita connection is built.
    ///
    /// The default differentiates [`Metric::matrix`] by `N` directional dual-number passes
    /// ([`crate::connection::metric_partials`]). A metric with structure may override it with an
    /// analytic form (the kinetic energy of a chain does); it must agree with the default, which
    /// [`crate::testing::check_metric`] checks.
    fn partials(&self, q: &SVector<f64, N>) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
        crate::connection::metric_partials(self, q)
    }

    /// `Γ(v, v)` at `q` (second kind), the quadratic term of the geodesic equation
    /// `q'' = −Γ(q', q')`, which [`crate::connection::Geodesic`] integrates.
    ///
    /// The default evaluates the connection ([`crate::LeviCivita::at`], the metric's first
    /// jet). A metric with structure may override it with a cheaper exact form (the kinetic
    /// energy of a chain uses the Newton-Euler recursion, `Γ(v, v) = M⁻¹ C(q, v) v`); it must
    /// agree with the default, which [`crate::testing::check_metric`] checks.
    ///
    /// # Errors
    /// A non-finite `v`, or the metric invalid at `q`.
    fn gamma_vv(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        check_velocity(q, v)?;
        Ok(crate::LeviCivita::at(self, q)?.gamma_vv(v))
    }

    /// `Ok` if `q` lies in the domain of the chart this metric is written in, else the
    /// [`GeomError::OutsideDomain`] naming the coordinate. The integrators of geodesics stop
    /// with an error where the solution leaves the domain. The default accepts every point; a
    /// metric that is also a [`crate::Chart`] overrides it with [`crate::Chart::check_point`].
    fn check_domain(&self, q: &SVector<f64, N>) -> Result<(), GeomError> {
        let _ = q;
        Ok(())
    }

    /// `G(q)` and its lower Cholesky factor `L` (`G = L Lᵀ`), checked as [`Metric::at`].
    fn factor(
        &self,
        q: &SVector<f64, N>,
    ) -> Result<(SMatrix<f64, N, N>, SMatrix<f64, N, N>), GeomError> {
        let g = self.matrix(q);
        let l = check_spd(&g, q)?;
        Ok((g, l))
    }

    /// The inner product `g_q(u, w) = uᵀ G(q) w`.
    fn inner(&self, q: &SVector<f64, N>, u: &SVector<f64, N>, w: &SVector<f64, N>) -> f64 {
        (self.matrix(q) * w).dot(u)
    }

    /// The norm `|v|_g = sqrt(g_q(v, v))`.
    fn norm(&self, q: &SVector<f64, N>, v: &SVector<f64, N>) -> f64 {
        self.inner(q, v, v).max(0.0).sqrt()
    }
}

/// A typed error if the velocity `v` at `q` is not finite.
pub fn check_velocity<const N: usize>(
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
) -> Result<(), GeomError> {
    if all_finite_fold(v.as_slice()) {
        Ok(())
    } else {
        Err(GeomError::NonFinite {
            what: "velocity",
            q: q.iter().copied().collect(),
        })
    }
}

/// Checks that `g` (the metric at `q`) is finite, symmetric and positive definite, and returns
/// its lower Cholesky factor `L` (`g = L Lᵀ`).
pub fn check_spd<const N: usize>(
    g: &SMatrix<f64, N, N>,
    q: &SVector<f64, N>,
) -> Result<SMatrix<f64, N, N>, GeomError> {
    check_spd_factor(g, q).map(|f| f.cholesky())
}

/// [`check_spd`], returning the factorization with reciprocal pivots ([`SpdFactor`]) for
/// division-free solves.
///
/// Symmetry is checked against the largest diagonal entry: a positive-definite matrix has
/// `|gᵢⱼ| ≤ max_k g_kk`, and a matrix that is not positive definite fails the factorization.
#[inline]
pub fn check_spd_factor<const N: usize>(
    g: &SMatrix<f64, N, N>,
    q: &SVector<f64, N>,
) -> Result<SpdFactor<N>, GeomError> {
    if !all_finite_fold(g.as_slice()) {
        return Err(invalid_metric(q.as_slice(), None, true));
    }
    let mut scale = f64::MIN_POSITIVE;
    let mut asym = 0.0f64;
    for i in 0..N {
        scale = scale.max(g[(i, i)].abs());
        for j in 0..i {
            asym = asym.max((g[(i, j)] - g[(j, i)]).abs());
        }
    }
    if asym > 1e-10 * scale {
        return Err(invalid_metric(q.as_slice(), None, false));
    }
    SpdFactor::new(g).map_err(|k| invalid_metric(q.as_slice(), Some(k), false))
}

/// The error of an invalid metric at `q` (kept out of line: the checks are on hot paths).
#[cold]
#[inline(never)]
fn invalid_metric(q: &[f64], pivot: Option<usize>, non_finite: bool) -> GeomError {
    if non_finite {
        GeomError::NonFinite {
            what: "metric matrix",
            q: q.to_vec(),
        }
    } else {
        GeomError::NotPositiveDefinite {
            q: q.to_vec(),
            pivot,
        }
    }
}

/// The flat metric `G = I` of Euclidean space in Cartesian coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Flat;

impl<const N: usize> Metric<N> for Flat {
    #[inline]
    fn matrix<T: Real>(&self, _q: &SVector<T, N>) -> SMatrix<T, N, N> {
        SMatrix::identity()
    }
}

/// The pullback `F*h` of a metric `h` on `Rᴹ` (or on a chart of an `M`-manifold) by a smooth
/// map `F: Rᴺ ⊇ U → Rᴹ`: `G(q) = DF(q)ᵀ H(F(q)) DF(q)`.
///
/// With `h` = [`Flat`] this is the metric induced by an immersion into Euclidean space, e.g. the
/// torus or sphere embedded in R³. With `F` a chart change it expresses a metric in another
/// chart. `DF` is computed by AD at the caller's scalar type, so the pullback can itself be
/// differentiated (Christoffel symbols need `∂G`, curvature `∂²G`).
///
/// A non-immersive point (where `DF` loses rank) gives a degenerate `G`, reported by
/// [`Metric::at`] as [`GeomError::NotPositiveDefinite`].
///
/// # Example
/// ```
/// use covariant_geom::{Metric, Real, SmoothMap, metric::Pullback};
/// use nalgebra::{SVector, Vector2, Vector3};
/// /// The unit sphere in (colatitude, longitude), embedded in R³.
/// struct Sphere;
/// impl SmoothMap<2, 3> for Sphere {
///     fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 3> {
///         Vector3::new(q[0].sin() * q[1].cos(), q[0].sin() * q[1].sin(), q[0].cos())
///     }
/// }
/// let g = Pullback::induced(Sphere).at(&Vector2::new(0.7, 0.1)).unwrap();
/// assert!((g[(1, 1)] - 0.7f64.sin().powi(2)).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Pullback<F, const M: usize, H = Flat> {
    /// The map.
    pub map: F,
    /// The metric on the target.
    pub target: H,
}

impl<F, const M: usize> Pullback<F, M, Flat> {
    /// The metric induced on `Rᴺ` by an immersion `F` into Euclidean `Rᴹ`: `G = DFᵀ DF`.
    pub fn induced(map: F) -> Self {
        Pullback { map, target: Flat }
    }
}

impl<F, H, const M: usize> Pullback<F, M, H> {
    /// The pullback of the metric `target` by `map`.
    pub fn new(map: F, target: H) -> Self {
        Pullback { map, target }
    }
}

impl<F, H, const N: usize, const M: usize> Metric<N> for Pullback<F, M, H>
where
    F: SmoothMap<N, M>,
    H: Metric<M>,
{
    fn matrix<T: Real>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        let (y, j) = jacobian_generic(&self.map, q);
        j.transpose() * self.target.matrix(&y) * j
    }
}

/// The product metric `g₁ ⊕ g₂` on `M₁ × M₂`: block-diagonal `diag(G₁(q₁), G₂(q₂))`, with
/// `q = (q₁, q₂)`, `q₁ ∈ R^{N1}`, `q₂ ∈ R^{N2}` and `N = N1 + N2` (checked at compile time).
///
/// # Example
/// ```
/// use covariant_geom::{Metric, metric::{Flat, Product}};
/// use nalgebra::Vector3;
/// let g = Product::<_, _, 1, 2>::new(Flat, Flat);
/// let m = Metric::<3>::at(&g, &Vector3::new(1.0, 2.0, 3.0)).unwrap();
/// assert_eq!(m, nalgebra::Matrix3::identity());
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Product<A, B, const N1: usize, const N2: usize> {
    /// The first factor.
    pub first: A,
    /// The second factor.
    pub second: B,
}

impl<A, B, const N1: usize, const N2: usize> Product<A, B, N1, N2> {
    /// The product of two metrics.
    pub fn new(first: A, second: B) -> Self {
        Product { first, second }
    }
}

impl<A, B, const N1: usize, const N2: usize, const N: usize> Metric<N> for Product<A, B, N1, N2>
where
    A: Metric<N1>,
    B: Metric<N2>,
{
    fn matrix<T: Real>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        const { assert!(N1 + N2 == N, "product metric: N1 + N2 must equal N") };
        let q1 = SVector::<T, N1>::from_fn(|i, _| q[i]);
        let q2 = SVector::<T, N2>::from_fn(|i, _| q[N1 + i]);
        let g1 = self.first.matrix(&q1);
        let g2 = self.second.matrix(&q2);
        let mut g = SMatrix::<T, N, N>::zeros();
        g.fixed_view_mut::<N1, N1>(0, 0).copy_from(&g1);
        g.fixed_view_mut::<N2, N2>(N1, N1).copy_from(&g2);
        g
    }
}

/// Defines a metric inline from a closure-like body, generic over the scalar.
///
/// Rust closures cannot be generic, so this macro writes the `impl Metric` for you: name the
/// scalar type and the dimension, list the `Copy` values the body captures, and give the body.
///
/// # Example
/// ```
/// use covariant_geom::{Metric, metric_fn};
/// use nalgebra::{Matrix2, Vector2};
/// let (big_r, r) = (2.0, 1.0);
/// // The embedded torus, metric diag((R + r cos v)², r²).
/// let torus = metric_fn!(<T, 2> [big_r: f64, r: f64] |q| {
///     let w = T::from(big_r) + T::from(r) * q[1].cos();
///     Matrix2::new(w * w, T::zero(), T::zero(), T::from(r * r))
/// });
/// let g = torus.at(&Vector2::new(0.3, 0.0)).unwrap();
/// assert!((g[(0, 0)] - 9.0).abs() < 1e-14);
/// ```
#[macro_export]
macro_rules! metric_fn {
    (<$t:ident, $n:literal> [$($cap:ident : $cty:ty),* $(,)?] |$q:ident| $body:expr) => {{
        #[derive(Clone, Copy, Debug)]
        #[allow(non_camel_case_types)]
        struct __CovariantMetricFn { $($cap: $cty),* }
        impl $crate::Metric<$n> for __CovariantMetricFn {
            #[allow(unused_variables)]
            fn matrix<$t: $crate::Real>(
                &self,
                $q: &::nalgebra::SVector<$t, $n>,
            ) -> ::nalgebra::SMatrix<$t, $n, $n> {
                $(let $cap: $cty = self.$cap;)*
                $body
            }
        }
        __CovariantMetricFn { $($cap),* }
    }};
}
