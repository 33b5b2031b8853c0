//! Metrics of any signature: the pivoted factorization, Schwarzschild (both charts), de Sitter,
//! Minkowski, against closed forms.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_geom::connection::{ConstantSpeed, Geodesic, geodesic_with_character};
use covariant_geom::integrate::{IntegrateOptions, Method, integrate};
use covariant_geom::metric::{CausalCharacter, Pullback, Signature, check_metric_factor};
use covariant_geom::scalar::{FactorError, SymFactor};
use covariant_geom::spaces::{
    DeSitter, EddingtonFinkelstein, Minkowski, Schwarzschild, SchwarzschildToEddingtonFinkelstein,
};
use covariant_geom::{Christoffel, Curvature, GeomError, LeviCivita, Metric, Real, metric_fn};
use nalgebra::{Matrix4, SMatrix, SVector, Vector4};
use proptest::prelude::*;
use std::f64::consts::PI;

/// A random symmetric 4 × 4 matrix `Qᵀ Λ Q` with `negative` negative eigenvalues of magnitude
/// in [0.1, 3], `Q` from a product of plane rotations.
fn symmetric_with_inertia(
    angles: &[f64],
    mags: &[f64],
    negative: usize,
) -> (SMatrix<f64, 4, 4>, usize) {
    let mut q = Matrix4::<f64>::identity();
    let mut a = 0;
    for i in 0..4 {
        for j in (i + 1)..4 {
            let (s, c) = angles[a].sin_cos();
            a += 1;
            let mut r = Matrix4::<f64>::identity();
            r[(i, i)] = c;
            r[(j, j)] = c;
            r[(i, j)] = -s;
            r[(j, i)] = s;
            q = r * q;
        }
    }
    let lam = Vector4::from_fn(|i, _| if i < negative { -mags[i] } else { mags[i] });
    let m = q.transpose() * Matrix4::from_diagonal(&lam) * q;
    ((m + m.transpose()) * 0.5, negative)
}

proptest! {
    #[test]
    fn sym_factor_solves_inverts_and_counts_inertia(
        angles in proptest::collection::vec(-PI..PI, 6),
        mags in proptest::collection::vec(0.1f64..3.0, 4),
        negative in 0usize..=4,
        b in proptest::collection::vec(-1.0f64..1.0, 4),
    ) {
        let (a, neg) = symmetric_with_inertia(&angles, &mags, negative);
        let f = SymFactor::new(&a).unwrap();
        prop_assert_eq!(f.negative(), neg);
        let b = Vector4::from_column_slice(&b);
        let x = f.solve(&b);
        // backward error of a stable factorization: O(ε) relative to |A||x|
        prop_assert!((a * x - b).norm() <= 1e-13 * (a.norm() * x.norm() + b.norm()));
        prop_assert!((f.inverse() * a - Matrix4::identity()).amax() <= 1e-12 * a.norm() * f.inverse().norm());
    }
}

#[test]
fn sym_factor_needs_its_two_by_two_pivots_and_rejects_singular_matrices() {
    // zero diagonal: any unpivoted L D Lᵀ divides by zero at the first pivot
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0, //
        1.0, 0.0, 0.0, 0.0, //
        0.0, 0.0, 0.0, 2.0, //
        0.0, 0.0, 2.0, 0.0,
    );
    let f = SymFactor::new(&a).unwrap();
    assert_eq!(f.negative(), 2);
    assert_relative_eq!(f.inverse() * a, Matrix4::identity(), epsilon = 1e-15);
    let singular = Matrix4::new(
        1.0, 2.0, 0.0, 0.0, //
        2.0, 4.0, 0.0, 0.0, //
        0.0, 0.0, -1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    );
    assert!(matches!(
        SymFactor::new(&singular),
        Err(FactorError::Degenerate { .. })
    ));
    let mut nan = Matrix4::identity();
    nan[(2, 2)] = f64::NAN;
    assert_eq!(SymFactor::new(&nan), Err(FactorError::NonFinite));
}

