//! A spatial six-joint chain from URDF whose tool is kept on a sphere while it is regulated to a
//! 3-D target on that sphere (Theorems 3.3 and 3.4 in three dimensions).
//!
//! Run with `cargo run --release --example spatial_sphere`.

use covariant::control::{ConstrainedRegulator, SimOptions, Sphere, Tool, ToolRegulator, simulate};
use covariant::geom::SmoothMap;
use covariant::mechanics::Lagrangian;
use covariant::mechanics::urdf::UrdfModel;
use nalgebra::{SVector, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let urdf = UrdfModel::from_urdf_str(include_str!(
        "../mechanics/tests/data/pinocchio/spatial6.urdf"
    ))?;
    // The tool: a point 5 cm along z of the last link, `link6`, named as in the URDF.
    let tool = Tool::<6, 3>::at_frame(&urdf, "link6", Vector3::new(0.0, 0.0, 0.05))?;
    let arm = Lagrangian::<6>::new(urdf.chain, Vector3::new(0.0, 0.0, -9.81))?;
    let q0 = SVector::<f64, 6>::from_column_slice(&[0.1, -0.4, 0.5, 0.2, -0.3, 0.1]);
    let q1 = SVector::<f64, 6>::from_column_slice(&[0.4, -0.2, 0.3, 0.5, -0.1, 0.3]);
    // A sphere through the start, centred 20 cm below it, and a target on it near x(q1).
    let x0 = tool.on(arm.metric()).value(&q0);
    let center = x0 - Vector3::new(0.0, 0.0, 0.2);
    let radius = (x0 - center).norm();
    let x1 = tool.on(arm.metric()).value(&q1);
    let target = center + (x1 - center).normalize() * radius;
    let reg = ToolRegulator::new(tool, target, 100.0, 10.0)?;
    let ctrl = ConstrainedRegulator::new(reg, Sphere::new(center, radius)?)
        .with_stabilization(2.0, 2.0)?;
    let sim = simulate(
        &arm,
        &ctrl,
        &q0,
        &SVector::zeros(),
        15.0,
        &SimOptions::default(),
    )?;
    println!("target {:?}", target.as_slice());
    println!("final tool {:?}", sim.last().tool.as_slice());
    println!(
        "final tool error {:.3e} m, max |Psi| {:.3e}",
        sim.final_error(),
        sim.max_constraint_drift().unwrap_or(0.0)
    );
    Ok(())
}
