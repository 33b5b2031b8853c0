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

/// `Lagrangian::<N>::forward_dynamics` stays allocation-free on both of its paths: the
/// composite-rigid-body solve below `ABA_FROM` and ABA from it.
#[test]
fn fixed_size_forward_dynamics_does_not_allocate_on_either_path() {
    use covariant_mechanics::Lagrangian;
    use nalgebra::SVector;
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let six = Lagrangian::<6>::new(random_spatial(6, 1), gravity).unwrap();
    let eight = Lagrangian::<8>::new(random_spatial(8, 1), gravity).unwrap();
    let (q6, v6) = (
        SVector::<f64, 6>::from_element(0.3),
        SVector::<f64, 6>::from_element(-0.2),
    );
    let (q8, v8) = (
        SVector::<f64, 8>::from_element(0.3),
        SVector::<f64, 8>::from_element(-0.2),
    );
    let mut a6 = SVector::zeros();
    let mut a8 = SVector::zeros();
    assert_eq!(
        allocations(|| a6 = six.forward_dynamics(&q6, &v6, &v6).unwrap()),
        0
    );
    assert_eq!(
        allocations(|| a8 = eight.forward_dynamics(&q8, &v8, &v8).unwrap()),
        0
    );
    assert!(a6.iter().chain(a8.iter()).all(|x| x.is_finite()));
}

/// The one mass-matrix and Newton-Euler kernel family on a stack workspace does not allocate:
/// `Lagrangian::<N>`'s mass matrix, gravity, Coriolis and inverse-dynamics torques and the
/// metric's analytic partials, on a 3-D chain and on a planar one (the planar recursions), and
/// the mass matrix through dual numbers.
#[test]
fn fixed_size_kernels_do_not_allocate() {
    use covariant_geom::Metric;
    use covariant_mechanics::Lagrangian;
    use nalgebra::SVector;
    use num_dual::DualSVec64;
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    fn check<const N: usize>(sys: &Lagrangian<N>) {
        let q = SVector::<f64, N>::from_fn(|i, _| 0.3 - 0.2 * i as f64);
        let v = SVector::<f64, N>::from_fn(|i, _| 0.1 * i as f64 - 0.4);
        let mut out = [SVector::<f64, N>::zeros(); 4];
        let mut m = nalgebra::SMatrix::<f64, N, N>::zeros();
        let mut dm = (m, [m; N]);
        let counts = [
            allocations(|| m = sys.mass_matrix(&q)),
            allocations(|| out[0] = sys.gravity_torque(&q)),
            allocations(|| out[1] = sys.coriolis_torque(&q, &v)),
            allocations(|| out[2] = sys.inverse_dynamics(&q, &v, &v)),
            allocations(|| out[3] = sys.acceleration(&q, &v, &v).unwrap()),
            allocations(|| dm = sys.metric().partials(&q)),
        ];
        assert_eq!(counts, [0; 6], "M, g, C v, τ, acceleration, ∂M");
        assert!(out.iter().flatten().chain(m.iter()).all(|x| x.is_finite()));
        assert!((dm.0 - m).amax() < 1e-12);
        let qd =
            SVector::<DualSVec64<N>, N>::from_fn(|i, _| DualSVec64::from_re(q[i]).derivative(i));
        let mut md = nalgebra::SMatrix::<DualSVec64<N>, N, N>::zeros();
        assert_eq!(allocations(|| md = sys.metric().matrix(&qd)), 0);
        assert!((md.map(|x| x.re) - m).amax() < 1e-12);
    }
    check(&Lagrangian::<6>::new(random_spatial(6, 1), gravity).unwrap());
    check(&Lagrangian::<2>::new(paper_arm(), gravity).unwrap());
}
