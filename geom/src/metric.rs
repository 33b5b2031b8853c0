//! Metrics in a chart, of any signature.
//!
//! A metric is one function, `q ↦ G(q)`, the symmetric nondegenerate matrix `gᵢⱼ(q)` of the
//! metric in the chart's coordinate basis, written once, generic over the scalar. Every derived
//! quantity (Christoffel symbols, curvature, gradients, geodesics) differentiates it by AD.
//!
//! A metric declares its [`Signature`] ([`Metric::SIGNATURE`], Riemannian by default). The
//! first and second jets of the metric (`G`, `∂G`, `∂²G`) are computed here
//! ([`metric_partials`], [`metric_second_jet`]) together with the tensor-free contraction
//! `Γ(v, v)` from the first jet ([`gamma_vv_lowered`]); the connection, curvature and Jacobi
//! fields are built on them, so the dependency runs one way: `connection → metric`.

use crate::chart::{SmoothMap, jacobian_generic};
use crate::error::GeomError;
use crate::scalar::{
    FactorError, MetricFactor, Real, SpdFactor, SymFactor, all_finite_fold, directional, seeded,
};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, Dual64};
use std::fmt;

/// The signature of a metric: how many of its eigenvalues are negative (its index `s`); the
/// other `N − s` are positive. Riemannian metrics have `s = 0`, Lorentzian ones `s = 1` (the
/// "mostly plus" convention `(−, +, …, +)` used throughout: timelike vectors have `g(v, v) < 0`).
///
/// # Example
/// ```
/// use covariant_geom::metric::Signature;
/// assert!(Signature::RIEMANNIAN.is_riemannian());
/// assert_eq!(Signature::LORENTZIAN.negative, 1);
/// assert_eq!(Signature::LORENTZIAN.to_string(), "(1 negative)");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Signature {
    /// The number of negative eigenvalues of `G`.
    pub negative: usize,
}

impl Signature {
    /// Positive definite.
    pub const RIEMANNIAN: Signature = Signature { negative: 0 };
    /// One negative direction (time), `(−, +, …, +)`.
    pub const LORENTZIAN: Signature = Signature { negative: 1 };

    /// Whether there are no negative directions.
    pub const fn is_riemannian(self) -> bool {
        self.negative == 0
    }
}

impl fmt::Display for Signature {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({} negative)", self.negative)
    }
}

/// The causal character of a tangent vector of a metric with negative directions, by the sign
/// of `g(v, v)` (mostly-plus convention): timelike `< 0`, null `= 0`, spacelike `> 0`. A
/// geodesic keeps the character of its velocity (`g(c', c')` is constant along it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CausalCharacter {
    /// `g(v, v) < 0`: the worldline of a massive particle, parametrized by proper time when
    /// `g(v, v) = −1`.
    Timelike,
    /// `g(v, v) = 0` (to the tolerance given), `v ≠ 0`: a light ray.
    Null,
    /// `g(v, v) > 0` (every nonzero vector of a Riemannian metric).
    Spacelike,
}

impl CausalCharacter {
    /// The character of a vector with squared norm `gvv = g(v, v)`, treating
    /// `|gvv| ≤ tol · |v|²_e` as null (`|v|_e` the coordinate Euclidean norm, which sets the
    /// scale).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::metric::CausalCharacter;
    /// assert_eq!(CausalCharacter::of(-1.0, 1.0, 1e-12), CausalCharacter::Timelike);
    /// assert_eq!(CausalCharacter::of(1e-15, 2.0, 1e-12), CausalCharacter::Null);
    /// ```
    pub fn of(gvv: f64, coordinate_norm2: f64, tol: f64) -> CausalCharacter {
        if gvv.abs() <= tol * coordinate_norm2 {
            CausalCharacter::Null
        } else if gvv < 0.0 {
            CausalCharacter::Timelike
        } else {
            CausalCharacter::Spacelike
        }
    }
}

