//! Jacobi fields, conjugate points, the logarithm by shooting, the distance and the Fréchet mean,
//! against closed forms.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_geom::connection::exp;
use covariant_geom::jacobi::{exp_with_differential, first_conjugate_point, jacobi_fields};
use covariant_geom::log::{LogOptions, distance, log, log_from, shooting_log};
use covariant_geom::mean::{MeanOptions, frechet_mean};
use covariant_geom::spaces::{
    EmbeddedTorus, FlatTorus, Minkowski, PoincareHalfPlane, S2, Schwarzschild, SphereSpherical,
    SphereStereographic,
};
use covariant_geom::{GeomError, Metric};
use nalgebra::{Matrix2, Matrix2x1, Vector2, Vector3, Vector4};
use std::f64::consts::{FRAC_PI_2, PI};

#[test]
fn jacobi_field_on_a_sphere_is_sin_t_and_vanishes_at_pi() {
    // stereographic chart of the sphere of radius 2: curvature 1/4, a unit-speed geodesic has
    // normal Jacobi fields |J(t)| = 2 sin(t / 2) |DJ/dt(0)|, vanishing at t = 2π.
    let s = SphereStereographic::new(2.0);
    let q = Vector2::new(0.7, -0.4);
    let g = s.at(&q).unwrap();
    let v =
        Vector2::new(1.0, 0.5) / (Vector2::new(1.0, 0.5).dot(&(g * Vector2::new(1.0, 0.5)))).sqrt();
    // a unit normal w ⊥_g v
    let w0 = Vector2::new(-(g * v)[1], (g * v)[0]);
    let w = w0 / s.norm(&q, &w0);
    assert_abs_diff_eq!(s.inner(&q, &v, &w), 0.0, epsilon = 1e-15);
    let fields = jacobi_fields(
        &s,
        &q,
        &v,
        &Matrix2x1::zeros(),
        &Matrix2x1::from_column_slice(w.as_slice()),
        5.0,
        1e-10,
    )
    .unwrap();
    assert!(fields.t.len() > 10);
    for ((t, qt), j) in fields.t.iter().zip(fields.q.iter()).zip(fields.j.iter()) {
        let jt = Vector2::new(j[(0, 0)], j[(1, 0)]);
        assert_abs_diff_eq!(s.norm(qt, &jt), 2.0 * (t / 2.0).sin(), epsilon = 1e-8);
    }
    let tc = first_conjugate_point(&s, &q, &v, 8.0, 1e-10)
        .unwrap()
        .unwrap();
    assert_relative_eq!(tc, 2.0 * PI, max_relative = 1e-8);
    // the unit sphere in its spherical chart, along the equator: conjugate at π
    let tc = first_conjugate_point(
        &SphereSpherical::unit(),
        &Vector2::new(FRAC_PI_2, 0.3),
        &Vector2::new(0.0, 1.0),
        4.0,
        1e-10,
    )
    .unwrap()
    .unwrap();
    assert_relative_eq!(tc, PI, max_relative = 1e-8);
}

#[test]
fn no_conjugate_points_in_negative_curvature() {
    let found = first_conjugate_point(
        &PoincareHalfPlane,
        &Vector2::new(0.0, 1.0),
        &Vector2::new(1.0, 0.3),
        6.0,
        1e-10,
    )
    .unwrap();
    assert_eq!(found, None);
}

#[test]
fn jacobi_field_of_the_hyperbolic_plane_grows_as_sinh() {
    // curvature −1: a unit normal field from zero has |J(t)| = sinh t
    let h = PoincareHalfPlane;
    let q = Vector2::new(0.2, 1.5);
    let v = Vector2::new(1.5, 0.0); // |v|_g = 1
    let w = Vector2::new(0.0, 1.5);
    let f = jacobi_fields(
        &h,
        &q,
        &v,
        &Matrix2x1::zeros(),
        &Matrix2x1::new(w[0], w[1]),
        2.0,
        1e-10,
    )
    .unwrap();
    for ((t, qt), j) in f.t.iter().zip(f.q.iter()).zip(f.j.iter()) {
        let jt = Vector2::new(j[(0, 0)], j[(1, 0)]);
        assert_relative_eq!(
            h.norm(qt, &jt),
            t.sinh(),
            epsilon = 1e-12,
            max_relative = 1e-8
        );
    }
}

