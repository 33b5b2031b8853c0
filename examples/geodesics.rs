//! Geodesics and holonomy on the sphere and the torus, each number printed beside its closed
//! form.
//!
//! Run with `cargo run --release --example geodesics`.

use covariant::geom::connection::{exp, geodesic, parallel_transport};
use covariant::geom::integrate::Method;
use covariant::geom::spaces::{EmbeddedTorus, SphereSpherical};
use covariant::geom::{Chart, Curvature, GeomError, Metric, SmoothMap};
use nalgebra::Vector2;
use std::f64::consts::{FRAC_PI_2, PI};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    sphere_exponential_map()?;
    torus_geodesic_invariants()?;
    sphere_holonomy()?;
    torus_holonomy()?;
    curvature_table()?;
    Ok(())
}

/// On the unit sphere the geodesic from p with unit velocity w (both in R³) is
/// cos(t) p + sin(t) w: compare exp_p(t v) with it.
fn sphere_exponential_map() -> Result<(), Box<dyn std::error::Error>> {
    println!("== Sphere: the exponential map is a great circle");
    let sphere = SphereSpherical::unit();
    let q = Vector2::new(1.0f64, 0.3);
    let v = Vector2::new(0.6, 0.8 / q[0].sin()); // unit speed: 0.6² + 0.8² = 1
    let (p, w) = sphere.push_forward(&q, &v);
    println!("  {:>5}  {:>24}  {:>10}", "t", "exp_q(t v) in R^3", "|err|");
    for t in [0.5, 1.0, 2.0, 3.0] {
        let end = exp(&sphere, &q, &(v * t), 1e-12)?;
        let x = sphere.value(&end);
        let exact = p * t.cos() + w * t.sin();
        println!(
            "  {t:>5.2}  ({:+.5}, {:+.5}, {:+.5})  {:>10.2e}",
            x[0],
            x[1],
            x[2],
            (x - exact).norm()
        );
    }
    Ok(())
}

/// On the torus, a surface of revolution, geodesics keep their speed and Clairaut's quantity
/// (R + r cos v)² u' (the angular momentum about the axis).
fn torus_geodesic_invariants() -> Result<(), Box<dyn std::error::Error>> {
    println!("\n== Torus (R = 2, r = 1): invariants along a geodesic over t in [0, 20]");
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let q0 = Vector2::new(0.0, 0.4);
    let v0 = Vector2::new(0.3, 0.9);
    let traj = geodesic(&torus, &q0, &v0, 20.0, &Method::dopri5(1e-11), Some(0.5))?;
    let clairaut = |q: &Vector2<f64>, v: &Vector2<f64>| {
        let w = 2.0 + q[1].cos();
        w * w * v[0]
    };
    let (s0, c0) = (torus.norm(&q0, &v0), clairaut(&q0, &v0));
    let mut ds = 0.0f64;
    let mut dc = 0.0f64;
    for (q, v) in traj.q.iter().zip(&traj.v) {
        ds = ds.max((torus.norm(q, v) - s0).abs());
        dc = dc.max((clairaut(q, v) - c0).abs());
    }
    println!("  speed |c'|_g = {s0:.12}: max drift {ds:.2e} (closed form: constant)");
    println!(
        "  Clairaut (R + r cos v)^2 u' = {c0:.12}: max drift {dc:.2e} (closed form: constant)"
    );
    println!(
        "  {} samples, {} steps, {} evaluations",
        traj.len(),
        traj.stats.accepted,
        traj.stats.evaluations
    );
    Ok(())
}

/// Transport a vector around the circle of colatitude a on the unit sphere: it comes back
/// rotated by 2π (1 − cos a) (mod 2π), the enclosed area.
fn sphere_holonomy() -> Result<(), GeomError> {
    println!("\n== Sphere: holonomy around the circle of colatitude a");
    println!(
        "  {:>6}  {:>12}  {:>12}  {:>9}",
        "a", "measured", "2pi(1-cos a)", "|err|"
    );
    let sphere = SphereSpherical::unit();
    for a in [0.3, FRAC_PI_2 / 2.0, 1.0, FRAC_PI_2, 2.5] {
        let curve = |t: f64| (Vector2::new(a, t), Vector2::new(0.0, 1.0));
        let w0 = Vector2::new(1.0, 0.0); // e_θ
        let w = parallel_transport(&sphere, curve, 0.0, 2.0 * PI, &w0, 4000)?;
        // angle in the orthonormal frame (e_θ, e_φ / sin a), measured from e_θ
        let measured = (w[1] * a.sin()).atan2(w[0]);
        let exact = 2.0 * PI * (1.0 - a.cos());
        let err = covariant::geom::chart::wrap_angle(measured - exact).abs();
        println!(
            "  {a:>6.3}  {:>12.9}  {:>12.9}  {err:>9.2e}",
            covariant::geom::chart::wrap_angle(measured),
            covariant::geom::chart::wrap_angle(exact)
        );
    }
    Ok(())
}

/// On the torus the parallel v = v0 has geodesic curvature sin(v0) / (R + r cos v0), so a vector
/// transported once around it rotates by −2π sin(v0) in the frame (e_u / |e_u|, e_v / |e_v|).
/// The outer and inner equators (v0 = 0, π) are geodesics: no rotation.
fn torus_holonomy() -> Result<(), GeomError> {
    println!("\n== Torus (R = 2, r = 1): holonomy around the parallel v = v0");
    println!(
        "  {:>6}  {:>12}  {:>12}  {:>9}",
        "v0", "measured", "-2pi sin v0", "|err|"
    );
    let torus = EmbeddedTorus::new(2.0, 1.0);
    for v0 in [0.0, 0.5, FRAC_PI_2, 2.0, PI] {
        let curve = |t: f64| (Vector2::new(t, v0), Vector2::new(1.0, 0.0));
        let w0 = Vector2::new(0.0, 1.0);
        let w = parallel_transport(&torus, curve, 0.0, 2.0 * PI, &w0, 4000)?;
        let scale = 2.0 + v0.cos();
        let measured = w[1].atan2(w[0] * scale) - w0[1].atan2(w0[0] * scale);
        let exact = -2.0 * PI * v0.sin();
        let err = covariant::geom::chart::wrap_angle(measured - exact).abs();
        println!(
            "  {v0:>6.3}  {:>12.9}  {:>12.9}  {err:>9.2e}",
            covariant::geom::chart::wrap_angle(measured),
            covariant::geom::chart::wrap_angle(exact)
        );
    }
    Ok(())
}

/// Gaussian curvature by second-order AD against the closed forms.
fn curvature_table() -> Result<(), GeomError> {
    println!("\n== Gaussian curvature by AD");
    let torus = EmbeddedTorus::new(2.0, 1.0);
    for v in [0.0, 1.0, 2.0, PI] {
        let q = torus.wrap(&Vector2::new(0.7, v));
        let k = Curvature::at(&torus, &q)?.gaussian();
        let exact = q[1].cos() / (1.0 * (2.0 + q[1].cos()));
        println!(
            "  torus  v = {:>6.3}: K = {k:+.12}  closed form {exact:+.12}",
            q[1]
        );
    }
    let sphere = SphereSpherical::new(3.0);
    let k = Curvature::at(&sphere, &Vector2::new(1.2, 0.0))?.gaussian();
    println!(
        "  sphere r = 3       : K = {k:+.12}  closed form {:+.12}",
        1.0 / 9.0
    );
    Ok(())
}