/// A metric (Riemannian by default, any signature if declared) in a chart of an `N`-manifold.
///
/// Implement [`Metric::matrix`] generically over `T: Real`; use `scalar::c::<T>(x)` or
/// `T::from(x)` for constants. The provided methods evaluate it at `f64` points with checks.
/// A metric with negative directions (general relativity's Lorentzian metrics) overrides
/// [`Metric::SIGNATURE`]; its matrix is then factored by a pivoted symmetric indefinite
/// `L D Lᵀ` ([`SymFactor`]) and its inertia checked against the declaration.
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
    /// The declared signature (number of negative eigenvalues of `G`): Riemannian unless
    /// overridden.
    const SIGNATURE: Signature = Signature::RIEMANNIAN;

    /// The metric matrix `G(q) = (gᵢⱼ(q))` in the chart's coordinate basis.
    fn matrix<T: Real>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N>;

    /// `G(q)` at an `f64` point, checked: finite, symmetric, nondegenerate and of the declared
    /// signature (positive definite for a Riemannian metric), or an error naming `q`.
    fn at(&self, q: &SVector<f64, N>) -> Result<SMatrix<f64, N, N>, GeomError> {
        let g = self.matrix(q);
        check_metric_factor(&g, q, Self::SIGNATURE)?;
        Ok(g)
    }

    /// `G(q)` and its coordinate partial derivatives `∂ₗG(q)` (`partials[l] = ∂ₗG`), the first
    /// jet from which the Levi-Civita connection is built.
    ///
    /// The default differentiates [`Metric::matrix`] by `N` directional dual-number passes
    /// ([`metric_partials`]). A metric with structure may override it with an
    /// analytic form (the kinetic energy of a chain does); it must agree with the default, which
    /// [`crate::testing::check_metric`] checks.
    #[inline]
    fn partials(&self, q: &SVector<f64, N>) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
        metric_partials(self, q)
    }

    /// `Γ(v, v)` at `q` (second kind), the quadratic term of the geodesic equation
    /// `q'' = −Γ(q', q')`, which [`crate::connection::Geodesic`] integrates.
    ///
    /// The default evaluates the metric's first jet ([`Metric::partials`]), factors `G` and
    /// contracts ([`gamma_vv_lowered`]), as [`crate::LeviCivita::gamma_vv`] does. A metric with structure may override it with a cheaper exact form (the kinetic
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
        let (g, dg) = self.partials(q);
        if Self::SIGNATURE.is_riemannian() {
            // the positive-definite factor directly, without the enum of every signature
            let factor = check_spd_jet(q, &g, &dg)?;
            return Ok(factor.solve(&gamma_vv_lowered(&dg, v)));
        }
        let factor = check_jet(q, &g, &dg, Self::SIGNATURE)?;
        Ok(factor.solve(&gamma_vv_lowered(&dg, v)))
    }

    /// `Ok` if `q` lies in the domain of the chart this metric is written in, else the
    /// [`GeomError::OutsideDomain`] naming the coordinate. The integrators of geodesics stop
    /// with an error where the solution leaves the domain. The default accepts every point; a
    /// metric that is also a [`crate::Chart`] overrides it with [`crate::Chart::check_point`].
    fn check_domain(&self, q: &SVector<f64, N>) -> Result<(), GeomError> {
        let _ = q;
        Ok(())
    }

    /// The Riemannian logarithm `log_q(p)` in closed form, where the space has one: `Some` of
    /// the initial velocity of the minimizing geodesic from `q` to the point `p` (any
    /// representative of it in angle coordinates), or of the error where it is not unique or
    /// `q` or `p` lies outside the chart. [`crate::log::log`] and [`crate::log::distance`] take
    /// it when it is `Some`; the default `None` sends them to the shooting solver
    /// ([`crate::log::shooting_log`]). The built-in spaces with a closed form
    /// (`Euclidean`, `FlatTorus`, `Circle`, `PoincareHalfPlane`, `SphereSpherical`) override it;
    /// see the notation page for the domain of each.
    fn closed_form_log(
        &self,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Option<Result<SVector<f64, N>, GeomError>> {
        let _ = (q, p);
        None
    }

    /// `G(q)` and its factorization, checked as [`Metric::at`]: [`MetricFactor::Spd`] for a
    /// Riemannian metric, the pivoted symmetric indefinite [`MetricFactor::Sym`] for any other
    /// declared signature. Solve with [`MetricFactor::solve`]; the Cholesky factor of a
    /// Riemannian metric is [`MetricFactor::cholesky`].
    ///
    /// # Example
    /// ```
    /// use covariant_geom::{Metric, spaces::Minkowski};
    /// use nalgebra::Vector4;
    /// let (g, f) = Minkowski::<4>.factor(&Vector4::zeros()).unwrap();
    /// assert_eq!(f.negative(), 1);
    /// let x = f.solve(&Vector4::new(1.0, 2.0, 3.0, 4.0));
    /// assert_eq!(g * x, Vector4::new(1.0, 2.0, 3.0, 4.0));
    /// assert!(f.cholesky().is_none()); // an indefinite metric has no Cholesky factor
    /// ```
    ///
    /// # Errors
    /// As [`Metric::at`].
    fn factor(
        &self,
        q: &SVector<f64, N>,
    ) -> Result<(SMatrix<f64, N, N>, MetricFactor<N>), GeomError> {
        let g = self.matrix(q);
        let factor = check_metric_factor(&g, q, Self::SIGNATURE)?;
        Ok((g, factor))
    }

    /// The inner product `g_q(u, w) = uᵀ G(q) w`.
    fn inner(&self, q: &SVector<f64, N>, u: &SVector<f64, N>, w: &SVector<f64, N>) -> f64 {
        (self.matrix(q) * w).dot(u)
    }

    /// The norm `|v|_g = sqrt(|g_q(v, v)|)`.
    ///
    /// For a Riemannian metric this is the length of `v`. For a metric with negative
    /// directions it is the magnitude only: proper time per unit parameter for a timelike `v`,
    /// proper length for a spacelike one, `0` for a null one; the sign of `g(v, v)` is given by
    /// [`Metric::causal_character`].
    fn norm(&self, q: &SVector<f64, N>, v: &SVector<f64, N>) -> f64 {
        self.inner(q, v, v).abs().sqrt()
    }

    /// The causal character of `v` at `q` (timelike, null or spacelike by the sign of
    /// `g(v, v)`, null within `tol · |v|²` of zero, `|v|` the coordinate norm). Every nonzero
    /// vector of a Riemannian metric is spacelike.
    fn causal_character(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
        tol: f64,
    ) -> CausalCharacter {
        CausalCharacter::of(self.inner(q, v, v), v.norm_squared(), tol)
    }
}