#[test]
fn the_declared_signature_is_checked() {
    let q = Vector4::new(0.0, 1.0, 0.0, 0.0);
    // Minkowski's matrix declared Riemannian: Cholesky fails at the time pivot
    let undeclared = metric_fn!(<T, 4> [] |q| {
        let _ = q;
        Matrix4::from_diagonal(&Vector4::new(-T::one(), T::one(), T::one(), T::one()))
    });
    assert!(matches!(
        LeviCivita::at(&undeclared, &q),
        Err(GeomError::NotPositiveDefinite { pivot: Some(0), .. })
    ));
    // declared Lorentzian, found two negative directions
    let e = check_metric_factor(
        &Matrix4::from_diagonal(&Vector4::new(-1.0, -1.0, 1.0, 1.0)),
        &q,
        Signature::LORENTZIAN,
    )
    .unwrap_err();
    assert!(matches!(
        e,
        GeomError::WrongSignature {
            expected_negative: 1,
            found_negative: 2,
            ..
        }
    ));
    assert!(e.to_string().contains("2 negative eigenvalue"));
    // Schwarzschild at the horizon is singular in its own chart (g_tt = 0): no connection
    let horizon = Vector4::new(0.0, 2.0, 1.0, 0.0);
    assert!(LeviCivita::at(&Schwarzschild::new(1.0), &horizon).is_err());
    // but the Eddington-Finkelstein chart is regular there, with the 2 × 2 pivot
    let lc = LeviCivita::at(&EddingtonFinkelstein::new(1.0), &horizon).unwrap();
    assert_eq!(lc.factor().negative(), 1);
}

/// The nonzero Christoffel symbols of Schwarzschild in its own chart (Misner-Thorne-Wheeler
/// eq. 31.4 with `f = 1 − 2M/r`).
fn schwarzschild_christoffel_closed_form(m: f64, r: f64, th: f64) -> [SMatrix<f64, 4, 4>; 4] {
    let f = 1.0 - 2.0 * m / r;
    let (s, c) = th.sin_cos();
    let mut g = [SMatrix::<f64, 4, 4>::zeros(); 4];
    let mut set = |k: usize, i: usize, j: usize, x: f64| {
        g[k][(i, j)] = x;
        g[k][(j, i)] = x;
    };
    set(0, 0, 1, m / (r * r * f));
    set(1, 0, 0, m * f / (r * r));
    set(1, 1, 1, -m / (r * r * f));
    set(1, 2, 2, -r * f);
    set(1, 3, 3, -r * f * s * s);
    set(2, 1, 2, 1.0 / r);
    set(2, 3, 3, -s * c);
    set(3, 1, 3, 1.0 / r);
    set(3, 2, 3, c / s);
    g
}

#[test]
fn schwarzschild_christoffel_symbols_match_the_closed_form() {
    for (m, r, th) in [(1.0, 3.0, 1.0), (1.0, 40.0, PI / 2.0), (2.5, 7.3, 0.4)] {
        let q = Vector4::new(0.7, r, th, -1.1);
        let gamma = LeviCivita::at(&Schwarzschild::new(m), &q)
            .unwrap()
            .christoffel();
        let expect = schwarzschild_christoffel_closed_form(m, r, th);
        for (got, want) in gamma.second.iter().zip(expect.iter()) {
            assert_relative_eq!(got, want, epsilon = 1e-14, max_relative = 1e-13);
        }
        // the approx impl on Christoffel<N>: equal to itself, and not to a perturbed copy
        let mut other = gamma.clone();
        assert_relative_eq!(gamma, other, epsilon = 1e-15);
        other.second[1][(2, 2)] += 1e-6;
        assert!(!approx::relative_eq!(gamma, other, epsilon = 1e-9));
        assert!(approx::abs_diff_eq!(gamma, other, epsilon = 1e-5));
        assert!(!approx::ulps_eq!(gamma, Christoffel::zeros()));
    }
}

