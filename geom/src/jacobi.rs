//! Jacobi fields along geodesics, the differential of the exponential map and conjugate points.
//!
//! A Jacobi field is the variation field `J = ∂ₛ c_s` of a family of geodesics `c_s`; it solves
//! the Jacobi equation
//!
//! ```text
//! D²J/dt² + R(J, c′) c′ = 0
//! ```
//!
//! (the sign convention of the notation page). In a chart the same fields are the solutions of
//! the variational equations of the geodesic equation `q″ = a(q, q′) = −Γ(q)(q′, q′)`:
//!
//! ```text
//! δq″ = A_q δq + A_v δq′,   A_q = ∂a/∂q,   A_v = ∂a/∂q′ = −2 Γ(q′, ·),
//! ```
//!
//! whose coefficients come from the second jet of the metric
//! ([`crate::metric::metric_second_jet`]). Writing `a = −G⁻¹ b`, `b = Γ♭(v, v)`, the
//! derivative along `δq` is `δa = −G⁻¹ (δb + (D_{δq} G) a)`. The covariant derivative is
//! `DJ/dt = δq′ + Γ(c′, J)`.
//!
//! The geodesic is integrated by the adaptive method [`Method::adaptive`] picks for the
//! tolerance (DOP853 from `rtol ≤ 1e-7`, Dormand-Prince 5(4) above); the variational
//! equations ride along on the same steps, by classical RK4 with the coefficients taken on the
//! geodesic's dense output at the stage times ([`crate::integrate::Step::interpolate`]).
//! DOP853's own seventh-order dense output is accurate across its long steps (the quintic
//! Hermite interpolant was not: on the sphere of radius 2 at `rtol = 1e-10` the normal Jacobi
//! field's error grew past 1e-8 against `2 sin(t/2)`). With `J(0) = 0` and `DJ/dt(0) = w` the field at `t = 1` is the differential of
//! the exponential map: `J(1) = d(exp_q)_v · w`. A point `c(t)` is conjugate to `c(0)` where
//! such a field vanishes, i.e. where `det J(t) = 0` for the fields with `DJ/dt(0) = eᵢ`.

use crate::connection::Geodesic;
use crate::error::GeomError;
use crate::integrate::{IntegrateError, IntegrateOptions, Method, integrate_with};
use crate::metric::{
    Metric, check_metric_factor, gamma_lowered, gamma_vv_lowered, metric_second_jet,
};
use crate::scalar::singular_values;
use nalgebra::{SMatrix, SVector};

/// The geodesic acceleration `a(q, v) = −Γ(q)(v, v)` and its derivatives
/// `A_q = ∂a/∂q` and `A_v = ∂a/∂v`, the coefficients of the variational (Jacobi) equations.
///
/// # Example
/// ```
/// use covariant_geom::{jacobi::linearized_geodesic, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// // Along the equator of the unit sphere, θ'' = sin θ cos θ φ'² gives ∂θ''/∂θ = cos 2θ φ'² = −1.
/// let (a, aq, _) = linearized_geodesic(&SphereSpherical::unit(),
///     &Vector2::new(std::f64::consts::FRAC_PI_2, 0.0), &Vector2::new(0.0, 1.0)).unwrap();
/// assert!(a.norm() < 1e-15);
/// assert!((aq[(0, 0)] + 1.0).abs() < 1e-14);
/// ```
///
/// # Errors
/// If the metric is not valid (of its declared signature) at `q`.
#[allow(clippy::type_complexity)]
pub fn linearized_geodesic<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>, SMatrix<f64, N, N>), GeomError> {
    let (g, dg, ddg) = metric_second_jet(metric, q);
    let factor = check_metric_factor(&g, q, G::SIGNATURE)?;
    let a = -factor.solve(&gamma_vv_lowered(&dg, v));
    let mut aq = SMatrix::<f64, N, N>::zeros();
    let mut av = SMatrix::<f64, N, N>::zeros();
    for m in 0..N {
        // δb along e_m: the derivative of Γ♭(v, v) = (D_v G) v − ½ ∇(vᵀ G v) in q_m
        let db = gamma_vv_lowered(&ddg[m], v);
        let col = -factor.solve(&(db + dg[m] * a));
        aq.set_column(m, &col);
        let mut e = SVector::<f64, N>::zeros();
        e[m] = 1.0;
        let colv = -factor.solve(&(gamma_lowered(&dg, v, &e) * 2.0));
        av.set_column(m, &colv);
    }
    // one pass without early exit over the few entries (a chained iterator with
    // short-circuiting cost about a fifth of the whole linearization here)
    let finite = |m: &[f64]| m.iter().fold(true, |ok, x| ok & x.is_finite());
    if !(finite(a.as_slice()) & finite(aq.as_slice()) & finite(av.as_slice())) {
        return Err(GeomError::NonFinite {
            what: "linearized geodesic equation",
            q: q.iter().copied().collect(),
        });
    }
    Ok((a, aq, av))
}