#[test]
fn differential_of_exp_matches_central_differences() {
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let q = Vector2::new(0.3, 0.2);
    let v = Vector2::new(0.6, 0.9);
    let (p, d) = exp_with_differential(&torus, &q, &v, 1e-13, 1e-10).unwrap();
    assert_relative_eq!(p, exp(&torus, &q, &v, 1e-13).unwrap(), epsilon = 1e-11);
    let h = 1e-5;
    let mut fd = Matrix2::zeros();
    for i in 0..2 {
        let mut e = Vector2::zeros();
        e[i] = h;
        let col = (exp(&torus, &q, &(v + e), 1e-13).unwrap()
            - exp(&torus, &q, &(v - e), 1e-13).unwrap())
            / (2.0 * h);
        fd.set_column(i, &col);
    }
    // central differences: truncation O(h²) ≈ 1e-10, round-off 1e-13 / h = 1e-8
    assert_relative_eq!(d, fd, epsilon = 1e-7);
}

#[test]
fn log_inverts_exp_on_the_torus_of_revolution() {
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let q = Vector2::new(0.3, 0.2);
    for v in [
        Vector2::new(0.6, 0.9),
        Vector2::new(-1.0, 0.4),
        Vector2::new(0.05, -1.5),
        Vector2::new(1e-4, 2e-4),
    ] {
        let p = exp(&torus, &q, &v, 1e-14).unwrap();
        let w = log(&torus, &q, &p, &LogOptions::default()).unwrap();
        assert_abs_diff_eq!(w, v, epsilon = 1e-10);
        let d = distance(&torus, &q, &p, &LogOptions::default()).unwrap();
        assert_relative_eq!(d, torus.norm(&q, &v), max_relative = 1e-9);
    }
}

#[test]
fn closed_form_logs_agree_with_the_shooting_solver() {
    let opts = LogOptions::default();
    // sphere, spherical chart
    let s = SphereSpherical::new(1.5);
    for (q, p) in [
        (Vector2::new(1.0, 0.2), Vector2::new(1.9, -0.4)),
        (Vector2::new(0.4, 1.0), Vector2::new(2.0, 2.5)),
    ] {
        let closed = s.log(&q, &p).unwrap();
        let shot = shooting_log(&s, &q, &p, &opts).unwrap();
        assert_abs_diff_eq!(shot, closed, epsilon = 1e-9);
        assert_relative_eq!(
            s.norm(&q, &shooting_log(&s, &q, &p, &opts).unwrap()),
            s.distance(&q, &p),
            max_relative = 1e-9
        );
    }
    // hyperbolic half-plane
    let h = PoincareHalfPlane;
    for (q, p) in [
        (Vector2::new(0.0, 1.0), Vector2::new(1.0, 2.0)),
        (Vector2::new(0.5, 0.3), Vector2::new(-0.7, 0.9)),
        (Vector2::new(0.2, 1.0), Vector2::new(0.2, 4.0)),
    ] {
        let closed = h.log(&q, &p);
        let shot = shooting_log(&h, &q, &p, &opts).unwrap();
        assert_abs_diff_eq!(shot, closed, epsilon = 1e-9);
        assert_relative_eq!(
            h.norm(&q, &closed),
            h.distance(&q, &p),
            max_relative = 1e-12
        );
        assert_relative_eq!(
            h.norm(&q, &shooting_log(&h, &q, &p, &opts).unwrap()),
            h.distance(&q, &p),
            max_relative = 1e-9
        );
    }
    // flat torus: the residual is in raw coordinates, so the target is given by the
    // representative at the short way round, q + difference(p, q)
    let t = FlatTorus::<2>;
    let (q, p) = (Vector2::new(3.0, 0.5), Vector2::new(-3.0, 1.0));
    let closed = t.log(&q, &p);
    assert_abs_diff_eq!(
        shooting_log(&t, &q, &(q + closed), &opts).unwrap(),
        closed,
        epsilon = 1e-12
    );
    assert_relative_eq!(
        t.distance(&q, &p),
        ((2.0 * PI - 6.0).powi(2) + 0.25f64).sqrt(),
        max_relative = 1e-14
    );
}