/// `G(q)` and its partials `∂ₗG(q)` (the default of [`Metric::partials`]): the first jet of
/// the user's metric by forward-mode AD.
///
/// Up to [`VECTOR_JET_MAX_N`] coordinates it is one pass of `N`-vector duals (`DualSVec64<N>`):
/// every elementary function (`sin`, `cos`, `exp`, ...) of the metric is evaluated once, its
/// derivative carried along all `N` directions at once. Above, it is `N` directional passes of
/// `Dual64` ([`metric_partials_directional`]), whose working set does not grow as `N²` per
/// entry.
///
/// # Example
/// ```
/// use covariant_geom::{metric::metric_partials, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// let (g, dg) = metric_partials(&SphereSpherical::unit(), &Vector2::new(0.5, 0.0));
/// assert!((g[(1, 1)] - 0.5f64.sin().powi(2)).abs() < 1e-15);
/// assert!((dg[0][(1, 1)] - (1.0f64).sin()).abs() < 1e-15); // ∂θ sin²θ = sin 2θ
/// ```
#[inline]
pub fn metric_partials<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
    if N <= VECTOR_JET_MAX_N {
        metric_partials_vector(metric, q)
    } else {
        metric_partials_directional(metric, q)
    }
}

/// The largest dimension at which [`metric_partials`] takes one pass of `N`-vector duals
/// instead of `N` passes of `Dual64`.
pub const VECTOR_JET_MAX_N: usize = 8;

