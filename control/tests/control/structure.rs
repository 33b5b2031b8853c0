//! The closed loop in Hamiltonian form: the paper's Simulation 1 by the conformally symplectic
//! Gauss-Legendre method against Dormand-Prince, the constrained example by RATTLE with `Ψ` at
//! round-off, the two Hamiltonian forms against each other, and the typed errors.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_control::simulation::ClosedLoop;
use covariant_control::{
    ConstrainedRegulator, ControlError, Controller, Ellipsoid, HamiltonianForm, SimOptions,
    Simulation, Tool, ToolRegulator, simulate,
};
use covariant_geom::hamiltonian::HamiltonianSystem;
use covariant_geom::integrate::{IntegrateOptions, Method, integrate_with};
use covariant_geom::{ScalarField, SmoothMap};
use covariant_mechanics::Lagrangian;
use covariant_mechanics::sample_models::paper_arm;
use nalgebra::{SVector, Vector2, Vector3};
use proptest::prelude::*;

fn arm() -> Lagrangian<2> {
    Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap()
}

/// Simulation 1's regulator: x_d = (0, 0.6), k₁ = 200, k = 30.
fn simulation_1() -> ToolRegulator<2, 2> {
    let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap();
    ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap()
}

/// The consistent constrained example: the ellipse (x/0.3)² + (y/0.6)² = 1, x_d = (0, 0.6),
/// k₁ = 40, k = 30, from rest with the tool at (0.3, 0), elbow up (relative angles).
fn constrained_example() -> (ConstrainedRegulator<2, 2, Ellipsoid<2>>, Vector2<f64>) {
    let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
    let ellipse = Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).unwrap();
    let a = 0.3f64.acos();
    (
        ConstrainedRegulator::new(reg, ellipse),
        Vector2::new(-a, 2.0 * a),
    )
}

fn run<C: Controller<Lagrangian<2>, 2>>(
    ctrl: &C,
    q0: &Vector2<f64>,
    horizon: f64,
    method: Method,
    sample_dt: f64,
) -> Simulation<2, 2> {
    let opts = SimOptions {
        method,
        sample_dt,
        ..SimOptions::default()
    };
    simulate(&arm(), ctrl, q0, &Vector2::zeros(), horizon, &opts).unwrap()
}

/// The largest difference in `(q, v)` between two runs sampled on the same grid.
fn max_difference(a: &Simulation<2, 2>, b: &Simulation<2, 2>) -> f64 {
    assert_eq!(a.samples.len(), b.samples.len());
    a.samples
        .iter()
        .zip(&b.samples)
        .map(|(x, y)| {
            assert_abs_diff_eq!(x.t, y.t, epsilon = 1e-12);
            (x.q - y.q).amax().max((x.v - y.v).amax())
        })
        .fold(0.0, f64::max)
}

/// Simulation 1 (10 s, sampled every 10 ms) against Dormand-Prince at rtol 1e-13. The
/// conformally symplectic method reaches the same final state (to 1e-12), its closed-loop
/// energy never increases, and both its trajectory error and its energy error `|E − E_DP|`
/// fall at its order, 4, from h = 0.005 to h = 0.0025 (to 2e-4 in (q, v)). The plain
/// Gauss-Legendre method (order 6, the damping in its vector field) follows to 1e-6 at
/// h = 0.005.
#[test]
fn simulation_1_by_conformal_gauss_legendre_matches_dormand_prince() {
    let reg = simulation_1();
    let q0 = Vector2::zeros();
    let dp = run(&reg, &q0, 10.0, Method::dopri5(1e-13), 0.01);
    let energy_error = |s: &Simulation<2, 2>| {
        s.samples
            .iter()
            .zip(&dp.samples)
            .map(|(a, b)| (a.energy - b.energy).abs())
            .fold(0.0, f64::max)
    };
    let mut errors = Vec::new();
    for h in [0.005, 0.0025] {
        let cgl = run(&reg, &q0, 10.0, Method::conformal_gauss_legendre(h), 0.01);
        assert_eq!(cgl.stats.accepted, (10.0 / h).round() as usize);
        assert_relative_eq!(cgl.last().q, dp.last().q, epsilon = 1e-12);
        assert!(
            cgl.final_error() < 1e-9,
            "final error {}",
            cgl.final_error()
        );
        assert!(cgl.energy_monotone(), "h = {h}");
        errors.push((max_difference(&cgl, &dp), energy_error(&cgl)));
    }
    let (e1, e2) = (errors[0], errors[1]);
    for (what, a, b) in [("trajectory", e1.0, e2.0), ("energy", e1.1, e2.1)] {
        let order = (a / b).log2();
        assert!(
            (order - 4.0).abs() < 0.3,
            "{what} order {order} ({a:e}, {b:e})"
        );
    }
    assert!(e2.0 < 2e-4, "trajectory error {:e} at h = 0.0025", e2.0);
    let gl = run(&reg, &q0, 10.0, Method::gauss_legendre(0.005), 0.01);
    let diff = max_difference(&gl, &dp);
    assert!(diff < 1e-6, "Gauss-Legendre: largest difference {diff:e}");
    assert!(gl.energy_monotone());
}

