//! Equilibria of the closed loop (critical points of V on M, or of V on N = Ψ⁻¹(0)), their Morse
//! indices and the hypotheses of Theorems 3.2 and 3.4, against hand analysis, finite-difference
//! Hessians and Morse theory on the torus.

use approx::assert_abs_diff_eq;
use covariant_control::equilibria::{
    Analysis, EquilibriumOptions, Kind, analyze, analyze_regulator, analyze_regulator_constrained,
    surface_condition,
};
use covariant_control::singular::{PreimageOptions, Starts, preimage, two_link_preimage};
use covariant_control::{Ellipsoid, Failure, Posture, Sphere, Surface, Tool, ToolRegulator};
use covariant_geom::SmoothMap;
use covariant_geom::chart::wrap_angle;
use covariant_mechanics::KineticMetric;
use covariant_mechanics::sample_models::{paper_arm, planar_rods};
use nalgebra::{DMatrix, SVector, Vector2, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// The paper's arm (its kinetic metric, the model the tool is evaluated on) and Simulation 1's
/// gains with the target `target`.
fn paper_regulator(target: Vector2<f64>) -> (KineticMetric<2>, ToolRegulator<2, 2>) {
    let arm = KineticMetric::new(paper_arm()).unwrap();
    let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    (arm, ToolRegulator::new(tool, target, 200.0, 30.0).unwrap())
}

fn torus_distance<const N: usize>(a: &SVector<f64, N>, b: &SVector<f64, N>) -> f64 {
    (0..N)
        .map(|i| wrap_angle(a[i] - b[i]).abs())
        .fold(0.0, f64::max)
}

/// Eigenvalues of the central finite-difference Hessian of `f` at `q` (step `h`).
fn fd_hessian_eigenvalues<const N: usize>(
    f: impl Fn(&SVector<f64, N>) -> f64,
    q: &SVector<f64, N>,
    h: f64,
) -> Vec<f64> {
    let e = |i: usize| SVector::<f64, N>::from_fn(|k, _| if k == i { h } else { 0.0 });
    let hess = DMatrix::from_fn(N, N, |i, j| {
        (f(&(q + e(i) + e(j))) - f(&(q + e(i) - e(j))) - f(&(q - e(i) + e(j)))
            + f(&(q - e(i) - e(j))))
            / (4.0 * h * h)
    });
    let mut ev: Vec<f64> = hess.symmetric_eigen().eigenvalues.iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    ev
}

/// The number of negative eigenvalues of the finite-difference Hessian, asserting that none is
/// near zero (so the count is unambiguous).
fn fd_index<const N: usize>(f: impl Fn(&SVector<f64, N>) -> f64, q: &SVector<f64, N>) -> usize {
    let ev = fd_hessian_eigenvalues(f, q, 1e-4);
    let scale = ev.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(
        ev.iter().all(|x| x.abs() > 1e-4 * scale),
        "ambiguous FD eigenvalues {ev:?} at {q:?}"
    );
    ev.iter().filter(|x| **x < 0.0).count()
}

/// Σ (−1)^index, computed from the indices directly.
fn euler<const N: usize, const D: usize>(a: &Analysis<N, D>) -> i64 {
    a.equilibria
        .iter()
        .map(|e| if e.morse_index % 2 == 0 { 1 } else { -1 })
        .sum()
}

/// Simulation 1's potential (x_d = (0, 0.6), k₁ = 200) on the torus. By hand: dV = k₁ dxᵀ(x − x_d)
/// vanishes at regular points only on x⁻¹(x_d) (the two elbow branches, minima), and at singular
/// points where x − x_d ⊥ im dx: on q₂ = 0 (x = u, im dx = u⊥) for u = ±x_d/|x_d|, a saddle at
/// q = (π/2, 0) (x = (0, 1)) and the maximum at q = (−π/2, 0) (x = (0, −1)); on q₂ = π (x ≡ 0,
/// im dx = u₁⊥) for u₁ ∥ x_d, two saddles at q = (±π/2, π). Six critical points, Σ(−1)^index =
/// 2 − 3 + 1 = 0 = χ(T²), and the indices agree with a finite-difference Hessian of V.
#[test]
fn simulation_1_equilibria_obey_morse_theory() {
    let (arm, reg) = paper_regulator(Vector2::new(0.0, 0.6));
    let a = analyze_regulator(&reg, &arm, &EquilibriumOptions::default()).unwrap();
    assert!(!a.constrained);
    assert!(
        a.equilibria.len() >= 4,
        "Morse: at least 4 critical points on T²"
    );
    assert_eq!(a.equilibria.len(), 6, "{a}");
    assert_eq!(euler(&a), 0);
    assert_eq!(a.euler_sum(), Some(0));
    assert_eq!(a.index_counts(), vec![2, 3, 1]);
    for e in &a.equilibria {
        // dV = 0 by the analytic Jacobian (not the AD path the search used)
        assert!(reg.potential_differential(&arm, &e.q).unwrap().norm() < 1e-8);
        assert_eq!(
            e.morse_index,
            fd_index(|q| reg.potential(&arm, q).unwrap(), &e.q),
            "{e:?}"
        );
        assert!(e.q.iter().all(|x| *x > -PI && *x <= PI));
        assert!((e.tool - reg.tool.on(&arm).value(&e.q)).norm() < 1e-15);
        assert_abs_diff_eq!(e.value, reg.potential(&arm, &e.q).unwrap(), epsilon = 1e-12);
    }
    // the two minima are the closed-form IK branches, at x_d
    let minima: Vec<_> = a.minima().collect();
    assert_eq!(minima.len(), 2);
    let ik = two_link_preimage(0.5, 0.5, &reg.target).unwrap();
    for m in &minima {
        assert!(!m.spurious && m.tool_error < 1e-10 && !m.singular);
        assert!(ik.iter().any(|q| torus_distance(q, &m.q) < 1e-8));
    }
    // the others are spurious, at singular points, exactly where the hand analysis puts them
    let expected = [
        (Vector2::new(FRAC_PI_2, 0.0), Kind::Saddle(1)),
        (Vector2::new(-FRAC_PI_2, 0.0), Kind::Maximum),
        (Vector2::new(FRAC_PI_2, PI), Kind::Saddle(1)),
        (Vector2::new(-FRAC_PI_2, PI), Kind::Saddle(1)),
    ];
    let spurious: Vec<_> = a.spurious().collect();
    assert_eq!(spurious.len(), 4);
    for e in &spurious {
        assert!(e.singular && e.kind != Kind::Minimum);
        assert!(wrap_angle(e.q[1]).abs() < 1e-8 || (wrap_angle(e.q[1]).abs() - PI).abs() < 1e-8);
        let (_, kind) = expected
            .iter()
            .find(|(q, _)| torus_distance(q, &e.q) < 1e-8)
            .unwrap_or_else(|| panic!("unexpected equilibrium {e:?}"));
        assert_eq!(e.kind, *kind);
    }
    // hypotheses: x_d is a regular value (a) but the spurious equilibria break Theorem 3.2
    let h = &a.hypotheses;
    assert!(h.target_reachable && h.regular_value && h.singular_preimage.is_empty());
    assert_eq!(h.preimage.len(), 2);
    assert!(h.surface.is_none());
    assert!(!h.holds());
    assert_eq!(h.failures.len(), 1);
    assert!(
        matches!(&h.failures[0], Failure::Spurious { constrained: false, points, components: 4 } if points.len() == 4)
    );
    assert!(h.failures[0].to_string().contains("4 spurious equilibria"));
}

/// Simulation 2 (x_d = (−0.6, 0)): the paper's initial state q = (0, 0), the stretched arm at
/// x = (1, 0), is found as a spurious equilibrium; it is the global maximum of V (index 2,
/// |x − x_d| = 1.6 is the largest distance from x_d to the workspace), hence unstable.
#[test]
fn simulation_2_initial_state_is_a_spurious_maximum() {
    let (arm, reg) = paper_regulator(Vector2::new(-0.6, 0.0));
    let a = analyze_regulator(&reg, &arm, &EquilibriumOptions::default()).unwrap();
    assert_eq!(a.equilibria.len(), 6);
    assert_eq!(a.euler_sum(), Some(0));
    let start = a
        .equilibria
        .iter()
        .find(|e| torus_distance(&e.q, &Vector2::zeros()) < 1e-8)
        .expect("q = (0, 0) is an equilibrium");
    assert!(start.spurious && start.singular);
    assert_eq!((start.morse_index, start.kind), (2, Kind::Maximum));
    assert_eq!(fd_index(|q| reg.potential(&arm, q).unwrap(), &start.q), 2);
    assert_abs_diff_eq!(start.tool_error, 1.6, epsilon = 1e-12);
    assert_abs_diff_eq!(start.value, 0.5 * 200.0 * 1.6 * 1.6, epsilon = 1e-9);
    assert_eq!(
        a.equilibria.last().unwrap().q,
        start.q,
        "the global maximum"
    );
    for e in &a.equilibria {
        assert_eq!(
            e.morse_index,
            fd_index(|q| reg.potential(&arm, q).unwrap(), &e.q)
        );
    }
}

/// A redundant three-link arm: without a posture term the minima of V are the self-motion
/// manifold x⁻¹(x_d), a curve, so every minimum found is degenerate with exactly one zero
/// eigenvalue (N − D = 1); with a posture term V_p centred on a preimage point q* the minima are
/// isolated (non-degenerate) and, for this target, unique and at x_d; the posture-augmented V is
/// a Morse function on T³ with Σ(−1)^index = χ(T³) = 0, indices matching a finite-difference
/// Hessian.
#[test]
fn three_link_minima_are_isolated_by_a_posture_term() {
    let chain = planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3]).unwrap();
    let arm = KineticMetric::<3>::new(chain.clone()).unwrap();
    let tool = Tool::<3, 2>::end_of_planar_arm(&chain).unwrap();
    let x_d = Vector2::new(0.8, 0.6);
    let reg = ToolRegulator::new(tool, x_d, 200.0, 30.0).unwrap();
    let opts = EquilibriumOptions {
        starts: Starts::Grid { per_axis: 6 },
        ..Default::default()
    };
    let free = analyze_regulator(&reg, &arm, &opts).unwrap();
    let at_target: Vec<_> = free.equilibria.iter().filter(|e| !e.spurious).collect();
    assert!(at_target.len() > 2, "a continuum of minima is sampled");
    for e in &at_target {
        assert_eq!(e.kind, Kind::Degenerate);
        let scale = e.eigenvalues.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let zeros = e
            .eigenvalues
            .iter()
            .filter(|x| x.abs() <= 1e-6 * scale)
            .count();
        assert_eq!(zeros, 1, "{:?}", e.eigenvalues);
        assert!(e.eigenvalues.iter().all(|x| *x > -1e-6 * scale));
    }
    assert!(free.euler_sum().is_none());
    assert!(free.minima().next().is_none());
    assert!(!free.hypotheses.holds());

    let q_star = preimage(tool.on(&arm), &x_d, &PreimageOptions::default())
        .unwrap()
        .points[0];
    let posture = Posture::new(Vector3::new(1.0, 1.0, 1.0), q_star).unwrap();
    let reg = reg.with_posture(posture);
    let a = analyze_regulator(&reg, &arm, &opts).unwrap();
    assert!(a.equilibria.iter().all(|e| e.kind != Kind::Degenerate));
    assert_eq!(a.euler_sum(), Some(0));
    let minima: Vec<_> = a.minima().collect();
    assert_eq!(minima.len(), 1, "{a}");
    assert!(torus_distance(&minima[0].q, &q_star) < 1e-8);
    assert!(minima[0].tool_error < 1e-10 && !minima[0].spurious);
    for e in &a.equilibria {
        assert!(reg.potential_differential(&arm, &e.q).unwrap().norm() < 1e-8);
        assert_eq!(
            e.morse_index,
            fd_index(|q| reg.potential(&arm, q).unwrap(), &e.q),
            "{e:?}"
        );
    }
}