/// [`metric_partials`] by one pass of `N`-vector duals (`DualSVec64<N>`, coordinate `i` seeded
/// with the unit derivative `eᵢ`).
///
/// num-dual stores the derivative as an `Option` (`None` for a constant), so an entry of `G`
/// that does not depend on `q` has no derivative: its partials are zero.
#[inline]
pub fn metric_partials_vector<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
    let m = metric.matrix(&seeded(q));
    let mut g = SMatrix::<f64, N, N>::zeros();
    let mut dg = [SMatrix::<f64, N, N>::zeros(); N];
    for j in 0..N {
        for i in 0..N {
            let e = &m[(i, j)];
            g[(i, j)] = e.re;
            if let Some(d) = &e.eps.0 {
                for (l, dgl) in dg.iter_mut().enumerate() {
                    dgl[(i, j)] = d[l];
                }
            }
        }
    }
    (g, dg)
}

/// [`metric_partials`] by `N` directional passes of first-order duals (`Dual64`), one per
/// coordinate: `N` evaluations of every elementary function of the metric.
#[inline]
pub fn metric_partials_directional<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
    let mut g = SMatrix::zeros();
    let mut dg = [SMatrix::zeros(); N];
    for (l, dgl) in dg.iter_mut().enumerate() {
        let e = SVector::<f64, N>::from_fn(|i, _| if i == l { 1.0 } else { 0.0 });
        let m = metric.matrix(&directional(q, &e));
        g = m.map(|d: Dual64| d.re);
        *dgl = m.map(|d: Dual64| d.eps);
    }
    if N == 0 {
        g = metric.matrix(q);
    }
    (g, dg)
}

/// The second jet of the metric at `q`: `G`, `dg[l] = ∂ₗG` and `ddg[l][m] = ∂ₗ∂ₘG`, by one pass
/// of second-order vector duals (curvature and Jacobi fields are built on it). Fixed size, on
/// the stack.
///
/// # Example
/// ```
/// use covariant_geom::{metric::metric_second_jet, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// let (_, _, ddg) = metric_second_jet(&SphereSpherical::unit(), &Vector2::new(0.5, 0.0));
/// assert!((ddg[0][0][(1, 1)] - 2.0 * (1.0f64).cos()).abs() < 1e-14); // ∂²θ sin²θ = 2 cos 2θ
/// ```
#[allow(clippy::type_complexity)]
pub fn metric_second_jet<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
) -> (
    SMatrix<f64, N, N>,
    [SMatrix<f64, N, N>; N],
    [[SMatrix<f64, N, N>; N]; N],
) {
    let x: SVector<Dual2SVec64<N>, N> =
        SVector::from_fn(|i, _| Dual2SVec64::from_re(q[i]).derivative(i));
    let m = metric.matrix(&x);
    let g = m.map(|d| d.re);
    let mut dg = [SMatrix::<f64, N, N>::zeros(); N];
    let mut ddg = [[SMatrix::<f64, N, N>::zeros(); N]; N];
    for i in 0..N {
        for j in 0..N {
            let e = m[(i, j)];
            let grad = e.v1.unwrap_generic(U1, Const::<N>);
            let hess = e.v2.unwrap_generic(Const::<N>, Const::<N>);
            for l in 0..N {
                dg[l][(i, j)] = grad[l];
                for mm in 0..N {
                    ddg[l][mm][(i, j)] = hess[(l, mm)];
                }
            }
        }
    }
    (g, dg, ddg)
}

/// The first-kind contraction `Γₖ(v, w) = Γₖᵢⱼ vⁱ wʲ` from the first jet, without the tensor:
/// `½ [(D_v G) w + (D_w G) v − ∇(vᵀ G w)]`.
#[inline]
pub fn gamma_lowered<const N: usize>(
    dg: &[SMatrix<f64, N, N>; N],
    v: &SVector<f64, N>,
    w: &SVector<f64, N>,
) -> SVector<f64, N> {
    let mut dvg = SMatrix::<f64, N, N>::zeros();
    let mut dwg = SMatrix::<f64, N, N>::zeros();
    let mut grad = SVector::<f64, N>::zeros();
    for l in 0..N {
        dvg += dg[l] * v[l];
        dwg += dg[l] * w[l];
        grad[l] = (dg[l] * w).dot(v);
    }
    (dvg * w + dwg * v - grad) * 0.5
}

