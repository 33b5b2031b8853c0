//! Level-set submanifolds: the g-orthogonal projector, Newton projection onto the level set,
//! rank errors, the second fundamental form and the induced connection, against independent
//! linear algebra, closed forms (circles, spheres) and the Gauss formula.

use super::strategies::{RandomMetric, point, random_metric};
use covariant_geom::calculus;
use covariant_geom::connection;
use covariant_geom::integrate::Projection;
use covariant_geom::metric::Flat;
use covariant_geom::spaces::{Euclidean, Polar};
use covariant_geom::submanifold::{LevelSet, NormalSpace};
use covariant_geom::{GeomError, Metric, Real, ScalarField, SmoothMap};
use nalgebra::{SMatrix, SVector, Vector1, Vector2, Vector3};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use std::f64::consts::PI;

/// A random constraint `Ψₐ(q) = aₐ·q + qᵀ Bₐ q + sₐ sin(wₐ·q) + dₐ`, `a = 1..C`.
#[derive(Clone, Debug)]
struct RandomConstraint<const N: usize, const C: usize> {
    lin: [SVector<f64, N>; C],
    quad: [SMatrix<f64, N, N>; C],
    amp: [f64; C],
    freq: [SVector<f64, N>; C],
    offset: [f64; C],
}

impl<const N: usize, const C: usize> SmoothMap<N, C> for RandomConstraint<N, C> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> SVector<T, C> {
        SVector::from_fn(|a, _| {
            let mut psi = T::from(self.offset[a]);
            let mut arg = T::zero();
            for i in 0..N {
                psi += q[i] * self.lin[a][i];
                arg += q[i] * self.freq[a][i];
                for j in 0..N {
                    psi += q[i] * q[j] * self.quad[a][(i, j)];
                }
            }
            psi + arg.sin() * self.amp[a]
        })
    }
}

impl<const N: usize, const C: usize> RandomConstraint<N, C> {
    /// The same constraint shifted so that its level set passes through `p`.
    fn through(mut self, p: &SVector<f64, N>) -> Self {
        let v = self.value(p);
        for a in 0..C {
            self.offset[a] -= v[a];
        }
        self
    }
}

fn random_constraint<const N: usize, const C: usize>()
-> impl Strategy<Value = RandomConstraint<N, C>> {
    use proptest::collection::vec;
    (
        vec(-1.0f64..1.0, C * N),
        vec(-0.4f64..0.4, C * N * N),
        vec(-0.5f64..0.5, C),
        vec(-1.5f64..1.5, C * N),
        vec(-0.5f64..0.5, C),
    )
        .prop_map(|(lin, quad, amp, freq, offset)| RandomConstraint {
            lin: std::array::from_fn(|a| SVector::from_fn(|i, _| lin[a * N + i])),
            quad: std::array::from_fn(|a| SMatrix::from_fn(|i, j| quad[(a * N + i) * N + j])),
            amp: std::array::from_fn(|a| amp[a]),
            freq: std::array::from_fn(|a| SVector::from_fn(|i, _| freq[a * N + i])),
            offset: std::array::from_fn(|a| offset[a]),
        })
}

/// Component `a` of a constraint as a scalar field.
struct Component<'a, F, const C: usize>(&'a F, usize);

impl<F: SmoothMap<N, C>, const N: usize, const C: usize> ScalarField<N> for Component<'_, F, C> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        self.0.eval(q)[self.1]
    }
}

/// The normal frame by plain dense linear algebra (LU inverses), independent of the crate's
/// Cholesky code: `(G⁻¹, DΨ, G⁻¹ DΨᵀ, A = DΨ G⁻¹ DΨᵀ, P = I − G⁻¹ DΨᵀ A⁻¹ DΨ)`.
struct Reference<const N: usize, const C: usize> {
    g: SMatrix<f64, N, N>,
    d: SMatrix<f64, C, N>,
    grads: SMatrix<f64, N, C>,
    gram: SMatrix<f64, C, C>,
    p: SMatrix<f64, N, N>,
}

fn reference<G: Metric<N>, F: SmoothMap<N, C>, const N: usize, const C: usize>(
    g: &G,
    psi: &F,
    q: &SVector<f64, N>,
) -> Reference<N, C> {
    let gm = g.matrix(q);
    let g_inv = gm.try_inverse().expect("metric is invertible");
    let (_, d) = psi.jacobian(q);
    let grads = g_inv * d.transpose();
    let gram = d * grads;
    let p = SMatrix::<f64, N, N>::identity() - grads * gram.try_inverse().expect("full rank") * d;
    Reference {
        g: gm,
        d,
        grads,
        gram,
        p,
    }
}

