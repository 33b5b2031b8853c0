//! The geometry figures of `reproduce`: the S² chart switch and the long-time energy plot,
//! their data against closed forms, and the sphere figure's error cases.

use super::{TempDir, assert_nothing_written, check_png, check_svg};
use covariant_app::figures::{FigureError, OrbitCircle, SphereCircle, orbit_plane, sphere_charts};
use covariant_app::geometry::{
    pole_to_pole_geodesic, schwarzschild_orbits, torus_energy_errors, write_geometry_figures,
};
use covariant_geom::integrate::Method;

/// The geodesic from (1, 0, 0) heading north is the great circle (cos t, 0, sin t) in the x-z
/// plane: every sample is on it to 1e-9, it switches charts four times a turn (near each pole
/// into the x-axis chart, and near (±1, 0, 0) back), each where the chart left rates the point
/// below ½, and after ten turns it is back at its start to 1e-8.
#[test]
fn pole_to_pole_geodesic_is_the_great_circle_and_switches_charts() {
    let dt = 0.01;
    let (points, charts, closure) = pole_to_pole_geodesic(10, dt).unwrap();
    assert_eq!(points.len(), charts.len());
    for (k, p) in points.iter().enumerate() {
        let t = (k as f64 * dt).min(10.0 * std::f64::consts::TAU);
        let exact = [t.cos(), 0.0, t.sin()];
        let err = (0..3).map(|i| (p[i] - exact[i]).abs()).fold(0.0, f64::max);
        assert!(err < 1e-9, "sample {k} (t = {t}): {p:?} vs {exact:?}");
    }
    let one_turn = (std::f64::consts::TAU / dt) as usize;
    let switches = charts[..one_turn]
        .windows(2)
        .filter(|w| w[0] != w[1])
        .count();
    assert_eq!(switches, 4);
    // a chart of spherical coordinates about an axis rates a point by sin θ = √(1 − (axis · p)²)
    // and is left below ½ at the end of an accepted step: every sample is inside its chart's
    // domain (away from that chart's poles), and at every switch the chart left rates the
    // point below ½
    let quality =
        |c: usize, p: &[f64; 3]| (1.0 - if c == 0 { p[2] * p[2] } else { p[0] * p[0] }).sqrt();
    for (k, (p, &c)) in points.iter().zip(&charts).enumerate() {
        assert!(quality(c, p) > 0.1, "sample {k}: {p:?} in chart {c}");
        if k > 0 && charts[k - 1] != c {
            assert!(quality(charts[k - 1], p) < 0.5, "switch at {k}: {p:?}");
        }
    }
    assert!(closure < 1e-8, "closure {closure:e}");
}

/// The energy error on the torus geodesic over t = 2000: Gauss-Legendre's stays bounded (its
/// last bins no larger than 1.5 times its first), Dormand-Prince's grows (its last bin at
/// least 3 times its first).
#[test]
fn torus_energy_errors_are_bounded_for_gauss_legendre_and_grow_for_dormand_prince() {
    let (t, runs) = torus_energy_errors(
        &[
            ("DP", Method::dopri5(1e-9)),
            ("GL", Method::gauss_legendre(0.35)),
        ],
        2000.0,
        20,
    )
    .unwrap();
    assert_eq!(t.len(), 20);
    assert!((t[19] - 2000.0).abs() < 1e-9);
    let (dp, gl) = (&runs[0], &runs[1]);
    assert!(gl.steps < dp.steps);
    let first = |r: &[f64]| r[..3].iter().copied().fold(0.0, f64::max);
    let last = |r: &[f64]| r[17..].iter().copied().fold(0.0, f64::max);
    assert!(last(&gl.error) <= 1.5 * first(&gl.error), "{:?}", gl.error);
    assert!(gl.error.iter().all(|&e| e < 1e-7), "{:?}", gl.error);
    assert!(last(&dp.error) >= 3.0 * first(&dp.error), "{:?}", dp.error);
    let err = torus_energy_errors(&[("GL", Method::gauss_legendre(0.35))], -1.0, 3).unwrap_err();
    assert!(err.to_string().contains("horizon"), "{err}");
}

