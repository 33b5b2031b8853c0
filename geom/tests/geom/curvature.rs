//! Curvature: symmetries and the Bianchi identity of the Riemann tensor, the tensor against
//! finite differences of the Christoffel symbols, closed-form curvatures of the model spaces
//! (also through pullback metrics), Ricci and scalar curvature, and Gauss–Bonnet by quadrature.

use super::strategies::{point, random_metric};
use covariant_geom::metric::{Product, Pullback};
use covariant_geom::spaces::{
    EmbeddedTorus, Euclidean, FlatTorus, PoincareHalfPlane, SphereSpherical, SphereStereographic,
};
use covariant_geom::{Curvature, LeviCivita, Metric, Real, SmoothMap};
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};
use proptest::prelude::*;
use std::f64::consts::PI;

/// The largest |Rᵢⱼₖₗ|.
fn riemann_scale<const N: usize>(c: &Curvature<N>) -> f64 {
    let mut s: f64 = 0.0;
    for i in 0..N {
        for j in 0..N {
            for k in 0..N {
                for l in 0..N {
                    s = s.max(c.lowered(i, j, k, l).abs());
                }
            }
        }
    }
    s
}

/// A g-orthonormal basis (the columns of `L⁻ᵀ`, `G = L Lᵀ`).
fn orthonormal_frame<const N: usize>(g: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let l = g.cholesky().expect("metric is positive definite").l();
    l.transpose().try_inverse().unwrap()
}

/// Whether `u`, `v` span a plane well enough for a sectional curvature to be accurate:
/// `(|u|²|v|² − g(u, v)²) / (|u|²|v|²) > 1e-4`.
fn spans_plane<const N: usize>(
    g: &SMatrix<f64, N, N>,
    u: &SVector<f64, N>,
    v: &SVector<f64, N>,
) -> bool {
    let (uu, vv, uv) = ((g * u).dot(u), (g * v).dot(v), (g * v).dot(u));
    uu * vv - uv * uv > 1e-4 * uu * vv
}