/// Whether the constraint is comfortably of full rank at `q`: the Gram matrix, normalized by
/// its diagonal, has condition number below 100 and no normal gradient is small.
fn well_conditioned<const C: usize>(gram: &SMatrix<f64, C, C>) -> bool {
    let diag = SVector::<f64, C>::from_fn(|a, _| gram[(a, a)]);
    if diag.iter().any(|&x| x.is_nan() || x <= 1e-2) {
        return false;
    }
    let normalized =
        SMatrix::<f64, C, C>::from_fn(|a, b| gram[(a, b)] / (diag[a] * diag[b]).sqrt());
    match normalized.try_inverse() {
        Some(inv) => inv.norm() * normalized.norm() < 100.0,
        None => false,
    }
}

fn check_projector<const C: usize>(
    g: &RandomMetric<3>,
    psi: &RandomConstraint<3, C>,
    q: &SVector<f64, 3>,
    u: &SVector<f64, 3>,
    w: &SVector<f64, 3>,
) -> Result<(), TestCaseError> {
    let r = reference(g, psi, q);
    prop_assume!(well_conditioned(&r.gram));
    let n = LevelSet::new(g, psi);
    let p = n.projector(q).unwrap();
    let s = 1.0 + r.p.norm();
    let tol = 1e-10 * s * s;
    prop_assert!((p - r.p).amax() <= tol, "P = {p}, reference {}", r.p);
    prop_assert!((p * p - p).amax() <= tol, "P² ≠ P: {}", p * p - p);
    // g-self-adjoint: g(Pu, w) = g(u, Pw), i.e. G P = Pᵀ G
    let lhs = g.inner(q, &(p * u), w);
    let rhs = g.inner(q, u, &(p * w));
    prop_assert!((lhs - rhs).abs() <= tol * (1.0 + r.g.norm()) * (1.0 + u.norm() * w.norm()));
    prop_assert!((r.g * p - p.transpose() * r.g).amax() <= tol * (1.0 + r.g.norm()));
    // the normal gradients are killed, and P maps into ker DΨ
    let pg = p * r.grads;
    prop_assert!(pg.amax() <= tol * (1.0 + r.grads.amax()), "P grad Ψ = {pg}");
    let dp = r.d * p;
    prop_assert!(dp.amax() <= tol * (1.0 + r.d.amax()), "DΨ P = {dp}");
    // a projector's trace is its rank, N − C
    prop_assert!((p.trace() - (3 - C) as f64).abs() <= tol);

    // the normal space agrees with the reference and splits vectors consistently
    let ns: NormalSpace<3, C> = n.normal_space(q).unwrap();
    prop_assert!((ns.differential - r.d).amax() <= 1e-14 * (1.0 + r.d.amax()));
    prop_assert!((ns.gradients - r.grads).amax() <= tol * (1.0 + r.grads.amax()));
    prop_assert!((ns.gram() - r.gram).amax() <= tol * (1.0 + r.gram.amax()));
    prop_assert!((ns.value - psi.value(q)).amax() <= 1e-15 * (1.0 + ns.value.amax()));
    let tangent = ns.tangent_part(u);
    let normal = ns.normal_part(u);
    prop_assert!((tangent + normal - u).norm() <= 1e-13 * (1.0 + u.norm()));
    prop_assert!((tangent - r.p * u).norm() <= tol * (1.0 + u.norm()));
    prop_assert!(
        (normal - ns.gradients * ns.normal_coefficients(u)).norm() <= 1e-14 * (1.0 + u.norm())
    );
    prop_assert!((n.project_tangent(q, u).unwrap() - tangent).norm() <= 1e-14 * (1.0 + u.norm()));
    // tangent and normal parts are g-orthogonal
    prop_assert!(
        g.inner(q, &tangent, &normal).abs() <= tol * (1.0 + r.g.norm()) * (1.0 + u.norm_squared())
    );
    let b = SVector::<f64, C>::from_fn(|a, _| u[a]);
    prop_assert!((r.gram * ns.solve_gram(&b) - b).norm() <= tol * (1.0 + b.norm()));
    Ok(())
}

