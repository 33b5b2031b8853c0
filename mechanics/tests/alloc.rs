//! The articulated-body algorithm on a stack workspace does not allocate: the counting global
//! allocator of `support/counting_alloc.rs` around single evaluations, with a positive control
//! that the counter sees an allocation.

use covariant_mechanics::aba::AbaLink;
use covariant_mechanics::sample_models::{paper_arm, random_spatial};
use nalgebra::Vector3;
use num_dual::Dual64;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn aba_on_a_stack_workspace_does_not_allocate() {
    // the counter works
    assert!(allocations(|| vec![0u8; 8]) > 0);
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let chain = random_spatial(7, 1);
    let (q, v, tau) = ([0.3; 7], [-0.2; 7], [0.5; 7]);
    let mut work = [AbaLink::zero(); 7];
    let mut qdd = [0.0f64; 7];
    assert_eq!(
        allocations(|| chain.aba(&q, &v, &tau, &gravity, &mut work, &mut qdd)),
        0
    );
    assert!(qdd.iter().all(|x| x.is_finite()));
    // with dual numbers, on a planar arm
    let arm = paper_arm();
    let qd = [Dual64::new(0.3, 1.0), Dual64::new(-0.4, 0.0)];
    let z = [Dual64::from(0.0); 2];
    let mut work = [AbaLink::zero(); 2];
    let mut qdd = [Dual64::from(0.0); 2];
    assert_eq!(
        allocations(|| arm.aba(&qd, &z, &z, &gravity, &mut work, &mut qdd)),
        0
    );
}