#[test]
fn schwarzschild_is_ricci_flat_with_kretschmann_48_m2_over_r6_in_both_charts() {
    let m = 1.3;
    for r in [1.0f64, 2.0 * m, 3.0, 5.5, 20.0] {
        let q = Vector4::new(0.2, r, 1.1, 0.4);
        let expect = 48.0 * m * m / r.powi(6);
        let mut charts: Vec<Curvature<4>> =
            vec![Curvature::at(&EddingtonFinkelstein::new(m), &q).unwrap()];
        if r > 2.0 * m {
            charts.push(Curvature::at(&Schwarzschild::new(m), &q).unwrap());
        }
        for k in &charts {
            assert_relative_eq!(k.kretschmann(), expect, max_relative = 1e-11);
            let ric = k.ricci();
            assert_abs_diff_eq!(
                ric,
                SMatrix::<f64, 4, 4>::zeros(),
                epsilon = 1e-11 * expect.sqrt().max(1.0)
            );
        }
    }
    // the curvature value type compares with approx: the same point twice is equal
    let q = Vector4::new(0.2, 5.0, 1.1, 0.4);
    let k1 = Curvature::at(&Schwarzschild::new(m), &q).unwrap();
    let k2 = Curvature::at(&Schwarzschild::new(m), &q).unwrap();
    assert_relative_eq!(k1, k2);
    let k3 = Curvature::at(&Schwarzschild::new(m * (1.0 + 1e-8)), &q).unwrap();
    assert!(!approx::relative_eq!(k1, k3, max_relative = 1e-12));
    assert!(approx::relative_eq!(k1, k3, max_relative = 1e-6));
}

#[test]
fn the_chart_change_pulls_eddington_finkelstein_back_to_schwarzschild() {
    let m = 0.8;
    let pulled = Pullback::new(
        SchwarzschildToEddingtonFinkelstein { mass: m },
        EddingtonFinkelstein::new(m),
    );
    fn signature<G: Metric<4>>(_: &G) -> Signature {
        G::SIGNATURE
    }
    assert_eq!(signature(&pulled), Signature::LORENTZIAN);
    let q = Vector4::new(1.0, 4.2, 0.9, 2.0);
    let a = LeviCivita::at(&pulled, &q).unwrap().christoffel();
    let b = LeviCivita::at(&Schwarzschild::new(m), &q)
        .unwrap()
        .christoffel();
    assert_relative_eq!(a, b, epsilon = 1e-13, max_relative = 1e-12);
}

#[test]
fn circular_photon_orbit_sits_at_r_3m() {
    let m = 1.0;
    let bh = Schwarzschild::new(m);
    let null_at = |r: f64| {
        let f = 1.0 - 2.0 * m / r;
        // equatorial, r' = 0, -f t'² + r² φ'² = 0 with t' = 1
        Vector4::new(1.0, 0.0, 0.0, f.sqrt() / r)
    };
    for (r, sign) in [(3.0 * m, 0.0), (3.3 * m, 1.0), (2.8 * m, -1.0)] {
        let q = Vector4::new(0.0, r, PI / 2.0, 0.0);
        let a = -bh.gamma_vv(&q, &null_at(r)).unwrap();
        if sign == 0.0 {
            assert_abs_diff_eq!(a[1], 0.0, epsilon = 1e-16);
        } else {
            // outside 3M the ray escapes outward, inside it falls: r'' has that sign
            assert!(a[1] * sign > 1e-3, "r = {r}: r'' = {}", a[1]);
        }
    }
    // one full turn on the (unstable) photon sphere: φ advances 2π in t = 2π · 3√3 M
    let q0 = Vector4::new(0.0, 3.0 * m, PI / 2.0, 0.0);
    let v0 = null_at(3.0 * m);
    let period = 2.0 * PI * 27f64.sqrt() * m;
    let (kind, traj) =
        geodesic_with_character(&bh, &q0, &v0, period, &Method::dopri5(1e-12), None, 1e-12)
            .unwrap();
    assert_eq!(kind, CausalCharacter::Null);
    let (_, q1, v1) = traj.last();
    assert_abs_diff_eq!(q1[1], 3.0 * m, epsilon = 1e-8);
    assert_relative_eq!(q1[3], 2.0 * PI, max_relative = 1e-9);
    assert_abs_diff_eq!(bh.inner(&q1, &v1, &v1), 0.0, epsilon = 1e-14);
}

