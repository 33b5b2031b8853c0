//! The equilibrium analysis on `N = Ψ⁻¹(0)` of codimension `c = 2` (Theorem 3.4 with several
//! constraints), against closed forms: an elbow arm holding its tool on a line in space, whose
//! constrained equilibria are the preimages of the target and the stretched configurations
//! where the line leaves the reachable ball; and the planar three-link arm on two intersecting
//! lines, which pins the tool to a point (the degenerate case).

use approx::assert_abs_diff_eq;
use covariant_control::equilibria::{
    DynFailure, EquilibriumOptions, Failure, Kind, analyze_regulator_constrained,
};
use covariant_control::singular::Starts;
use covariant_control::{
    DynTool, DynToolRegulator, Plane, Surfaces, Tool, ToolRegulator, line_in_space,
};
use covariant_geom::chart::wrap_angle;
use covariant_mechanics::joint::{Joint, JointKind};
use covariant_mechanics::sample_models::planar_rods;
use covariant_mechanics::{Chain, DynamicLagrangian, KineticMetric, RigidBody};
use nalgebra::{Matrix3, SVector, Vector2, Vector3};

const H: f64 = 0.3;
const L1: f64 = 0.5;
const L2: f64 = 0.4;

/// The elbow arm: a waist about z at the origin, a shoulder about y at height `H`, an elbow
/// about y a distance `L1` out; the tool `L2` beyond the elbow. Stretched (`q₃ = 0`) the tool
/// is `L1 + L2` from the shoulder `(0, 0, H)`.
fn elbow_arm() -> Chain {
    let body = |name: &str, m: f64, com: Vector3<f64>, i: Vector3<f64>| {
        RigidBody::new(name, m, com, Matrix3::from_diagonal(&i)).unwrap()
    };
    let joint = |name: &str, t: Vector3<f64>, axis: Vector3<f64>| {
        Joint::new(name, JointKind::Revolute, Matrix3::identity(), t, axis).unwrap()
    };
    let mut chain = Chain::new("base");
    chain.push(
        "waist",
        joint("j1", Vector3::zeros(), Vector3::z()),
        body(
            "waist",
            2.0,
            Vector3::new(0.0, 0.0, 0.15),
            Vector3::new(0.02, 0.02, 0.01),
        ),
    );
    chain.push(
        "upper",
        joint("j2", Vector3::new(0.0, 0.0, H), Vector3::y()),
        body(
            "upper",
            1.0,
            Vector3::new(L1 / 2.0, 0.0, 0.0),
            Vector3::new(0.002, 0.02, 0.02),
        ),
    );
    chain.push(
        "fore",
        joint("j3", Vector3::new(L1, 0.0, 0.0), Vector3::y()),
        body(
            "fore",
            0.6,
            Vector3::new(L2 / 2.0, 0.0, 0.0),
            Vector3::new(0.001, 0.008, 0.008),
        ),
    );
    chain
}

/// The line of the test: through `(0.3, 0, H + 0.1)` along `(0.2, 1, 0.3)`; it stays 0.29 from
/// the waist axis (no shoulder singularity on it) and 0.30 from the shoulder (beyond the inner
/// radius `L1 − L2 = 0.1`: no folded configuration on it).
fn the_line() -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(0.3, 0.0, H + 0.1),
        Vector3::new(0.2, 1.0, 0.3).normalize(),
    )
}

/// The two points where the line meets the sphere of radius `L1 + L2` about the shoulder:
/// `|p − c + s d|² = R²`, a quadratic in `s`.
fn stretched_points() -> [Vector3<f64>; 2] {
    let (p, d) = the_line();
    let w = p - Vector3::new(0.0, 0.0, H);
    let r = L1 + L2;
    let (b, c) = (w.dot(&d), w.norm_squared() - r * r);
    let disc = (b * b - c).sqrt();
    [p + d * (-b - disc), p + d * (-b + disc)]
}