/// Gauss–Legendre nodes and weights on `[-1, 1]` (Newton on `P_n`).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let legendre = |x: f64| {
        let (mut p0, mut p1) = (1.0, x);
        for k in 2..=n {
            let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
            p0 = p1;
            p1 = p2;
        }
        // P_n(x) and P_n'(x)
        (p1, n as f64 * (x * p1 - p0) / (x * x - 1.0))
    };
    (0..n)
        .map(|i| {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            for _ in 0..100 {
                let (p, dp) = legendre(x);
                let dx = p / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            let (_, dp) = legendre(x);
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// `∫∫ K dA = ∫∫ K √det G du dv` over `[a0, a1] × [-π, π]`: Gauss–Legendre with `n0` nodes in
/// the first coordinate, or (for `n0 = None`, a periodic first coordinate on `[-π, π]`) the
/// periodic trapezoidal rule with `n1` nodes; periodic trapezoidal rule with `n1` nodes in the
/// second coordinate. Returns the total curvature and the area.
fn total_curvature<G: Metric<2>>(
    metric: &G,
    a0: f64,
    a1: f64,
    n0: Option<usize>,
    n1: usize,
) -> (f64, f64) {
    let first: Vec<(f64, f64)> = match n0 {
        Some(n) => gauss_legendre(n)
            .into_iter()
            .map(|(x, w)| (0.5 * (a0 + a1) + 0.5 * (a1 - a0) * x, 0.5 * (a1 - a0) * w))
            .collect(),
        None => (0..n1)
            .map(|i| (-PI + 2.0 * PI * i as f64 / n1 as f64, 2.0 * PI / n1 as f64))
            .collect(),
    };
    let second: Vec<(f64, f64)> = (0..n1)
        .map(|i| {
            (
                -PI + 2.0 * PI * (i as f64 + 0.5) / n1 as f64,
                2.0 * PI / n1 as f64,
            )
        })
        .collect();
    let (mut total, mut area) = (0.0, 0.0);
    for &(u, wu) in &first {
        for &(v, wv) in &second {
            let q = Vector2::new(u, v);
            let c = Curvature::at(metric, &q).unwrap();
            let da = c.metric().determinant().sqrt() * wu * wv;
            total += c.gaussian() * da;
            area += da;
        }
    }
    (total, area)
}

/// The ellipsoid with semi-axes (a, b, c) in (colatitude, longitude).
#[derive(Clone, Copy)]
struct Ellipsoid {
    a: f64,
    b: f64,
    c: f64,
}
impl SmoothMap<2, 3> for Ellipsoid {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 3> {
        let (st, ct) = q[0].sin_cos();
        let (sp, cp) = q[1].sin_cos();
        Vector3::new(st * cp * self.a, st * sp * self.b, ct * self.c)
    }
}
impl Ellipsoid {
    /// Closed-form Gaussian curvature at the embedded point `x`:
    /// `K = 1 / (a²b²c² (x²/a⁴ + y²/b⁴ + z²/c⁴)²)`.
    fn gaussian(&self, x: &Vector3<f64>) -> f64 {
        let s = x[0].powi(2) / self.a.powi(4)
            + x[1].powi(2) / self.b.powi(4)
            + x[2].powi(2) / self.c.powi(4);
        1.0 / ((self.a * self.b * self.c).powi(2) * s * s)
    }
}

/// A torus whose tube radius varies around the axis: ρ(u) = r (1 + 0.3 cos 2u).
#[derive(Clone, Copy)]
struct BumpyTorus {
    big_r: f64,
    r: f64,
}
impl SmoothMap<2, 3> for BumpyTorus {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 3> {
        let rho = ((q[0] * 2.0).cos() * 0.3 + 1.0) * self.r;
        let (su, cu) = q[0].sin_cos();
        let (sv, cv) = q[1].sin_cos();
        let w = rho * cv + self.big_r;
        Vector3::new(w * cu, w * su, rho * sv)
    }
}

/// The round 3-sphere of radius r in hyperspherical coordinates (χ, θ, φ):
/// `G = r² diag(1, sin²χ, sin²χ sin²θ)`, constant sectional curvature 1/r².
struct Sphere3 {
    radius: f64,
}
impl Metric<3> for Sphere3 {
    fn matrix<T: Real>(&self, q: &SVector<T, 3>) -> SMatrix<T, 3, 3> {
        let r2 = T::from(self.radius * self.radius);
        let s1 = q[0].sin();
        let s2 = q[1].sin();
        Matrix3::from_diagonal(&Vector3::new(r2, r2 * s1 * s1, r2 * s1 * s1 * s2 * s2))
    }
}

/// The upper half-space model of hyperbolic 3-space, `G = I / z²`, constant curvature −1.
struct HalfSpace;
impl Metric<3> for HalfSpace {
    fn matrix<T: Real>(&self, q: &SVector<T, 3>) -> SMatrix<T, 3, 3> {
        Matrix3::identity() * (q[2] * q[2]).recip()
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Rᵢⱼₖₗ = −Rⱼᵢₖₗ = −Rᵢⱼₗₖ = Rₖₗᵢⱼ and Rᵢⱼₖₗ + Rᵢₖₗⱼ + Rᵢₗⱼₖ = 0 for random metrics.
    #[test]
    fn riemann_symmetries_and_first_bianchi(m in random_metric::<3>(), q in point::<3>(2.0)) {
        let c = Curvature::at(&m, &q).unwrap();
        let tol = 1e-11 * (1.0 + riemann_scale(&c));
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    for l in 0..3 {
                        let r = c.lowered(i, j, k, l);
                        prop_assert!((r + c.lowered(j, i, k, l)).abs() <= tol);
                        prop_assert!((r + c.lowered(i, j, l, k)).abs() <= tol);
                        prop_assert!((r - c.lowered(k, l, i, j)).abs() <= tol);
                        let bianchi = r + c.lowered(i, k, l, j) + c.lowered(i, l, j, k);
                        prop_assert!(bianchi.abs() <= tol, "Bianchi ({i}{j}{k}{l}): {bianchi}");
                    }
                }
            }
        }
        let ric = c.ricci();
        prop_assert!((ric - ric.transpose()).amax() <= tol);
    }

    /// Rⁱⱼₖₗ = ∂ₖΓⁱₗⱼ − ∂ₗΓⁱₖⱼ + Γⁱₖₐ Γᵃₗⱼ − Γⁱₗₐ Γᵃₖⱼ with ∂Γ by central differences of the
    /// (independently computed, first-order AD) Christoffel symbols.
    #[test]
    fn riemann_matches_finite_differences_of_christoffel(
        m in random_metric::<3>(),
        q in point::<3>(2.0),
    ) {
        let c = Curvature::at(&m, &q).unwrap();
        let gamma = |x: &SVector<f64, 3>| LeviCivita::at(&m, x).unwrap().christoffel().second;
        let g0 = gamma(&q);
        let h = 1e-5;
        // dgam[k][i] = ∂ₖ Γⁱ (as a matrix in the lower indices)
        let dgam: [[Matrix3<f64>; 3]; 3] = std::array::from_fn(|k| {
            let mut e = Vector3::zeros();
            e[k] = h;
            let (gp, gm) = (gamma(&(q + e)), gamma(&(q - e)));
            std::array::from_fn(|i| (gp[i] - gm[i]) / (2.0 * h))
        });
        let tol = 1e-6 * (1.0 + riemann_scale(&c));
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    for l in 0..3 {
                        let mut r = dgam[k][i][(l, j)] - dgam[l][i][(k, j)];
                        for a in 0..3 {
                            r += g0[i][(k, a)] * g0[a][(l, j)] - g0[i][(l, a)] * g0[a][(k, j)];
                        }
                        prop_assert!((c.riemann(i, j, k, l) - r).abs() <= tol,
                            "R^{i}_{j}{k}{l}: {} vs FD {r}", c.riemann(i, j, k, l));
                    }
                }
            }
        }
        for (got, want) in c.christoffel().second.iter().zip(&g0) {
            prop_assert!((got - want).amax() <= 1e-11 * (1.0 + want.amax()));
        }
    }

    /// In a g-orthonormal frame (Eₐ): Ric(Eₐ, Eₐ) = Σ_{b≠a} K(Eₐ, E_b) and S = Σ_{a≠b} K(Eₐ, E_b);
    /// the sectional curvature depends only on the plane; `apply` is R(u, v)w lowered.
    #[test]
    fn ricci_scalar_and_sectional_agree(
        m in random_metric::<3>(),
        q in point::<3>(2.0),
        u in point::<3>(1.0),
        v in point::<3>(1.0),
        w in point::<3>(1.0),
    ) {
        let c = Curvature::at(&m, &q).unwrap();
        let g = *c.metric();
        let e = orthonormal_frame(&g);
        let tol = 1e-10 * (1.0 + riemann_scale(&c)) * (1.0 + e.amax()).powi(4);
        let ric = c.ricci();
        let mut scalar = 0.0;
        for a in 0..3 {
            let ea = e.column(a).into_owned();
            let mut sum = 0.0;
            for b in 0..3 {
                if b != a {
                    sum += c.sectional(&ea, &e.column(b).into_owned()).unwrap();
                }
            }
            prop_assert!((ea.dot(&(ric * ea)) - sum).abs() <= tol);
            scalar += sum;
        }
        prop_assert!((c.scalar() - scalar).abs() <= tol, "scalar {} vs Σ K {scalar}", c.scalar());
        if spans_plane(&g, &u, &v) {
            let k = c.sectional(&u, &v).unwrap();
            let k2 = c.sectional(&(u * 2.0 + v * 0.7), &(v - u * 0.3)).unwrap();
            prop_assert!((k - k2).abs() <= 1e-8 * (1.0 + k.abs()));
        }
        prop_assert!(c.sectional(&u, &(u * 3.0)).is_err());
        let rw = c.apply(&u, &v, &w);
        let low = g * rw;
        for i in 0..3 {
            let mut s = 0.0;
            for j in 0..3 {
                for k in 0..3 {
                    for l in 0..3 {
                        s += c.lowered(i, j, k, l) * w[j] * u[k] * v[l];
                    }
                }
            }
            prop_assert!((low[i] - s).abs() <= tol);
        }
    }

    /// On any surface: S = 2K and Ric = K G.
    #[test]
    fn surface_scalar_is_twice_gaussian_and_ricci_is_k_g(
        m in random_metric::<2>(),
        q in point::<2>(2.0),
    ) {
        let c = Curvature::at(&m, &q).unwrap();
        let k = c.gaussian();
        let tol = 1e-10 * (1.0 + riemann_scale(&c)) * (1.0 + c.metric().try_inverse().unwrap().amax());
        prop_assert!((c.scalar() - 2.0 * k).abs() <= tol, "S = {} vs 2K = {}", c.scalar(), 2.0 * k);
        prop_assert!((c.ricci() - c.metric() * k).amax() <= tol * (1.0 + c.metric().amax()));
        let kk = c.sectional(&Vector2::new(1.0, 0.0), &Vector2::new(0.3, 1.0)).unwrap();
        prop_assert!((kk - k).abs() <= tol);
    }

    /// The sphere of radius r has K = 1/r² in the spherical and the stereographic chart, and
    /// through the pullback of either embedding into R³; S = 2/r², Ric = G/r².
    #[test]
    fn sphere_curvature_is_inverse_radius_squared(
        radius in 0.3f64..3.0,
        th in 0.1f64..3.04,
        ph in -PI..PI,
        x in -5.0f64..5.0,
        y in -5.0f64..5.0,
    ) {
        let k = 1.0 / (radius * radius);
        let q = Vector2::new(th, ph);
        let p = Vector2::new(x * radius, y * radius);
        let tol = 1e-10 * k;
        let spherical = Curvature::at(&SphereSpherical::new(radius), &q).unwrap();
        prop_assert!((spherical.gaussian() - k).abs() <= tol, "spherical K = {}", spherical.gaussian());
        prop_assert!((spherical.scalar() - 2.0 * k).abs() <= 2.0 * tol);
        prop_assert!((spherical.ricci() - spherical.metric() * k).amax() <= tol);
        let stereo = Curvature::at(&SphereStereographic::new(radius), &p).unwrap();
        prop_assert!((stereo.gaussian() - k).abs() <= tol, "stereographic K = {}", stereo.gaussian());
        prop_assert!((stereo.scalar() - 2.0 * k).abs() <= 2.0 * tol);
        let induced = Curvature::at(&Pullback::induced(SphereSpherical::new(radius)), &q).unwrap();
        prop_assert!((induced.gaussian() - k).abs() <= tol, "induced K = {}", induced.gaussian());
        let induced = Curvature::at(&Pullback::induced(SphereStereographic::new(radius)), &p).unwrap();
        prop_assert!((induced.gaussian() - k).abs() <= tol, "induced stereographic K = {}", induced.gaussian());
    }

    /// The embedded torus: K = cos v / (r (R + r cos v)), from the closed-form metric and from the
    /// pullback of its embedding.
    #[test]
    fn embedded_torus_curvature(
        big_r in 1.5f64..4.0,
        r in 0.2f64..1.4,
        q in point::<2>(PI),
    ) {
        let torus = EmbeddedTorus::new(big_r, r);
        let expect = q[1].cos() / (r * (big_r + r * q[1].cos()));
        let tol = 1e-10 * (1.0 + expect.abs());
        let closed = Curvature::at(&torus, &q).unwrap();
        prop_assert!((closed.gaussian() - expect).abs() <= tol, "K = {} vs {expect}", closed.gaussian());
        prop_assert!((closed.scalar() - 2.0 * expect).abs() <= 2.0 * tol);
        let induced = Curvature::at(&Pullback::induced(torus), &q).unwrap();
        prop_assert!((induced.gaussian() - expect).abs() <= tol, "induced K = {} vs {expect}", induced.gaussian());
    }

    /// The ellipsoid (pullback metric only): K = 1 / (a²b²c² (x²/a⁴ + y²/b⁴ + z²/c⁴)²).
    #[test]
    fn ellipsoid_curvature(
        a in 0.5f64..2.0,
        b in 0.5f64..2.0,
        c in 0.5f64..2.0,
        th in 0.1f64..3.04,
        ph in -PI..PI,
    ) {
        let e = Ellipsoid { a, b, c };
        let q = Vector2::new(th, ph);
        let expect = e.gaussian(&e.value(&q));
        let k = Curvature::at(&Pullback::induced(e), &q).unwrap().gaussian();
        prop_assert!((k - expect).abs() <= 1e-9 * expect, "K = {k} vs {expect}");
    }

    /// The Poincaré half-plane has K = −1 everywhere; hyperbolic 3-space has all sectional
    /// curvatures −1, Ric = −2G and S = −6.
    #[test]
    fn hyperbolic_curvature_is_minus_one(
        x in -10.0f64..10.0,
        y in 0.05f64..10.0,
        u in point::<3>(1.0),
        v in point::<3>(1.0),
    ) {
        let c = Curvature::at(&PoincareHalfPlane, &Vector2::new(x, y)).unwrap();
        prop_assert!((c.gaussian() + 1.0).abs() <= 1e-10, "K = {}", c.gaussian());
        prop_assert!((c.scalar() + 2.0).abs() <= 2e-10);
        let q = Vector3::new(x, 0.5 * x, y);
        let c3 = Curvature::at(&HalfSpace, &q).unwrap();
        if spans_plane(c3.metric(), &u, &v) {
            let k = c3.sectional(&u, &v).unwrap();
            prop_assert!((k + 1.0).abs() <= 1e-8, "K(u, v) = {k}");
        }
        prop_assert!((c3.ricci() + c3.metric() * 2.0).amax() <= 1e-10 / (y * y));
        prop_assert!((c3.scalar() + 6.0).abs() <= 1e-9);
    }

    /// The round 3-sphere of radius r: every sectional curvature is 1/r², Ric = 2G/r², S = 6/r².
    #[test]
    fn three_sphere_has_constant_curvature(
        radius in 0.5f64..2.0,
        chi in 0.3f64..2.8,
        th in 0.3f64..2.8,
        ph in -PI..PI,
        u in point::<3>(1.0),
        v in point::<3>(1.0),
    ) {
        let k = 1.0 / (radius * radius);
        let c = Curvature::at(&Sphere3 { radius }, &Vector3::new(chi, th, ph)).unwrap();
        if spans_plane(c.metric(), &u, &v) {
            let ks = c.sectional(&u, &v).unwrap();
            prop_assert!((ks - k).abs() <= 1e-8 * k, "K(u, v) = {ks} vs {k}");
        }
        prop_assert!((c.ricci() - c.metric() * (2.0 * k)).amax() <= 1e-10 * (1.0 + radius * radius));
        prop_assert!((c.scalar() - 6.0 * k).abs() <= 1e-9 * k);
    }

    /// S² × R (product metric): K(e_θ, e_φ) = 1/r², K(e_θ, e_z) = K(e_φ, e_z) = 0, the mixed plane
    /// span(e_θ + e_z, e_φ) has K = 1/(r² + 1); S = 2/r², Ric = diag(1, sin²θ, 0).
    #[test]
    fn product_of_sphere_and_line(
        radius in 0.5f64..2.0,
        th in 0.2f64..2.9,
        ph in -PI..PI,
        z in -3.0f64..3.0,
    ) {
        let prod = Product::<_, _, 2, 1>::new(SphereSpherical::new(radius), Euclidean::<1>);
        let c = Curvature::at(&prod, &Vector3::new(th, ph, z)).unwrap();
        let (et, ep, ez) = (Vector3::x(), Vector3::y(), Vector3::z());
        let k = 1.0 / (radius * radius);
        prop_assert!((c.sectional(&et, &ep).unwrap() - k).abs() <= 1e-10 * k);
        prop_assert!(c.sectional(&et, &ez).unwrap().abs() <= 1e-12);
        prop_assert!(c.sectional(&ep, &ez).unwrap().abs() <= 1e-12);
        let mixed = c.sectional(&(et + ez), &ep).unwrap();
        prop_assert!((mixed - 1.0 / (radius * radius + 1.0)).abs() <= 1e-10, "mixed K = {mixed}");
        prop_assert!((c.scalar() - 2.0 * k).abs() <= 1e-10 * k);
        let ric = Matrix3::from_diagonal(&Vector3::new(1.0, th.sin().powi(2), 0.0));
        prop_assert!((c.ricci() - ric).amax() <= 1e-10);
    }

    /// The flat torus T³: every Riemann component and sectional curvature vanishes.
    #[test]
    fn flat_torus_is_flat(q in point::<3>(PI), u in point::<3>(1.0), v in point::<3>(1.0)) {
        let c = Curvature::at(&FlatTorus::<3>, &q).unwrap();
        prop_assert_eq!(riemann_scale(&c), 0.0);
        if let Ok(k) = c.sectional(&u, &v) {
            prop_assert_eq!(k, 0.0);
        }
        prop_assert_eq!(c.scalar(), 0.0);
    }
}

