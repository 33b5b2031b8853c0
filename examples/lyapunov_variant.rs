//! The Lyapunov variant of the paper's abstract: regulate the tool and the relative angle
//! θ₂ − θ₁ → δ_d, choosing the elbow branch, via V₂ = V + k₂ (1 − cos(θ₂ − θ₁ − δ_d)).
//!
//! Run with `cargo run --release --example lyapunov_variant`.

use covariant::control::{Posture, SimOptions, Tool, ToolRegulator, simulate};
use covariant::mechanics::Lagrangian;
use covariant::mechanics::sample_models::paper_arm;
use nalgebra::{Vector2, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0))?;
    let target = Vector2::new(0.0f64, 0.6);
    // Closed-form elbow angle of the target: cos(q2) = (|x|² − l1² − l2²) / (2 l1 l2).
    let elbow = ((target.norm_squared() - 0.5) / 0.5).acos();
    for (name, delta) in [("elbow up", elbow), ("elbow down", -elbow)] {
        // In relative joint angles q2 = θ2 − θ1, so the posture term acts on joint 2 only.
        let posture = Posture::new(Vector2::new(0.0, 50.0), Vector2::new(0.0, delta))?;
        let reg = ToolRegulator::new(Tool::end_of_planar_arm(&paper_arm())?, target, 200.0, 30.0)?
            .with_posture(posture);
        let sim = simulate(
            &arm,
            &reg,
            &Vector2::zeros(),
            &Vector2::zeros(),
            10.0,
            &SimOptions::default(),
        )?;
        let q = sim.last().q;
        println!(
            "{name:>10}: theta2 - theta1 = {:+.6} rad (target {delta:+.6}), tool error {:.2e} m",
            q[1],
            sim.final_error()
        );
    }
    Ok(())
}
