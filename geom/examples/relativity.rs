//! Light bending and perihelion precession around a Schwarzschild black hole, integrated as
//! geodesics of the Lorentzian metric ([`Schwarzschild::light_ray`],
//! [`Schwarzschild::bound_orbit`]) and printed beside their closed forms.
//!
//! ```text
//! cargo run --release -p covariant-geom --example relativity [-- target/relativity-orbit.csv]
//! ```
//!
//! With a path (under `target/`), the precessing orbit `p = 20M, e = 0.5` is written there as
//! CSV (`tau,t,r,phi,x,y`, every 0.5 M of proper time) for plotting. `covariant reproduce`
//! draws the figure of the orbits (`docs/figures/relativity-orbits.png`).

use covariant_geom::spaces::Schwarzschild;
use std::error::Error;
use std::f64::consts::PI;
use std::io::Write;

fn main() -> Result<(), Box<dyn Error>> {
    let bh = Schwarzschild::new(1.0);
    println!("Light bending by a mass M = 1 (G = c = 1), rays from r = 1e6 and back:");
    println!(
        "{:>8} {:>14} {:>16} {:>14} {:>12}",
        "b / M", "integrated", "to (M/b)³", "4M/b", "ratio to 4M/b"
    );
    for b in [20.0f64, 100.0, 1000.0] {
        let num = bh.light_ray(b, 1e6, 1e-12, None)?.deflection;
        // weak-field series 4M/b + 15πM²/(4b²) + 128M³/(3b³) (Keeton & Petters 2005)
        let series = 4.0 / b + 15.0 * PI / (4.0 * b * b) + 128.0 / (3.0 * b * b * b);
        println!(
            "{b:>8.0} {num:>14.6e} {series:>16.6e} {:>14.6e} {:>12.6}",
            4.0 / b,
            num / (4.0 / b)
        );
    }

    println!("\nPerihelion advance per orbit, bound timelike orbits (5 radial periods):");
    println!(
        "{:>6} {:>5} {:>16} {:>16} {:>14}",
        "p / M", "e", "integrated", "exact (quad.)", "6πM/p"
    );
    let csv_path = std::env::args().nth(1);
    for (p, e) in [(20.0f64, 0.5f64), (100.0, 0.3), (1000.0, 0.2)] {
        let dt = (p == 20.0 && csv_path.is_some()).then_some(0.5);
        let orbit = bh.bound_orbit(p, e, 5.5, 1e-12, dt)?;
        println!(
            "{p:>6.0} {e:>5.2} {:>16.10e} {:>16.10e} {:>14.8e}",
            orbit.advance,
            bh.periapsis_advance(p, e),
            6.0 * PI / p
        );
        if let (Some(path), Some(_)) = (&csv_path, dt) {
            let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
            writeln!(file, "tau,t,r,phi,x,y")?;
            let traj = &orbit.trajectory;
            for (tau, q) in traj.t.iter().zip(&traj.q) {
                let (r, phi) = (q[1], q[3]);
                writeln!(
                    file,
                    "{tau},{},{r},{phi},{},{}",
                    q[0],
                    r * phi.cos(),
                    r * phi.sin()
                )?;
            }
            println!("       (orbit p = 20M written to {path})");
        }
    }
    Ok(())
}
