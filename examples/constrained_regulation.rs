//! Regulation on a surface (Theorems 3.3 and 3.4): the two-link arm's tool slides along the
//! ellipse (x/0.3)² + (y/0.6)² = 1 to x_d = (0, 0.6), kept on it by the unique normal contact
//! force. This is the closest consistent version of the paper's constrained example (see the
//! README for why the printed one cannot run).
//!
//! Run with `cargo run --release --example constrained_regulation`.

use covariant::control::{
    ConstrainedRegulator, Ellipsoid, SimOptions, Tool, ToolRegulator, simulate,
};
use covariant::geom::integrate::Method;
use covariant::mechanics::Lagrangian;
use covariant::mechanics::sample_models::paper_arm;
use nalgebra::{Vector2, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0))?;
    let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm())?;
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 40.0, 30.0)?;
    let ellipse = Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6))?;
    let ctrl = ConstrainedRegulator::new(reg, ellipse);
    // Start with the tool at (0.3, 0) on the ellipse, elbow up: theta = (-acos 0.3, acos 0.3),
    // i.e. relative joint angles (-acos 0.3, 2 acos 0.3).
    let a = 0.3f64.acos();
    let q0 = Vector2::new(-a, 2.0 * a);
    let options = SimOptions {
        method: Method::dopri5(1e-11),
        ..SimOptions::default()
    };
    let sim = simulate(&arm, &ctrl, &q0, &Vector2::zeros(), 20.0, &options)?;
    println!("final tool error {:.3e} m", sim.final_error());
    println!(
        "max constraint drift max|Psi| = {:.3e} (no stabilization)",
        sim.max_constraint_drift().unwrap_or(0.0)
    );
    println!(
        "closed-loop energy non-increasing: {}",
        sim.energy_monotone()
    );
    Ok(())
}
