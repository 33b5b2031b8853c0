//! A redundant planar three-link arm (3 joints, 2 tool coordinates) reaching a target; the
//! self-motion is fixed by a weak posture term.
//!
//! Run with `cargo run --release --example redundant_three_link`.

use covariant::control::{Posture, SimOptions, Tool, ToolRegulator, simulate};
use covariant::mechanics::Lagrangian;
use covariant::mechanics::sample_models::planar_rods;
use nalgebra::{SVector, Vector2, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let chain = planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3])?;
    let arm = Lagrangian::<3>::new(chain.clone(), Vector3::new(0.0, -9.81, 0.0))?;
    let tool = Tool::<3, 2>::end_of_planar_arm(&chain)?;
    let target = Vector2::new(-0.3, 0.7);
    let reg = ToolRegulator::new(tool, target, 100.0, 20.0)?;
    let q0 = SVector::<f64, 3>::new(0.2, 0.3, -0.4);
    let sim = simulate(
        &arm,
        &reg,
        &q0,
        &SVector::zeros(),
        10.0,
        &SimOptions::default(),
    )?;
    println!(
        "without posture: tool error {:.2e} m, q = {:?}",
        sim.final_error(),
        sim.last().q.as_slice()
    );
    // Which of the one-parameter family of solutions? A posture term on the elbow picks one.
    let posture = Posture::new(
        SVector::<f64, 3>::new(0.0, 1.0, 0.0),
        SVector::<f64, 3>::new(0.0, 1.0, 0.0),
    )?;
    let reg = ToolRegulator::new(tool, target, 100.0, 20.0)?.with_posture(posture);
    let sim = simulate(
        &arm,
        &reg,
        &q0,
        &SVector::zeros(),
        20.0,
        &SimOptions::default(),
    )?;
    println!(
        "with posture:    tool error {:.2e} m, q = {:?}",
        sim.final_error(),
        sim.last().q.as_slice()
    );
    Ok(())
}
