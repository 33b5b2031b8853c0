//! The articulated-body algorithm (`Chain::aba`) against three independent truths: the
//! composite-rigid-body solve `M⁻¹ (τ − C v − g)` of the run-time-sized and fixed-size paths
//! (different algorithms, same equations), the Pinocchio fixtures' `qdd` on every robot, and
//! central finite differences of itself for the dual-number derivative.
//!
//! Tolerances: the two solves agree to round-off amplified by the conditioning of `M(q)`, so
//! the comparison is relative to the largest entry with `1e-9` (about `10⁷` ulps, which covers
//! `cond(M)` up to about `10⁶`; the chains here stay below that). The fixtures use the
//! fixture suite's `1e-9` on every robot: ABA agrees with Pinocchio's (also an ABA) to about
//! `1e-12` even on `spatial200`, whose README warns that a dense solve differs there by about
//! `4e-8` (an ill-conditioned `M`).

use super::{Worst, json, read, rel_err, vec1};
use covariant_mechanics::aba::AbaLink;
use covariant_mechanics::dynamic::DynamicLagrangian;
use covariant_mechanics::sample_models::{planar_rods, random_spatial};
use covariant_mechanics::urdf::UrdfModel;
use covariant_mechanics::{Chain, Joint, JointKind, Lagrangian, MechanicsError, RigidBody};
use nalgebra::{DVector, Matrix3, SVector, Vector3};
use num_dual::Dual64;

const TOL: f64 = 1e-9;

/// A reproducible uniform sampler on `[lo, hi)` (a linear congruential generator).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

/// The composite-rigid-body solve `M⁻¹ (τ − C v − g)` from the run-time-sized path's `M` (CRBA),
/// `C v` and `g` (RNEA) and nalgebra's Cholesky factorization, whatever algorithm
/// `DynamicLagrangian::forward_dynamics` picks for this size.
fn crba_solve(sys: &DynamicLagrangian, q: &[f64], v: &[f64], tau: &[f64]) -> DVector<f64> {
    let m = sys.mass_matrix(q).unwrap();
    let rhs = DVector::from_column_slice(tau)
        - sys.coriolis_torque(q, v).unwrap()
        - sys.gravity_torque(q).unwrap();
    m.cholesky().expect("M is positive definite").solve(&rhs)
}

/// ABA through the validated run-time-sized entry against the CRBA solve of
/// `DynamicLagrangian` at `states` random states; returns the worst relative error.
fn aba_vs_crba(chain: &Chain, gravity: Vector3<f64>, seed: u64, states: usize) -> f64 {
    let n = chain.dof();
    let sys = DynamicLagrangian::new(chain.clone(), gravity).unwrap();
    let mut rng = Lcg(seed);
    let mut worst = 0.0f64;
    for _ in 0..states {
        let q = rng.vec(n, -3.0, 3.0);
        let v = rng.vec(n, -2.0, 2.0);
        let tau = rng.vec(n, -5.0, 5.0);
        let aba = chain.forward_dynamics_aba(&q, &v, &tau, &gravity).unwrap();
        let crba = crba_solve(&sys, &q, &v, &tau);
        let err = rel_err(aba.as_slice(), crba.as_slice());
        assert!(err < TOL, "n = {n}, q = {q:?}: relative error {err:.3e}");
        worst = worst.max(err);
    }
    worst
}

#[test]
fn aba_matches_the_crba_solve_on_random_spatial_chains() {
    let gravity = Vector3::new(0.3, -0.5, -9.81);
    let mut worst = 0.0f64;
    for n in [1, 2, 3, 4, 5, 6, 7, 8, 10, 13, 17, 20, 25, 32, 40, 50] {
        for seed in 0..3 {
            let chain = random_spatial(n, 100 * n as u64 + seed);
            worst = worst.max(aba_vs_crba(&chain, gravity, seed, 4));
        }
    }
    println!("ABA vs CRBA solve, random spatial chains: worst relative error {worst:.2e}");
}