/// The posture term is not free: for x_d = (0.5, 0.6) the same construction leaves a second,
/// spurious local minimum a few millimetres from the target (where dV balances −dV_p), a stable
/// equilibrium that LaSalle's principle allows the closed loop to reach.
#[test]
fn a_posture_term_can_add_a_spurious_minimum() {
    let chain = planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3]).unwrap();
    let arm = KineticMetric::<3>::new(chain.clone()).unwrap();
    let tool = Tool::<3, 2>::end_of_planar_arm(&chain).unwrap();
    let x_d = Vector2::new(0.5, 0.6);
    let q_star = preimage(tool.on(&arm), &x_d, &PreimageOptions::default())
        .unwrap()
        .points[0];
    let reg = ToolRegulator::new(tool, x_d, 200.0, 30.0)
        .unwrap()
        .with_posture(Posture::new(Vector3::new(1.0, 1.0, 1.0), q_star).unwrap());
    let opts = EquilibriumOptions {
        starts: Starts::Grid { per_axis: 6 },
        ..Default::default()
    };
    let a = analyze_regulator(&reg, &arm, &opts).unwrap();
    assert_eq!(a.euler_sum(), Some(0));
    let minima: Vec<_> = a.minima().collect();
    assert_eq!(minima.len(), 2, "{a}");
    assert!(!minima[0].spurious && torus_distance(&minima[0].q, &q_star) < 1e-8);
    assert!(minima[1].spurious && minima[1].tool_error < 0.02);
    assert_eq!(
        fd_index(|q| reg.potential(&arm, q).unwrap(), &minima[1].q),
        0
    );
}