/// `K` Jacobi fields along a geodesic, sampled at the RK4 steps of the variational equations
/// (the geodesic there from its Hermite interpolant): positions
/// `J(tᵢ)` and coordinate derivatives `δq′(tᵢ)` as `N × K` matrices (one field per column).
#[derive(Clone, Debug, Default)]
pub struct JacobiFields<const N: usize, const K: usize> {
    /// Sample times `0 = t₀ < … < t₁`.
    pub t: Vec<f64>,
    /// The geodesic `c(tᵢ)`.
    pub q: Vec<SVector<f64, N>>,
    /// Its velocity `c′(tᵢ)`.
    pub v: Vec<SVector<f64, N>>,
    /// The fields `J(tᵢ)`, one per column.
    pub j: Vec<SMatrix<f64, N, K>>,
    /// Their coordinate derivatives `δq′(tᵢ)` (the covariant derivative is
    /// `DJ/dt = δq′ + Γ(c′, J)`).
    pub dj: Vec<SMatrix<f64, N, K>>,
}

/// A point conjugate to the start of a geodesic: the parameter `t` where `multiplicity`
/// independent Jacobi fields that vanish at `t = 0` vanish again.
///
/// By the Morse index theorem the index of the geodesic on `[0, t₁]` (the number of independent
/// directions in which a variation shortens it) is the sum of the multiplicities of the
/// conjugate points in `(0, t₁)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConjugatePoint {
    /// The parameter along the geodesic.
    pub t: f64,
    /// The dimension of the space of Jacobi fields with `J(0) = 0` that vanish at `t`
    /// (`n − 1` at the antipode of a round `n`-sphere).
    pub multiplicity: usize,
}

/// A Jacobi map whose smallest singular value is below this fraction of its largest is
/// singular: the default of [`JacobiFields::conjugate_points`] callers here (the integration
/// error of the fields at the tolerances used is far below it).
pub const CONJUGATE_TOL: f64 = 1e-6;

impl<const N: usize, const K: usize> JacobiFields<N, K> {
    /// The cubic Hermite interpolant of `J` on the sample interval `[tᵢ, tᵢ₊₁]` at `t`.
    fn j_at(&self, i: usize, t: f64) -> SMatrix<f64, N, K> {
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let h = t1 - t0;
        let s = (t - t0) / h;
        let (h00, h10, h01, h11) = (
            (1.0 + 2.0 * s) * (1.0 - s) * (1.0 - s),
            s * (1.0 - s) * (1.0 - s),
            s * s * (3.0 - 2.0 * s),
            s * s * (s - 1.0),
        );
        self.j[i] * h00 + self.dj[i] * (h * h10) + self.j[i + 1] * h01 + self.dj[i + 1] * (h * h11)
    }