#[test]
fn aba_matches_the_crba_solve_on_random_planar_arms() {
    // Planar arms take the planar specialization in the fixed-size path and the spatial
    // recursions here; gravity in the plane.
    let gravity = Vector3::new(0.0, -9.81, 0.0);
    let mut rng = Lcg(17);
    let mut worst = 0.0f64;
    for n in 1..=12 {
        let masses = rng.vec(n, 0.2, 3.0);
        let lengths = rng.vec(n, 0.1, 0.8);
        let chain = planar_rods(&masses, &lengths).unwrap();
        assert!(chain.is_planar());
        worst = worst.max(aba_vs_crba(&chain, gravity, n as u64, 5));
    }
    println!("ABA vs CRBA solve, random planar arms: worst relative error {worst:.2e}");
}

/// A random chain whose joints alternate revolute and prismatic, with general axes.
fn mixed_chain(n: usize, seed: u64) -> Chain {
    let mut rng = Lcg(seed);
    let mut chain = Chain::new("base_link");
    for k in 0..n {
        let kind = if k % 3 == 1 {
            JointKind::Prismatic
        } else {
            JointKind::Revolute
        };
        let rot = covariant_mechanics::spatial::rpy(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        );
        let t = Vector3::from_vec(rng.vec(3, -0.2, 0.2));
        let axis = Vector3::from_vec(rng.vec(3, -1.0, 1.0)) + Vector3::new(0.0, 0.0, 1.5);
        let joint = Joint::new(&format!("j{k}"), kind, rot, t, axis).unwrap();
        let (a, b) = (rng.uniform(0.002, 0.02), rng.uniform(0.002, 0.02));
        let c = rng.uniform((a - b).abs() + 1e-4, a + b);
        let body = RigidBody::new(
            &format!("l{k}"),
            rng.uniform(0.5, 3.0),
            Vector3::from_vec(rng.vec(3, -0.1, 0.1)),
            Matrix3::from_diagonal(&Vector3::new(a, b, c)),
        )
        .unwrap();
        chain.push(&format!("l{k}"), joint, body);
    }
    chain
}

#[test]
fn aba_matches_the_crba_solve_with_prismatic_joints() {
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let mut worst = 0.0f64;
    for n in [2, 3, 5, 9, 16, 31] {
        let chain = mixed_chain(n, n as u64);
        assert!(
            chain
                .links()
                .iter()
                .any(|l| l.joint.kind == JointKind::Prismatic)
        );
        worst = worst.max(aba_vs_crba(&chain, gravity, 7 + n as u64, 4));
    }
    println!("ABA vs CRBA solve, revolute-prismatic chains: worst relative error {worst:.2e}");
}

#[test]
fn aba_on_a_stack_workspace_matches_the_fixed_size_path() {
    let chain = random_spatial(7, 3);
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let sys = Lagrangian::<7>::new(chain.clone(), gravity).unwrap();
    let mut rng = Lcg(5);
    let mut work = [AbaLink::zero(); 7];
    let mut qdd = [0.0; 7];
    for _ in 0..10 {
        let q = SVector::<f64, 7>::from_vec(rng.vec(7, -3.0, 3.0));
        let v = SVector::<f64, 7>::from_vec(rng.vec(7, -2.0, 2.0));
        let tau = SVector::<f64, 7>::from_vec(rng.vec(7, -5.0, 5.0));
        chain.aba(
            q.as_slice(),
            v.as_slice(),
            tau.as_slice(),
            &gravity,
            &mut work,
            &mut qdd,
        );
        // Lagrangian::<7> runs ABA (N >= ABA_FROM): the same numbers as the raw kernel
        let got = sys.forward_dynamics(&q, &v, &tau).unwrap();
        assert_eq!(got.as_slice(), &qdd);
        // and the composite-rigid-body solve M⁻¹ (τ − C v − g), with the bias by Newton-Euler
        let m = sys.mass_matrix(&q);
        let bias = sys.inverse_dynamics(&q, &v, &SVector::zeros());
        let want = m.cholesky().unwrap().solve(&(tau - bias));
        assert!(rel_err(&qdd, want.as_slice()) < TOL);
        // the pivots are those of M(q): their product is det M
        let det: f64 = work.iter().map(|w| w.pivot()).product();
        approx::assert_relative_eq!(det, m.determinant(), max_relative = 1e-9);
    }
}