/// The circle |x| = 0.7 with x_d = (0, 0.7) on it. N = x⁻¹(S) is the pair of circles
/// {q₂ = ±a}, cos a = (0.49 − 0.5)/0.5, and V|N has, on each, the minimum at x_d and, by
/// symmetry, the maximum at the antipode (0, −0.7), where x − x_d is normal to the circle: a
/// spurious constrained equilibrium at a regular point, so Theorem 3.4's surface condition fails.
/// Checked: Ψ = 0 and dV = μ dΨ by the analytic Jacobian; the kinds by a finite-difference second
/// derivative of V along N (q₁ ↦ V(q₁, ±a)).
#[test]
fn constrained_equilibria_on_a_centred_circle() {
    let (arm, reg) = paper_regulator(Vector2::new(0.0, 0.7));
    let circle = Sphere::<2>::new(Vector2::zeros(), 0.7).unwrap();
    let a =
        analyze_regulator_constrained(&reg, &arm, &circle, &EquilibriumOptions::default()).unwrap();
    assert!(a.constrained);
    assert_eq!(a.equilibria.len(), 4, "{a}");
    assert_eq!(a.index_counts(), vec![2, 2]);
    assert_eq!(a.euler_sum(), Some(0), "χ of a union of circles");
    let alpha = ((0.49f64 - 0.5) / 0.5).acos();
    for e in &a.equilibria {
        let (x, j) = reg.tool.on(&arm).value_and_jacobian(&e.q);
        assert!((x.norm_squared() - 0.49).abs() < 1e-10, "Ψ = 0");
        let dpsi = j.transpose() * x * 2.0;
        let mu = e.multipliers[0];
        assert!((reg.potential_differential(&arm, &e.q).unwrap() - dpsi * mu).norm() < 1e-8);
        assert_abs_diff_eq!(e.q[1].abs(), alpha, epsilon = 1e-8);
        // V along N: q₁ ↦ V(q₁, q₂) with q₂ fixed
        let h = 1e-4;
        let v = |d: f64| {
            reg.potential(&arm, &Vector2::new(e.q[0] + d, e.q[1]))
                .unwrap()
        };
        let second = (v(h) - 2.0 * v(0.0) + v(-h)) / (h * h);
        assert!(second.abs() > 1.0);
        let expected = if second > 0.0 {
            Kind::Minimum
        } else {
            Kind::Maximum
        };
        assert_eq!(e.kind, expected);
        assert!(!e.singular);
        if e.spurious {
            assert!((x - Vector2::new(0.0, -0.7)).norm() < 1e-8);
            assert_eq!(e.kind, Kind::Maximum);
        } else {
            assert!(e.tool_error < 1e-10 && e.kind == Kind::Minimum);
        }
    }
    let s = a.hypotheses.surface.as_ref().unwrap();
    assert!(s.target_on_surface && s.target_value[0].abs() < 1e-15);
    assert!(!s.condition_holds);
    assert_eq!(s.violations.len(), 2);
    for q in &s.violations {
        assert!((reg.tool.on(&arm).value(q) - Vector2::new(0.0, -0.7)).norm() < 1e-8);
    }
    assert!(s.constraint_singular.is_empty());
    assert!(a.hypotheses.regular_value);
    assert!(a.hypotheses.failures.iter().any(|f| matches!(f, Failure::SurfaceCondition { .. }) && f.to_string().contains("(b)")));
}

