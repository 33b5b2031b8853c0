//! Equilibrium analysis and preimages on chains with prismatic joints: the configuration space
//! `Tʳ × Rᵖ`, searched on `[−π, π)ʳ` times the prismatic joints' limits (or a default range).
//!
//! Truths: the closed-form critical points of the tool potential of a revolute–prismatic (RP)
//! arm, `x(q) = (d₀ + q₂)(cos q₁, sin q₁)`, with their Morse indices and the eigenvalues of the
//! pencil `H w = λ G w` (the closed-form Hessian against the composite-rigid-body metric), the
//! Euler characteristic of `T¹ × R`, the closed-form preimage, central differences of the
//! potential for a 32-joint chain, and the tool position at the minima.

use crate::runtime::mixed_chain;
use covariant_control::equilibria::{EquilibriumOptions, Kind, analyze_regulator};
use covariant_control::{
    Budget, ControlError, Coordinate, DynTool, DynToolRegulator, PreimageOptions, SearchDomain,
    Starts, Tool, ToolRegulator, preimage_on,
};
use covariant_mechanics::{
    Chain, DynamicLagrangian, Joint, JointKind, JointLimits, KineticMetric, RigidBody,
};
use nalgebra::{DVector, Matrix2, Matrix3, Matrix4, Vector2, Vector3, Vector4};
use std::f64::consts::PI;

/// The RP arm's slide sits `D0` along the arm's x axis.
const D0: f64 = 0.5;
const K1: f64 = 10.0;

fn rp_chain(limits: Option<(f64, f64)>) -> Chain {
    let slide = Joint::new(
        "slide",
        JointKind::Prismatic,
        Matrix3::identity(),
        Vector3::new(D0, 0.0, 0.0),
        Vector3::x(),
    )
    .unwrap();
    let mut chain = Chain::new("base")
        .with(
            "arm",
            Joint::revolute_z("turn", Vector3::zeros()),
            RigidBody::rod("arm", 1.0, D0).unwrap(),
        )
        .with("ram", slide, RigidBody::rod("ram", 0.5, 0.3).unwrap());
    if let Some(range) = limits {
        chain
            .set_limits(
                1,
                JointLimits::new("slide", Some(range), None, None).unwrap(),
            )
            .unwrap();
    }
    chain
}

fn rp_regulator(chain: &Chain, target: Vector2<f64>) -> ToolRegulator<2, 2> {
    let tool = Tool::<2, 2>::new(chain, 1, Vector3::zeros()).unwrap();
    ToolRegulator::new(tool, target, K1, 1.0).unwrap()
}

fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI { w + 2.0 * PI } else { w }
}

/// The critical points of `V = K1/2 |r u(q₁) − ρ u(φ)|²`, `r = D0 + q₂`: `(q, index)`.
///
/// `∂V/∂r = K1 (r − ρ cos(q₁ − φ))`, `∂V/∂q₁ = K1 r ρ sin(q₁ − φ)`: either `sin(q₁ − φ) = 0`
/// and `r = ±ρ` (the two minima, `x = x_d`), or `r = 0` and `cos(q₁ − φ) = 0` (two saddles with
/// the tool at the base, `det H = −K1² ρ² < 0`).
fn rp_critical_points(target: Vector2<f64>) -> Vec<([f64; 2], usize)> {
    let (rho, phi) = (target.norm(), target[1].atan2(target[0]));
    vec![
        ([wrap(phi), rho - D0], 0),
        ([wrap(phi + PI), -rho - D0], 0),
        ([wrap(phi + PI / 2.0), -D0], 1),
        ([wrap(phi - PI / 2.0), -D0], 1),
    ]
}

/// The closed-form coordinate Hessian of `V` at `q`.
fn rp_hessian(q: [f64; 2], target: Vector2<f64>) -> Matrix2<f64> {
    let (rho, phi) = (target.norm(), target[1].atan2(target[0]));
    let r = D0 + q[1];
    let (s, c) = (q[0] - phi).sin_cos();
    K1 * Matrix2::new(r * rho * c, rho * s, rho * s, 1.0)
}