/// A smooth extra potential for the ABA path of `Lagrangian`: `U = 2 q₀² + cos q₃`.
struct Springs;

impl covariant_geom::ScalarField<8> for Springs {
    fn eval<T: covariant_geom::Real>(&self, q: &SVector<T, 8>) -> T {
        q[0] * q[0] * 2.0 + q[3].cos()
    }
}

/// `Lagrangian::<N>` chooses its forward dynamics by size (`ABA_FROM = 7`): at N = 6 the
/// composite-rigid-body solve, at N = 8 ABA with an extra potential entering as a torque. Both
/// undo inverse dynamics (Newton-Euler, a different algorithm) to round-off.
#[test]
fn lagrangian_forward_dynamics_switches_to_aba_and_inverts_newton_euler() {
    use covariant_mechanics::lagrangian::ABA_FROM;
    assert_eq!(ABA_FROM, 7);
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let mut rng = Lcg(11);
    let six = Lagrangian::<6>::new(random_spatial(6, 2), gravity).unwrap();
    let eight = Lagrangian::<8>::new(random_spatial(8, 4), gravity)
        .unwrap()
        .with_potential(Springs);
    for _ in 0..10 {
        let q = SVector::<f64, 6>::from_vec(rng.vec(6, -3.0, 3.0));
        let v = SVector::<f64, 6>::from_vec(rng.vec(6, -2.0, 2.0));
        let tau = SVector::<f64, 6>::from_vec(rng.vec(6, -5.0, 5.0));
        let a = six.forward_dynamics(&q, &v, &tau).unwrap();
        assert!(rel_err(six.inverse_dynamics(&q, &v, &a).as_slice(), tau.as_slice()) < TOL);
        let q = SVector::<f64, 8>::from_vec(rng.vec(8, -3.0, 3.0));
        let v = SVector::<f64, 8>::from_vec(rng.vec(8, -2.0, 2.0));
        let tau = SVector::<f64, 8>::from_vec(rng.vec(8, -5.0, 5.0));
        let a = eight.forward_dynamics(&q, &v, &tau).unwrap();
        assert!(
            rel_err(
                eight.inverse_dynamics(&q, &v, &a).as_slice(),
                tau.as_slice()
            ) < TOL
        );
    }
    let bad = SVector::<f64, 8>::from_element(f64::NAN);
    assert!(
        eight
            .forward_dynamics(&bad, &SVector::zeros(), &SVector::zeros())
            .is_err()
    );
}

#[test]
fn aba_matches_pinocchio_qdd_on_every_fixture() {
    for name in [
        "planar2",
        "planar3",
        "spatial4p",
        "spatial6",
        "spatial20",
        "spatial50",
        "spatial100",
        "spatial200",
    ] {
        let chain = UrdfModel::from_urdf_str(&read(&format!("{name}.urdf")))
            .unwrap()
            .chain;
        let data = json(&format!("{name}.json"));
        let g = vec1(&data["gravity"]);
        let gravity = Vector3::new(g[0], g[1], g[2]);
        let mut worst = Worst::default();
        for s in data["states"].as_array().unwrap() {
            let ctx = format!("{name} state `{}` (ABA)", s["label"].as_str().unwrap());
            let (q, v, tau) = (vec1(&s["q"]), vec1(&s["v"]), vec1(&s["tau"]));
            let qdd = chain.forward_dynamics_aba(&q, &v, &tau, &gravity).unwrap();
            worst.check("qdd", &ctx, rel_err(qdd.as_slice(), &vec1(&s["qdd"])), TOL);
        }
        worst.report(name);
    }
}

