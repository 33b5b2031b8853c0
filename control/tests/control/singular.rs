//! Preimages, singular points and regular values of the two-link arm's tool (Section 2.B and
//! Section 4 of the paper), against closed forms worked out by hand.

use covariant_control::ControlError;
use covariant_control::Tool;
use covariant_control::singular::{
    PreimageOptions, Starts, is_regular_value, preimage, two_link_preimage,
};
use covariant_geom::SmoothMap;
use covariant_geom::chart::wrap_angle;
use covariant_mechanics::sample_models::{paper_arm, planar_rods};
use covariant_mechanics::{AbsoluteFromRelative, Joint, JointKind, KineticMetric, RigidBody};
use nalgebra::{Matrix3, SVector, Vector2, Vector3};
use proptest::prelude::*;
use std::f64::consts::PI;

/// The two-link arm with rods of lengths `l1`, `l2` and unit masses, and its end point.
fn two_link(l1: f64, l2: f64) -> (KineticMetric<2>, Tool<2, 2>) {
    let arm = KineticMetric::new(planar_rods(&[1.0, 1.0], &[l1, l2]).unwrap()).unwrap();
    let tool = Tool::end_of_planar_arm(arm.chain()).unwrap();
    (arm, tool)
}

/// The tool of the two-link arm in closed form (the paper's x(θ) in absolute angles).
fn closed_form_tool(l1: f64, l2: f64, q: &Vector2<f64>) -> Vector2<f64> {
    let theta = AbsoluteFromRelative::<2>.value(q);
    Vector2::new(
        l1 * theta[0].cos() + l2 * theta[1].cos(),
        l1 * theta[0].sin() + l2 * theta[1].sin(),
    )
}

fn torus_distance<const N: usize>(a: &SVector<f64, N>, b: &SVector<f64, N>) -> f64 {
    (0..N)
        .map(|i| wrap_angle(a[i] - b[i]).abs())
        .fold(0.0, f64::max)
}

/// Every point of `a` is within `tol` of a point of `b` and conversely (modulo 2π).
fn same_points<const N: usize>(a: &[SVector<f64, N>], b: &[SVector<f64, N>], tol: f64) -> bool {
    a.len() == b.len()
        && a.iter()
            .all(|p| b.iter().any(|q| torus_distance(p, q) <= tol))
        && b.iter()
            .all(|q| a.iter().any(|p| torus_distance(p, q) <= tol))
}

fn is_target_error(e: &ControlError) -> bool {
    matches!(e, ControlError::InvalidParameter { name: "target", .. })
}

