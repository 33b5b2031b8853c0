//! Calculus with the metric: gradients, covariant Hessians, inner products and the musical
//! isomorphisms between covectors (forces, torques) and vectors (accelerations).
//!
//! ```text
//! grad_g f = G⁻¹ df,                       df(X) = g(grad_g f, X),
//! Hess f(X, Y) = d²f(X, Y) − df(Γ(X, Y)),  (Hess f)ᵢⱼ = ∂ᵢ∂ⱼ f − Γᵏᵢⱼ ∂ₖ f.
//! ```

use crate::chart::{ScalarField, SmoothMap};
use crate::connection::LeviCivita;
use crate::error::GeomError;
use crate::metric::{Metric, check_metric_factor};
use crate::scalar::{Real, seeded, split_gradient, values};
use nalgebra::{SMatrix, SVector};

/// The Riemannian gradient `grad_g f(q) = G(q)⁻¹ df(q)`.
///
/// # Example
/// ```
/// use covariant_geom::{Real, ScalarField, calculus::gradient, spaces::PoincareHalfPlane};
/// use nalgebra::{SVector, Vector2};
/// struct Height;
/// impl ScalarField<2> for Height {
///     fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T { q[1] }
/// }
/// // On the half-plane G = I / y², so grad y = y² e_y.
/// let g = gradient(&PoincareHalfPlane, &Height, &Vector2::new(0.0, 2.0)).unwrap();
/// assert!((g - Vector2::new(0.0, 4.0)).norm() < 1e-14);
/// ```
///
/// # Errors
/// If the metric is not a valid metric of its declared signature at `q` (not finite, degenerate,
/// or of another signature).
pub fn gradient<G, F, const N: usize>(
    metric: &G,
    f: &F,
    q: &SVector<f64, N>,
) -> Result<SVector<f64, N>, GeomError>
where
    G: Metric<N> + ?Sized,
    F: ScalarField<N> + ?Sized,
{
    let factor = check_metric_factor(&metric.matrix(q), q, G::SIGNATURE)?;
    let (_, df) = f.differential(q);
    Ok(factor.solve(&df))
}

/// The covariant Hessian `(Hess f)ᵢⱼ = ∂ᵢ∂ⱼ f − Γᵏᵢⱼ ∂ₖ f`, a symmetric matrix whose
/// quadratic form is `Hess f(X, X)`. At a critical point it equals the coordinate Hessian.
///
/// # Errors
/// If the metric is not a valid metric of its declared signature at `q` (not finite, degenerate,
/// or of another signature).
pub fn hessian<G, F, const N: usize>(
    metric: &G,
    f: &F,
    q: &SVector<f64, N>,
) -> Result<SMatrix<f64, N, N>, GeomError>
where
    G: Metric<N> + ?Sized,
    F: ScalarField<N> + ?Sized,
{
    let lc = LeviCivita::at(metric, q)?;
    let (_, df, d2f) = f.hessian(q);
    let grad = lc.sharp(&df);
    let first = lc.christoffel_first();
    let mut h = d2f;
    for k in 0..N {
        h -= first[k] * grad[k];
    }
    // symmetrize the rounding
    Ok((h + h.transpose()) * 0.5)
}

/// The sharp map `ω ↦ G(q)⁻¹ ω`: the vector (e.g. acceleration) of a covector (e.g. torque).
/// The paper writes it `g♯` (Section 3: the real control `u ∈ T*M` acts by `ũ = g♯(u)`).
///
/// # Errors
/// If the metric is not a valid metric of its declared signature at `q` (not finite, degenerate,
/// or of another signature).
pub fn sharp<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    omega: &SVector<f64, N>,
) -> Result<SVector<f64, N>, GeomError> {
    let factor = check_metric_factor(&metric.matrix(q), q, G::SIGNATURE)?;
    Ok(factor.solve(omega))
}

/// The flat map `v ↦ G(q) v`: the covector of a vector.
///
/// # Errors
/// If the metric is not a valid metric of its declared signature at `q` (not finite, degenerate,
/// or of another signature).
pub fn flat<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
) -> Result<SVector<f64, N>, GeomError> {
    Ok(metric.at(q)? * v)
}

/// The gradient `grad_g f` of a scalar field as a vector field, itself generic over the scalar
/// (so it can be differentiated, e.g. `D_v grad_g Ψ` for the contact force of Theorem 3.3).
///
/// The inner differential is taken by nested dual numbers. `G⁻¹` is applied through the
/// factorization of the real part of `G` ([`MetricFactor`](crate::scalar::MetricFactor), for any nondegenerate signature:
/// Lorentzian metrics included), its derivatives by [`MetricFactor::solve_generic`](crate::scalar::MetricFactor::solve_generic). Where the
/// metric is not valid of its declared signature (degenerate, not finite, another signature) the
/// values are non-finite (NaN), which [`gradient`] and the checked callers turn into typed
/// errors.
///
/// # Example
/// ```
/// use covariant_geom::{Real, ScalarField, SmoothMap, calculus::GradientField, spaces::Minkowski};
/// use nalgebra::{SVector, Vector2};
/// struct Interval; // f = −t² + x², the squared interval from the origin
/// impl ScalarField<2> for Interval {
///     fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T { -q[0] * q[0] + q[1] * q[1] }
/// }
/// // grad f = η⁻¹ df = (2t, 2x): the position vector, doubled
/// let field = GradientField { metric: &Minkowski::<2>, f: &Interval };
/// assert_eq!(field.value(&Vector2::new(3.0, 1.0)), Vector2::new(6.0, 2.0));
/// ```
#[derive(Clone, Copy, Debug)]
pub struct GradientField<'a, G: ?Sized, F: ?Sized> {
    /// The metric.
    pub metric: &'a G,
    /// The function.
    pub f: &'a F,
}

impl<G, F, const N: usize> SmoothMap<N, N> for GradientField<'_, G, F>
where
    G: Metric<N> + ?Sized,
    F: ScalarField<N> + ?Sized,
{
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> SVector<T, N> {
        let (_, df) = split_gradient(self.f.eval(&seeded(q)));
        let g = self.metric.matrix(q);
        match check_metric_factor(&g.map(|x| x.re()), &values(q), G::SIGNATURE) {
            Ok(factor) => factor.solve_generic(&g, &df),
            Err(_) => SVector::from_element(T::from(f64::NAN)),
        }
    }
}