/// `qdd(q + t dq, v + t dv, τ + t dτ)` by ABA at scalar `T`.
fn aba_along<T: covariant_geom::Real>(
    chain: &Chain,
    gravity: &Vector3<f64>,
    x: [&[f64]; 3],
    dx: [&[f64]; 3],
    t: T,
) -> Vec<T> {
    let n = chain.dof();
    let at = |i: usize| -> Vec<T> { (0..n).map(|k| t * dx[i][k] + T::from(x[i][k])).collect() };
    let (q, v, tau) = (at(0), at(1), at(2));
    let mut work = vec![AbaLink::zero(); n];
    let mut qdd = vec![T::zero(); n];
    chain.aba(&q, &v, &tau, gravity, &mut work, &mut qdd);
    qdd
}

#[test]
fn dual_numbers_through_aba_match_central_differences() {
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    for (n, chain) in [
        (4, random_spatial(4, 11)),
        (9, mixed_chain(9, 4)),
        (24, random_spatial(24, 12)),
    ] {
        let mut rng = Lcg(n as u64);
        let (q, v, tau) = (
            rng.vec(n, -2.0, 2.0),
            rng.vec(n, -1.0, 1.0),
            rng.vec(n, -3.0, 3.0),
        );
        let (dq, dv, dtau) = (
            rng.vec(n, -1.0, 1.0),
            rng.vec(n, -1.0, 1.0),
            rng.vec(n, -1.0, 1.0),
        );
        let x = [q.as_slice(), v.as_slice(), tau.as_slice()];
        let dx = [dq.as_slice(), dv.as_slice(), dtau.as_slice()];
        let ad: Vec<f64> = aba_along(&chain, &gravity, x, dx, Dual64::new(0.0, 1.0))
            .iter()
            .map(|d| d.eps)
            .collect();
        // the real part is the f64 result (to rounding: dual arithmetic orders some products
        // differently)
        let re: Vec<f64> = aba_along(&chain, &gravity, x, dx, Dual64::new(0.0, 1.0))
            .iter()
            .map(|d| d.re)
            .collect();
        let re_err = rel_err(&re, &aba_along(&chain, &gravity, x, dx, 0.0));
        assert!(re_err < 1e-12, "n = {n}: real part {re_err:.3e}");
        // central differences: truncation error O(h²) ≈ 1e-8 relative at h = 1e-4, round-off
        // about 1e-16 / h = 1e-12
        let central = |h: f64| -> Vec<f64> {
            let plus = aba_along(&chain, &gravity, x, dx, h);
            let minus = aba_along(&chain, &gravity, x, dx, -h);
            plus.iter()
                .zip(&minus)
                .map(|(p, m)| (p - m) / (2.0 * h))
                .collect()
        };
        let h = 1e-4;
        let err = rel_err(&ad, &central(h));
        assert!(err < 1e-6, "n = {n}: dual vs central differences {err:.3e}");
        // halving h divides the difference by about 4 (second order): the check can fail
        let fd2 = central(h / 2.0);
        let err2 = rel_err(&ad, &fd2);
        assert!(
            err2 < err / 2.5,
            "n = {n}: not second order ({err:.3e} -> {err2:.3e})"
        );
    }
}

#[test]
fn forward_dynamics_aba_rejects_bad_input() {
    let chain = random_spatial(5, 2);
    let g = Vector3::new(0.0, 0.0, -9.81);
    let ok = [0.1; 5];
    match chain.forward_dynamics_aba(&ok[..4], &ok, &ok, &g) {
        Err(MechanicsError::Dimension {
            what: "q",
            expected: 5,
            found: 4,
        }) => {}
        other => panic!("{other:?}"),
    }
    let mut bad = ok;
    bad[2] = f64::NAN;
    assert_eq!(
        chain.forward_dynamics_aba(&ok, &bad, &ok, &g),
        Err(MechanicsError::NonFinite { what: "v" })
    );
    assert_eq!(
        chain.forward_dynamics_aba(&ok, &ok, &bad, &g),
        Err(MechanicsError::NonFinite { what: "tau" })
    );
    assert_eq!(
        chain.forward_dynamics_aba(&ok, &ok, &ok, &Vector3::new(0.0, f64::INFINITY, 0.0)),
        Err(MechanicsError::NonFinite { what: "gravity" })
    );
    // a valid chain always has positive pivots
    assert!(chain.forward_dynamics_aba(&ok, &ok, &ok, &g).is_ok());
}