/// The eigenvalues, ascending, of the pencil `H w = λ G w` (2 × 2): the roots of
/// `det(H − λ G) = 0`.
fn pencil_eigenvalues(h: Matrix2<f64>, g: Matrix2<f64>) -> [f64; 2] {
    let a = g.determinant();
    let b = -(h[(0, 0)] * g[(1, 1)] + h[(1, 1)] * g[(0, 0)]
        - h[(0, 1)] * g[(1, 0)]
        - h[(1, 0)] * g[(0, 1)]);
    let c = h.determinant();
    let d = (b * b - 4.0 * a * c).sqrt();
    let (x, y) = ((-b - d) / (2.0 * a), (-b + d) / (2.0 * a));
    [x.min(y), x.max(y)]
}

fn distance(a: &[f64], b: &[f64; 2]) -> f64 {
    wrap(a[0] - b[0]).abs().max((a[1] - b[1]).abs())
}

#[test]
fn an_rp_arm_has_exactly_the_closed_form_critical_points() {
    let chain = rp_chain(None);
    let arm = KineticMetric::<2>::new(chain.clone()).unwrap();
    let target = Vector2::new(0.3, 0.7);
    let reg = rp_regulator(&chain, target);
    let options = EquilibriumOptions {
        prismatic_range: Some((-2.0, 2.0)),
        ..Default::default()
    };
    let a = analyze_regulator(&reg, &arm, &options).unwrap();
    assert!(!a.search.is_exhausted(), "{a}");
    assert_eq!(
        a.domain.coordinates(),
        &[
            Coordinate::Angle,
            Coordinate::Interval {
                lower: -2.0,
                upper: 2.0,
                from_limits: false
            }
        ]
    );
    let exact = rp_critical_points(target);
    assert_eq!(a.equilibria.len(), exact.len(), "{a}");
    for (q, index) in &exact {
        let e = a
            .equilibria
            .iter()
            .find(|e| distance(e.q.as_slice(), q) < 1e-7)
            .unwrap_or_else(|| panic!("no equilibrium at {q:?}: {a}"));
        assert_eq!(e.morse_index, *index, "{q:?}");
        assert_eq!(
            e.kind,
            if *index == 0 {
                Kind::Minimum
            } else {
                Kind::Saddle(1)
            }
        );
        // the eigenvalues of the closed-form Hessian against the metric
        let g = chain.mass_matrix_dyn(q).unwrap();
        let g = Matrix2::new(g[(0, 0)], g[(0, 1)], g[(1, 0)], g[(1, 1)]);
        let lambda = pencil_eigenvalues(rp_hessian(*q, target), g);
        for (x, y) in e.eigenvalues.iter().zip(lambda) {
            assert!(
                (x - y).abs() <= 1e-6 * (1.0 + y.abs()),
                "{:?} vs {lambda:?}",
                e.eigenvalues
            );
        }
        // minima at the target; saddles spurious at the singular point r = 0 (the tool at the
        // base, where dx = [r u⊥, u] has rank 1)
        assert_eq!(e.spurious, *index == 1);
        assert_eq!(e.singular, *index == 1);
        assert!(e.outside_range.is_empty());
    }
    // Σ (−1)^index = χ(T¹ × R) = 0; V is proper here (the slide's axis u(q₁) never vanishes)
    assert_eq!(a.domain.euler_characteristic(), 0);
    assert_eq!(a.euler_sum(), Some(0));
    assert!(
        a.to_string().contains("on T^1 × [-2, 2] (default range)"),
        "{a}"
    );
}

#[test]
fn equilibria_beyond_the_slides_limits_are_reported_not_dropped() {
    // limits [−0.2, 1]: r = 0.5 + q₂ ∈ [0.3, 1.5], so only the minimum with the ram out along
    // x_d (q₂ = ρ − 0.5 ≈ 0.26) lies inside; the reversed minimum (q₂ = −ρ − 0.5) and the
    // saddles (q₂ = −0.5) lie beyond the lower limit
    let chain = rp_chain(Some((-0.2, 1.0)));
    let arm = KineticMetric::<2>::new(chain.clone()).unwrap();
    let target = Vector2::new(0.3, 0.7);
    let reg = rp_regulator(&chain, target);
    let a = analyze_regulator(&reg, &arm, &EquilibriumOptions::default()).unwrap();
    assert!(matches!(
        a.domain.coordinates()[1],
        Coordinate::Interval {
            lower: -0.2,
            upper: 1.0,
            from_limits: true
        }
    ));
    let exact = rp_critical_points(target);
    // everything found is a closed-form critical point; inside the limits iff it is the first
    for e in &a.equilibria {
        let k = exact
            .iter()
            .position(|(q, _)| distance(e.q.as_slice(), q) < 1e-7)
            .unwrap_or_else(|| panic!("{:?} is no critical point: {a}", e.q));
        assert_eq!(e.morse_index, exact[k].1);
        assert_eq!(
            e.outside_range,
            if k == 0 { vec![] } else { vec![1] },
            "{a}"
        );
    }
    assert!(
        a.equilibria.iter().any(|e| e.outside_range.is_empty()),
        "{a}"
    );
    // the starts lie inside the limits, yet Newton runs reach critical points beyond them:
    // these are reported, with the note in the printed analysis
    assert!(
        a.equilibria.iter().any(|e| !e.outside_range.is_empty()),
        "{a}"
    );
    assert!(
        a.to_string().contains("outside the searched range of q[1]"),
        "{a}"
    );
}

