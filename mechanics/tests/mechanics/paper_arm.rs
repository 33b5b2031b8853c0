//! The paper's two-link arm (Section 4.A): the AD metric and Christoffel symbols against the
//! closed forms derived by hand in absolute link angles, which are the paper's printed ones.
//!
//! With `a = J₁ + ¼(m₁ + 4m₂) l₁²`, `b = ½ m₂ l₁ l₂`, `c = J₂ + ¼ m₂ l₂²` and `δ = θ₁ − θ₂`:
//! `G = [[a, b cos δ], [b cos δ, c]]`; the only first-kind symbols are `Γ₁,₂₂ = b sin δ` and
//! `Γ₂,₁₁ = −b sin δ`, so the mixed symbols `Γᵏ₁₂` vanish and
//! `Γ¹₁₁ = b² sin 2δ / (2 det G)`, `Γ¹₂₂ = b c sin δ / det G`, `Γ²₁₁ = −a b sin δ / det G`,
//! `Γ²₂₂ = −b² sin 2δ / (2 det G)` — the four formulas printed in the paper, which are right.
//! The paper's printed kinetic energy has a typo: its rotational terms read `½ J₁ θ̇₁ + ½ J₂ θ̇₂`
//! where they must be `½ J₁ θ̇₁² + ½ J₂ θ̇₂²`; its matrix `G` is right.

use covariant_geom::integrate::{IntegrateOptions, Method, integrate};
use covariant_geom::metric::Pullback;
use covariant_geom::{LeviCivita, Metric, SmoothMap};
use covariant_mechanics::sample_models::{planar_rods, random_spatial};
use covariant_mechanics::{
    Chain, Joint, KineticMetric, Lagrangian, RelativeFromAbsolute, RigidBody,
};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};
use proptest::prelude::*;

#[derive(Debug)]
struct Params {
    m1: f64,
    m2: f64,
    l1: f64,
    l2: f64,
    j1: f64,
    j2: f64,
}

impl Params {
    fn chain(&self) -> Chain {
        let body = |name: &str, m: f64, l: f64, j: f64| {
            RigidBody::new(
                name,
                m,
                Vector3::new(0.5 * l, 0.0, 0.0),
                nalgebra::Matrix3::from_diagonal(&Vector3::new(1e-3 * j, j, j)),
            )
            .unwrap()
        };
        Chain::new("base")
            .with(
                "link1",
                Joint::revolute_z("joint1", Vector3::zeros()),
                body("link1", self.m1, self.l1, self.j1),
            )
            .with(
                "link2",
                Joint::revolute_z("joint2", Vector3::new(self.l1, 0.0, 0.0)),
                body("link2", self.m2, self.l2, self.j2),
            )
    }

    /// `(a, b, c)` of the closed form.
    fn abc(&self) -> (f64, f64, f64) {
        (
            self.j1 + 0.25 * (self.m1 + 4.0 * self.m2) * self.l1 * self.l1,
            0.5 * self.m2 * self.l1 * self.l2,
            self.j2 + 0.25 * self.m2 * self.l2 * self.l2,
        )
    }
}

fn params() -> impl Strategy<Value = Params> {
    (
        0.2f64..3.0,
        0.2f64..3.0,
        0.2f64..1.5,
        0.2f64..1.5,
        0.001f64..0.3,
        0.001f64..0.3,
    )
        .prop_map(|(m1, m2, l1, l2, j1, j2)| Params {
            m1,
            m2,
            l1,
            l2,
            j1,
            j2,
        })
}

fn angles() -> impl Strategy<Value = Vector2<f64>> {
    (-3.1f64..3.1, -3.1f64..3.1).prop_map(|(a, b)| Vector2::new(a, b))
}