#[test]
fn circular_timelike_orbit_has_the_closed_form_period() {
    let m = 1.0;
    let bh = Schwarzschild::new(m);
    let big_r = 10.0 * m;
    let gamma = 1.0 / (1.0 - 3.0 * m / big_r).sqrt();
    // dφ/dt = √(M/R³) exactly (Kepler's third law in Schwarzschild time)
    let omega = (m / big_r.powi(3)).sqrt();
    let v0 = Vector4::new(gamma, 0.0, 0.0, omega * gamma);
    let q0 = Vector4::new(0.0, big_r, PI / 2.0, 0.0);
    assert_relative_eq!(bh.inner(&q0, &v0, &v0), -1.0, max_relative = 1e-14);
    assert_eq!(
        bh.causal_character(&q0, &v0, 1e-12),
        CausalCharacter::Timelike
    );
    assert_relative_eq!(bh.norm(&q0, &v0), 1.0, max_relative = 1e-14);
    let proper_period = 2.0 * PI / (omega * gamma);
    let (_, traj) = geodesic_with_character(
        &bh,
        &q0,
        &v0,
        proper_period,
        &Method::dopri5(1e-12),
        None,
        1e-12,
    )
    .unwrap();
    let (_, q1, v1) = traj.last();
    assert_relative_eq!(q1[3], 2.0 * PI, max_relative = 1e-9);
    assert_relative_eq!(q1[0], 2.0 * PI / omega, max_relative = 1e-9);
    assert_relative_eq!(q1[1], big_r, max_relative = 1e-9);
    assert_relative_eq!(bh.inner(&q1, &v1, &v1), -1.0, max_relative = 1e-13);
    let (e0, l0) = bh.energy_angular_momentum(&q0, &v0);
    let (e1, l1) = bh.energy_angular_momentum(&q1, &v1);
    assert_relative_eq!(e1, e0, max_relative = 1e-10);
    assert_relative_eq!(l1, l0, max_relative = 1e-10);
}

#[test]
fn a_radial_light_ray_crosses_the_horizon_in_eddington_finkelstein_coordinates() {
    // ingoing radial null rays are v = const with r an affine parameter: r(λ) = r₀ − λ
    let ef = EddingtonFinkelstein::new(1.0);
    let q0 = Vector4::new(0.0, 3.0, PI / 2.0, 0.0);
    let v0 = Vector4::new(0.0, -1.0, 0.0, 0.0);
    let (kind, traj) = geodesic_with_character(
        &ef,
        &q0,
        &v0,
        2.5,
        &Method::dopri5(1e-12),
        Some(0.25),
        1e-12,
    )
    .unwrap();
    assert_eq!(kind, CausalCharacter::Null);
    for (t, q) in traj.t.iter().zip(traj.q.iter()) {
        assert_abs_diff_eq!(q[1], 3.0 - t, epsilon = 1e-12);
        assert_abs_diff_eq!(q[0], 0.0, epsilon = 1e-12);
    }
    assert!(traj.last().1[1] < 1.0); // well inside r = 2M
}