/// Projects `p + δ` onto the level set, checks the residual, then checks that the projection
/// is first-order the g-orthogonal one: `proj(q* + ε u) = q* + ε P u + O(ε²)`, both for a random
/// `u` and for `u` normal (which comes back to `q*`).
fn check_project_point<const C: usize>(
    g: &RandomMetric<3>,
    psi: &RandomConstraint<3, C>,
    p: &SVector<f64, 3>,
    delta: &SVector<f64, 3>,
    u: &SVector<f64, 3>,
) -> Result<(), TestCaseError> {
    let psi = psi.clone().through(p);
    let r = reference(g, &psi, p);
    prop_assume!(well_conditioned(&r.gram));
    let n = LevelSet::new(g, &psi);
    let q0 = p + delta;
    let q = n.project_point(&q0).unwrap();
    prop_assert!(
        psi.value(&q).norm() <= n.projection_tol,
        "Ψ = {}",
        psi.value(&q)
    );
    prop_assert!((q - q0).norm() <= 10.0 * delta.norm() + 1e-12);

    let r = reference(g, &psi, &q);
    let eps = 1e-4;
    let normal = r.grads * SVector::<f64, C>::from_fn(|a, _| 1.0 + a as f64);
    let normal = normal / g.norm(&q, &normal);
    for (what, dir) in [("random", *u), ("normal", normal)] {
        let back = n.project_point(&(q + dir * eps)).unwrap();
        prop_assert!(psi.value(&back).norm() <= n.projection_tol);
        let expected = q + r.p * dir * eps;
        let err = (back - expected).norm();
        prop_assert!(
            err <= 50.0 * eps * eps * (1.0 + dir.norm_squared()),
            "{what} offset: projection off the g-orthogonal one by {err:e}"
        );
    }
    // The trait impl projects the point and the velocity.
    let (mut qq, mut vv) = (q0, *u);
    n.project(&mut qq, &mut vv).unwrap();
    prop_assert!(psi.value(&qq).norm() <= n.projection_tol);
    let (_, d) = psi.jacobian(&qq);
    prop_assert!(
        (d * vv).norm() <= 1e-12 * (1.0 + u.norm()) * (1.0 + d.norm()),
        "DΨ v = {}",
        d * vv
    );
    let pr = reference(g, &psi, &qq).p;
    prop_assert!((vv - pr * u).norm() <= 1e-10 * (1.0 + pr.norm()) * (1.0 + u.norm()));
    Ok(())
}

