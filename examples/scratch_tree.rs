use covariant::control::{DynTool, DynToolRegulator, SimOptions, simulate};
use covariant::mechanics::{DynamicLagrangian, urdf::UrdfModel};
use nalgebra::{DVector, Vector3};
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = UrdfModel::from_urdf_file("mechanics/tests/data/pinocchio-trees/tree15.urdf".as_ref())?;
    let robot = DynamicLagrangian::new(model.chain.clone(), Vector3::new(0.0, 0.0, -9.81))?;
    let q0 = DVector::from_element(15, 0.2);
    let hand = DynTool::<3>::at_frame(&model, "left_tip", Vector3::zeros())?;
    let x0 = hand.position(&robot, &q0)?;
    for (k1, k, t) in [(100.0, 10.0, 3.0), (100.0, 10.0, 5.0), (100.0, 20.0, 5.0), (400.0, 40.0, 3.0)] {
        let reg = DynToolRegulator::new(hand, x0 + Vector3::new(0.05, 0.0, 0.0), k1, k)?;
        let sim = simulate(&robot, &reg, &q0, &DVector::zeros(15), t, &SimOptions::default())?;
        println!("{k1} {k} {t}: monotone {} err {:e}", sim.energy_monotone(), sim.final_error());
    }
    Ok(())
}