/// The kinetic-energy metric in the paper's absolute angles θ, pulled back from the relative
/// joint angles of the chain.
fn absolute_metric(p: &Params) -> Pullback<RelativeFromAbsolute<2>, 2, KineticMetric<2>> {
    Pullback::new(
        RelativeFromAbsolute::<2>,
        KineticMetric::<2>::new(p.chain()).unwrap(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn metric_in_absolute_angles_is_the_papers(p in params(), theta in angles()) {
        let g = absolute_metric(&p).at(&theta).unwrap();
        let (a, b, c) = p.abc();
        let cd = (theta[0] - theta[1]).cos();
        let expect = Matrix2::new(a, b * cd, b * cd, c);
        prop_assert!((g - expect).amax() < 1e-12 * a.max(c), "{g} vs {expect}");
    }

    #[test]
    fn kinetic_energy_is_the_corrected_formula(p in params(), theta in angles(), w in angles()) {
        // w = (θ̇₁, θ̇₂); the paper's formula with the squares restored on the J terms
        let g = absolute_metric(&p).at(&theta).unwrap();
        let t = 0.5 * (g * w).dot(&w);
        let cd = (theta[0] - theta[1]).cos();
        let expect = (p.m1 + 4.0 * p.m2) * p.l1 * p.l1 * w[0] * w[0] / 8.0
            + p.m2 * p.l2 * p.l2 * w[1] * w[1] / 8.0
            + 0.5 * p.m2 * p.l1 * p.l2 * cd * w[0] * w[1]
            + 0.5 * p.j1 * w[0] * w[0]
            + 0.5 * p.j2 * w[1] * w[1];
        prop_assert!((t - expect).abs() < 1e-12 * (1.0 + expect.abs()));
    }

    #[test]
    fn christoffel_symbols_are_the_papers(p in params(), theta in angles()) {
        let gamma = LeviCivita::at(&absolute_metric(&p), &theta).unwrap().christoffel();
        let (a, b, c) = p.abc();
        let d = theta[0] - theta[1];
        let det = a * c - b * b * d.cos() * d.cos();
        let m2l1l2 = p.m2 * p.l1 * p.l2;
        // the paper's four formulas, verbatim
        let g111 = p.m2 * p.m2 * p.l1 * p.l1 * p.l2 * p.l2 * (2.0 * d).sin() / (8.0 * det);
        let g122 = m2l1l2 * (4.0 * p.j2 + p.m2 * p.l2 * p.l2) * d.sin() / (8.0 * det);
        let g211 = -m2l1l2 * (4.0 * p.j1 + (p.m1 + 4.0 * p.m2) * p.l1 * p.l1) * d.sin() / (8.0 * det);
        let g222 = -g111;
        let tol = 1e-11 * (1.0 + g122.abs().max(g211.abs()));
        prop_assert!((gamma.second[0][(0, 0)] - g111).abs() < tol);
        prop_assert!((gamma.second[0][(1, 1)] - g122).abs() < tol);
        prop_assert!((gamma.second[1][(0, 0)] - g211).abs() < tol);
        prop_assert!((gamma.second[1][(1, 1)] - g222).abs() < tol);
        // the mixed symbols vanish in absolute angles
        for k in 0..2 {
            prop_assert!(gamma.second[k][(0, 1)].abs() < tol);
        }
        // and the first kind is b sin δ, −b sin δ
        prop_assert!((gamma.first[0][(1, 1)] - b * d.sin()).abs() < 1e-12 * (1.0 + b));
        prop_assert!((gamma.first[1][(0, 0)] + b * d.sin()).abs() < 1e-12 * (1.0 + b));
    }

    /// Γ in the relative chart transformed by the (linear) chart change equals Γ computed
    /// directly in the absolute chart: Γ_abs^k_ij = (J⁻¹)ᵏ_c Γ_rel^c_ab Jᵃᵢ Jᵇⱼ, J = D(q ∘ θ).
    #[test]
    fn christoffel_transformation_law_between_charts(p in params(), theta in angles()) {
        let rel = KineticMetric::<2>::new(p.chain()).unwrap();
        let q = RelativeFromAbsolute::<2>.value(&theta);
        let (_, jac) = RelativeFromAbsolute::<2>.jacobian(&theta);
        let jinv = jac.try_inverse().unwrap();
        let g_rel = LeviCivita::at(&rel, &q).unwrap().christoffel();
        let g_abs = LeviCivita::at(&absolute_metric(&p), &theta).unwrap().christoffel();
        for k in 0..2 {
            let mut expect = Matrix2::zeros();
            for cc in 0..2 {
                expect += jac.transpose() * g_rel.second[cc] * jac * jinv[(k, cc)];
            }
            prop_assert!((g_abs.second[k] - expect).amax() < 1e-11 * (1.0 + expect.amax()));
        }
    }

    /// M is symmetric positive definite, equals the matrix assembled column by column from
    /// inverse dynamics, and inverse dynamics undoes forward dynamics, on random spatial chains.
    #[test]
    fn random_chains_mass_matrix_and_dynamics(seed in 0u64..1000, q in proptest::collection::vec(-3.0f64..3.0, 6),
                                              v in proptest::collection::vec(-2.0f64..2.0, 6),
                                              tau in proptest::collection::vec(-5.0f64..5.0, 6)) {
        let sys = Lagrangian::<6>::new(random_spatial(6, seed), Vector3::new(0.0, 0.0, -9.81)).unwrap();
        let (q, v, tau) = (SVector::<f64, 6>::from_vec(q), SVector::<f64, 6>::from_vec(v), SVector::<f64, 6>::from_vec(tau));
        let m = sys.mass_matrix(&q);
        prop_assert!((m - m.transpose()).amax() < 1e-13 * m.amax());
        prop_assert!(m.symmetric_eigen().eigenvalues.min() > 0.0);
        let bias = sys.inverse_dynamics(&q, &SVector::zeros(), &SVector::zeros());
        let m_id = SMatrix::<f64, 6, 6>::from_fn(|i, j| {
            let e = SVector::<f64, 6>::from_fn(|r, _| if r == j { 1.0 } else { 0.0 });
            (sys.inverse_dynamics(&q, &SVector::zeros(), &e) - bias)[i]
        });
        prop_assert!((m - m_id).amax() < 1e-12 * m.amax());
        let a = sys.forward_dynamics(&q, &v, &tau).unwrap();
        prop_assert!((sys.inverse_dynamics(&q, &v, &a) - tau).amax() < 1e-10 * (1.0 + tau.amax()));
    }

    /// Ṁ − 2C is skew-symmetric for C built from the Christoffel symbols (Ṁ = Σₖ ∂ₖM vᵏ),
    /// and C v equals the Newton-Euler Coriolis torque.
    #[test]
    fn coriolis_matrix_skew_identity(seed in 0u64..1000, q in proptest::collection::vec(-3.0f64..3.0, 4),
                                     v in proptest::collection::vec(-2.0f64..2.0, 4)) {
        let sys = Lagrangian::<4>::new(random_spatial(4, seed), Vector3::zeros()).unwrap();
        let (q, v) = (SVector::<f64, 4>::from_vec(q), SVector::<f64, 4>::from_vec(v));
        let c = sys.coriolis_matrix(&q, &v).unwrap();
        let lc = LeviCivita::at(sys.metric(), &q).unwrap();
        let mut mdot = SMatrix::<f64, 4, 4>::zeros();
        for k in 0..4 {
            mdot += lc.partials()[k] * v[k];
        }
        let s = mdot - c * 2.0;
        prop_assert!((s + s.transpose()).amax() < 1e-12 * (1.0 + mdot.amax()));
        prop_assert!((c * v - sys.coriolis_torque(&q, &v)).amax() < 1e-12 * (1.0 + (c * v).amax()));
    }
}

/// Without control or friction the total energy is conserved to integrator accuracy.
#[test]
fn energy_is_conserved_without_control() {
    let sys = Lagrangian::<3>::new(
        planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3]).unwrap(),
        Vector3::new(0.0, -9.81, 0.0),
    )
    .unwrap();
    let q0 = SVector::<f64, 3>::new(0.3, -0.5, 1.0);
    let v0 = SVector::<f64, 3>::new(1.0, 0.0, -2.0);
    let free = sys.with_torque(|_, _, _| SVector::zeros());
    let traj = integrate(
        &free,
        &q0,
        &v0,
        &IntegrateOptions::new(Method::dopri5(1e-11), 5.0).sampled_every(0.01),
    )
    .unwrap();
    let e0 = sys.total_energy(&q0, &v0);
    let drift = traj
        .q
        .iter()
        .zip(&traj.v)
        .map(|(q, v)| (sys.total_energy(q, v) - e0).abs())
        .fold(0.0, f64::max);
    assert!(
        drift < 1e-8 * (1.0 + e0.abs()),
        "energy drift {drift:e} from {e0}"
    );
}