fn is_outside_error(e: &ControlError) -> bool {
    matches!(e, ControlError::OutsideWorkspace { .. })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Both closed-form branches reach the target (to 1e-12), through the chain's own forward
    /// kinematics and through the paper's formula; they are distinct and mirror each other
    /// (q₂ ↦ −q₂).
    #[test]
    fn closed_form_branches_reach_the_target(
        l1 in 0.2f64..1.0, l2 in 0.2f64..1.0, s in 0.01f64..0.99, phi in -PI..PI,
    ) {
        let (inner, outer) = ((l1 - l2).abs(), l1 + l2);
        let r = inner + s * (outer - inner);
        let x_d = Vector2::new(r * phi.cos(), r * phi.sin());
        let (arm, frame) = two_link(l1, l2);
        let tool = frame.on(&arm);
        let pre = two_link_preimage(l1, l2, &x_d).unwrap();
        prop_assert_eq!(pre.len(), 2);
        for q in &pre {
            prop_assert!((tool.value(q) - x_d).norm() < 1e-12);
            prop_assert!((closed_form_tool(l1, l2, q) - x_d).norm() < 1e-12);
            prop_assert!(q.iter().all(|a| *a > -PI && *a <= PI));
        }
        prop_assert!(pre[0][1] > 0.0 && pre[1][1] < 0.0);
        prop_assert!((pre[0][1] + pre[1][1]).abs() < 1e-12);
    }

    /// Targets outside the annulus |l₁ − l₂| ≤ |x| ≤ l₁ + l₂ are typed errors, in closed form
    /// and numerically.
    #[test]
    fn outside_the_workspace_is_an_error(
        l1 in 0.2f64..1.0, l2 in 0.2f64..1.0, s in 0.05f64..1.0, phi in -PI..PI, out in proptest::bool::ANY,
    ) {
        let (inner, outer) = ((l1 - l2).abs(), l1 + l2);
        prop_assume!(out || inner > 0.05);
        let r = if out { outer * (1.0 + s) } else { inner * (1.0 - s) * 0.95 };
        let x_d = Vector2::new(r * phi.cos(), r * phi.sin());
        let e = two_link_preimage(l1, l2, &x_d).unwrap_err();
        prop_assert!(is_outside_error(&e), "{e}");
        let opts = PreimageOptions { starts: Starts::Kronecker { count: 16 }, ..Default::default() };
        let (arm, tool) = two_link(l1, l2);
        let e = preimage(tool.on(&arm), &x_d, &opts).unwrap_err();
        prop_assert!(is_outside_error(&e), "{e}");
    }

    /// The numerical multi-start preimage finds exactly the closed-form points.
    #[test]
    fn numerical_preimage_matches_the_closed_form(
        l1 in 0.2f64..1.0, l2 in 0.2f64..1.0, s in 0.02f64..0.98, phi in -PI..PI,
    ) {
        let (inner, outer) = ((l1 - l2).abs(), l1 + l2);
        let r = inner + s * (outer - inner);
        let x_d = Vector2::new(r * phi.cos(), r * phi.sin());
        let exact = two_link_preimage(l1, l2, &x_d).unwrap();
        let opts = PreimageOptions { starts: Starts::Kronecker { count: 32 }, ..Default::default() };
        let (arm, tool) = two_link(l1, l2);
        let found = preimage(tool.on(&arm), &x_d, &opts).unwrap();
        prop_assert!(!found.continuous);
        prop_assert!(same_points(&found.points, &exact, 1e-8), "{:?} vs {:?}", found.points, exact);
        prop_assert!(found.residuals.iter().all(|r| *r <= 1e-10));
        let reg = is_regular_value(tool.on(&arm), &x_d, &opts).unwrap();
        prop_assert!(reg.regular && reg.singular_points.is_empty());
    }

    /// The paper's singular set: in absolute angles θ₁ = θ₂ or θ₁ = θ₂ + π, i.e. q₂ ∈ {0, π} in
    /// relative angles, is exactly where the tool is singular (manipulability l₁ l₂ |sin q₂| = 0).
    #[test]
    fn singular_points_are_the_papers_set(q1 in -PI..PI, q2 in -PI..PI, fold in proptest::bool::ANY) {
        let arm = KineticMetric::<2>::new(paper_arm().clone()).unwrap();
    let frame = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let tool = frame.on(&arm);
        let generic = Vector2::new(q1, q2);
        prop_assume!(q2.sin().abs() > 1e-3);
        prop_assert!(!tool.is_singular(&generic, 1e-6));
        prop_assert_eq!(tool.rank(&generic, 1e-6), 2);
        prop_assert!((tool.manipulability(&generic) - 0.25 * q2.sin().abs()).abs() < 1e-14);
        let on_set = Vector2::new(q1, if fold { PI } else { 0.0 });
        let theta = AbsoluteFromRelative::<2>.value(&on_set);
        let d = wrap_angle(theta[0] - theta[1]);
        prop_assert!(d.abs() < 1e-15 || (d.abs() - PI).abs() < 1e-15);
        prop_assert!(tool.is_singular(&on_set, 1e-6));
        prop_assert_eq!(tool.rank(&on_set, 1e-6), 1);
        // the product of the singular values of a rank-1 J: a rounding error
        prop_assert!(tool.manipulability(&on_set) < 1e-15);
    }
}

/// On the boundary circles the two branches merge into one singular point: q₂ = 0 on
/// |x| = l₁ + l₂ with singular values (√((l₁ + l₂)² + l₂²), 0), and q₂ = π on |x| = |l₁ − l₂|
/// with (√((l₁ − l₂)² + l₂²), 0) (dx = u⊥ [l₁ ± l₂, ±l₂] by hand). These are the paper's singular
/// values; the numerical test agrees.
#[test]
fn boundary_circles_are_singular_values() {
    for (l1, l2) in [(0.5, 0.5), (0.6, 0.4), (0.3, 0.7)] {
        let (arm, frame) = two_link(l1, l2);
        let tool = frame.on(&arm);
        let mut radii = vec![(l1 + l2, 0.0, ((l1 + l2) * (l1 + l2) + l2 * l2).sqrt())];
        if (l1 - l2).abs() > 0.0 {
            let inner = (l1 - l2) * (l1 - l2);
            radii.push(((l1 - l2).abs(), PI, (inner + l2 * l2).sqrt()));
        }
        for (r, q2, sigma) in radii {
            for phi in [0.3, -2.0, 3.0] {
                let x_d = Vector2::new(r * f64::cos(phi), r * f64::sin(phi));
                let pre = two_link_preimage(l1, l2, &x_d).unwrap();
                assert_eq!(pre.len(), 1, "r = {r}: {pre:?}");
                let q = pre[0];
                assert!(wrap_angle(q[1] - q2).abs() < 1e-12);
                assert!((tool.value(&q) - x_d).norm() < 1e-12);
                let s = tool.singular_values(&q);
                assert!((s[0] - sigma).abs() < 1e-12, "{s:?} vs {sigma}");
                // σ₂ is the square root of an eigenvalue of J Jᵀ that is a rounding error
                assert!(s[1] < 1e-7, "{s:?}");
                let reg = is_regular_value(tool, &x_d, &PreimageOptions::default()).unwrap();
                assert!(!reg.regular);
                assert_eq!(reg.preimage.points.len(), 1);
                assert!(same_points(&reg.singular_points, &pre, 1e-6));
            }
        }
    }
}