    /// The points `t ∈ (0, t₁]` where the `N` fields (`K = N`) are linearly dependent, with
    /// the dimension of the dependence. With `J(0) = 0` and independent `DJ/dt(0)` these are the
    /// points conjugate to `c(0)`, of every multiplicity.
    ///
    /// The test is the rank of the Jacobi map `J(t)`: `ρ(t) = σ_min / σ_max`, the ratio of its
    /// extreme singular values ([`singular_values`], one-sided Jacobi, accurate for small
    /// ones). It vanishes at a conjugate point whatever its multiplicity, where `det J` changes
    /// sign only for odd ones (at the antipode of the round 3-sphere `det J ∝ t sin² t` touches
    /// zero). Each local minimum of `ρ` over the samples is refined by golden-section search on
    /// the cubic Hermite interpolant of `J`; it is a conjugate point if `ρ ≤ tol` there, and its
    /// multiplicity is the number of singular values `≤ tol · σ_max`.
    pub fn conjugate_points(&self, tol: f64) -> Vec<ConjugatePoint> {
        let mut found = Vec::new();
        let n = self.t.len();
        if N != K || n < 3 {
            return found;
        }
        let ratio = |m: &SMatrix<f64, N, K>| {
            let s = singular_values(m);
            if s[0] > 0.0 { s[K - 1] / s[0] } else { 0.0 }
        };
        let rho: Vec<f64> = self.j.iter().map(ratio).collect();
        let at = |t: f64| {
            // the sample interval holding t (t lies in [t_{i−1}, t_{i+1}] of a candidate)
            let k = match self.t.partition_point(|&x| x <= t) {
                0 => 0,
                k => (k - 1).min(n - 2),
            };
            self.j_at(k, t)
        };
        let mut record = |t: f64, m: &SMatrix<f64, N, K>| {
            let s = singular_values(m);
            if s[0] > 0.0 && s[K - 1] <= tol * s[0] {
                let multiplicity = s.iter().filter(|&&x| x <= tol * s[0]).count();
                found.push(ConjugatePoint { t, multiplicity });
            }
        };
        // skip t = 0, where J vanishes by construction, and its first step
        for i in 2..n {
            let last = i + 1 == n;
            let minimum = rho[i] < rho[i - 1] && (last || rho[i] <= rho[i + 1]);
            if !minimum {
                continue;
            }
            let (mut lo, mut hi) = (self.t[i - 1], if last { self.t[i] } else { self.t[i + 1] });
            // golden-section search for the minimum of ρ on [t_{i−1}, t_{i+1}]
            let g = 0.5 * (5f64.sqrt() - 1.0);
            let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
            let (mut fa, mut fb) = (ratio(&at(a)), ratio(&at(b)));
            for _ in 0..90 {
                if fa <= fb {
                    hi = b;
                    (b, fb) = (a, fa);
                    a = hi - g * (hi - lo);
                    fa = ratio(&at(a));
                } else {
                    lo = a;
                    (a, fa) = (b, fb);
                    b = lo + g * (hi - lo);
                    fb = ratio(&at(b));
                }
                if hi - lo <= 4.0 * f64::EPSILON * hi.abs() {
                    break;
                }
            }
            let t = 0.5 * (lo + hi);
            // the end sample itself may be the minimum
            if last && rho[i] <= ratio(&at(t)) {
                record(self.t[i], &self.j[i]);
            } else {
                record(t, &at(t));
            }
        }
        found
    }

    /// The first `t ∈ (0, t₁]` where the `N` fields (`K = N`) are linearly dependent: the first
    /// of [`JacobiFields::conjugate_points`] at tolerance [`CONJUGATE_TOL`]. With `J(0) = 0`
    /// and independent `DJ/dt(0)`, this is the first point conjugate to `c(0)`, of any
    /// multiplicity.
    pub fn first_singular_time(&self) -> Option<f64> {
        self.conjugate_points(CONJUGATE_TOL).first().map(|c| c.t)
    }
}