/// With a joint torque τ(t), dE/dt = τ · q' (the paper's Theorem 3.1, in torque form): the
/// change of energy equals the work done, integrated by Simpson's rule on a fine grid.
#[test]
fn energy_balance_with_control() {
    let sys = Lagrangian::<2>::new(
        planar_rods(&[1.0, 1.0], &[0.5, 0.5]).unwrap(),
        Vector3::new(0.0, -9.81, 0.0),
    )
    .unwrap();
    let torque = |t: f64, _q: &SVector<f64, 2>, v: &SVector<f64, 2>| {
        SVector::<f64, 2>::new(0.8 * (2.0 * t).sin(), -0.3 * v[1] + 0.2)
    };
    let driven = sys.with_torque(torque);
    let (q0, v0) = (Vector2::new(0.1, 0.2), Vector2::new(0.0, 0.5));
    let dt = 1e-3;
    let traj = integrate(
        &driven,
        &q0,
        &v0,
        &IntegrateOptions::new(Method::dopri5(1e-12), 2.0).sampled_every(dt),
    )
    .unwrap();
    assert_eq!(traj.len(), 2001);
    let power: Vec<f64> = (0..traj.len())
        .map(|i| torque(traj.t[i], &traj.q[i], &traj.v[i]).dot(&traj.v[i]))
        .collect();
    let mut work = 0.0;
    for i in (0..power.len() - 2).step_by(2) {
        work += dt / 3.0 * (power[i] + 4.0 * power[i + 1] + power[i + 2]);
    }
    let (_, q1, v1) = traj.last();
    let de = sys.total_energy(&q1, &v1) - sys.total_energy(&q0, &v0);
    assert!((de - work).abs() < 1e-7, "dE = {de}, work = {work}");
}