/// The origin of an arm with l₁ = l₂ has the whole circle {q₂ = π} as preimage: the closed form
/// refuses it, and the numerical search returns distinct samples of that circle, all singular.
#[test]
fn origin_of_the_equal_arm_has_a_circle_of_preimages() {
    let e = two_link_preimage(0.5, 0.5, &Vector2::zeros()).unwrap_err();
    assert!(is_target_error(&e));
    let arm = KineticMetric::<2>::new(paper_arm().clone()).unwrap();
    let frame = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let tool = frame.on(&arm);
    let opts = PreimageOptions {
        starts: Starts::Grid { per_axis: 4 },
        ..Default::default()
    };
    let reg = is_regular_value(tool, &Vector2::zeros(), &opts).unwrap();
    assert!(reg.preimage.points.len() >= 3);
    assert!(!reg.regular);
    assert_eq!(reg.singular_points.len(), reg.preimage.points.len());
    for q in &reg.preimage.points {
        assert!(wrap_angle(q[1] - PI).abs() < 1e-6, "{q:?}");
    }
}

/// A redundant arm has a continuum of preimages: the search reports samples, all at the target.
#[test]
fn redundant_preimage_is_sampled() {
    let chain = planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3]).unwrap();
    let arm = KineticMetric::<3>::new(chain.clone()).unwrap();
    let frame = Tool::<3, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let tool = frame.on(&arm);
    let x_d = Vector2::new(0.8, 0.6);
    let opts = PreimageOptions {
        starts: Starts::Kronecker { count: 16 },
        ..Default::default()
    };
    let pre = preimage(tool, &x_d, &opts).unwrap();
    assert!(pre.continuous);
    assert!(pre.points.len() > 2);
    for q in &pre.points {
        assert!((tool.value(q) - x_d).norm() <= 1e-10);
    }
}

/// Bad inputs are typed errors: lengths, non-finite targets, empty start sets, bad prismatic
/// ranges.
#[test]
fn invalid_inputs_are_errors() {
    assert!(two_link_preimage(0.0, 0.5, &Vector2::new(0.3, 0.0)).is_err());
    assert!(two_link_preimage(0.5, f64::NAN, &Vector2::new(0.3, 0.0)).is_err());
    assert!(two_link_preimage(0.5, 0.5, &Vector2::new(f64::INFINITY, 0.0)).is_err());
    let arm = KineticMetric::<2>::new(paper_arm().clone()).unwrap();
    let frame = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let tool = frame.on(&arm);
    let no_starts = PreimageOptions {
        starts: Starts::Kronecker { count: 0 },
        ..Default::default()
    };
    assert!(preimage(tool, &Vector2::new(0.3, 0.2), &no_starts).is_err());
    let bad_tol = PreimageOptions {
        tol: -1.0,
        ..Default::default()
    };
    assert!(preimage(tool, &Vector2::new(0.3, 0.2), &bad_tol).is_err());
    let mut chain = paper_arm();
    let slider = Joint::new(
        "slider",
        JointKind::Prismatic,
        Matrix3::identity(),
        Vector3::new(0.5, 0.0, 0.0),
        Vector3::x(),
    )
    .unwrap();
    chain.push("link3", slider, RigidBody::rod("link3", 1.0, 0.2).unwrap());
    let arm = KineticMetric::<3>::new(chain.clone()).unwrap();
    let frame = Tool::<3, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let tool = frame.on(&arm);
    // a chain with a prismatic joint is searched on T² × R (prismatic.rs has the closed-form
    // cases); a default range without interior is a typed error
    let bad_range = PreimageOptions {
        prismatic_range: Some((0.5, -0.5)),
        ..Default::default()
    };
    let e = preimage(tool, &Vector2::new(0.3, 0.2), &bad_range).unwrap_err();
    assert!(matches!(
        e,
        ControlError::InvalidParameter {
            name: "prismatic_range",
            ..
        }
    ));
    let found = preimage(tool, &Vector2::new(0.3, 0.2), &PreimageOptions::default()).unwrap();
    for q in &found.points {
        assert!((tool.value(q) - Vector2::new(0.3, 0.2)).norm() <= 1e-10);
    }
}