/// The RK4 step `h` of the variational equations satisfies `h ω ≤ κ`, `ω` the rate of the
/// linearized system (`sqrt|A_q| + |A_v|`, Frobenius norms), with `κ = (120 tol)^{1/5}` so
/// that RK4's local error `(h ω)⁵ / 120` stays near `tol`: the geodesic's own step, set by its
/// error, can be far longer than the Jacobi fields allow (along the equator of a sphere the
/// geodesic is linear in the chart and Dormand-Prince steps over it in one go).
fn substeps<const N: usize>(
    h: f64,
    aq: &SMatrix<f64, N, N>,
    av: &SMatrix<f64, N, N>,
    tol: f64,
) -> usize {
    let kappa = (120.0 * tol).powf(0.2).clamp(1e-3, 0.5);
    let omega = aq.norm().sqrt() + av.norm();
    ((h * omega / kappa).ceil() as usize).clamp(1, 100_000)
}

/// The sample observer of [`propagate`]: `(t, q, v, J, δq′)`.
type Observer<'a, const N: usize, const K: usize> = dyn FnMut(f64, &SVector<f64, N>, &SVector<f64, N>, &SMatrix<f64, N, K>, &SMatrix<f64, N, K>)
    + 'a;

/// Integrates the geodesic from `(q, v)` over `[0, t1]` with the variational equations for `K`
/// fields with `J(0) = j0`, `δq′(0) = dq0`, handing each sample `(t, q, v, J, δq′)` (after each
/// RK4 step of the variational equations) to `observe` (allocation-free).
#[allow(clippy::too_many_arguments)]
fn propagate<G: Metric<N> + ?Sized, const N: usize, const K: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    j0: &SMatrix<f64, N, K>,
    dq0: &SMatrix<f64, N, K>,
    t1: f64,
    rtol: f64,
    jacobi_tol: f64,
    observe: &mut Observer<'_, N, K>,
) -> Result<(), GeomError> {
    let (mut j, mut dj) = (*j0, *dq0);
    let mut failure: Option<GeomError> = None;
    let (_, aq0, av0) = linearized_geodesic(metric, q, v)?;
    let mut coeff_start = (aq0, av0);
    observe(0.0, q, v, &j, &dj);
    let rhs = |c: &(SMatrix<f64, N, N>, SMatrix<f64, N, N>),
               j: &SMatrix<f64, N, K>,
               dj: &SMatrix<f64, N, K>| (*dj, c.0 * j + c.1 * dj);
    let result = integrate_with(
        &Geodesic(metric),
        q,
        v,
        &IntegrateOptions::new(Method::adaptive(rtol), t1),
        &mut |step| {
            if failure.is_some() {
                return;
            }
            // the geodesic at t from the step's dense output, and the coefficients there
            #[allow(clippy::type_complexity)]
            let mut coeff = |t: f64| -> Option<(
                (SMatrix<f64, N, N>, SMatrix<f64, N, N>),
                (SVector<f64, N>, SVector<f64, N>),
            )> {
                // the step's end is known exactly
                let (qs, vs) = if t >= step.t1 {
                    (*step.q1, *step.v1)
                } else {
                    step.interpolate(t)
                };
                match linearized_geodesic(metric, &qs, &vs) {
                    Ok((_, aq, av)) => Some(((aq, av), (qs, vs))),
                    Err(e) => {
                        failure.get_or_insert(e);
                        None
                    }
                }
            };
            let n = substeps(
                step.t1 - step.t0,
                &coeff_start.0,
                &coeff_start.1,
                jacobi_tol,
            );
            let h = (step.t1 - step.t0) / n as f64;
            for s in 0..n {
                let ts = step.t0 + h * s as f64;
                let c0 = coeff_start;
                let end = if s + 1 == n { step.t1 } else { ts + h };
                let (Some((cm, _)), Some((c1, (q1, v1)))) = (coeff(ts + 0.5 * h), coeff(end))
                else {
                    return;
                };
                let k1 = rhs(&c0, &j, &dj);
                let k2 = rhs(&cm, &(j + k1.0 * (0.5 * h)), &(dj + k1.1 * (0.5 * h)));
                let k3 = rhs(&cm, &(j + k2.0 * (0.5 * h)), &(dj + k2.1 * (0.5 * h)));
                let k4 = rhs(&c1, &(j + k3.0 * h), &(dj + k3.1 * h));
                j += (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (h / 6.0);
                dj += (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (h / 6.0);
                coeff_start = c1;
                if s + 1 == n {
                    observe(step.t1, step.q1, step.v1, &j, &dj);
                } else {
                    observe(ts + h, &q1, &v1, &j, &dj);
                }
            }
        },
    );
    if let Some(e) = failure {
        return Err(e);
    }
    result.map(|_| ()).map_err(|e| integration_error(e, q))
}

/// A geodesic integration error as a [`GeomError`]: the system's own error where there is
/// one (the metric's, or the chart's domain), else [`GeomError::Integration`] (see the
/// conversion `From<IntegrateError<GeomError>>`).
pub(crate) fn integration_error<const N: usize>(
    e: IntegrateError<GeomError>,
    _q: &SVector<f64, N>,
) -> GeomError {
    GeomError::from(e)
}

/// `K` Jacobi fields along the geodesic `c` with `c(0) = q`, `c′(0) = v`, over `[0, t1]`, with
/// `J(0) = j0` and covariant derivative `DJ/dt(0) = dj0` (columns), integrated at relative
/// tolerance `rtol`.
///
/// # Example
/// ```
/// use covariant_geom::{jacobi::jacobi_fields, spaces::SphereSpherical};
/// use nalgebra::{Matrix2x1, Vector2};
/// use std::f64::consts::{FRAC_PI_2, PI};
/// // Along the equator of the unit sphere, the field with J(0) = 0, DJ/dt(0) = ∂θ is
/// // J(t) = sin t ∂θ: it vanishes again at the antipode, t = π.
/// let f = jacobi_fields(&SphereSpherical::unit(), &Vector2::new(FRAC_PI_2, 0.0),
///     &Vector2::new(0.0, 1.0), &Matrix2x1::zeros(), &Matrix2x1::new(1.0, 0.0), 2.0, 1e-10).unwrap();
/// let (t, j) = (*f.t.last().unwrap(), f.j.last().unwrap());
/// assert!((j[(0, 0)] - t.sin()).abs() < 1e-8);
/// ```
///
/// # Errors
/// If the metric is invalid along the geodesic or the integration fails.
#[allow(clippy::too_many_arguments)]
pub fn jacobi_fields<G: Metric<N> + ?Sized, const N: usize, const K: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    j0: &SMatrix<f64, N, K>,
    dj0: &SMatrix<f64, N, K>,
    t1: f64,
    rtol: f64,
) -> Result<JacobiFields<N, K>, GeomError> {
    let lc = crate::LeviCivita::at(metric, q)?;
    // coordinate derivative δq′(0) = DJ/dt(0) − Γ(c′, J(0))
    let mut dq0 = *dj0;
    for k in 0..K {
        let col = dj0.column(k) - lc.gamma(v, &j0.column(k).into_owned());
        dq0.set_column(k, &col);
    }
    let mut out = JacobiFields::<N, K>::default();
    propagate(
        metric,
        q,
        v,
        j0,
        &dq0,
        t1,
        rtol,
        rtol,
        &mut |t, q, v, j, dj| {
            out.t.push(t);
            out.q.push(*q);
            out.v.push(*v);
            out.j.push(*j);
            out.dj.push(*dj);
        },
    )?;
    Ok(out)
}

/// The exponential map and its differential: `(exp_q(v), d(exp_q)_v)`, the differential being
/// the Jacobi fields with `J(0) = 0`, `DJ/dt(0) = eᵢ` at `t = 1` (not finite differences).
/// The geodesic is integrated at relative tolerance `rtol`, the Jacobi fields to about
/// `jacobian_tol` (a Newton iteration needs far less accuracy in its Jacobian than in its
/// residual). Allocation-free.
///
/// # Example
/// ```
/// use covariant_geom::{jacobi::exp_with_differential, spaces::Euclidean};
/// use nalgebra::{Matrix2, Vector2};
/// let (p, d) = exp_with_differential(&Euclidean::<2>, &Vector2::new(1.0, 2.0), &Vector2::new(0.5, 0.0), 1e-10, 1e-8).unwrap();
/// assert!((p - Vector2::new(1.5, 2.0)).norm() < 1e-14);
/// assert!((d - Matrix2::identity()).norm() < 1e-14);
/// ```
///
/// # Errors
/// If the metric is invalid along the geodesic or the integration fails.
#[allow(clippy::type_complexity)]
pub fn exp_with_differential<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    rtol: f64,
    jacobian_tol: f64,
) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>), GeomError> {
    let mut end = (*q, SMatrix::<f64, N, N>::zeros());
    propagate(
        metric,
        q,
        v,
        &SMatrix::zeros(),
        &SMatrix::identity(),
        1.0,
        rtol,
        jacobian_tol,
        &mut |_, q, _, j, _| end = (*q, *j),
    )?;
    Ok(end)
}

