//! One-sided contact against closed forms: a mass on a rod sliding on a table (the normal force
//! by hand), the lift-off instant of a mass driven over a hump faster than gravity can hold it,
//! and the energy bookkeeping of plastic impacts (against a dense KKT projection).

use covariant_control::hybrid::{HybridOptions, simulate_unilateral};
use covariant_control::{
    ControlError, Controller, Plane, Sphere, Tool, ToolRegulator, ToolRegulatorOf,
};
use covariant_mechanics::joint::{Joint, JointKind};
use covariant_mechanics::{Chain, Lagrangian, RigidBody};
use nalgebra::{Const, Matrix2, Matrix3, Vector2, Vector3};

const G: f64 = 9.81;

/// A mass `m2` on a vertical rod (prismatic joint along y) whose carriage, of mass `m1`,
/// slides on a horizontal rail (prismatic along x): `q = (x, y)` is the mass's position,
/// `M = diag(m1 + m2, m2)`, and gravity loads only the vertical joint.
fn mass_on_rod(m1: f64, m2: f64) -> Lagrangian<2> {
    let mut chain = Chain::new("base");
    let tiny = Matrix3::from_diagonal_element(1e-12);
    for (name, axis, m) in [("carriage", Vector3::x(), m1), ("mass", Vector3::y(), m2)] {
        let joint = Joint::new(
            name,
            JointKind::Prismatic,
            Matrix3::identity(),
            Vector3::zeros(),
            axis,
        )
        .unwrap();
        chain.push(
            name,
            joint,
            RigidBody::new(name, m, Vector3::zeros(), tiny).unwrap(),
        );
    }
    Lagrangian::<2>::new(chain, Vector3::new(0.0, -G, 0.0)).unwrap()
}

/// The mass itself as the tool (its regulator is only the tool map; the laws below ignore it).
fn tool_regulator(arm: &Lagrangian<2>) -> ToolRegulator<2, 2> {
    let tool = Tool::<2, 2>::new(arm.chain(), 1, Vector3::zeros()).unwrap();
    ToolRegulator::new(tool, Vector2::zeros(), 1.0, 1.0).unwrap()
}

/// No actuation: the plant's own dynamics.
struct Passive(ToolRegulator<2, 2>);

impl Controller<Lagrangian<2>, 2> for Passive {
    fn torque(
        &self,
        _: &Lagrangian<2>,
        _: &Vector2<f64>,
        _: &Vector2<f64>,
    ) -> Result<Vector2<f64>, ControlError> {
        Ok(Vector2::zeros())
    }
    fn regulator(&self) -> &ToolRegulatorOf<Const<2>, 2> {
        &self.0
    }
}

/// Cancels the tangential part of gravity about the centre of a hump of radius `R` at the
/// origin: `τ = m₂ g (ŷ·t̂) t̂` with `t̂ ⊥ x`, so a mass in contact keeps its speed.
struct Drive(ToolRegulator<2, 2>, f64);

impl Controller<Lagrangian<2>, 2> for Drive {
    fn torque(
        &self,
        _: &Lagrangian<2>,
        q: &Vector2<f64>,
        _: &Vector2<f64>,
    ) -> Result<Vector2<f64>, ControlError> {
        let r = q.normalize();
        let t = Vector2::new(r.y, -r.x);
        Ok(t * (self.1 * G * t.y))
    }
    fn regulator(&self) -> &ToolRegulatorOf<Const<2>, 2> {
        &self.0
    }
}