/// The circle about (0, 1) of radius 0.4 through x_d = (0, 0.6). On a circle x − x_d is normal
/// at x only at x_d and at its antipode (0, 1.4), which is out of reach: the surface condition
/// holds. Yet V|N still has spurious equilibria: the maxima at the ends of the reachable arc,
/// x = (±√(1 − 0.92²), 0.92) on the boundary circle |x| = 1 (singular points, q₂ = 0), which the
/// paper's hypothesis "no singularities" was meant to exclude.
#[test]
fn surface_condition_holds_but_singular_points_remain() {
    let (arm, reg) = paper_regulator(Vector2::new(0.0, 0.6));
    let circle = Sphere::<2>::new(Vector2::new(0.0, 1.0), 0.4).unwrap();
    let opts = EquilibriumOptions::default();
    let s = surface_condition(reg.tool.on(&arm), &reg.target, &circle, &opts).unwrap();
    assert!(s.condition_holds && s.violations.is_empty() && s.target_on_surface);
    assert!(s.surface_reachable);
    let a = analyze_regulator_constrained(&reg, &arm, &circle, &opts).unwrap();
    assert!(a.hypotheses.surface.as_ref().unwrap().condition_holds);
    assert_eq!(a.equilibria.len(), 4, "{a}");
    assert_eq!(a.euler_sum(), Some(0));
    let ends = [
        Vector2::new((1.0f64 - 0.92 * 0.92).sqrt(), 0.92),
        Vector2::new(-(1.0f64 - 0.92 * 0.92).sqrt(), 0.92),
    ];
    for e in &a.equilibria {
        assert!(circle.phi(&e.tool).abs() < 1e-10);
        if e.spurious {
            assert_eq!(e.kind, Kind::Maximum);
            assert!(e.singular && wrap_angle(e.q[1]).abs() < 1e-8);
            assert!(
                ends.iter().any(|x| (x - e.tool).norm() < 1e-8),
                "{:?}",
                e.tool
            );
        } else {
            assert_eq!(e.kind, Kind::Minimum);
        }
    }
    assert_eq!(a.spurious().count(), 2);
    let f = &a.hypotheses.failures;
    assert_eq!(f.len(), 1, "{f:?}");
    assert!(
        matches!(&f[0], Failure::Spurious { constrained: true, points, components: 2 } if points.len() == 2)
    );
    assert!(f[0].to_string().contains("2 spurious equilibria"));
    assert!(a.spurious().all(|e| e.singular), "{a}");
}

