//! Light bending and perihelion precession around a Schwarzschild black hole, integrated as
//! geodesics of the Lorentzian metric and printed beside their closed forms.
//!
//! ```text
//! cargo run -p covariant-geom --example relativity [-- target/relativity-orbit.csv]
//! ```
//!
//! With a path (under `target/`), the precessing orbit is written there as CSV
//! (`tau,t,r,phi,x,y`) for plotting.

use covariant_geom::connection::{ConstantSpeed, Geodesic};
use covariant_geom::integrate::{IntegrateOptions, Method, Step, integrate_with};
use covariant_geom::spaces::Schwarzschild;
use nalgebra::{Vector2, Vector4};
use std::error::Error;
use std::f64::consts::{FRAC_PI_2, PI};
use std::io::Write;

/// Direction of motion in the equatorial plane, in Cartesian components.
fn direction(q: &Vector4<f64>, v: &Vector4<f64>) -> Vector2<f64> {
    let (s, c) = q[3].sin_cos();
    Vector2::new(v[1] * c - q[1] * v[3] * s, v[1] * s + q[1] * v[3] * c)
}

/// Deflection of a light ray of impact parameter `b` (mass 1), from `r0` in and out again.
fn deflection(bh: &Schwarzschild, b: f64, r0: f64) -> Result<f64, Box<dyn Error>> {
    let f = 1.0 - 2.0 / r0;
    // E = 1, L = b: ṫ = 1/f, φ̇ = b/r², ṙ = −sqrt(1 − f b²/r²)
    let v0 = Vector4::new(
        1.0 / f,
        -(1.0 - f * b * b / (r0 * r0)).sqrt(),
        0.0,
        b / (r0 * r0),
    );
    let q0 = Vector4::new(0.0, r0, FRAC_PI_2, 0.0);
    let mut end = (q0, v0);
    let projection = ConstantSpeed {
        metric: bh,
        value: 0.0,
    };
    integrate_with(
        &Geodesic(bh),
        &q0,
        &v0,
        &IntegrateOptions::new(Method::dopri5(1e-12), 2.0 * (r0 * r0 - b * b).sqrt())
            .projected_by(&projection),
        &mut |s: Step<'_, nalgebra::SVector<f64, 4>>| end = (*s.q1, *s.v1),
    )?;
    let (d0, d1) = (direction(&q0, &v0), direction(&end.0, &end.1));
    Ok((d0.perp(&d1)).atan2(d0.dot(&d1)).abs())
}

/// The exact periapsis advance per radial period of a bound orbit of semi-latus rectum `p` and
/// eccentricity `e` (mass 1): `Δφ = 2 ∫₀^π sqrt(p / (p − 6 − 2e cos χ)) dχ − 2π`, with
/// `r = p / (1 + e cos χ)` (Cutler, Kennefick & Poisson 1994), by Simpson's rule on the smooth
/// integrand.
fn precession_exact(p: f64, e: f64) -> f64 {
    let n = 2000;
    let h = PI / n as f64;
    let g = |x: f64| (p / (p - 6.0 - 2.0 * e * x.cos())).sqrt();
    let mut s = g(0.0) + g(PI);
    for k in 1..n {
        s += g(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    2.0 * s * h / 3.0 - 2.0 * PI
}

fn main() -> Result<(), Box<dyn Error>> {
    let bh = Schwarzschild::new(1.0);
    println!("Light bending by a mass M = 1 (G = c = 1), rays from r = 1e5 and back:");
    println!(
        "{:>8} {:>14} {:>14} {:>14}",
        "b / M", "integrated", "to (M/b)³", "4M/b"
    );
    for b in [20.0f64, 100.0, 1000.0] {
        let num = deflection(&bh, b, 1e5)?;
        // weak-field series 4M/b + 15πM²/(4b²) + 128M³/(3b³) (Keeton & Petters 2005)
        let series = 4.0 / b + 15.0 * PI / (4.0 * b * b) + 128.0 / (3.0 * b * b * b);
        println!("{b:>8.0} {num:>14.6e} {series:>16.6e} {:>14.6e}", 4.0 / b);
    }

    println!("\nPerihelion advance per orbit, bound timelike orbits:");
    println!(
        "{:>6} {:>5} {:>14} {:>14} {:>14}",
        "p / M", "e", "integrated", "exact (quad.)", "6πM/p"
    );
    let csv_path = std::env::args().nth(1);
    for (p, e) in [(20.0f64, 0.5f64), (100.0, 0.3), (1000.0, 0.2)] {
        // L² = p² / (p − 3 − e²), E² = (p − 2 − 2e)(p − 2 + 2e) / (p (p − 3 − e²)); start at
        // apoapsis r = p / (1 − e) with ṙ = 0
        let l = (p * p / (p - 3.0 - e * e)).sqrt();
        let en = ((p - 2.0 - 2.0 * e) * (p - 2.0 + 2.0 * e) / (p * (p - 3.0 - e * e))).sqrt();
        let ra = p / (1.0 - e);
        let q0 = Vector4::new(0.0, ra, FRAC_PI_2, 0.0);
        let v0 = Vector4::new(en / (1.0 - 2.0 / ra), 0.0, 0.0, l / (ra * ra));
        // five radial periods of the Newtonian orbit, a = p / (1 − e²), T = 2π a^{3/2}
        let tau = 5.5 * 2.0 * PI * (p / (1.0 - e * e)).powf(1.5);
        let mut periapses: Vec<f64> = Vec::new();
        let mut rows: Vec<[f64; 4]> = Vec::new();
        let projection = ConstantSpeed {
            metric: &bh,
            value: -1.0,
        };
        integrate_with(
            &Geodesic(&bh),
            &q0,
            &v0,
            &IntegrateOptions::new(Method::dopri5(1e-12), tau).projected_by(&projection),
            &mut |s: Step<'_, nalgebra::SVector<f64, 4>>| {
                if s.v0[1] < 0.0 && s.v1[1] >= 0.0 {
                    // periapsis inside this step: bisect ṙ = 0 on the interpolant
                    let (mut lo, mut hi) = (s.t0, s.t1);
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if s.interpolate(mid).1[1] < 0.0 {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    periapses.push(s.interpolate(0.5 * (lo + hi)).0[3]);
                }
                if p == 20.0 {
                    rows.push([s.t1, s.q1[0], s.q1[1], s.q1[3]]);
                }
            },
        )?;
        let advances: Vec<f64> = periapses
            .windows(2)
            .map(|w| w[1] - w[0] - 2.0 * PI)
            .collect();
        let mean = advances.iter().sum::<f64>() / advances.len().max(1) as f64;
        println!(
            "{p:>6.0} {e:>5.2} {mean:>14.8e} {:>14.8e} {:>14.8e}",
            precession_exact(p, e),
            6.0 * PI / p
        );
        if let (Some(path), false) = (&csv_path, rows.is_empty()) {
            let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
            writeln!(file, "tau,t,r,phi,x,y")?;
            for [tau, t, r, phi] in rows {
                writeln!(
                    file,
                    "{tau},{t},{r},{phi},{},{}",
                    r * phi.cos(),
                    r * phi.sin()
                )?;
            }
            println!("       (orbit p = 20M written to {path})");
        }
    }
    Ok(())
}
