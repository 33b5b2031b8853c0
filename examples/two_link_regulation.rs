//! Tool regulation of the paper's two-link arm (Theorem 3.2, Simulation 1).
//!
//! Run with `cargo run --release --example two_link_regulation`.

use covariant::control::{SimOptions, Tool, ToolRegulator, simulate};
use covariant::mechanics::Lagrangian;
use covariant::mechanics::sample_models::paper_arm;
use nalgebra::{Vector2, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The plant: uniform rods l = 0.5 m, m = 1 kg, gravity along -y (compensated by the law).
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0))?;
    // The tool: the far end of the second rod, seen in the plane.
    let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm())?;
    // u = grad U - k v - grad V,  V = k1/2 |x - x_d|^2
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0)?;
    let sim = simulate(
        &arm,
        &reg,
        &Vector2::zeros(),
        &Vector2::zeros(),
        10.0,
        &SimOptions::default(),
    )?;
    println!("final tool error {:.3e} m", sim.final_error());
    println!("settling time to 1 mm: {:?} s", sim.settling_time(1e-3));
    println!(
        "closed-loop energy non-increasing: {}",
        sim.energy_monotone()
    );
    let q = sim.last().q;
    println!(
        "final joint angles (relative): ({:.4}, {:.4}) rad",
        q[0], q[1]
    );
    Ok(())
}