/// The paper's constrained example by RATTLE (h = 0.005, 20 s): at every step
/// |Ψ| ≤ 1e-14 and |dΨ(v)| ≤ 1e-12 with no projection (Dormand-Prince at rtol 1e-11 drifts to
/// about 1e-8), E never increases, the tool reaches x_d, and the sampled run through `simulate`
/// agrees with the projected Dormand-Prince run to the method's second order.
#[test]
fn constrained_example_by_rattle_keeps_psi_to_round_off() {
    let (ctrl, q0) = constrained_example();
    let sys = arm();
    let psi = ctrl.constraint(sys.metric());
    let n = covariant_geom::LevelSet::new(sys.metric(), &psi);
    let closed = ClosedLoop::<_, _, 2> {
        system: &sys,
        controller: &ctrl,
    };
    let (mut worst_psi, mut worst_dpsi) = (0.0f64, 0.0f64);
    let opts = IntegrateOptions::new(Method::rattle(0.005), 20.0).constrained_by(&n);
    integrate_with(&closed, &q0, &Vector2::zeros(), &opts, &mut |s| {
        let (value, jac) = psi.jacobian(s.q1);
        worst_psi = worst_psi.max(value[0].abs());
        worst_dpsi = worst_dpsi.max((jac * s.v1)[0].abs());
    })
    .unwrap();
    assert!(worst_psi <= 1e-14, "|Psi| up to {worst_psi:e}");
    assert!(worst_dpsi <= 1e-12, "|dPsi(v)| up to {worst_dpsi:e}");

    let rattle = run(&ctrl, &q0, 20.0, Method::rattle(0.005), 0.005);
    assert!(rattle.max_constraint_drift().unwrap() <= 1e-14);
    assert!(rattle.energy_monotone());
    assert!(
        rattle.final_error() < 1e-3,
        "final error {}",
        rattle.final_error()
    );
    let reference = simulate(
        &sys,
        &ctrl,
        &q0,
        &Vector2::zeros(),
        2.0,
        &SimOptions {
            method: Method::dopri5(1e-12),
            project: true,
            sample_dt: 2.0,
            ..SimOptions::default()
        },
    )
    .unwrap()
    .last()
    .q;
    let err = |h: f64| (run(&ctrl, &q0, 2.0, Method::rattle(h), 2.0).last().q - reference).norm();
    let (e1, e2) = (err(0.01), err(0.005));
    let order = (e1 / e2).log2();
    assert!((order - 2.0).abs() < 0.2, "order {order} ({e1:e}, {e2:e})");
}

/// RATTLE without a constraint, and RATTLE with the projection, are typed errors naming the
/// option.
#[test]
fn rattle_without_a_constraint_or_with_a_projection_is_rejected() {
    let reg = simulation_1();
    let opts = SimOptions {
        method: Method::rattle(0.01),
        ..SimOptions::default()
    };
    let z = Vector2::zeros();
    let err = simulate(&arm(), &reg, &z, &z, 1.0, &opts).unwrap_err();
    assert!(
        matches!(err, ControlError::InvalidParameter { name: "method", .. }),
        "{err}"
    );
    assert!(err.to_string().contains("no constraint"), "{err}");
    let (ctrl, q0) = constrained_example();
    let opts = SimOptions {
        project: true,
        ..opts
    };
    let err = simulate(&arm(), &ctrl, &q0, &z, 1.0, &opts).unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::InvalidParameter {
                name: "project",
                ..
            }
        ),
        "{err}"
    );
}

/// The tool regulator behind the default [`HamiltonianForm::Forced`]: its acceleration as a
/// force in the momenta.
struct AsForced(ToolRegulator<2, 2>);
impl<P: ScalarField<2>> Controller<Lagrangian<2, P>, 2> for AsForced {
    fn torque(
        &self,
        system: &Lagrangian<2, P>,
        q: &SVector<f64, 2>,
        v: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 2>, ControlError> {
        self.0.torque(system, q, v)
    }
    fn regulator(&self) -> &ToolRegulator<2, 2> {
        &self.0
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// The two Hamiltonian forms of the tool regulator agree: (q', p') of the mechanical form
    /// with its damping −k p equals the forced form's (the acceleration run through the
    /// plant's forward dynamics), and both have the closed-loop energy E = ½|v|²_g + V.
    #[test]
    fn mechanical_and_forced_forms_of_the_regulator_agree(
        q1 in -3.0f64..3.0, q2 in -3.0f64..3.0, v1 in -3.0f64..3.0, v2 in -3.0f64..3.0,
    ) {
        let sys = arm();
        let reg = simulation_1();
        let forced = AsForced(reg.clone());
        assert_eq!(Controller::<Lagrangian<2>, 2>::hamiltonian_form(&reg), HamiltonianForm::Mechanical);
        assert_eq!(Controller::<Lagrangian<2>, 2>::hamiltonian_form(&forced), HamiltonianForm::Forced);
        let a = ClosedLoop::<_, _, 2> { system: &sys, controller: &reg };
        let b = ClosedLoop::<_, _, 2> { system: &sys, controller: &forced };
        let (q, v) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
        let p = a.momentum(&q, &v).unwrap();
        prop_assert!((p - sys.mass_matrix(&q) * v).amax() < 1e-12 * (1.0 + p.amax()));
        let (qa, pa) = a.phase_velocity(0.0, &q, &p).unwrap();
        let (qb, pb) = b.phase_velocity(0.0, &q, &p).unwrap();
        let pa = pa - p * a.damping();
        prop_assert_eq!(b.damping(), 0.0);
        prop_assert!((qa - v).amax() < 1e-12 && (qb - v).amax() < 1e-12);
        prop_assert!((pa - pb).amax() < 1e-9 * (1.0 + pb.amax()), "{pa} vs {pb}");
        let e = reg.energy(&sys, &q, &v).unwrap();
        prop_assert!((a.energy(&q, &p).unwrap() - e).abs() < 1e-12 * (1.0 + e.abs()));
        prop_assert!((b.energy(&q, &p).unwrap() - e).abs() < 1e-12 * (1.0 + e.abs()));
    }
}