/// For `X, Y ∈ T_q N`: `II(X, Y)` is symmetric, normal, and satisfies the Gauss formula
/// `g(II(X, Y), grad Ψₐ) = −Hess Ψₐ(X, Y)` with the covariant Hessian of `calculus`.
fn check_second_fundamental_form<const C: usize>(
    g: &RandomMetric<3>,
    psi: &RandomConstraint<3, C>,
    q: &SVector<f64, 3>,
    x: &SVector<f64, 3>,
    y: &SVector<f64, 3>,
) -> Result<(), TestCaseError> {
    let r = reference(g, psi, q);
    prop_assume!(well_conditioned(&r.gram));
    let n = LevelSet::new(g, psi);
    let (x, y) = (r.p * x, r.p * y);
    let ii = n.second_fundamental_form(q, &x, &y).unwrap();
    let ii_yx = n.second_fundamental_form(q, &y, &x).unwrap();
    let s = (1.0 + ii.norm()) * (1.0 + r.p.norm()).powi(2);
    prop_assert!(
        (ii - ii_yx).norm() <= 1e-12 * s,
        "II(X, Y) = {ii}, II(Y, X) = {ii_yx}"
    );
    prop_assert!(
        (r.p * ii).norm() <= 1e-10 * s,
        "II not normal: P II = {}",
        r.p * ii
    );
    for a in 0..C {
        let hess = calculus::hessian(g, &Component(psi, a), q).unwrap();
        let lhs = g.inner(q, &ii, &r.grads.column(a).into_owned());
        let rhs = -(hess * y).dot(&x);
        prop_assert!(
            (lhs - rhs).abs() <= 1e-10 * (1.0 + hess.norm()) * s * (1.0 + x.norm() * y.norm()),
            "Gauss formula, constraint {a}: g(II, grad Ψ) = {lhs}, −Hess Ψ(X, Y) = {rhs}"
        );
    }
    // bilinear
    let ii2 = n
        .second_fundamental_form(q, &(x * 2.0), &(y * -3.0))
        .unwrap();
    prop_assert!((ii2 + ii * 6.0).norm() <= 1e-12 * s * 6.0);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn projector_properties_one_constraint(
        g in random_metric::<3>(), psi in random_constraint::<3, 1>(),
        q in point::<3>(1.0), u in point::<3>(1.0), w in point::<3>(1.0),
    ) {
        check_projector(&g, &psi, &q, &u, &w)?;
    }

    #[test]
    fn projector_properties_two_constraints(
        g in random_metric::<3>(), psi in random_constraint::<3, 2>(),
        q in point::<3>(1.0), u in point::<3>(1.0), w in point::<3>(1.0),
    ) {
        check_projector(&g, &psi, &q, &u, &w)?;
    }

    #[test]
    fn project_point_one_constraint(
        g in random_metric::<3>(), psi in random_constraint::<3, 1>(),
        p in point::<3>(1.0), delta in point::<3>(0.05), u in point::<3>(1.0),
    ) {
        check_project_point(&g, &psi, &p, &delta, &u)?;
    }

    #[test]
    fn project_point_two_constraints(
        g in random_metric::<3>(), psi in random_constraint::<3, 2>(),
        p in point::<3>(1.0), delta in point::<3>(0.05), u in point::<3>(1.0),
    ) {
        check_project_point(&g, &psi, &p, &delta, &u)?;
    }

    #[test]
    fn second_fundamental_form_one_constraint(
        g in random_metric::<3>(), psi in random_constraint::<3, 1>(),
        q in point::<3>(1.0), x in point::<3>(1.0), y in point::<3>(1.0),
    ) {
        check_second_fundamental_form(&g, &psi, &q, &x, &y)?;
    }

    #[test]
    fn second_fundamental_form_two_constraints(
        g in random_metric::<3>(), psi in random_constraint::<3, 2>(),
        q in point::<3>(1.0), x in point::<3>(1.0), y in point::<3>(1.0),
    ) {
        check_second_fundamental_form(&g, &psi, &q, &x, &y)?;
    }

    /// A second constraint that is a multiple of the first is dependent: constraint index 1.
    #[test]
    fn dependent_constraints_are_rank_deficient(
        g in random_metric::<3>(), psi in random_constraint::<3, 1>(),
        q in point::<3>(1.0), factor in prop_oneof![-3.0f64..-0.3, 0.3f64..3.0],
    ) {
        let r = reference(&g, &psi, &q);
        prop_assume!(well_conditioned(&r.gram));
        let pair = Scaled { psi: &psi, factor };
        let n = LevelSet::new(&g, &pair);
        match n.normal_space(&q) {
            Err(GeomError::RankDeficient { q: at, constraint }) => {
                prop_assert_eq!(constraint, 1);
                prop_assert_eq!(at, q.iter().copied().collect::<Vec<_>>());
            }
            other => prop_assert!(false, "expected RankDeficient, got {other:?}"),
        }
    }

    /// Unit circle in the flat plane: `II(T, T) = ∇_T T = −q` at `q = (cos t, sin t)` with the
    /// unit tangent `T = (−sin t, cos t)`.
    #[test]
    fn unit_circle_second_fundamental_form(t in -PI..PI, s in -2.0f64..2.0) {
        let n = LevelSet::new(&Flat, &UnitCircle);
        let q = Vector2::new(t.cos(), t.sin());
        let tan = Vector2::new(-t.sin(), t.cos());
        let ii = n.second_fundamental_form(&q, &tan, &tan).unwrap();
        prop_assert!((ii + q).norm() <= 1e-14, "II(T, T) = {ii}, q = {q}");
        let ii = n.second_fundamental_form(&q, &(tan * s), &tan).unwrap();
        prop_assert!((ii + q * s).norm() <= 1e-14 * (1.0 + s.abs()));
    }

    /// The circle `r = ρ` in polar coordinates: with the unit tangent `T = ∂_θ / ρ`,
    /// `II(T, T) = −∂_r / ρ`, which comes entirely from the Christoffel term `Γʳ_θθ = −r`.
    #[test]
    fn polar_circle_second_fundamental_form(rho in 0.2f64..3.0, theta in -PI..PI) {
        let circle = PolarCircle(rho);
        let n = LevelSet::new(&Polar, &circle);
        let q = Vector2::new(rho, theta);
        let tan = Vector2::new(0.0, 1.0 / rho);
        let ii = n.second_fundamental_form(&q, &tan, &tan).unwrap();
        prop_assert!((ii - Vector2::new(-1.0 / rho, 0.0)).norm() <= 1e-13 / rho, "II = {ii}");
    }

    /// Sphere of radius `ρ` in R³: `II(X, Y) = −g(X, Y) q / ρ²` for tangent `X, Y`.
    #[test]
    fn sphere_second_fundamental_form(
        rho in 0.3f64..3.0, u in point::<3>(1.0), x in point::<3>(2.0), y in point::<3>(2.0),
    ) {
        prop_assume!(u.norm() > 0.1);
        let sphere = Sphere(rho);
        let n = LevelSet::new(&Euclidean::<3>, &sphere);
        let q = u.normalize() * rho;
        let nu = u.normalize();
        let (x, y) = (x - nu * nu.dot(&x), y - nu * nu.dot(&y));
        let ii = n.second_fundamental_form(&q, &x, &y).unwrap();
        let expected = -q * (x.dot(&y) / (rho * rho));
        prop_assert!((ii - expected).norm() <= 1e-13 * (1.0 + x.norm() * y.norm()) / rho, "{ii} vs {expected}");
    }

    /// Along the unit circle `c(t) = (cos t, sin t)` the unit tangent `W = (−sin t, cos t)` is
    /// parallel for the induced connection (`D^N W/dt = 0`) but not for the ambient one
    /// (`DW/dt = W' = −c`); `W = t T` has `D^N W/dt = T`.
    #[test]
    fn circle_tangent_is_parallel_for_induced_connection(t in -PI..PI) {
        let n = LevelSet::new(&Flat, &UnitCircle);
        let c = Vector2::new(t.cos(), t.sin());
        let w = Vector2::new(-t.sin(), t.cos());
        let dw = Vector2::new(-t.cos(), -t.sin());
        let induced = n.covariant_derivative_along(&c, &w, &w, &dw).unwrap();
        prop_assert!(induced.norm() <= 1e-14, "D^N W/dt = {induced}");
        let ambient = connection::covariant_derivative_along(&Flat, &c, &w, &w, &dw).unwrap();
        prop_assert!((ambient + c).norm() <= 1e-14, "DW/dt = {ambient}");
        prop_assert!(ambient.norm() > 0.5);
        // W = t T, W' = T + t T'
        let induced = n.covariant_derivative_along(&c, &w, &(w * t), &(w + dw * t)).unwrap();
        prop_assert!((induced - w).norm() <= 1e-14 * (1.0 + t.abs()), "D^N (tT)/dt = {induced}");
    }

    /// The same circle in polar coordinates, `c(t) = (1, t)`, `W = ∂_θ` with constant components:
    /// the ambient derivative is the Christoffel term `Γ(∂_θ, ∂_θ) = −∂_r`, the induced one 0.
    #[test]
    fn polar_circle_tangent_is_parallel(t in -PI..PI) {
        let circle = PolarCircle(1.0);
        let n = LevelSet::new(&Polar, &circle);
        let c = Vector2::new(1.0, t);
        let w = Vector2::new(0.0, 1.0);
        let zero = Vector2::zeros();
        let ambient = connection::covariant_derivative_along(&Polar, &c, &w, &w, &zero).unwrap();
        prop_assert!((ambient - Vector2::new(-1.0, 0.0)).norm() <= 1e-14, "DW/dt = {ambient}");
        let induced = n.covariant_derivative_along(&c, &w, &w, &zero).unwrap();
        prop_assert!(induced.norm() <= 1e-14, "D^N W/dt = {induced}");
    }

    /// For random metrics and constraints the induced derivative is the g-orthogonal tangent
    /// part (reference projector) of the ambient one, and is tangent.
    #[test]
    fn induced_derivative_is_tangent_part_of_ambient(
        g in random_metric::<3>(), psi in random_constraint::<3, 2>(),
        q in point::<3>(1.0), dq in point::<3>(1.0), w in point::<3>(1.0), dw in point::<3>(1.0),
    ) {
        let r = reference(&g, &psi, &q);
        prop_assume!(well_conditioned(&r.gram));
        let n = LevelSet::new(&g, &psi);
        let (dq, w) = (r.p * dq, r.p * w);
        let induced = n.covariant_derivative_along(&q, &dq, &w, &dw).unwrap();
        let ambient = connection::covariant_derivative_along(&g, &q, &dq, &w, &dw).unwrap();
        let s = (1.0 + r.p.norm()) * (1.0 + ambient.norm());
        prop_assert!((induced - r.p * ambient).norm() <= 1e-10 * s);
        prop_assert!((r.d * induced).norm() <= 1e-10 * s * (1.0 + r.d.norm()));
    }
}