/// The elbow arm on the line, regulated to `x_d = p + 0.1 d` with `k₁ = 100`, `k = 10`.
///
/// Closed form. Write the line `p + s d`. At a regular point of `x` the map `x|N: N → line` is a
/// local diffeomorphism, so `V|N = k₁/2 (s − s_d)²` is critical only at `s = s_d`: the four
/// inverse-kinematics solutions of `x_d` (waist `θ` or `θ + π`, elbow up or down), each a
/// strict minimum. The singular points of `x` on `N` are the stretched configurations
/// (`q₃ = 0`) where the line meets the sphere `|x − (0, 0, H)| = L₁ + L₂` (the line misses the
/// waist axis and the inner sphere): two points, each reached with the waist at `θ` or `θ + π`.
/// There `s` is extreme on `N`, so `V|N` has a strict maximum: four spurious equilibria
/// (Morse index 1 on the curve `N`). `N` is a union of circles, so the indices sum to
/// `χ = 0`. Checked besides: `Ψ = 0` and `dV = Σ μₐ dΨₐ` with `dV`, `dΨ` by central differences
/// (not the analysis's analytic jets), and the same analysis on the run-time-sized model.
#[test]
fn an_elbow_arm_on_a_line_has_the_closed_form_critical_points() {
    let arm = KineticMetric::<3>::new(elbow_arm()).unwrap();
    let tool = Tool::<3, 3>::new(arm.chain(), 2, Vector3::new(L2, 0.0, 0.0)).unwrap();
    let (p, d) = the_line();
    let target = p + d * 0.1;
    let reg = ToolRegulator::new(tool, target, 100.0, 10.0).unwrap();
    let line = line_in_space(p, d).unwrap();
    let options = EquilibriumOptions {
        starts: Starts::Grid { per_axis: 8 },
        ..Default::default()
    };
    let a = analyze_regulator_constrained(&reg, &arm, &line, &options).unwrap();
    assert!(a.constrained && a.codimension == 2, "{a}");
    assert!(!a.search.is_exhausted(), "{a}");
    assert_eq!(a.equilibria.len(), 8, "{a}");
    assert_eq!(a.index_counts(), vec![4, 4], "{a}");
    assert_eq!(a.euler_sum(), Some(0));
    let ends = stretched_points();
    let mut at_end = [0usize; 2];
    let h = 1e-6;
    for e in &a.equilibria {
        // Ψ = 0: on the line
        let psi: SVector<f64, 2> = line.phis(&e.tool);
        assert!(psi.norm() < 1e-9, "{psi}");
        // dV = Σ μₐ dΨₐ by central differences of V and of Ψ = Φ ∘ x
        assert_eq!(e.multipliers.len(), 2);
        for i in 0..3 {
            let step = |t: f64| {
                let mut q = e.q;
                q[i] += t;
                q
            };
            let dv = (reg.potential(&arm, &step(h)).unwrap()
                - reg.potential(&arm, &step(-h)).unwrap())
                / (2.0 * h);
            let psi_at =
                |q| -> SVector<f64, 2> { line.phis(&reg.tool.position(&arm, &q).unwrap()) };
            let dpsi = (psi_at(step(h)) - psi_at(step(-h))) / (2.0 * h);
            let lagrange = dv - e.multipliers[0] * dpsi[0] - e.multipliers[1] * dpsi[1];
            assert!(lagrange.abs() < 1e-6, "dV − μ·dΨ = {lagrange} at {}", e.q);
        }
        if e.spurious {
            let k = (0..2)
                .find(|&k| (e.tool - ends[k]).norm() < 1e-7)
                .unwrap_or_else(|| panic!("spurious tool {} is not a stretched point", e.tool));
            at_end[k] += 1;
            assert!(e.singular);
            assert_abs_diff_eq!(wrap_angle(e.q[2]), 0.0, epsilon = 1e-7);
            assert_eq!(e.kind, Kind::Maximum, "{a}");
        } else {
            assert!((e.tool - target).norm() < 1e-9);
            assert!(!e.singular);
            assert_eq!(e.kind, Kind::Minimum, "{a}");
            assert!(e.multipliers.iter().all(|m| m.abs() < 1e-6));
        }
    }
    assert_eq!(at_end, [2, 2]);
    // Theorem 3.4's surface condition holds (x − x_d is along the line, never normal to it),
    // yet there are spurious equilibria: they sit at singular points of x, outside the theorem.
    let surface = a.hypotheses.surface.as_ref().unwrap();
    assert!(surface.target_on_surface && surface.condition_holds);
    assert!(surface.constraint_singular.is_empty());
    assert!(a.hypotheses.failures.iter().any(
        |f| matches!(f, Failure::Spurious { constrained: true, points, .. } if points.len() == 4)
    ));
    // the same analysis on the model of the run-time size
    let plant = DynamicLagrangian::new(elbow_arm(), Vector3::zeros()).unwrap();
    let dyn_tool = DynTool::<3>::new(plant.chain(), 2, Vector3::new(L2, 0.0, 0.0)).unwrap();
    let dyn_reg = DynToolRegulator::new(dyn_tool, target, 100.0, 10.0).unwrap();
    let b = analyze_regulator_constrained(&dyn_reg, &plant, &line, &options).unwrap();
    assert_eq!(b.equilibria.len(), a.equilibria.len());
    for (x, y) in a.equilibria.iter().zip(&b.equilibria) {
        assert!((x.tool - y.tool).norm() < 1e-8);
        assert_eq!((x.kind, x.morse_index), (y.kind, y.morse_index));
    }
    assert!(
        b.hypotheses
            .failures
            .iter()
            .all(|f| !matches!(f, DynFailure::IsolatedTool { .. }))
    );
}