#[test]
fn the_default_range_of_a_slide_without_limits_is_the_chains_reach() {
    let chain = rp_chain(None);
    // the joint placements have lengths 0 and D0: the reach is D0
    assert_eq!(SearchDomain::default_prismatic_range(&chain), (-D0, D0));
    let d = SearchDomain::of_chain(&chain, None).unwrap();
    assert_eq!((d.angles(), d.translations()), (1, 1));
    assert_eq!(d.to_string(), "T^1 × [-0.5, 0.5] (default range)");
    // every start lies in the domain
    for q in (Starts::Kronecker { count: 50 }).iter_in(nalgebra::Dyn(2), &d) {
        assert!(
            (-PI..PI).contains(&q[0]) && (-D0..=D0).contains(&q[1]),
            "{q}"
        );
    }
    // a chain of slides alone: R^p, contractible
    let slides = Chain::new("base").with(
        "ram",
        Joint::new(
            "x",
            JointKind::Prismatic,
            Matrix3::identity(),
            Vector3::zeros(),
            Vector3::x(),
        )
        .unwrap(),
        RigidBody::rod("ram", 1.0, 0.2).unwrap(),
    );
    let d = SearchDomain::of_chain(&slides, None).unwrap();
    assert_eq!(d.euler_characteristic(), 1);
    // every placement at the origin: the documented fallback of ±1 m
    assert_eq!(SearchDomain::default_prismatic_range(&slides), (-1.0, 1.0));
}

#[test]
fn the_rp_preimage_is_the_closed_form_pair() {
    let chain = rp_chain(None);
    let arm = KineticMetric::<2>::new(chain.clone()).unwrap();
    let target = Vector2::new(0.3, 0.7);
    let tool = Tool::<2, 2>::new(&chain, 1, Vector3::zeros()).unwrap();
    let options = PreimageOptions {
        prismatic_range: Some((-2.0, 2.0)),
        ..Default::default()
    };
    let p = preimage_on(&tool, &arm, &target, &options).unwrap();
    let exact = rp_critical_points(target);
    assert_eq!(p.points.len(), 2, "{:?}", p.points);
    for (q, _) in &exact[..2] {
        assert!(
            p.points.iter().any(|x| distance(x.as_slice(), q) < 1e-8),
            "{q:?} not in {:?}",
            p.points
        );
    }
    // the slide is unbounded (no limits): a target farther than any start's reach is still
    // reached, at q₂ = ±3 − 0.5, the reversed one beyond the start range [−2, 2]; the runs are
    // not confined to the start domain, and the domain says which points lie outside it
    let far = Vector2::new(0.0, 3.0);
    let p = preimage_on(&tool, &arm, &far, &options).unwrap();
    let exact = rp_critical_points(far);
    assert_eq!(p.points.len(), 2, "{:?}", p.points);
    let domain = SearchDomain::of_chain(&chain, options.prismatic_range).unwrap();
    for (q, _) in &exact[..2] {
        let found = p
            .points
            .iter()
            .find(|x| distance(x.as_slice(), q) < 1e-8)
            .unwrap_or_else(|| panic!("{q:?} not in {:?}", p.points));
        let beyond = q[1].abs() > 2.0;
        assert_eq!(
            domain.outside(found.as_slice(), 1e-9),
            if beyond { vec![1] } else { vec![] }
        );
    }
}