#[test]
fn de_sitter_has_constant_curvature_h2() {
    let h = 0.7;
    let ds = DeSitter::<4>::new(h);
    let q = Vector4::new(0.4, -1.0, 0.5, 2.0);
    let k = Curvature::at(&ds, &q).unwrap();
    let g = ds.at(&q).unwrap();
    for i in 0..4 {
        for j in 0..4 {
            for kk in 0..4 {
                for l in 0..4 {
                    let expect = h * h * (g[(i, kk)] * g[(j, l)] - g[(i, l)] * g[(j, kk)]);
                    assert_abs_diff_eq!(k.lowered(i, j, kk, l), expect, epsilon = 1e-12);
                }
            }
        }
    }
    let t = Vector4::new(1.0, 0.2, 0.0, 0.0); // timelike
    let x = Vector4::new(0.0, 1.0, 0.3, 0.0);
    let y = Vector4::new(0.1, 0.0, 1.0, -0.5);
    for (u, w) in [(t, x), (x, y), (t, y)] {
        assert_relative_eq!(k.sectional(&u, &w).unwrap(), h * h, max_relative = 1e-11);
    }
    // a null plane is degenerate: no sectional curvature
    let a = (-h * q[0]).exp();
    let null = Vector4::new(1.0, a, 0.0, 0.0);
    let z = Vector4::new(0.0, 0.0, 0.0, 1.0);
    assert_abs_diff_eq!(ds.inner(&q, &null, &null), 0.0, epsilon = 1e-15);
    assert!(k.sectional(&null, &z).is_err());
    assert_relative_eq!(k.scalar(), 12.0 * h * h, max_relative = 1e-12);
}

#[test]
fn minkowski_is_flat_and_its_geodesics_are_straight() {
    let q = Vector4::new(1.0, 2.0, -3.0, 0.5);
    let gamma = LeviCivita::at(&Minkowski::<4>, &q).unwrap().christoffel();
    assert_abs_diff_eq!(gamma, Christoffel::zeros(), epsilon = 0.0);
    let k = Curvature::at(&Minkowski::<4>, &q).unwrap();
    assert_abs_diff_eq!(k.kretschmann(), 0.0, epsilon = 0.0);
    let v = Vector4::new(2.0, 0.5, 0.1, 0.0);
    assert_eq!(
        Minkowski::<4>.causal_character(&q, &v, 1e-12),
        CausalCharacter::Timelike
    );
    // |v| = sqrt(|g(v, v)|) = sqrt(4 − 0.26)
    assert_relative_eq!(
        Minkowski::<4>.norm(&q, &v),
        (4.0f64 - 0.26).sqrt(),
        max_relative = 1e-15
    );
    let speed = ConstantSpeed {
        metric: &Minkowski::<4>,
        value: -3.74,
    };
    let opts = IntegrateOptions::new(Method::dopri5(1e-10), 3.0).projected_by(&speed);
    let traj = integrate(&Geodesic(&Minkowski::<4>), &q, &v, &opts).unwrap();
    assert_relative_eq!(traj.last().1, q + v * 3.0, max_relative = 1e-12);
}

/// `Real` bound in scope for `metric_fn!`.
#[allow(dead_code)]
fn _uses<T: Real>(_: SVector<T, 1>) {}

#[test]
fn the_conformance_suite_runs_on_lorentzian_metrics() {
    use covariant_geom::testing::check_metric;
    let q = Vector4::new(0.3, 5.0, 1.1, 0.4);
    for report in [
        check_metric(&Schwarzschild::new(1.0), &q, 1e-5).unwrap(),
        check_metric(&EddingtonFinkelstein::new(1.0), &q, 1e-5).unwrap(),
        check_metric(&DeSitter::<4>::new(0.7), &q, 1e-5).unwrap(),
        check_metric(&Minkowski::<4>, &q, 1e-5).unwrap(),
    ] {
        assert!(report.passed(1e-10), "{report:?}");
    }
}