/// `Γₖ(v, v) = [(D_v G) v − ½ ∇(vᵀ G v)]ₖ` from the first jet: the lowered quadratic term of the
/// geodesic equation (`Γ(v, v) = G⁻¹ Γ♭(v, v)`).
#[inline]
pub fn gamma_vv_lowered<const N: usize>(
    dg: &[SMatrix<f64, N, N>; N],
    v: &SVector<f64, N>,
) -> SVector<f64, N> {
    let mut dvg = SMatrix::<f64, N, N>::zeros();
    let mut half_grad = SVector::<f64, N>::zeros();
    for l in 0..N {
        dvg += dg[l] * v[l];
        half_grad[l] = 0.5 * (dg[l] * v).dot(v);
    }
    dvg * v - half_grad
}

/// Checks a first jet `(G, ∂G)` at `q` (finite, `G` symmetric, nondegenerate, of signature
/// `signature`) and returns the factorization of `G`.
///
/// # Errors
/// As [`check_metric_factor`], or [`GeomError::NonFinite`] for a non-finite derivative.
#[inline(always)]
pub fn check_jet<const N: usize>(
    q: &SVector<f64, N>,
    g: &SMatrix<f64, N, N>,
    dg: &[SMatrix<f64, N, N>; N],
    signature: Signature,
) -> Result<MetricFactor<N>, GeomError> {
    if signature.is_riemannian() {
        return check_spd_jet(q, g, dg).map(MetricFactor::Spd);
    }
    let factor = check_metric_factor(g, q, signature)?;
    check_finite_derivative(q, dg)?;
    Ok(factor)
}

/// A typed error if a metric derivative at `q` is not finite.
///
/// The hot path is one sum: a sum of floating-point numbers is finite only if every term is
/// (a NaN or an infinity propagates; `+∞ + −∞` is NaN), so a finite sum of all `N³` entries
/// proves them finite. The converse fails only by overflow (finite entries whose sum exceeds
/// `f64::MAX`), so a non-finite sum is followed by the exact entry-wise test, off the hot
/// path: the error is raised exactly when an entry is NaN or infinite.
#[inline(always)]
fn check_finite_derivative<const N: usize>(
    q: &SVector<f64, N>,
    dg: &[SMatrix<f64, N, N>; N],
) -> Result<(), GeomError> {
    // the matrices added entry-wise first (vectorizable), then the N² entries of the sum
    let mut acc = SMatrix::<f64, N, N>::zeros();
    for m in dg {
        acc += m;
    }
    if acc.sum().is_finite() {
        return Ok(());
    }
    check_finite_derivative_exact(q, dg)
}

/// The exact entry-wise test behind [`check_finite_derivative`] (out of line: reached only
/// when the sum of the entries is not finite).
#[cold]
#[inline(never)]
fn check_finite_derivative_exact<const N: usize>(
    q: &SVector<f64, N>,
    dg: &[SMatrix<f64, N, N>; N],
) -> Result<(), GeomError> {
    if dg
        .iter()
        .fold(true, |ok, m| ok & all_finite_fold(m.as_slice()))
    {
        Ok(())
    } else {
        Err(non_finite_derivative(q.as_slice()))
    }
}

/// The error of a non-finite metric derivative at `q` (out of line: the checks are hot).
#[cold]
#[inline(never)]
fn non_finite_derivative(q: &[f64]) -> GeomError {
    GeomError::NonFinite {
        what: "metric derivative",
        q: q.to_vec(),
    }
}