/// The paper's constrained example: the ellipse (x/0.3)² + (y/0.6)² = 1 with x_d = (0, 0.3) is
/// reported as (c) x_d ∉ S, with Φ(x_d) = (0.3/0.6)² − 1 = −0.75.
#[test]
fn papers_ellipse_target_is_off_the_surface() {
    let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
    let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.3), 40.0, 30.0).unwrap();
    let ellipse = Ellipsoid::<2>::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).unwrap();
    let a = analyze_regulator_constrained(&reg, &arm, &ellipse, &EquilibriumOptions::default())
        .unwrap();
    let s = a.hypotheses.surface.as_ref().unwrap();
    assert!(!s.target_on_surface);
    assert!((s.target_value[0] + 0.75).abs() < 1e-15);
    assert!(a.hypotheses.failures.iter().any(|f| matches!(f, Failure::TargetOffSurface { .. }) && f.to_string().contains("(c)")));
    // no equilibrium reaches the target; all lie on the ellipse
    assert!(a.equilibria.iter().all(|e| e.spurious));
    assert!(
        a.equilibria
            .iter()
            .all(|e| ellipse.phi(&e.tool).abs() < 1e-10)
    );
    assert_eq!(a.euler_sum(), Some(0));
}

/// A general potential goes through `analyze`, and bad options are typed errors.
#[test]
fn analyze_accepts_any_potential_and_rejects_bad_options() {
    let (arm, reg) = paper_regulator(Vector2::new(0.3, 0.4));
    let a = analyze(
        &reg.potential_on(&arm),
        reg.tool.on(&arm),
        &reg.target,
        &EquilibriumOptions::default(),
    )
    .unwrap();
    assert_eq!(a.minima().count(), 2);
    let bad = EquilibriumOptions {
        gradient_tol: 0.0,
        ..Default::default()
    };
    assert!(analyze_regulator(&reg, &arm, &bad).is_err());
    let bad = EquilibriumOptions {
        starts: Starts::Grid { per_axis: 0 },
        ..Default::default()
    };
    assert!(analyze_regulator(&reg, &arm, &bad).is_err());
    // an unreachable target: every equilibrium is spurious; the only minimum is the stretched arm
    // pointing at it (the nearest workspace point), with saddles at q₂ = π and the maximum
    let (arm, far) = paper_regulator(Vector2::new(2.0, 0.0));
    let a = analyze_regulator(&far, &arm, &EquilibriumOptions::default()).unwrap();
    assert!(!a.hypotheses.target_reachable && !a.hypotheses.regular_value);
    assert!(
        matches!(a.hypotheses.failures[0], Failure::Unreachable { distance, .. } if (distance - 1.0).abs() < 1e-9),
        "{:?}",
        a.hypotheses.failures[0]
    );
    assert!(
        a.hypotheses.failures[0]
            .to_string()
            .contains("not reachable")
    );
    assert_eq!(a.index_counts(), vec![1, 2, 1], "{a}");
    assert!(a.equilibria.iter().all(|e| e.spurious && e.singular));
    assert!(torus_distance(&a.equilibria[0].q, &Vector2::zeros()) < 1e-8);
    let nan = Vector2::new(f64::NAN, 0.0);
    assert!(
        analyze(
            &reg.potential_on(&arm),
            reg.tool.on(&arm),
            &nan,
            &EquilibriumOptions::default()
        )
        .is_err()
    );
}

/// The self-motion manifold x⁻¹(x_d) of a redundant planar 3-link arm, by hand: with the first
/// link at absolute angle φ, links 2-3 must reach x_d − l₁ u(φ), at distance r(φ) with
/// r² = |x_d|² + l₁² − 2 l₁ |x_d| cos(φ − φ_d). For l = (0.5, 0.4, 0.3) and |x_d| = 1,
/// r ≤ l₂ + l₃ = 0.7 holds on one arc of φ, with the two elbow branches of links 2-3 meeting at its
/// ends (r = 0.7, stretched): the fibre is one closed curve. For l = (0.3, 0.5, 0.4) and
/// |x_d| = 0.15, r ∈ [0.15, 0.45] stays strictly inside [|l₂ − l₃|, l₂ + l₃] = [0.1, 0.9] for
/// every φ: the two branches never meet, and the fibre is two disjoint closed curves. Without a
/// posture term the minima of V are these curves; the analysis reports each as one component of
/// dimension N − D = 1 and Morse–Bott index 0, whatever the number of samples.
#[test]
fn self_motion_manifolds_are_reported_as_connected_components() {
    let opts = EquilibriumOptions {
        starts: Starts::Grid { per_axis: 6 },
        ..Default::default()
    };
    for (lengths, x_d, expected) in [
        ([0.5, 0.4, 0.3], Vector2::new(0.8, 0.6), 1),
        ([0.3, 0.5, 0.4], Vector2::new(0.09, 0.12), 2),
    ] {
        let chain = planar_rods(&[1.0, 0.8, 0.6], &lengths).unwrap();
        let arm = KineticMetric::<3>::new(chain.clone()).unwrap();
        let tool = Tool::<3, 2>::end_of_planar_arm(&chain).unwrap();
        let reg = ToolRegulator::new(tool, x_d, 200.0, 30.0).unwrap();
        let a = analyze_regulator(&reg, &arm, &opts).unwrap();
        let on_target: Vec<_> = a.components.iter().filter(|c| !c.spurious).collect();
        assert_eq!(on_target.len(), expected, "{a}");
        let samples: usize = on_target.iter().map(|c| c.members.len()).sum();
        assert!(
            samples > 2 * expected,
            "each curve is sampled more than once: {a}"
        );
        for c in &on_target {
            assert_eq!((c.dimension, c.morse_index), (1, 0), "{c:?}");
            assert!(c.value.abs() < 1e-12);
        }
        if expected == 2 {
            // the two curves are the two elbow branches of links 2-3: sin q₃ has one sign on each
            let sign = |c: &&covariant_control::equilibria::Component| {
                c.members
                    .iter()
                    .map(|&i| a.equilibria[i].q[2].sin().signum())
                    .collect::<Vec<_>>()
            };
            let (s0, s1) = (sign(&on_target[0]), sign(&on_target[1]));
            assert!(s0.iter().all(|s| *s == s0[0]) && s1.iter().all(|s| *s == s1[0]));
            assert_ne!(s0[0], s1[0]);
        }
        // every member of every component is an equilibrium of the analysis, once
        let mut all: Vec<usize> = a
            .components
            .iter()
            .flat_map(|c| c.members.clone())
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..a.equilibria.len()).collect::<Vec<_>>());
    }
}