/// The first point `c(t)`, `0 < t ≤ t1`, conjugate to `c(0) = q` along the geodesic with
/// `c′(0) = v` (of any multiplicity; see [`JacobiFields::conjugate_points`]), or `None`.
///
/// # Example
/// ```
/// use covariant_geom::{jacobi::first_conjugate_point, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// use std::f64::consts::{FRAC_PI_2, PI};
/// let t = first_conjugate_point(&SphereSpherical::unit(), &Vector2::new(FRAC_PI_2, 0.0),
///     &Vector2::new(0.0, 1.0), 4.0, 1e-10).unwrap().unwrap();
/// assert!((t - PI).abs() < 1e-7);
/// ```
///
/// # Errors
/// If the metric is invalid along the geodesic or the integration fails.
pub fn first_conjugate_point<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    t1: f64,
    rtol: f64,
) -> Result<Option<f64>, GeomError> {
    Ok(conjugate_points(metric, q, v, t1, rtol)?
        .first()
        .map(|c| c.t))
}

/// The points `c(t)`, `0 < t ≤ t1`, conjugate to `c(0) = q` along the geodesic with
/// `c′(0) = v`, with their multiplicities ([`JacobiFields::conjugate_points`] at tolerance
/// [`CONJUGATE_TOL`]); the sum of the multiplicities in `(0, t1)` is the Morse index of the
/// geodesic there.
///
/// # Example
/// ```
/// use covariant_geom::{jacobi::conjugate_points, metric::Product, spaces::SphereSpherical};
/// use nalgebra::Vector4;
/// use std::f64::consts::{FRAC_PI_2, PI};
/// // S² × S², along the equators at unit speed in each factor: both factors refocus at t = π,
/// // a conjugate point of multiplicity 2 (det J touches zero there without changing sign)
/// let s2xs2 = Product::<_, _, 2, 2>::new(SphereSpherical::unit(), SphereSpherical::unit());
/// let found = conjugate_points(&s2xs2, &Vector4::new(FRAC_PI_2, 0.0, FRAC_PI_2, 0.0),
///     &Vector4::new(0.0, 1.0, 0.0, 1.0), 4.0, 1e-10).unwrap();
/// assert_eq!(found.len(), 1);
/// assert!((found[0].t - PI).abs() < 1e-7 && found[0].multiplicity == 2);
/// ```
///
/// # Errors
/// If the metric is invalid along the geodesic or the integration fails.
pub fn conjugate_points<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    t1: f64,
    rtol: f64,
) -> Result<Vec<ConjugatePoint>, GeomError> {
    let fields = jacobi_fields::<G, N, N>(
        metric,
        q,
        v,
        &SMatrix::zeros(),
        &SMatrix::identity(),
        t1,
        rtol,
    )?;
    Ok(fields.conjugate_points(CONJUGATE_TOL))
}