/// Checks that `g` (the metric at `q`) is finite, symmetric, nondegenerate and of the declared
/// signature, and factors it: [`SpdFactor`] for a Riemannian signature (the fast path, errors
/// as [`check_spd_factor`]), the pivoted [`SymFactor`] otherwise.
///
/// # Example
/// ```
/// use covariant_geom::{GeomError, metric::{Signature, check_metric_factor}};
/// use nalgebra::{Matrix2, Vector2};
/// let q = Vector2::new(0.0, 0.0);
/// let f = check_metric_factor(&Matrix2::new(-1.0, 0.0, 0.0, 1.0), &q, Signature::LORENTZIAN).unwrap();
/// assert_eq!(f.negative(), 1);
/// // Declared Lorentzian, found Riemannian:
/// let e = check_metric_factor(&Matrix2::identity(), &q, Signature::LORENTZIAN).unwrap_err();
/// assert!(matches!(e, GeomError::WrongSignature { expected_negative: 1, found_negative: 0, .. }));
/// // Singular:
/// let e = check_metric_factor(&Matrix2::new(1.0, 1.0, 1.0, 1.0), &q, Signature::LORENTZIAN).unwrap_err();
/// assert!(matches!(e, GeomError::Degenerate { .. }));
/// ```
///
/// # Errors
/// [`GeomError::NonFinite`], [`GeomError::NotPositiveDefinite`] (Riemannian, or asymmetric),
/// [`GeomError::Degenerate`] or [`GeomError::WrongSignature`], naming `q`.
#[inline(always)]
pub fn check_metric_factor<const N: usize>(
    g: &SMatrix<f64, N, N>,
    q: &SVector<f64, N>,
    signature: Signature,
) -> Result<MetricFactor<N>, GeomError> {
    if signature.is_riemannian() {
        return check_spd_factor(g, q).map(MetricFactor::Spd);
    }
    // an indefinite matrix can have a zero diagonal: the scale is its largest entry
    let (_, asym) = diagonal_scale_and_asymmetry(g);
    if asym > 1e-10 * g.amax() {
        return Err(invalid_metric(q.as_slice(), None, false));
    }
    match SymFactor::new(g) {
        Ok(f) if f.negative() == signature.negative => Ok(MetricFactor::Sym(f)),
        Ok(f) => Err(GeomError::WrongSignature {
            q: q.iter().copied().collect(),
            expected_negative: signature.negative,
            found_negative: f.negative(),
        }),
        Err(FactorError::NonFinite) => Err(invalid_metric(q.as_slice(), None, true)),
        Err(FactorError::Degenerate { pivot }) => Err(GeomError::Degenerate {
            q: q.iter().copied().collect(),
            pivot,
        }),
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
#[inline(always)]
pub fn check_spd_factor<const N: usize>(
    g: &SMatrix<f64, N, N>,
    q: &SVector<f64, N>,
) -> Result<SpdFactor<N>, GeomError> {
    match spd_fast(g, 0.0) {
        Some(f) => Ok(f),
        None => check_spd_factor_exact(g, q),
    }
}

/// [`check_spd_factor`] of `G(q)` together with the finiteness of its derivatives `∂ₗG(q)`:
/// the checks of the first jet of a Riemannian metric ([`check_jet`] with
/// [`Signature::RIEMANNIAN`]).
///
/// The checks run inside the factorization (issue 11): the pivots are tested for sign (a NaN
/// pivot fails `d > 0`), and one comparison tests the finiteness of every pivot and of every
/// derivative at once (the sum of the positive pivots plus `0 · Σ ∂G`, which is finite only if
/// every term is, up to overflow). Only when it fails are the exact tests run, out of
/// line, to name what was wrong: [`GeomError::NonFinite`] for the metric matrix,
/// [`GeomError::NotPositiveDefinite`] (asymmetric: pivot `None`; not positive definite: the
/// failing pivot), or [`GeomError::NonFinite`] for a derivative, in that order.
///
/// # Errors
/// As above, naming `q`.
#[inline(always)]
pub fn check_spd_jet<const N: usize>(
    q: &SVector<f64, N>,
    g: &SMatrix<f64, N, N>,
    dg: &[SMatrix<f64, N, N>; N],
) -> Result<SpdFactor<N>, GeomError> {
    // the matrices added entry-wise first (vectorizable), then the N² entries of the sum
    let mut acc = SMatrix::<f64, N, N>::zeros();
    for m in dg {
        acc += m;
    }
    match spd_fast(g, acc.sum()) {
        Some(f) => Ok(f),
        // by value: the copies are made on the cold path only
        None => check_spd_jet_exact(q, *g, *dg),
    }
}

/// The fast test of [`check_spd_factor`] and [`check_spd_jet`]: the factor of `g` if its pivots
/// are positive and finite, `g` is symmetric (to `1e-10` of its largest diagonal entry) and
/// `extra` is finite; `None` if any of these fails, or (rarely) by overflow of the sum that
/// tests finiteness, which the exact path then clears.
///
/// One comparison tests finiteness: `evidence + 0 · extra < ∞`, with `evidence` the sum of the
/// positive pivots ([`SpdFactor::new_positive`]). A sum of positive numbers is finite only if
/// each is; `0 · extra` is `0` for a finite `extra` and NaN for an infinite or NaN one (NaN
/// fails the comparison). A non-finite entry of the lower triangle of `g` reaches a pivot (as
/// NaN or ±∞); one of the upper triangle fails the symmetry comparison.
#[inline(always)]
fn spd_fast<const N: usize>(g: &SMatrix<f64, N, N>, extra: f64) -> Option<SpdFactor<N>> {
    let (f, evidence) = SpdFactor::new_positive(g)?;
    let mut scale = f64::MIN_POSITIVE;
    for i in 0..N {
        scale = scale.max(g[(i, i)].abs());
    }
    let tol = 1e-10 * scale;
    let mut symmetric = true;
    for i in 0..N {
        for j in 0..i {
            symmetric &= (g[(i, j)] - g[(j, i)]).abs() <= tol;
        }
    }
    (symmetric & (evidence + 0.0 * extra < f64::INFINITY)).then_some(f)
}

/// The exact path of [`check_spd_factor`], in its order of precedence (non-finite,
/// asymmetric, not positive definite): the typed error, or the factor when the fast test failed
/// only by overflow of its finiteness sum (out of line, off the hot path).
#[cold]
#[inline(never)]
fn check_spd_factor_exact<const N: usize>(
    g: &SMatrix<f64, N, N>,
    q: &SVector<f64, N>,
) -> Result<SpdFactor<N>, GeomError> {
    if !all_finite_fold(g.as_slice()) {
        return Err(invalid_metric(q.as_slice(), None, true));
    }
    let (scale, asym) = diagonal_scale_and_asymmetry(g);
    if asym > 1e-10 * scale {
        return Err(invalid_metric(q.as_slice(), None, false));
    }
    SpdFactor::new(g).map_err(|k| invalid_metric(q.as_slice(), Some(k), false))
}

/// The exact path of [`check_spd_jet`] (out of line).
#[cold]
#[inline(never)]
fn check_spd_jet_exact<const N: usize>(
    q: &SVector<f64, N>,
    g: SMatrix<f64, N, N>,
    dg: [SMatrix<f64, N, N>; N],
) -> Result<SpdFactor<N>, GeomError> {
    let f = check_spd_factor_exact(&g, q)?;
    check_finite_derivative_exact(q, &dg)?;
    Ok(f)
}

/// `(max(max_i |gᵢᵢ|, MIN_POSITIVE), max_{i>j} |gᵢⱼ − gⱼᵢ|)`, in one pass.
#[inline]
fn diagonal_scale_and_asymmetry<const N: usize>(g: &SMatrix<f64, N, N>) -> (f64, f64) {
    let mut scale = f64::MIN_POSITIVE;
    let mut asym = 0.0f64;
    for i in 0..N {
        scale = scale.max(g[(i, i)].abs());
        for j in 0..i {
            asym = asym.max((g[(i, j)] - g[(j, i)]).abs());
        }
    }
    (scale, asym)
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
    /// The target's signature: right for a chart change (`N = M`, a local diffeomorphism) and
    /// for any immersion into a Riemannian target. The pullback of an indefinite metric by an
    /// immersion of lower dimension can have another signature (a spacelike slice of spacetime
    /// is Riemannian): wrap such a pullback in a type that declares its own.
    const SIGNATURE: Signature = H::SIGNATURE;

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
    /// The negative directions of both factors.
    const SIGNATURE: Signature = Signature {
        negative: A::SIGNATURE.negative + B::SIGNATURE.negative,
    };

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