/// The relativity figure's data: the rays start at r = 100 M, pass outside the photon sphere
/// and head out again (the closest approach r_min of a ray of impact parameter b solves
/// b² = r³/(r − 2M), which the samples reach from above), bending more the closer they pass;
/// the orbit stays between its periapsis p/(1 + e) and apoapsis p/(1 − e) and advances by the
/// closed form per orbit. A captured ray (b ≤ 3√3 M) is a typed error.
#[test]
fn schwarzschild_orbits_bend_and_precess() {
    let (rays, orbit) = schwarzschild_orbits(&[5.3, 6.0, 8.0, 12.0]).unwrap();
    let radius = |p: &[f64; 2]| p[0].hypot(p[1]);
    assert!(rays[0].deflection > std::f64::consts::PI);
    let mut previous = f64::INFINITY;
    for ray in &rays {
        // closest approach: b² = r³ / (r − 2) by bisection on (3, b)
        let (mut lo, mut hi) = (3.0, ray.b);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if mid * mid * mid / (mid - 2.0) < ray.b * ray.b {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let r_min = ray.points.iter().map(radius).fold(f64::INFINITY, f64::min);
        assert!(
            r_min >= lo - 1e-9 && r_min < lo + 1e-3,
            "b = {}: {r_min} vs {lo}",
            ray.b
        );
        assert!((radius(&ray.points[0]) - 100.0).abs() < 1e-12);
        // heading out again at the end
        let n = ray.points.len();
        assert!(radius(&ray.points[n - 1]) > radius(&ray.points[n - 10]));
        assert!(radius(&ray.points[n - 1]) > 10.0 * r_min.min(5.0));
        assert!(ray.deflection < previous && ray.deflection > 4.0 / ray.b);
        // the chord directions of the first and last sample pairs turn by the deflection,
        // up to whole turns (the deflection is unwrapped; b = 5.3M winds past a half turn)
        let chord = |a: &[f64; 2], b: &[f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
        let (p, n) = (&ray.points, ray.points.len());
        let turn = chord(&p[n - 2], &p[n - 1]) - chord(&p[0], &p[1]) - ray.deflection;
        let tau = std::f64::consts::TAU;
        assert!(
            (turn - tau * (turn / tau).round()).abs() < 1e-2,
            "b = {}",
            ray.b
        );
        previous = ray.deflection;
    }
    let (rp, ra) = (orbit.p / (1.0 + orbit.e), orbit.p / (1.0 - orbit.e));
    assert!(
        orbit
            .points
            .iter()
            .all(|p| radius(p) > rp - 1e-9 && radius(p) < ra + 1e-9)
    );
    assert!((orbit.advance - orbit.exact).abs() < 1e-8, "{orbit:?}");
    assert!(schwarzschild_orbits(&[5.0]).is_err());
}

/// Bad input to the orbit figure is a typed error and writes nothing.
#[test]
fn orbit_figure_errors() {
    let dir = TempDir::new("orbit-errors");
    let out = dir.path("bad");
    let path = [[1.0, 0.0], [0.0, 1.0]];
    let circle = OrbitCircle {
        label: "horizon",
        radius: 2.0,
        filled: true,
    };
    assert!(matches!(
        orbit_plane(&out, "t", &[], &[circle], 5.0, ""),
        Err(FigureError::Empty { .. })
    ));
    assert!(matches!(
        orbit_plane(&out, "t", &[("a", &path[..1])], &[circle], 5.0, ""),
        Err(FigureError::TooFew { .. })
    ));
    assert!(matches!(
        orbit_plane(
            &out,
            "t",
            &[("a", &[[f64::NAN, 0.0], [0.0, 1.0]])],
            &[],
            5.0,
            ""
        ),
        Err(FigureError::NonFinite { index: 0, .. })
    ));
    assert!(matches!(
        orbit_plane(&out, "t", &[("a", &path)], &[], -1.0, ""),
        Err(FigureError::InvalidParameter { .. })
    ));
    let bad = OrbitCircle {
        radius: 0.0,
        ..circle
    };
    assert!(matches!(
        orbit_plane(&out, "t", &[("a", &path)], &[bad], 5.0, ""),
        Err(FigureError::InvalidParameter { .. })
    ));
    assert_nothing_written(&out);
    orbit_plane(&out, "t", &[("a", &path)], &[circle], 5.0, "note").unwrap();
    check_svg(&out, &["horizon", "note"]);
    check_png(&out);
}

/// The three geometry figures are written as SVG and PNG.
#[test]
fn geometry_figures_are_written() {
    let dir = TempDir::new("geometry");
    let written = write_geometry_figures(&dir.0).unwrap();
    assert_eq!(written.len(), 3);
    check_svg(&written[0], &["Gauss-Legendre (GL)", "DP 1e-10: "]);
    check_svg(&written[1], &["spherical about z", "chart switch (4)"]);
    check_svg(
        &written[2],
        &["photon sphere r = 3M", "light, b = 5.3M: bent", "°/orbit"],
    );
    for p in &written {
        check_png(p);
    }
}

/// Bad input to the sphere figure is a typed error and writes nothing.
#[test]
fn sphere_errors() {
    let dir = TempDir::new("sphere-errors");
    let out = dir.path("bad");
    let pts = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let circle = SphereCircle {
        axis: [0.0, 0.0, 1.0],
        height: 0.5,
        chart: 0,
    };
    let names = ["a", "b"];
    let draw = |points: &[[f64; 3]], charts: &[usize], circles: &[SphereCircle]| {
        sphere_charts(&out, "t", points, charts, &names, circles, "c", "n")
    };
    assert!(matches!(
        draw(&pts[..1], &[0], &[]),
        Err(FigureError::TooFew { .. })
    ));
    assert!(matches!(
        draw(&pts, &[0], &[]),
        Err(FigureError::LengthMismatch { .. })
    ));
    assert!(matches!(
        draw(&[[f64::NAN, 0.0, 0.0], pts[1]], &[0, 0], &[]),
        Err(FigureError::NonFinite { index: 0, .. })
    ));
    assert!(matches!(
        draw(&[[2.0, 0.0, 0.0], pts[1]], &[0, 0], &[]),
        Err(FigureError::InvalidParameter { what: "points", .. })
    ));
    assert!(matches!(
        draw(&pts, &[0, 2], &[]),
        Err(FigureError::InvalidParameter { what: "charts", .. })
    ));
    let flat = SphereCircle {
        height: 1.0,
        ..circle
    };
    assert!(matches!(
        draw(&pts, &[0, 1], &[flat]),
        Err(FigureError::InvalidParameter {
            what: "circles",
            ..
        })
    ));
    assert_nothing_written(&out);
    draw(&pts, &[0, 1], &[circle]).unwrap();
    check_svg(&out, &["chart switch (1)"]);
    check_png(&out);
}