/// `x² + y² − 1`.
struct UnitCircle;

impl SmoothMap<2, 1> for UnitCircle {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 1> {
        Vector1::new(q[0] * q[0] + q[1] * q[1] - T::one())
    }
}

/// `r − ρ` in polar coordinates.
struct PolarCircle(f64);

impl SmoothMap<2, 1> for PolarCircle {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 1> {
        Vector1::new(q[0] - self.0)
    }
}

/// `|q|² − ρ²` in R³.
struct Sphere(f64);

impl SmoothMap<3, 1> for Sphere {
    fn eval<T: Real>(&self, q: &SVector<T, 3>) -> SVector<T, 1> {
        Vector1::new(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] - self.0 * self.0)
    }
}

/// The unit circle twice.
struct DoubleCircle;

impl SmoothMap<2, 2> for DoubleCircle {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 2> {
        let c = q[0] * q[0] + q[1] * q[1] - T::one();
        Vector2::new(c, c)
    }
}

/// `(Ψ, k Ψ)` for a single constraint `Ψ`.
struct Scaled<'a> {
    psi: &'a RandomConstraint<3, 1>,
    factor: f64,
}

impl SmoothMap<3, 2> for Scaled<'_> {
    fn eval<T: Real>(&self, q: &SVector<T, 3>) -> SVector<T, 2> {
        let v = self.psi.eval(q)[0];
        Vector2::new(v, v * self.factor)
    }
}