/// The mass slides on the table `y ≥ 0` at 1.5 m/s: the table carries exactly the mass on the
/// rod, `m₂ g` (the carriage rides on its rail), and the motion is uniform, `x = 1.5 t`.
#[test]
fn mass_on_a_rod_sliding_on_a_table_has_the_hand_computed_normal_force() {
    let (m1, m2) = (0.5, 2.0);
    let arm = mass_on_rod(m1, m2);
    let table = Plane::new(Vector2::new(0.0, 1.0), 0.0).unwrap();
    let law = Passive(tool_regulator(&arm));
    let (q0, v0) = (Vector2::new(0.0, 0.0), Vector2::new(1.5, 0.0));
    let run =
        simulate_unilateral(&arm, &law, &table, &q0, &v0, 2.0, &HybridOptions::default()).unwrap();
    assert!(run.liftoffs.is_empty() && run.impacts.is_empty());
    assert!(run.samples.len() > 150);
    for s in &run.samples {
        assert!(s.in_contact);
        assert!((s.normal_force - m2 * G).abs() < 1e-9, "{}", s.normal_force);
        assert!((s.sample.q[0] - 1.5 * s.sample.t).abs() < 1e-9 && s.sample.q[1].abs() < 1e-9);
    }
}

/// Driven over a hump of radius R = 1 m at a constant 2 m/s from its top, the mass needs the
/// centripetal acceleration s²/R, more than the normal part of gravity g cos θ provides once
/// cos θ < s²/(g R): the reaction `m₂ (g cos θ − s²/R)` (checked along the way) reaches zero
/// and the mass lifts off at `t* = (R/s) arccos(s²/(g R))`.
///
/// The closed form is for an isotropic mass; the carriage's 1 µg against the 1 kg mass makes
/// the metric isotropic to 1e-9, well inside the tolerances.
#[test]
fn lift_off_instant_of_a_mass_driven_over_a_hump() {
    let (m1, m2, r, s) = (1e-9, 1.0, 1.0, 2.0);
    let arm = mass_on_rod(m1, m2);
    let hump = Sphere::new(Vector2::zeros(), r).unwrap();
    let law = Drive(tool_regulator(&arm), m2);
    let (q0, v0) = (Vector2::new(0.0, r), Vector2::new(s, 0.0));
    let run =
        simulate_unilateral(&arm, &law, &hump, &q0, &v0, 1.0, &HybridOptions::default()).unwrap();
    let expected = r / s * (s * s / (G * r)).acos();
    assert_eq!(run.liftoffs.len(), 1, "{:?}", run.liftoffs);
    assert!(
        (run.liftoffs[0] - expected).abs() < 1e-7,
        "lift-off at {} s, expected {expected} s",
        run.liftoffs[0]
    );
    for x in run.samples.iter().filter(|x| x.in_contact) {
        let cos = x.sample.q[1] / x.sample.q.norm();
        let hand = m2 * (G * cos - s * s / r);
        assert!(
            (x.normal_force - hand).abs() < 1e-6,
            "{} vs {hand}",
            x.normal_force
        );
        assert!((x.sample.v.norm() - s).abs() < 1e-7);
    }
    // after it the mass flies clear of the hump
    assert!(
        run.samples
            .iter()
            .filter(|x| !x.in_contact)
            .all(|x| x.sample.psi >= -1e-12)
    );
    assert!(run.samples.last().unwrap().sample.psi > 1e-3);
}

/// A mass dropped from 0.2 m while moving at 1 m/s lands on the table at `√(2h/g)` and the
/// plastic impact removes exactly the vertical kinetic energy `m₂ g h`; afterwards it slides in
/// contact at 1 m/s.
#[test]
fn plastic_impact_on_a_table_loses_the_normal_kinetic_energy() {
    let (m1, m2, h) = (0.5, 2.0, 0.2);
    let arm = mass_on_rod(m1, m2);
    let table = Plane::new(Vector2::new(0.0, 1.0), 0.0).unwrap();
    let law = Passive(tool_regulator(&arm));
    let (q0, v0) = (Vector2::new(0.0, h), Vector2::new(1.0, 0.0));
    let run =
        simulate_unilateral(&arm, &law, &table, &q0, &v0, 1.0, &HybridOptions::default()).unwrap();
    assert_eq!(run.impacts.len(), 1);
    let impact = run.impacts[0];
    assert!(
        (impact.t - (2.0 * h / G).sqrt()).abs() < 1e-9,
        "{}",
        impact.t
    );
    assert!((impact.energy_lost - m2 * G * h).abs() < 1e-8);
    assert!((impact.kinetic_before - impact.kinetic_after - impact.energy_lost).abs() < 1e-10);
    assert!(run.liftoffs.is_empty());
    let last = run.samples.last().unwrap();
    assert!(last.in_contact && (last.sample.v - Vector2::new(1.0, 0.0)).norm() < 1e-9);
    assert!((last.normal_force - m2 * G).abs() < 1e-9);
}

