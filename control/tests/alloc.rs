//! Hot paths of fixed-size problems do not allocate: the counting global allocator (per thread,
//! so concurrently running tests do not disturb each other) of mechanics'
//! `tests/support/counting_alloc.rs` around single evaluations.

use covariant_control::{Tool, ToolRegulator};
use covariant_geom::{LeviCivita, Metric};
use covariant_mechanics::Lagrangian;
use covariant_mechanics::sample_models::{paper_arm, random_spatial};
use nalgebra::{SVector, Vector2, Vector3};
#[path = "../../mechanics/tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn check_chain<const N: usize>(sys: &Lagrangian<N>) {
    let q = SVector::<f64, N>::from_fn(|i, _| 0.3 + 0.1 * i as f64);
    let v = SVector::<f64, N>::from_fn(|i, _| 0.5 - 0.2 * i as f64);
    let tau = SVector::<f64, N>::from_element(0.1);
    assert_eq!(allocations(|| sys.metric().matrix(&q)), 0, "metric");
    assert_eq!(
        allocations(|| LeviCivita::at(sys.metric(), &q).unwrap().gamma_vv(&v)),
        0,
        "gamma_vv"
    );
    assert_eq!(
        allocations(|| LeviCivita::at(sys.metric(), &q).unwrap().christoffel()),
        0,
        "christoffel"
    );
    assert_eq!(
        allocations(|| sys.forward_dynamics(&q, &v, &tau).unwrap()),
        0,
        "forward dynamics"
    );
    assert_eq!(
        allocations(|| sys.inverse_dynamics(&q, &v, &tau)),
        0,
        "inverse dynamics"
    );
    assert_eq!(allocations(|| sys.gravity_torque(&q)), 0, "gravity torque");
}

#[test]
fn the_counter_counts() {
    assert_eq!(allocations(|| vec![1.0f64; 3]), 1);
}

#[test]
fn dynamics_hot_paths_do_not_allocate() {
    check_chain(&Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap());
    check_chain(
        &Lagrangian::<7>::new(random_spatial(7, 1), Vector3::new(0.0, 0.0, -9.81)).unwrap(),
    );
}

#[test]
fn regulator_torque_does_not_allocate() {
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
    let (q, v) = (Vector2::new(0.3, 0.2), Vector2::new(-0.1, 0.4));
    assert_eq!(allocations(|| reg.torque(&arm, &q, &v)), 0);
}

#[test]
fn closed_loop_right_hand_sides_do_not_allocate() {
    use covariant_control::simulation::ClosedLoop;
    use covariant_control::{ConstrainedRegulator, Ellipsoid};
    use covariant_geom::integrate::SecondOrderSystem;
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
    let ellipse = Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).unwrap();
    // the state below is off the ellipse: the default drift tolerance (none) runs the full path
    let ctrl = ConstrainedRegulator::new(reg.clone(), ellipse);
    let (q, v) = (Vector2::new(-1.2, 2.4), Vector2::new(0.3, 0.1));
    let free = ClosedLoop::<_, _, 2> {
        system: &arm,
        controller: &reg,
    };
    let constrained = ClosedLoop::<_, _, 2> {
        system: &arm,
        controller: &ctrl,
    };
    assert_eq!(
        allocations(|| free.acceleration(0.0, &q, &v)),
        0,
        "regulator"
    );
    assert_eq!(
        allocations(|| constrained.acceleration(0.0, &q, &v)),
        0,
        "constrained regulator"
    );
}