/// Asserts that a run-time-sized analysis equals a fixed-size one of the same chain: the same
/// equilibria (configurations to 1e-9, values, kinds, indices, eigenvalues to round-off), the
/// same components and the same failures.
fn assert_same_analysis<const N: usize, const D: usize>(
    fixed: &Analysis<N, D>,
    dynamic: &covariant_control::DynAnalysis<D>,
) {
    assert_eq!(
        fixed.equilibria.len(),
        dynamic.equilibria.len(),
        "{fixed}\n{dynamic}"
    );
    assert_eq!(
        (fixed.starts, fixed.converged_starts),
        (dynamic.starts, dynamic.converged_starts)
    );
    assert_eq!(fixed.dof, dynamic.dof);
    for (a, b) in fixed.equilibria.iter().zip(&dynamic.equilibria) {
        assert_eq!(b.q.len(), N);
        assert!(torus_distance(&a.q, &SVector::<f64, N>::from_column_slice(b.q.as_slice())) < 1e-9);
        assert!((a.tool - b.tool).norm() < 1e-9);
        assert_abs_diff_eq!(a.value, b.value, epsilon = 1e-9 * (1.0 + a.value.abs()));
        assert_eq!(
            (a.kind, a.morse_index, a.spurious, a.singular),
            (b.kind, b.morse_index, b.spurious, b.singular)
        );
        assert_eq!(a.eigenvalues.len(), b.eigenvalues.len());
        let scale = a.eigenvalues.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (x, y) in a.eigenvalues.iter().zip(&b.eigenvalues) {
            assert!((x - y).abs() < 1e-7 * scale, "{x} vs {y}");
        }
        assert_eq!(a.multipliers.len(), b.multipliers.len());
        for (x, y) in a.multipliers.iter().zip(&b.multipliers) {
            assert_abs_diff_eq!(*x, *y, epsilon = 1e-7 * (1.0 + x.abs()));
        }
    }
    assert_eq!(fixed.components, dynamic.components);
    let names = |f: &[String]| f.to_vec();
    let fa: Vec<String> = fixed
        .hypotheses
        .failures
        .iter()
        .map(|f| format!("{:?}", std::mem::discriminant(f)))
        .collect();
    let fb: Vec<String> = dynamic
        .hypotheses
        .failures
        .iter()
        .map(|f| format!("{:?}", std::mem::discriminant(f)))
        .collect();
    assert_eq!(names(&fa), names(&fb));
    assert_eq!(
        fixed.hypotheses.regular_value,
        dynamic.hypotheses.regular_value
    );
    assert_eq!(
        fixed.hypotheses.preimage.len(),
        dynamic.hypotheses.preimage.len()
    );
    assert!(!fixed.search.is_exhausted() && !dynamic.search.is_exhausted());
}