/// On an inclined table with an anisotropic mass matrix the plastic impact is the
/// g-orthogonal projection, not the Euclidean one: the post-impact velocity and the energy lost
/// match the dense KKT solve of `min ½ wᵀ M w` subject to `n · w = 0`.
#[test]
fn plastic_impact_is_the_kinetic_energy_projection() {
    let (m1, m2) = (3.0, 1.0);
    let arm = mass_on_rod(m1, m2);
    let a: f64 = 0.3;
    let n = Vector2::new(a.sin(), a.cos());
    let table = Plane::new(n, 0.0).unwrap();
    let law = Passive(tool_regulator(&arm));
    let (q0, v0) = (Vector2::new(0.0, 0.3), Vector2::new(0.5, 0.0));
    let run =
        simulate_unilateral(&arm, &law, &table, &q0, &v0, 0.6, &HybridOptions::default()).unwrap();
    assert_eq!(run.impacts.len(), 1);
    let impact = run.impacts[0];
    // the samples either side of the impact, at its instant
    let at: Vec<_> = run
        .samples
        .iter()
        .filter(|s| s.sample.t == impact.t)
        .collect();
    assert_eq!(at.len(), 2);
    let (before, after) = (at[0].sample.v, at[1].sample.v);
    let m = Matrix2::new(m1 + m2, 0.0, 0.0, m2);
    let mut k = nalgebra::Matrix3::<f64>::zeros();
    k.fixed_view_mut::<2, 2>(0, 0).copy_from(&m);
    k[(0, 2)] = n.x;
    k[(1, 2)] = n.y;
    k[(2, 0)] = n.x;
    k[(2, 1)] = n.y;
    let rhs = Vector3::new((m * before).x, (m * before).y, 0.0);
    let w = k.lu().solve(&rhs).unwrap();
    let kkt = Vector2::new(w.x, w.y);
    assert!((after - kkt).norm() < 1e-10, "{after:?} vs {kkt:?}");
    let lost = 0.5 * before.dot(&(m * before)) - 0.5 * kkt.dot(&(m * kkt));
    assert!((impact.energy_lost - lost).abs() < 1e-10);
    assert!((impact.normal_speed - (2.0 * lost).sqrt()).abs() < 1e-10);
}

/// Bad starts are typed: beyond the surface, on it with a normal velocity, an implicit method.
#[test]
fn bad_hybrid_setups_are_typed_errors() {
    let arm = mass_on_rod(0.5, 2.0);
    let table = Plane::new(Vector2::new(0.0, 1.0), 0.0).unwrap();
    let law = Passive(tool_regulator(&arm));
    let opts = HybridOptions::default();
    let below = simulate_unilateral(
        &arm,
        &law,
        &table,
        &Vector2::new(0.0, -0.1),
        &Vector2::zeros(),
        1.0,
        &opts,
    );
    assert!(matches!(
        below,
        Err(ControlError::InvalidParameter {
            name: "initial state",
            ..
        })
    ));
    let into = simulate_unilateral(
        &arm,
        &law,
        &table,
        &Vector2::zeros(),
        &Vector2::new(0.0, -1.0),
        1.0,
        &opts,
    );
    assert!(matches!(
        into,
        Err(ControlError::InvalidParameter {
            name: "initial state",
            ..
        })
    ));
    let implicit = HybridOptions {
        method: covariant_geom::integrate::Method::gauss_legendre(0.01),
        ..opts
    };
    let e = simulate_unilateral(
        &arm,
        &law,
        &table,
        &Vector2::new(0.0, 0.1),
        &Vector2::zeros(),
        1.0,
        &implicit,
    );
    assert!(matches!(
        e,
        Err(ControlError::InvalidParameter { name: "method", .. })
    ));
}
