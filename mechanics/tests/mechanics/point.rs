//! The point Jacobian's rate `D_v J` against a dual-number derivative of the point Jacobian, and
//! the orientation Jacobian against `R' Rᵀ = hat(ω)` and the planar closed form.

use covariant_geom::scalar::directional;
use covariant_mechanics::sample_models::{paper_arm, random_spatial};
use covariant_mechanics::urdf::chain_from_urdf_str;
use covariant_mechanics::{Chain, LinkState};
use nalgebra::{SVector, Vector3};
use num_dual::Dual64;
use proptest::prelude::*;

/// `x`, `J` and `D_v J` of the analytic path against `J` at `f64` and the `ε` part of `J` at
/// `q + v ε`.
fn agree<const N: usize>(
    chain: &Chain,
    link: usize,
    offset: &Vector3<f64>,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
) -> Result<(), TestCaseError> {
    let mut links = [LinkState::<f64>::zero(); N];
    chain.forward_kinematics(q.as_slice(), &mut links);
    let (mut jac, mut jac_dot) = (vec![0.0; 3 * N], vec![0.0; 3 * N]);
    let x = chain.point_jacobian_rate(&links, link, offset, v.as_slice(), &mut jac, &mut jac_dot);

    let mut reference = vec![0.0; 3 * N];
    chain.point_jacobian(&links, link, offset, &mut reference);
    prop_assert!((x - chain.point_position(&links, link, offset)).norm() == 0.0);
    for (a, b) in jac.iter().zip(&reference) {
        prop_assert!((a - b).abs() <= 1e-14 * (1.0 + b.abs()));
    }

    let qd = directional(q, v);
    let mut dual_links = [LinkState::<Dual64>::zero(); N];
    chain.forward_kinematics(qd.as_slice(), &mut dual_links);
    let mut dual_jac = vec![Dual64::from(0.0); 3 * N];
    chain.point_jacobian(&dual_links, link, offset, &mut dual_jac);
    let scale = 1.0 + dual_jac.iter().map(|d| d.eps.abs()).fold(0.0, f64::max);
    for (a, d) in jac_dot.iter().zip(&dual_jac) {
        prop_assert!((a - d.eps).abs() <= 1e-13 * scale, "{a} vs {}", d.eps);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn jacobian_rate_equals_ad_on_random_spatial_chains(
        seed in 0u64..10_000,
        link in 0usize..6,
        q in proptest::collection::vec(-3.0f64..3.0, 6),
        v in proptest::collection::vec(-2.0f64..2.0, 6),
        offset in proptest::collection::vec(-0.5f64..0.5, 3),
    ) {
        let chain = random_spatial(6, seed);
        agree::<6>(
            &chain,
            link,
            &Vector3::from_vec(offset),
            &SVector::from_vec(q),
            &SVector::from_vec(v),
        )?;
    }

    #[test]
    fn jacobian_rate_equals_ad_with_a_prismatic_joint(
        q in proptest::collection::vec(-1.0f64..1.0, 4),
        v in proptest::collection::vec(-2.0f64..2.0, 4),
    ) {
        let chain = chain_from_urdf_str(include_str!("../data/pinocchio/spatial4p.urdf")).unwrap();
        agree::<4>(&chain, 3, &Vector3::new(0.1, -0.2, 0.3), &SVector::from_vec(q), &SVector::from_vec(v))?;
    }
}

#[test]
fn tool_acceleration_of_the_paper_arm_is_the_closed_form() {
    // x = l₁ e(θ₁) + l₂ e(θ₁ + θ₂): at q'' = 0, x'' = −l₁ θ₁'² e(θ₁) − l₂ (θ₁' + θ₂')² e(θ₁ + θ₂).
    let arm = paper_arm();
    let (q, v) = ([0.4, -1.1], [0.7, 1.9]);
    let mut links = [LinkState::<f64>::zero(); 2];
    arm.forward_kinematics(&q, &mut links);
    let (mut j, mut jd) = ([0.0; 6], [0.0; 6]);
    arm.point_jacobian_rate(&links, 1, &Vector3::new(0.5, 0.0, 0.0), &v, &mut j, &mut jd);
    let e = |a: f64| Vector3::new(a.cos(), a.sin(), 0.0);
    let expect = -e(q[0]) * (0.5 * v[0] * v[0]) - e(q[0] + q[1]) * (0.5 * (v[0] + v[1]).powi(2));
    for r in 0..3 {
        let acc = jd[r * 2] * v[0] + jd[r * 2 + 1] * v[1];
        assert!(
            (acc - expect[r]).abs() < 1e-14,
            "row {r}: {acc} vs {}",
            expect[r]
        );
    }
}

/// The orientation Jacobian against the identity `R' Rᵀ = hat(ω)` along a motion `q + t v`, with
/// `R'` the dual-number derivative of the link's rotation (not the Jacobian): `ω = J_ω v` in world
/// axes, and `R'` itself must be skew after the product (an orthogonality check of `R`).
fn angular_agrees<const N: usize>(
    chain: &Chain,
    link: usize,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
) -> Result<(), TestCaseError> {
    let mut links = [LinkState::<f64>::zero(); N];
    chain.forward_kinematics(q.as_slice(), &mut links);
    let mut jac = vec![0.0; 3 * N];
    chain.angular_jacobian(&links, link, &mut jac);
    let omega = Vector3::from_fn(|r, _| (0..N).map(|i| jac[r * N + i] * v[i]).sum::<f64>());
    // the existing angular velocity of the same link agrees
    let w = chain.angular_velocity(&links, link, v.as_slice());
    prop_assert!((omega - w).norm() <= 1e-14 * (1.0 + w.norm()));

    let qd = directional(q, v);
    let mut dual_links = [LinkState::<Dual64>::zero(); N];
    chain.forward_kinematics(qd.as_slice(), &mut dual_links);
    let r = links[link].rotation;
    let r_dot = dual_links[link].rotation.map(|d| d.eps);
    let w_hat = r_dot * r.transpose();
    let hat = covariant_geom::spaces::SO3::hat(&omega);
    let scale = 1.0 + omega.norm();
    prop_assert!(
        (w_hat - hat).abs().max() <= 1e-13 * scale,
        "R' Rᵀ = {w_hat} but hat(J_ω v) = {hat}"
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn angular_jacobian_satisfies_r_dot_r_transpose_on_random_chains(
        seed in 0u64..10_000,
        link in 0usize..7,
        q in proptest::collection::vec(-3.0f64..3.0, 7),
        v in proptest::collection::vec(-2.0f64..2.0, 7),
    ) {
        let chain = random_spatial(7, seed);
        angular_agrees::<7>(&chain, link, &SVector::from_vec(q), &SVector::from_vec(v))?;
    }

    #[test]
    fn angular_jacobian_of_the_fixture_chains(
        q in proptest::collection::vec(-1.0f64..1.0, 6),
        v in proptest::collection::vec(-2.0f64..2.0, 6),
    ) {
        let chain = chain_from_urdf_str(include_str!("../data/pinocchio/spatial6.urdf")).unwrap();
        angular_agrees::<6>(&chain, 5, &SVector::from_vec(q.clone()), &SVector::from_vec(v.clone()))?;
        // a prismatic joint contributes no angular velocity
        let chain = chain_from_urdf_str(include_str!("../data/pinocchio/spatial4p.urdf")).unwrap();
        let (q4, v4) = (SVector::<f64, 4>::from_column_slice(&q[..4]), SVector::<f64, 4>::from_column_slice(&v[..4]));
        angular_agrees::<4>(&chain, 3, &q4, &v4)?;
        let mut links = [LinkState::<f64>::zero(); 4];
        chain.forward_kinematics(q4.as_slice(), &mut links);
        let mut jac = [0.0; 12];
        chain.angular_jacobian(&links, 3, &mut jac);
        prop_assert!((0..3).all(|r| jac[r * 4 + 1] == 0.0), "prismatic column {jac:?}");
    }
}

/// A planar arm's last link is turned about z by the sum of its relative angles: `R = Rz(Σ qᵢ)`,
/// `J_ω = [0; 0; 1 … 1]`, and for an earlier link only the columns up to it are non-zero.
#[test]
fn planar_arm_orientation_is_the_sum_of_the_angles() {
    let chain = covariant_mechanics::sample_models::planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3])
        .unwrap();
    let q = [0.4, -1.3, 2.2];
    let mut links = [LinkState::<f64>::zero(); 3];
    chain.forward_kinematics(&q, &mut links);
    for link in 0..3 {
        let a: f64 = q[..=link].iter().sum();
        let rz =
            nalgebra::Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0);
        assert!(
            (links[link].rotation - rz).abs().max() < 1e-15,
            "link {link}"
        );
        let mut jac = [0.0; 9];
        chain.angular_jacobian(&links, link, &mut jac);
        let expect: Vec<f64> = (0..9)
            .map(|k| {
                if k / 3 == 2 && k % 3 <= link {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        assert_eq!(jac.to_vec(), expect, "link {link}");
    }
}