/// One implementation for both sizes: the analysis of the paper's arm (Simulation 1, free and on
/// the centred circle) and of a three-link arm with a posture term, run on a run-time-sized
/// `DynamicLagrangian`, equals the fixed-size analysis on the `KineticMetric`; the fixed-size
/// results are checked against hand analysis and finite differences in the tests above.
#[test]
fn run_time_analysis_equals_the_fixed_size_one() {
    use covariant_control::{DynPosture, DynTool, DynToolRegulator};
    use covariant_mechanics::DynamicLagrangian;
    use nalgebra::DVector;
    let g = Vector3::new(0.0, -9.81, 0.0);
    // the paper's arm
    let (arm, reg) = paper_regulator(Vector2::new(0.0, 0.6));
    let plant = DynamicLagrangian::new(paper_arm(), g).unwrap();
    let dyn_reg = DynToolRegulator::new(
        DynTool::<2>::end_of_planar_arm(plant.chain()).unwrap(),
        reg.target,
        200.0,
        30.0,
    )
    .unwrap();
    let opts = EquilibriumOptions::default();
    let fixed = analyze_regulator(&reg, &arm, &opts).unwrap();
    let dynamic = analyze_regulator(&dyn_reg, &plant, &opts).unwrap();
    assert_eq!(dynamic.equilibria.len(), 6);
    assert_same_analysis(&fixed, &dynamic);
    let (arm, reg) = paper_regulator(Vector2::new(0.0, 0.7));
    let dyn_reg = DynToolRegulator::new(dyn_reg.tool, reg.target, 200.0, 30.0).unwrap();
    let circle = Sphere::<2>::new(Vector2::zeros(), 0.7).unwrap();
    let fixed = analyze_regulator_constrained(&reg, &arm, &circle, &opts).unwrap();
    let dynamic = analyze_regulator_constrained(&dyn_reg, &plant, &circle, &opts).unwrap();
    assert_eq!(dynamic.equilibria.len(), 4);
    assert_same_analysis(&fixed, &dynamic);
    let (sf, sd) = (
        fixed.hypotheses.surface.unwrap(),
        dynamic.hypotheses.surface.unwrap(),
    );
    assert_eq!(
        (sf.violations.len(), sf.condition_holds),
        (sd.violations.len(), sd.condition_holds)
    );
    // a three-link arm with a posture term (Morse), and without (a self-motion manifold)
    let chain = planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3]).unwrap();
    let arm = KineticMetric::<3>::new(chain.clone()).unwrap();
    let plant = DynamicLagrangian::new(chain.clone(), g).unwrap();
    let x_d = Vector2::new(0.8, 0.6);
    let reg = ToolRegulator::new(
        Tool::<3, 2>::end_of_planar_arm(&chain).unwrap(),
        x_d,
        200.0,
        30.0,
    )
    .unwrap();
    let dyn_reg = DynToolRegulator::new(
        DynTool::<2>::end_of_planar_arm(&chain).unwrap(),
        x_d,
        200.0,
        30.0,
    )
    .unwrap();
    let opts = EquilibriumOptions {
        starts: Starts::Grid { per_axis: 6 },
        ..Default::default()
    };
    let fixed = analyze_regulator(&reg, &arm, &opts).unwrap();
    let dynamic = analyze_regulator(&dyn_reg, &plant, &opts).unwrap();
    assert_same_analysis(&fixed, &dynamic);
    let q_star = fixed.hypotheses.preimage[0];
    let reg = reg.with_posture(Posture::new(Vector3::new(1.0, 1.0, 1.0), q_star).unwrap());
    let dyn_reg = dyn_reg.with_posture(
        DynPosture::new(
            DVector::from_element(3, 1.0),
            DVector::from_column_slice(q_star.as_slice()),
        )
        .unwrap(),
    );
    let fixed = analyze_regulator(&reg, &arm, &opts).unwrap();
    let dynamic = analyze_regulator(&dyn_reg, &plant, &opts).unwrap();
    assert_eq!(dynamic.minima().count(), 1);
    assert_eq!(dynamic.euler_sum(), Some(0));
    assert_same_analysis(&fixed, &dynamic);
}

/// The analytic Hessian of the regulator's potential (the tool's Jacobian rates, any size)
/// against hyper-dual automatic differentiation of the same potential, on a random spatial
/// chain and on the three-link planar arm with a posture term.
#[test]
fn analytic_potential_hessian_matches_automatic_differentiation() {
    use covariant_control::{DynTool, DynToolRegulator};
    use covariant_geom::ScalarField;
    use covariant_mechanics::DynamicLagrangian;
    use covariant_mechanics::sample_models::random_spatial;
    use nalgebra::DVector;
    let chain = random_spatial(5, 7);
    let arm = KineticMetric::<5>::new(chain.clone()).unwrap();
    let tool = Tool::<5, 3>::new(&chain, 4, Vector3::new(0.1, -0.2, 0.3)).unwrap();
    let reg = ToolRegulator::new(tool, Vector3::new(0.2, 0.1, 0.4), 50.0, 3.0).unwrap();
    let plant = DynamicLagrangian::new(chain.clone(), Vector3::zeros()).unwrap();
    let dyn_reg = DynToolRegulator::new(
        DynTool::<3>::new(&chain, 4, tool.offset()).unwrap(),
        reg.target,
        50.0,
        3.0,
    )
    .unwrap();
    for k in 0..5 {
        let q = SVector::<f64, 5>::from_fn(|i, _| (0.7 * (i + 2 * k) as f64).sin() * 2.0);
        let (v, dv, h) = reg.potential_on(&arm).hessian(&q);
        let (va, dva, ha) = reg.potential_second_jet(&arm, &q).unwrap();
        let scale = h.amax().max(1.0);
        assert_abs_diff_eq!(v, va, epsilon = 1e-12 * (1.0 + v.abs()));
        assert!((dv - dva).amax() < 1e-11 * scale);
        assert!((h - ha).amax() < 1e-11 * scale, "{h} vs {ha}");
        let (vd, dvd, hd) = dyn_reg
            .potential_second_jet(&plant, &DVector::from_column_slice(q.as_slice()))
            .unwrap();
        assert_abs_diff_eq!(v, vd, epsilon = 1e-12 * (1.0 + v.abs()));
        assert!((DVector::from_column_slice(dv.as_slice()) - dvd).amax() < 1e-11 * scale);
        assert!((DMatrix::from_column_slice(5, 5, h.as_slice()) - hd).amax() < 1e-11 * scale);
    }
    let chain = planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3]).unwrap();
    let arm = KineticMetric::<3>::new(chain.clone()).unwrap();
    let reg = ToolRegulator::new(
        Tool::<3, 2>::end_of_planar_arm(&chain).unwrap(),
        Vector2::new(0.3, 0.4),
        200.0,
        3.0,
    )
    .unwrap()
    .with_posture(Posture::new(Vector3::new(1.0, 0.5, 2.0), Vector3::new(0.1, -0.4, 1.0)).unwrap());
    let q = Vector3::new(0.4, -1.1, 2.5);
    let (_, _, h) = reg.potential_on(&arm).hessian(&q);
    let (_, _, ha) = reg.potential_second_jet(&arm, &q).unwrap();
    assert!((h - ha).amax() < 1e-11 * h.amax());
    // a configuration of the wrong length is an error, not a panic
    assert!(
        dyn_reg
            .potential_second_jet(&plant, &DVector::zeros(3))
            .is_err()
    );
}