/// The unit circle's gradient vanishes at the origin: every operation reports
/// `RankDeficient` for constraint 0 at that point.
#[test]
fn circle_at_origin_is_rank_deficient() {
    let n = LevelSet::new(&Flat, &UnitCircle);
    let o = Vector2::zeros();
    let expected = GeomError::RankDeficient {
        q: vec![0.0, 0.0],
        constraint: 0,
    };
    assert_eq!(n.normal_space(&o).unwrap_err(), expected);
    assert_eq!(n.projector(&o).unwrap_err(), expected);
    assert_eq!(
        n.project_tangent(&o, &Vector2::new(1.0, 0.0)).unwrap_err(),
        expected
    );
    assert_eq!(n.project_point(&o).unwrap_err(), expected);
    let x = Vector2::new(1.0, 0.0);
    assert_eq!(n.second_fundamental_form(&o, &x, &x).unwrap_err(), expected);
    assert_eq!(
        n.covariant_derivative_along(&o, &x, &x, &x).unwrap_err(),
        expected
    );
    // next to the origin the gradient is small but nonzero: still a valid normal space
    assert!(n.normal_space(&Vector2::new(1e-3, 0.0)).is_ok());
}

/// Two identical constraints: the second is dependent on the first.
#[test]
fn identical_constraints_are_rank_deficient() {
    let n = LevelSet::new(&Flat, &DoubleCircle);
    let q = Vector2::new(0.6, 0.8);
    assert_eq!(
        n.normal_space(&q).unwrap_err(),
        GeomError::RankDeficient {
            q: vec![0.6, 0.8],
            constraint: 1
        }
    );
    assert!(matches!(
        n.projector(&q),
        Err(GeomError::RankDeficient { constraint: 1, .. })
    ));
    assert!(matches!(
        n.project_point(&Vector2::new(0.7, 0.8)),
        Err(GeomError::RankDeficient { constraint: 1, .. })
    ));
}

/// A starting point on the wrong side of a circle's centre, far from it, still converges to the
/// nearest point along the ray (the Newton correction for the flat circle is radial).
#[test]
fn project_point_onto_circle_is_radial() {
    let n = LevelSet::new(&Flat, &UnitCircle);
    for &(x, y) in &[(3.0, 4.0), (-0.2, 0.1), (0.0, -7.0), (0.9, 0.9)] {
        let q0 = Vector2::new(x, y);
        let q = n.project_point(&q0).unwrap();
        assert!((q - q0.normalize()).norm() <= 1e-12, "{q0} ↦ {q}");
    }
}

/// A sphere of radius 2 in R³: the projection of a point is the radial one, within
/// `projection_tol` on `Ψ`.
#[test]
fn project_point_onto_sphere_is_radial() {
    let sphere = Sphere(2.0);
    let n = LevelSet::new(&Euclidean::<3>, &sphere);
    let q0 = Vector3::new(1.0, -2.0, 0.5);
    let q = n.project_point(&q0).unwrap();
    assert!(sphere.value(&q)[0].abs() <= n.projection_tol);
    assert!((q - q0.normalize() * 2.0).norm() <= 1e-12);
}