#[test]
fn log_reports_conjugate_points_and_non_convergence() {
    let s = SphereSpherical::unit();
    let q = Vector2::new(FRAC_PI_2, 0.0);
    // from the guess v = (0, π), exp's differential is singular (the antipode is conjugate):
    // Newton cannot start there, and the continuation from q finds the minimizing geodesic
    let p = Vector2::new(FRAC_PI_2 + 0.2, PI - 0.1);
    let v = log_from(&s, &q, &p, &Vector2::new(0.0, PI), &LogOptions::default()).unwrap();
    assert_abs_diff_eq!(v, s.log(&q, &p).unwrap(), epsilon = 1e-9);
    let opts = LogOptions {
        max_iterations: 1,
        ..LogOptions::default()
    };
    match log(
        &EmbeddedTorus::new(2.0, 1.0),
        &Vector2::new(0.3, 0.2),
        &Vector2::new(1.5, 1.6),
        &opts,
    ) {
        Err(GeomError::NotConverged {
            estimate, residual, ..
        }) => {
            assert_eq!(estimate.len(), 2);
            assert!(residual > 0.0);
        }
        other => panic!("expected non-convergence, got {other:?}"),
    }
    // no distance without a Riemannian metric
    let e = distance(
        &Minkowski::<4>,
        &Vector4::zeros(),
        &Vector4::x(),
        &LogOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, GeomError::NotRiemannian { negative: 1, .. }));
    // but the logarithm exists: between two events of Schwarzschild spacetime
    let bh = Schwarzschild::new(1.0);
    let (q, v) = (
        Vector4::new(0.0, 10.0, FRAC_PI_2, 0.0),
        Vector4::new(1.2, 0.1, 0.0, 0.03),
    );
    let p = exp(&bh, &q, &v, 1e-13).unwrap();
    assert_abs_diff_eq!(
        log(&bh, &q, &p, &LogOptions::default()).unwrap(),
        v,
        epsilon = 1e-9
    );
}

#[test]
fn frechet_mean_of_a_symmetric_configuration() {
    // four points at distance a from the equator point (π/2, 0): symmetric under the isometries
    // θ ↦ π − θ and φ ↦ −φ, so the mean is that point. By the shooting solver in the chart:
    let s = SphereSpherical::unit();
    let a = 0.4;
    let c = Vector2::new(FRAC_PI_2, 0.0);
    let pts = [
        c + Vector2::new(a, 0.0),
        c - Vector2::new(a, 0.0),
        c + Vector2::new(0.0, a),
        c - Vector2::new(0.0, a),
    ];
    let opts = LogOptions::default();
    let m = frechet_mean(
        &pts,
        None,
        &Vector2::new(FRAC_PI_2 + 0.1, 0.05),
        |m, v| {
            exp(&s, m, v, 1e-12).map_err(|e| GeomError::InvalidArgument {
                name: "exp",
                reason: e.to_string(),
            })
        },
        |m, x| log(&s, m, x, &opts),
        &MeanOptions {
            tol: 1e-11,
            max_iterations: 100,
        },
    )
    .unwrap();
    assert_abs_diff_eq!(m, c, epsilon = 1e-9);
    // by the closed form on unit vectors, with weights: two pairs about the north pole
    let at = |th: f64, ph: f64| Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
    let pts = [
        at(0.5, 0.0),
        at(0.5, PI),
        at(0.8, FRAC_PI_2),
        at(0.8, -FRAC_PI_2),
    ];
    let m = frechet_mean(
        &pts,
        Some(&[2.0, 2.0, 1.0, 1.0]),
        &pts[0],
        |p, v| Ok(S2::exp(p, v)),
        S2::log,
        &MeanOptions::default(),
    )
    .unwrap();
    assert_abs_diff_eq!(m, Vector3::z(), epsilon = 1e-12);
    // and the weighted mean of two points lies on their geodesic at the weight ratio
    let (x, y) = (at(0.3, 0.0), at(1.3, 0.0));
    let m = frechet_mean(
        &[x, y],
        Some(&[3.0, 1.0]),
        &x,
        |p, v| Ok(S2::exp(p, v)),
        S2::log,
        &MeanOptions::default(),
    )
    .unwrap();
    assert_abs_diff_eq!(m, at(0.55, 0.0), epsilon = 1e-12);
    assert!(
        frechet_mean::<Vector3<f64>, 3, _, _>(
            &[],
            None,
            &x,
            |p, v| Ok(S2::exp(p, v)),
            S2::log,
            &MeanOptions::default()
        )
        .is_err()
    );
}