/// A 12-link planar arm chosen at run time: its analysis stops within its budget and says so
/// (evaluation budget exactly, time budget within a generous margin), keeping only true
/// equilibria (dV = 0 by the analytic Jacobian) and reporting the search as incomplete. With
/// enough budget and 32 starts it completes, and the minima it finds are samples of the
/// self-motion manifold x⁻¹(x_d), of dimension N − D = 10 (ten zero Hessian eigenvalues).
#[test]
fn a_twelve_link_arms_analysis_stops_within_its_budget_and_says_so() {
    use covariant_control::equilibria::Limit;
    use covariant_control::{Budget, DynTool, DynToolRegulator};
    use covariant_mechanics::DynamicLagrangian;
    use std::time::Duration;
    let chain = planar_rods(&[0.5; 12], &[0.1; 12]).unwrap();
    let plant = DynamicLagrangian::new(chain.clone(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let tool = DynTool::<2>::end_of_planar_arm(&chain).unwrap();
    let reg = DynToolRegulator::new(tool, Vector2::new(0.6, 0.5), 100.0, 10.0).unwrap();
    let by_count = EquilibriumOptions {
        budget: Budget {
            evaluations: Some(2_000),
            time: None,
        },
        ..Default::default()
    };
    let a = analyze_regulator(&reg, &plant, &by_count).unwrap();
    let s = a.search;
    assert_eq!(
        s.exhausted.map(|e| e.limit),
        Some(Limit::Evaluations(2_000)),
        "{a}"
    );
    assert!(s.evaluations <= 2_000);
    assert!(
        s.starts_tried < s.starts_planned && s.starts_planned == 128,
        "{s}"
    );
    assert!(!a.hypotheses.holds());
    assert!(
        a.hypotheses
            .failures
            .iter()
            .any(|f| matches!(f, covariant_control::FailureOf::Incomplete { .. }))
    );
    assert!(a.to_string().contains("the budget ran out"), "{a}");
    for e in &a.equilibria {
        assert!(reg.potential_differential(&plant, &e.q).unwrap().norm() < 1e-8);
    }
    let by_time = EquilibriumOptions {
        starts: Starts::Kronecker { count: 1_000_000 },
        budget: Budget {
            evaluations: None,
            time: Some(Duration::from_millis(200)),
        },
        ..Default::default()
    };
    let a = analyze_regulator(&reg, &plant, &by_time).unwrap();
    assert_eq!(
        a.search.exhausted.map(|e| e.limit),
        Some(Limit::Time(Duration::from_millis(200)))
    );
    assert!(a.search.seconds < 5.0, "{}", a.search);
    assert!(a.search.starts_tried < 1_000_000);
    // enough budget for 32 starts: complete, and the minima are 10-dimensional manifolds
    let few = EquilibriumOptions {
        starts: Starts::Kronecker { count: 32 },
        budget: Budget::UNLIMITED,
        ..Default::default()
    };
    let a = analyze_regulator(&reg, &plant, &few).unwrap();
    assert!(
        !a.search.is_exhausted() && a.search.starts_tried == 32,
        "{a}"
    );
    let at_target: Vec<_> = a.equilibria.iter().filter(|e| !e.spurious).collect();
    assert!(!at_target.is_empty(), "{a}");
    for e in at_target {
        assert_eq!(e.kind, Kind::Degenerate);
        let scale = e.eigenvalues.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert_eq!(
            e.eigenvalues
                .iter()
                .filter(|x| x.abs() <= 1e-6 * scale)
                .count(),
            10,
            "{:?}",
            e.eigenvalues
        );
    }
    // a zero budget is a typed error
    let zero = EquilibriumOptions {
        budget: Budget {
            evaluations: Some(0),
            time: None,
        },
        ..Default::default()
    };
    assert!(analyze_regulator(&reg, &plant, &zero).is_err());
}