/// Gauss–Bonnet, `∫ K dA = 2π χ`, by quadrature of the computed curvature.
///
/// Quadrature: in the colatitude θ ∈ (0, π) Gauss–Legendre (the integrand K √det G is analytic
/// in θ on the closed interval, so the rule converges exponentially); in periodic angles the
/// trapezoidal rule (exponentially convergent for smooth periodic integrands). With the node
/// counts below the quadrature error is far below the stated tolerances: 1e-11 (round sphere,
/// integrand sin θ), 1e-8 (ellipsoid, bumpy torus), 1e-11 (embedded torus).
#[test]
fn gauss_bonnet_by_quadrature() {
    // the quadrature itself: ∫₀^π sin θ dθ = 2
    let gl = gauss_legendre(24);
    let s: f64 = gl
        .iter()
        .map(|&(x, w)| (0.5 * PI * (x + 1.0)).sin() * w * 0.5 * PI)
        .sum();
    assert!((s - 2.0).abs() < 1e-14, "Gauss–Legendre ∫ sin = {s}");

    for &radius in &[1.0, 0.6, 2.3] {
        let (total, area) = total_curvature(&SphereSpherical::new(radius), 0.0, PI, Some(24), 8);
        assert!(
            (total - 4.0 * PI).abs() < 1e-11,
            "sphere r = {radius}: ∫K dA = {total}"
        );
        let exact = 4.0 * PI * radius * radius;
        assert!(
            (area - exact).abs() < 1e-11 * exact,
            "sphere area {area} vs {exact}"
        );
    }

    let e = Pullback::induced(Ellipsoid {
        a: 1.0,
        b: 1.6,
        c: 0.7,
    });
    let (total, _) = total_curvature(&e, 0.0, PI, Some(48), 48);
    assert!(
        (total - 4.0 * PI).abs() < 1e-8,
        "ellipsoid: ∫K dA = {total}"
    );

    for &(big_r, r) in &[(2.0, 0.5), (3.0, 1.2)] {
        let (total, area) = total_curvature(&EmbeddedTorus::new(big_r, r), -PI, PI, None, 32);
        assert!(total.abs() < 1e-11, "torus: ∫K dA = {total}");
        let exact = 4.0 * PI * PI * big_r * r;
        assert!(
            (area - exact).abs() < 1e-11 * exact,
            "torus area {area} vs {exact}"
        );
    }
    let bumpy = Pullback::induced(BumpyTorus { big_r: 2.0, r: 0.6 });
    let (total, _) = total_curvature(&bumpy, -PI, PI, None, 64);
    assert!(total.abs() < 1e-8, "bumpy torus: ∫K dA = {total}");
}