#[test]
fn bad_ranges_and_locked_slides_are_typed_errors() {
    let chain = rp_chain(None);
    let arm = KineticMetric::<2>::new(chain.clone()).unwrap();
    let reg = rp_regulator(&chain, Vector2::new(0.3, 0.7));
    for range in [
        (1.0, 1.0),
        (2.0, -2.0),
        (f64::NAN, 1.0),
        (-1.0, f64::INFINITY),
    ] {
        let options = EquilibriumOptions {
            prismatic_range: Some(range),
            ..Default::default()
        };
        let e = analyze_regulator(&reg, &arm, &options).unwrap_err();
        assert!(
            matches!(
                e,
                ControlError::InvalidParameter {
                    name: "prismatic_range",
                    ..
                }
            ),
            "{range:?}: {e}"
        );
        let options = PreimageOptions {
            prismatic_range: Some(range),
            ..Default::default()
        };
        let e = preimage_on(&reg.tool, &arm, &reg.target, &options).unwrap_err();
        assert!(
            matches!(
                e,
                ControlError::InvalidParameter {
                    name: "prismatic_range",
                    ..
                }
            ),
            "{range:?}: {e}"
        );
    }
    // a slide locked by its limits (lower = upper) has no interval to search
    let locked = rp_chain(Some((0.3, 0.3)));
    let arm = KineticMetric::<2>::new(locked.clone()).unwrap();
    let reg = rp_regulator(&locked, Vector2::new(0.3, 0.7));
    let e = analyze_regulator(&reg, &arm, &EquilibriumOptions::default()).unwrap_err();
    match e {
        ControlError::InvalidParameter {
            name: "chain",
            reason,
        } => {
            assert!(reason.contains("`slide`"), "{reason}")
        }
        e => panic!("{e}"),
    }
    // a hand-made domain: an interval without interior names its coordinate
    let e = SearchDomain::new(vec![
        Coordinate::Angle,
        Coordinate::Interval {
            lower: 0.0,
            upper: -1.0,
            from_limits: false,
        },
    ])
    .unwrap_err();
    assert!(e.to_string().contains("coordinate 1"), "{e}");
}

/// The gradient of the regulator's potential by central differences of its value.
fn numeric_gradient(
    reg: &DynToolRegulator<3>,
    arm: &DynamicLagrangian,
    q: &DVector<f64>,
) -> DVector<f64> {
    let h = 1e-6;
    DVector::from_fn(q.len(), |i, _| {
        let (mut a, mut b) = (q.clone(), q.clone());
        a[i] += h;
        b[i] -= h;
        (reg.potential(arm, &a).unwrap() - reg.potential(arm, &b).unwrap()) / (2.0 * h)
    })
}