/// The orbit angle swept by a light ray of impact parameter `b` (mass `m`) from `u = 1/r` at
/// `ua` in to its closest approach and out to `ub`, from the orbit equation
/// `(du/dφ)² = P(u) = 1/b² − u² + 2m u³`: `Δφ = ∫ du / √P` on both legs. With `u0` the root of
/// `P` at the closest approach, `P(u) = (u0 − u) R(u)` with `R` quadratic, and `u = u0 − w²`
/// turns each leg into `∫₀^√(u0 − u) 2 dw / √R(u0 − w²)`, a smooth integrand (Simpson's rule).
fn light_ray_sweep(m: f64, b: f64, ua: f64, ub: f64) -> f64 {
    let p = |u: f64| 1.0 / (b * b) - u * u + 2.0 * m * u * u * u;
    // the root between 0 (P > 0) and the photon sphere u = 1/(3m) (P < 0 for b > 3√3 m)
    let (mut lo, mut hi) = (0.0, 1.0 / (3.0 * m));
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if p(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let u0 = 0.5 * (lo + hi);
    // P(u) = (u − u0)(2m u² + q1 u + q0) by synthetic division
    let (q1, q0) = (-1.0 + 2.0 * m * u0, u0 * (-1.0 + 2.0 * m * u0));
    let r = |u: f64| -(2.0 * m * u * u + q1 * u + q0);
    let leg = |u: f64| {
        let top = (u0 - u).sqrt();
        let n = 4000;
        let h = top / n as f64;
        let f = |w: f64| 2.0 / r(u0 - w * w).sqrt();
        let mut s = f(0.0) + f(top);
        for k in 1..n {
            s += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    };
    leg(ua) + leg(ub)
}

/// Light bending: the ray's swept angle matches the orbit equation's quadrature, in the strong
/// field (b = 5.5M, just outside capture at 3√3 M ≈ 5.196M, bent by more than a right angle)
/// and in the weak field, where the deflection is `4M/b + 15πM²/(4b²) + 128M³/(3b³) + …`
/// (Keeton & Petters 2005); the ray stays null to round-off.
#[test]
fn light_rays_bend_as_the_orbit_equation_says() {
    let bh = Schwarzschild::new(1.0);
    for (b, r0) in [(5.5, 60.0), (8.0, 60.0), (30.0, 500.0)] {
        let ray = bh.light_ray(b, r0, 1e-12, None).unwrap();
        let (_, q, v) = ray.trajectory.last();
        let sweep = light_ray_sweep(1.0, b, 1.0 / r0, 1.0 / q[1]);
        assert!(
            (q[3] - sweep).abs() < 1e-9,
            "b = {b}: swept {} against {sweep}",
            q[3]
        );
        // the deflection from the end state's direction, by the same geometry
        let beta = |r: f64, rdot: f64| (b / r).atan2(rdot);
        let f0 = 1.0 - 2.0 / r0;
        let start = beta(r0, -(1.0 - f0 * b * b / (r0 * r0)).sqrt());
        let turn = q[3] + beta(q[1], v[1]) - start;
        let expected = turn;
        assert!(
            (ray.deflection - expected).abs() < 1e-8,
            "b = {b}: deflection {} against {expected}",
            ray.deflection
        );
        for (qi, vi) in ray.trajectory.q.iter().zip(&ray.trajectory.v) {
            assert!(bh.inner(qi, vi, vi).abs() < 1e-12 * vi[0] * vi[0]);
        }
    }
    // strong field: bent by more than 90 degrees at b = 5.5M, and by more than 180 degrees
    // (unwrapped) at 5.3M, where the ray winds around the photon sphere
    assert!(bh.light_ray(5.5, 60.0, 1e-12, None).unwrap().deflection > PI / 2.0);
    let winding = bh.light_ray(5.3, 100.0, 1e-12, None).unwrap();
    let (_, q, _) = winding.trajectory.last();
    let sweep = light_ray_sweep(1.0, 5.3, 1e-2, 1.0 / q[1]);
    assert!((q[3] - sweep).abs() < 1e-9 && winding.deflection > PI);
    // weak field, source and observer at r0 = 10³ b: the series to (M/b)³, whose next term
    // (about 170 (M/b)⁴) and the finite distance (about 2Mb/r0²) are each below 1e-8 here
    let b = 1000.0;
    let d = bh.light_ray(b, 1e6, 1e-12, None).unwrap().deflection;
    let series = 4.0 / b + 15.0 * PI / (4.0 * b * b) + 128.0 / (3.0 * b * b * b);
    assert!(
        (d - series).abs() < 1e-8,
        "deflection {d:e} against the series {series:e}"
    );
}

/// Perihelion precession: the advance per orbit measured on the integrated orbit matches the
/// closed-form quadrature, which matches the post-Newtonian series
/// `6πM/p + (3π/2)(18 + e²)(M/p)²` to `O((M/p)³)`; the orbit keeps `g(u, u) = −1`, and bad
/// parameters are typed errors.
#[test]
fn bound_orbits_precess_by_the_closed_form() {
    let bh = Schwarzschild::new(1.0);
    for (p, e) in [(12.0, 0.5), (20.0, 0.5), (100.0, 0.3)] {
        let orbit = bh.bound_orbit(p, e, 4.5, 1e-12, Some(1.0)).unwrap();
        assert_eq!(orbit.periapses.len(), 4, "p = {p}");
        let exact = bh.periapsis_advance(p, e);
        assert!(
            (orbit.advance - exact).abs() < 1e-8 * exact.max(1.0),
            "p = {p}, e = {e}: {} against {exact}",
            orbit.advance
        );
        let traj = &orbit.trajectory;
        for (qi, vi) in traj.q.iter().zip(&traj.v) {
            assert!((bh.inner(qi, vi, vi) + 1.0).abs() < 1e-12);
        }
        // r stays between periapsis and apoapsis
        let (rp, ra) = (p / (1.0 + e), p / (1.0 - e));
        assert!(
            traj.q
                .iter()
                .all(|q| q[1] > rp * (1.0 - 1e-9) && q[1] < ra * (1.0 + 1e-9))
        );
    }
    for (p, e) in [(1000.0, 0.2), (5000.0, 0.6)] {
        let series = 6.0 * PI / p + 1.5 * PI * (18.0 + e * e) / (p * p);
        let d = bh.periapsis_advance(p, e);
        assert!(
            (d - series).abs() < 2e3 / (p * p * p),
            "p = {p}: {d} against {series}"
        );
    }
    let invalid = |r: Result<_, GeomError>, name: &str| {
        assert!(
            matches!(r, Err(GeomError::InvalidArgument { name: n, .. }) if n == name),
            "{name}"
        );
    };
    invalid(bh.bound_orbit(7.0, 0.5, 1.0, 1e-12, None).map(|_| ()), "p");
    invalid(bh.bound_orbit(20.0, 1.0, 1.0, 1e-12, None).map(|_| ()), "e");
    invalid(
        bh.bound_orbit(20.0, 0.5, 0.0, 1e-12, None).map(|_| ()),
        "radial_periods",
    );
    invalid(
        bh.bound_orbit(20.0, 0.5, 1.0, f64::NAN, None).map(|_| ()),
        "rtol",
    );
    invalid(bh.light_ray(5.0, 60.0, 1e-12, None).map(|_| ()), "b");
    invalid(bh.light_ray(8.0, 8.0, 1e-12, None).map(|_| ()), "r0");
    invalid(
        Schwarzschild::new(-1.0)
            .light_ray(8.0, 60.0, 1e-12, None)
            .map(|_| ()),
        "mass",
    );
    assert!(bh.periapsis_advance(7.0, 0.5).is_nan());
}