/// The planar three-link arm on two lines that cross at `p = (0.5, 0.3)`: `c = 2 = D`, so the
/// tool is pinned to `p` and `N = x⁻¹(p)` is the arm's self-motion curve (dimension
/// `N − D = 1`), on which `V = k₁/2 |x − x_d|²` is constant. Every equilibrium found is a point
/// of that curve (checked by the arm's closed-form kinematics `x = Σ lᵢ (cos θᵢ, sin θᵢ)`,
/// `θᵢ = q₁ + … + qᵢ`), degenerate with one zero eigenvalue on `T N`, and the report names the
/// degenerate case.
#[test]
fn two_crossing_lines_pin_a_planar_three_link_tool_degenerately() {
    let lengths = [0.4, 0.35, 0.3];
    let arm = KineticMetric::<3>::new(planar_rods(&[1.0, 0.8, 0.6], &lengths).unwrap()).unwrap();
    let tool = Tool::<3, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let p = Vector2::new(0.5, 0.3);
    let n2 = Vector2::new(0.6, 0.8);
    let lines = (
        Plane::new(Vector2::x(), p.x).unwrap(),
        Plane::new(n2, n2.dot(&p)).unwrap(),
    );
    for target in [p, Vector2::new(0.2, 0.6)] {
        let reg = ToolRegulator::new(tool, target, 100.0, 10.0).unwrap();
        let options = EquilibriumOptions {
            starts: Starts::Kronecker { count: 24 },
            ..Default::default()
        };
        let a = analyze_regulator_constrained(&reg, &arm, &lines, &options).unwrap();
        assert_eq!(a.codimension, 2);
        assert!(!a.equilibria.is_empty(), "{a}");
        for e in &a.equilibria {
            let mut theta = 0.0;
            let mut x = Vector2::zeros();
            for (i, l) in lengths.iter().enumerate() {
                theta += e.q[i];
                x += Vector2::new(theta.cos(), theta.sin()) * *l;
            }
            assert!((x - p).norm() < 1e-9, "x(q) = {x} is not p");
            assert_eq!(e.kind, Kind::Degenerate, "{a}");
            assert_eq!((e.eigenvalues.len(), e.nullity), (1, 1), "{a}");
            assert_eq!(e.spurious, target != p);
        }
        assert!(a.components.iter().all(|c| c.dimension == 1), "{a}");
        let failures = &a.hypotheses.failures;
        assert!(failures.iter().any(|f| matches!(
            f,
            Failure::IsolatedTool {
                constraints: 2,
                workspace: 2
            }
        )));
        assert!(
            failures
                .iter()
                .any(|f| matches!(f, Failure::Degenerate { .. }))
        );
        assert!(a.to_string().contains("isolated points"), "{a}");
        // the target off the point: (c) fails as well
        assert_eq!(
            failures
                .iter()
                .any(|f| matches!(f, Failure::TargetOffSurface { .. })),
            target != p
        );
    }
}