#[test]
fn a_32_joint_chain_with_prismatic_joints_is_analysed_within_a_budget() {
    let n = 32;
    let chain = mixed_chain(n);
    let arm = DynamicLagrangian::new(chain.clone(), Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let tool = DynTool::<3>::new(&chain, n - 1, Vector3::zeros()).unwrap();
    let q0 = DVector::from_fn(n, |i, _| 0.05 * ((i % 5) as f64 - 2.0));
    let target = tool.position(&arm, &q0).unwrap() + Vector3::new(0.1, 0.05, -0.05);
    let reg = DynToolRegulator::new(tool, target, 100.0, 10.0).unwrap();
    let options = EquilibriumOptions {
        starts: Starts::Kronecker { count: 24 },
        budget: Budget {
            evaluations: Some(40_000),
            time: None,
        },
        ..Default::default()
    };
    let a = analyze_regulator(&reg, &arm, &options).unwrap();
    // what was searched: 21 angles and 11 slides on their default range (± the reach)
    assert_eq!((a.domain.angles(), a.domain.translations()), (21, 11));
    let (lo, hi) = SearchDomain::default_prismatic_range(&chain);
    assert!(lo < 0.0 && hi == -lo);
    assert!(a.search.starts_tried >= 1 && a.search.evaluations <= 40_000);
    assert_eq!(a.search.starts_planned, 24);
    assert!(a.to_string().contains("T^21 × ["), "{a}");
    assert!(!a.equilibria.is_empty(), "{a}");
    for e in &a.equilibria {
        // each is a critical point of V (central differences, independent of the analytic jet)
        let g = numeric_gradient(&reg, &arm, &e.q);
        assert!(g.amax() < 1e-5, "|dV| = {} at {}", g.amax(), e.q);
        // and the reported tool position is the tool's
        let x = reg.tool.position(&arm, &e.q).unwrap();
        assert!((x - e.tool).norm() < 1e-12);
        assert_eq!(e.spurious, (x - target).norm() > options.tool_tol);
        assert_eq!(
            e.outside_range,
            a.domain.outside(e.q.as_slice(), options.dedup_tol)
        );
    }
    // the target is reached: minima at x_d, on the 29-dimensional self-motion manifold
    assert!(a.hypotheses.target_reachable, "{a}");
    assert!(
        a.equilibria
            .iter()
            .any(|e| !e.spurious && e.nullity == n - 3 && e.morse_index == 0),
        "{a}"
    );
    // a budget too small for the search stops it there and the report says so
    let tight = EquilibriumOptions {
        budget: Budget {
            evaluations: Some(300),
            time: None,
        },
        ..options
    };
    let a = analyze_regulator(&reg, &arm, &tight).unwrap();
    assert!(
        a.search.is_exhausted() && a.search.evaluations <= 300,
        "{a}"
    );
    assert!(a.search.starts_tried < 24, "{a}");
    assert!(!a.hypotheses.holds());
    assert!(a.to_string().contains("the budget ran out"), "{a}");
}

/// The coordinate Hessian of the regulator's potential by central differences of its value.
fn numeric_hessian(reg: &ToolRegulator<4, 3>, arm: &KineticMetric<4>, q: &[f64]) -> Matrix4<f64> {
    let h = 1e-4;
    let v = |dq: &[(usize, f64)]| {
        let mut x = Vector4::from_column_slice(q);
        for &(i, d) in dq {
            x[i] += d;
        }
        reg.potential(arm, &x).unwrap()
    };
    let mut m = Matrix4::zeros();
    for i in 0..4 {
        for j in 0..4 {
            m[(i, j)] = (v(&[(i, h), (j, h)]) - v(&[(i, h), (j, -h)]) - v(&[(i, -h), (j, h)])
                + v(&[(i, -h), (j, -h)]))
                / (4.0 * h * h);
        }
    }
    0.5 * (m + m.transpose())
}

#[test]
fn the_spatial4p_fixture_is_analysed_on_its_limits() {
    // Pinocchio's 4-joint fixture, joint2 prismatic with URDF limits [−100, 100] m; a fixed-size
    // model (the same code as the run-time size)
    let chain = covariant_mechanics::urdf::chain_from_urdf_str(include_str!(
        "../../../mechanics/tests/data/pinocchio/spatial4p.urdf"
    ))
    .unwrap();
    let arm = KineticMetric::<4>::new(chain.clone()).unwrap();
    let tool = Tool::<4, 3>::new(&chain, 3, Vector3::new(-0.0391, 0.0312, 0.1598)).unwrap();
    let q0 = Vector4::new(0.3, 0.05, -0.4, 0.7);
    let target = tool.position(&arm, &q0).unwrap() + Vector3::new(0.03, -0.02, 0.04);
    let reg = ToolRegulator::new(tool, target, 50.0, 5.0).unwrap();
    let a = analyze_regulator(&reg, &arm, &EquilibriumOptions::default()).unwrap();
    assert!(!a.search.is_exhausted(), "{a}");
    assert_eq!(
        a.domain.coordinates()[1],
        Coordinate::Interval {
            lower: -100.0,
            upper: 100.0,
            from_limits: true
        }
    );
    assert_eq!((a.domain.angles(), a.domain.translations()), (3, 1));
    assert!(a.hypotheses.target_reachable, "{a}");
    assert!(a.equilibria.iter().any(|e| !e.spurious), "{a}");
    for e in &a.equilibria {
        assert!(e.outside_range.is_empty(), "{a}");
        // the Morse index (and a zero eigenvalue where degenerate) from the Hessian by central
        // differences, whose inertia is the covariant Hessian's at a critical point (Sylvester)
        let h = numeric_hessian(&reg, &arm, e.q.as_slice());
        let eig = h.symmetric_eigen().eigenvalues;
        let scale = eig.amax();
        if e.kind == Kind::Degenerate {
            assert!(
                eig.iter().any(|x| x.abs() <= 1e-4 * scale),
                "{eig} at {}",
                e.q
            );
        } else {
            let negative = eig.iter().filter(|&&x| x < -1e-4 * scale).count();
            assert_eq!(negative, e.morse_index, "{eig} at {}", e.q);
            assert!(eig.iter().all(|x| x.abs() > 1e-4 * scale), "{eig}");
        }
    }
}
