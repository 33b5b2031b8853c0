//! One integrator for every size: the same system on `SVector<f64, N>` and on `DVector<f64>`
//! gives the same trajectory for every method, a run-time-sized system of 40 degrees of
//! freedom follows its closed form (and keeps its energy and its constraint), and vectors of
//! the wrong length are a typed error.

use approx::assert_relative_eq;
use covariant_geom::GeomError;
use covariant_geom::hamiltonian::HamiltonianSystem;
use covariant_geom::integrate::{
    FnSystem, Holonomic, IntegrateError, IntegrateOptions, Method, Projection, SecondOrderSystem,
    StateVector, Trajectory, integrate, integrate_with,
};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use std::convert::Infallible;

/// A chain of oscillators with position-dependent masses, written once for any state vector:
///
/// ```text
/// H(q, p) = Σᵢ pᵢ² / (2 m(qᵢ)) + U(q),   m(x) = 1 + μ x² / 2,
/// U(q) = ½ Σᵢ ωᵢ² qᵢ² + ½ κ Σᵢ (qᵢ₊₁ − qᵢ)²,
/// ```
///
/// with damping `−k v`. Its Lagrange equations are `m(qᵢ) aᵢ = −½ m′(qᵢ) vᵢ² − ∂ᵢU − k m(qᵢ) vᵢ`.
/// With `μ = 0` the kinetic energy is flat; with `κ = 0` too the oscillators are uncoupled,
/// `qᵢ(t) = qᵢ(0) cos ωᵢt + vᵢ(0) sin ωᵢt / ωᵢ`.
struct Chain {
    omega2: Vec<f64>,
    coupling: f64,
    mu: f64,
    damping: f64,
}

impl Chain {
    fn mass(&self, x: f64) -> f64 {
        1.0 + 0.5 * self.mu * x * x
    }

    /// `∂ᵢU` into `out`.
    fn grad_u(&self, q: &[f64], out: &mut [f64]) {
        let n = q.len();
        for i in 0..n {
            let mut g = self.omega2[i] * q[i];
            if i > 0 {
                g += self.coupling * (q[i] - q[i - 1]);
            }
            if i + 1 < n {
                g -= self.coupling * (q[i + 1] - q[i]);
            }
            out[i] = g;
        }
    }

    fn potential(&self, q: &[f64]) -> f64 {
        let springs: f64 = q.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum();
        let wells: f64 = q.iter().zip(&self.omega2).map(|(x, w2)| w2 * x * x).sum();
        0.5 * wells + 0.5 * self.coupling * springs
    }
}

impl<V: StateVector> SecondOrderSystem<V> for Chain {
    type Error = Infallible;
    fn acceleration(&self, _t: f64, q: &V, v: &V) -> Result<V, Infallible> {
        let mut a = q.zeros_like();
        self.grad_u(q.components(), a.components_mut());
        for ((ai, &qi), &vi) in a
            .components_mut()
            .iter_mut()
            .zip(q.components())
            .zip(v.components())
        {
            let m = self.mass(qi);
            *ai = (-0.5 * self.mu * qi * vi * vi - *ai) / m - self.damping * vi;
        }
        Ok(a)
    }
    fn hamiltonian(&self) -> Option<&dyn HamiltonianSystem<V, Error = Infallible>> {
        Some(self)
    }
}

impl<V: StateVector> HamiltonianSystem<V> for Chain {
    type Error = Infallible;
    fn momentum(&self, q: &V, v: &V) -> Result<V, Infallible> {
        let mut p = v.clone();
        for (pi, &qi) in p.components_mut().iter_mut().zip(q.components()) {
            *pi *= self.mass(qi);
        }
        Ok(p)
    }
    fn velocity(&self, q: &V, p: &V) -> Result<V, Infallible> {
        let mut v = p.clone();
        for (vi, &qi) in v.components_mut().iter_mut().zip(q.components()) {
            *vi /= self.mass(qi);
        }
        Ok(v)
    }
    fn phase_velocity(&self, _t: f64, q: &V, p: &V) -> Result<(V, V), Infallible> {
        let v = self.velocity(q, p)?;
        let mut dp = q.zeros_like();
        self.grad_u(q.components(), dp.components_mut());
        for ((dpi, &qi), &vi) in dp
            .components_mut()
            .iter_mut()
            .zip(q.components())
            .zip(v.components())
        {
            // −∂H/∂qᵢ = ½ m′(qᵢ) vᵢ² − ∂ᵢU
            *dpi = 0.5 * self.mu * qi * vi * vi - *dpi;
        }
        Ok((v, dp))
    }
    fn energy(&self, q: &V, p: &V) -> Result<f64, Infallible> {
        let v = self.velocity(q, p)?;
        Ok(0.5 * v.dot_with(p) + self.potential(q.components()))
    }
    fn damping(&self) -> f64 {
        self.damping
    }
}

/// The sphere `|q|² − r² = 0` in any dimension, as a holonomic constraint (one equation).
struct Sphere(f64);

fn sphere_value<V: StateVector>(r: f64, q: &V) -> V {
    let mut value = q.zeros_like();
    value.components_mut()[0] = q.dot_with(q) - r * r;
    value
}

impl<const N: usize> Holonomic<SVector<f64, N>> for Sphere {
    fn count(&self) -> usize {
        1
    }
    fn jet(&self, q: &SVector<f64, N>) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let mut j = SMatrix::<f64, N, N>::zeros();
        j.set_row(0, &(q * 2.0).transpose());
        (sphere_value(self.0, q), j)
    }
}

impl Holonomic<DVector<f64>> for Sphere {
    fn count(&self) -> usize {
        1
    }
    fn jet(&self, q: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
        let mut j = DMatrix::<f64>::zeros(q.len(), q.len());
        j.set_row(0, &(q * 2.0).transpose());
        (sphere_value(self.0, q), j)
    }
}

/// Every method, with the options it needs (RATTLE: the sphere).
fn methods() -> Vec<(&'static str, Method)> {
    vec![
        ("rk4", Method::rk4(0.01)),
        ("dopri5", Method::dopri5(1e-10)),
        ("dop853", Method::dop853(1e-10)),
        (
            "gauss_legendre_1",
            Method::GaussLegendre {
                step: 0.05,
                stages: 1,
            },
        ),
        (
            "gauss_legendre_2",
            Method::GaussLegendre {
                step: 0.05,
                stages: 2,
            },
        ),
        ("gauss_legendre_3", Method::gauss_legendre(0.05)),
        (
            "conformal_gauss_legendre",
            Method::conformal_gauss_legendre(0.05),
        ),
        ("rattle", Method::rattle(0.01)),
    ]
}

fn to_dynamic<const N: usize>(x: &SVector<f64, N>) -> DVector<f64> {
    DVector::from_column_slice(x.as_slice())
}

/// The same coupled, non-separable, damped chain of 5 oscillators, integrated on `SVector` and
/// on `DVector` by every method, gives bitwise-equal trajectories: both run the same generic
/// code, and every vector operation (nalgebra's `axpy`, scaling, `dot`, matrix-vector products
/// and the hand-written elimination of RATTLE) evaluates the same floating-point operations in
/// the same order for both storages, so equality is exact, not to round-off.
#[test]
fn fixed_and_run_time_sizes_give_bitwise_equal_trajectories_for_every_method() {
    let chain = Chain {
        omega2: vec![1.0, 1.5, 2.0, 2.5, 3.0],
        coupling: 0.7,
        mu: 0.4,
        damping: 0.1,
    };
    let sphere = Sphere(1.0);
    for (name, method) in methods() {
        // RATTLE starts on the sphere, with a tangent velocity
        let (q0, v0) = if name == "rattle" {
            let q = SVector::<f64, 5>::new(0.3, -0.5, 0.4, 0.2, 0.1).normalize();
            let v = SVector::<f64, 5>::new(0.2, 0.1, -0.3, 0.5, 0.4);
            (q, v - q * q.dot(&v))
        } else {
            (
                SVector::<f64, 5>::new(0.3, -0.5, 0.4, 0.2, 0.1),
                SVector::<f64, 5>::new(0.2, 0.1, -0.3, 0.5, 0.4),
            )
        };
        let mut opts_s = IntegrateOptions::new(method, 3.0).sampled_every(0.25);
        let mut opts_d = IntegrateOptions::new(method, 3.0).sampled_every(0.25);
        if name == "rattle" {
            opts_s = opts_s.constrained_by(&sphere);
            opts_d = opts_d.constrained_by(&sphere);
        }
        let fixed: Trajectory<SVector<f64, 5>> = integrate(&chain, &q0, &v0, &opts_s).unwrap();
        let dynamic: Trajectory<DVector<f64>> =
            integrate(&chain, &to_dynamic(&q0), &to_dynamic(&v0), &opts_d).unwrap();
        assert_eq!(fixed.stats, dynamic.stats, "{name}: counters");
        assert_eq!(fixed.t, dynamic.t, "{name}: times");
        assert_eq!(fixed.len(), 13, "{name}: samples");
        for i in 0..fixed.len() {
            assert_eq!(
                to_dynamic(&fixed.q[i]),
                dynamic.q[i],
                "{name}: q at sample {i}"
            );
            assert_eq!(
                to_dynamic(&fixed.v[i]),
                dynamic.v[i],
                "{name}: v at sample {i}"
            );
            assert_eq!(
                to_dynamic(&fixed.a[i]),
                dynamic.a[i],
                "{name}: a at sample {i}"
            );
        }
        // every step too, through integrate_with
        let (mut steps_s, mut steps_d) = (Vec::new(), Vec::new());
        integrate_with(&chain, &q0, &v0, &opts_s, &mut |s| {
            steps_s.push((s.t1, to_dynamic(s.q1), to_dynamic(s.v1)))
        })
        .unwrap();
        integrate_with(
            &chain,
            &to_dynamic(&q0),
            &to_dynamic(&v0),
            &opts_d,
            &mut |s| steps_d.push((s.t1, s.q1.clone(), s.v1.clone())),
        )
        .unwrap();
        assert_eq!(steps_s, steps_d, "{name}: steps");
    }
}

/// The size of the run-time tests.
const N: usize = 40;

fn omega(i: usize) -> f64 {
    1.0 + 0.1 * i as f64
}

/// 40 uncoupled oscillators `qᵢ'' = −ωᵢ² qᵢ`, ωᵢ = 1 + i/10, as a run-time-sized system, against
/// the closed form `qᵢ(t) = qᵢ(0) cos ωᵢt + vᵢ(0) sin ωᵢt / ωᵢ` and its derivative on a grid over
/// t ∈ [0, 10]: Dormand-Prince at rtol 1e-11 to 1e-8; RK4 (h = 0.005, ω h ≤ 0.025, error
/// ~ t ω⁵ h⁴ / 120 ≈ 4e-7 at ω = 4.9; measured 4.3e-7) to 1e-6; three-stage Gauss-Legendre
/// (h = 0.05; its phase error per step is (ω h)⁷ (3!)² / (6! 7!) ≤ 5e-10 at ω h = 0.245, so
/// ≤ 1e-7 over 200 steps, and ω ≤ 4.9 times that in the velocity; measured 3.1e-7) to 1e-6.
#[test]
fn forty_run_time_sized_oscillators_follow_their_closed_form() {
    let chain = Chain {
        omega2: (0..N).map(|i| omega(i).powi(2)).collect(),
        coupling: 0.0,
        mu: 0.0,
        damping: 0.0,
    };
    let q0 = DVector::from_fn(N, |i, _| (0.3 * i as f64).cos());
    let v0 = DVector::from_fn(N, |i, _| (0.7 * i as f64).sin());
    let exact = |t: f64| {
        let q = DVector::from_fn(N, |i, _| {
            let w = omega(i);
            q0[i] * (w * t).cos() + v0[i] * (w * t).sin() / w
        });
        let v = DVector::from_fn(N, |i, _| {
            let w = omega(i);
            -q0[i] * w * (w * t).sin() + v0[i] * (w * t).cos()
        });
        (q, v)
    };
    for (method, tol) in [
        (Method::dopri5(1e-11), 1e-8),
        (Method::rk4(0.005), 1e-6),
        (Method::gauss_legendre(0.05), 1e-6),
    ] {
        let opts = IntegrateOptions::new(method, 10.0).sampled_every(0.5);
        let traj = integrate(&chain, &q0, &v0, &opts).unwrap();
        assert_eq!(traj.len(), 21);
        for i in 0..traj.len() {
            let (q, v) = exact(traj.t[i]);
            assert_eq!(traj.q[i].len(), N);
            assert_relative_eq!(traj.q[i], q, epsilon = tol);
            assert_relative_eq!(traj.v[i], v, epsilon = tol);
        }
    }
    // the same closed form through a closure on DVector
    let w2 = DVector::from_fn(N, |i, _| omega(i).powi(2));
    let sys = FnSystem(|_t: f64, q: &DVector<f64>, _v: &DVector<f64>| -q.component_mul(&w2));
    let traj = integrate(
        &sys,
        &q0,
        &v0,
        &IntegrateOptions::new(Method::dopri5(1e-11), 10.0),
    )
    .unwrap();
    let (t, q, v) = traj.last();
    let (qe, ve) = exact(t);
    assert_eq!(t, 10.0);
    assert_relative_eq!(q, qe, epsilon = 1e-8);
    assert_relative_eq!(v, ve, epsilon = 1e-8);
    // DOP853 at every step it takes (its steps, not a grid: between them the output is the
    // shared quintic Hermite interpolant, less accurate than the method across its long steps)
    let traj = integrate(
        &sys,
        &q0,
        &v0,
        &IntegrateOptions::new(Method::dop853(1e-11), 10.0),
    )
    .unwrap();
    assert_eq!(traj.last().0, 10.0);
    for i in 0..traj.len() {
        let (qe, ve) = exact(traj.t[i]);
        assert_relative_eq!(traj.q[i], qe, epsilon = 1e-8);
        assert_relative_eq!(traj.v[i], ve, epsilon = 1e-8);
    }
}

/// A coupled, non-separable chain of 40 oscillators at run time: the energy
/// `H = Σ m(qᵢ) vᵢ²/2 + U` is conserved. Three-stage Gauss-Legendre (h = 0.05, symplectic)
/// keeps its error bounded (below 1e-9 relative, measured 5.6e-10; no drift: the last fifth of
/// t ∈ [0, 50] no worse than twice the first); RATTLE on the sphere |q| = 1 of R⁴⁰ keeps |q|² − 1 and q·v at
/// round-off at every step with no projection, and the energy within 1e-3 relative (second
/// order at h = 0.01).
#[test]
fn forty_run_time_sized_coupled_oscillators_keep_their_energy_and_constraint() {
    let chain = Chain {
        omega2: (0..N).map(|i| omega(i).powi(2)).collect(),
        coupling: 2.0,
        mu: 0.5,
        damping: 0.0,
    };
    let energy = |q: &DVector<f64>, v: &DVector<f64>| {
        let p = HamiltonianSystem::<DVector<f64>>::momentum(&chain, q, v).unwrap();
        HamiltonianSystem::<DVector<f64>>::energy(&chain, q, &p).unwrap()
    };
    let q0 = DVector::from_fn(N, |i, _| 0.5 * (0.3 * i as f64).cos());
    let v0 = DVector::from_fn(N, |i, _| 0.5 * (0.7 * i as f64).sin());
    let e0 = energy(&q0, &v0);
    let (mut early, mut late) = (0.0f64, 0.0f64);
    let t1 = 50.0;
    integrate_with(
        &chain,
        &q0,
        &v0,
        &IntegrateOptions::new(Method::gauss_legendre(0.05), t1),
        &mut |s| {
            let de = ((energy(s.q1, s.v1) - e0) / e0).abs();
            if s.t1 <= 0.2 * t1 {
                early = early.max(de);
            } else if s.t1 >= 0.8 * t1 {
                late = late.max(de);
            }
        },
    )
    .unwrap();
    assert!(
        early < 1e-9 && late < 1e-9,
        "energy error {early:e}, {late:e}"
    );
    assert!(late <= 2.0 * early, "drift: {early:e}, then {late:e}");

    // RATTLE on the unit sphere of R⁴⁰
    let q0 = q0.normalize();
    let v0 = &v0 - &q0 * q0.dot(&v0);
    let e0 = energy(&q0, &v0);
    let (mut worst_phi, mut worst_dphi, mut worst_e) = (0.0f64, 0.0f64, 0.0f64);
    let sphere = Sphere(1.0);
    let stats = integrate_with(
        &chain,
        &q0,
        &v0,
        &IntegrateOptions::new(Method::rattle(0.01), 10.0).constrained_by(&sphere),
        &mut |s| {
            worst_phi = worst_phi.max((s.q1.norm_squared() - 1.0).abs());
            // the hidden constraint DΦ G⁻¹ p = 2 q·v
            worst_dphi = worst_dphi.max((2.0 * s.q1.dot(s.v1)).abs());
            worst_e = worst_e.max(((energy(s.q1, s.v1) - e0) / e0).abs());
        },
    )
    .unwrap();
    assert_eq!(stats.accepted, 1000);
    assert!(worst_phi < 1e-13, "|Φ| up to {worst_phi:e}");
    assert!(worst_dphi < 1e-12, "|DΦ v| up to {worst_dphi:e}");
    assert!(worst_e < 1e-3, "energy error up to {worst_e:e}");
}

/// A system that returns an acceleration of the wrong length.
struct Short;
impl SecondOrderSystem<DVector<f64>> for Short {
    type Error = Infallible;
    fn acceleration(
        &self,
        _t: f64,
        q: &DVector<f64>,
        _v: &DVector<f64>,
    ) -> Result<DVector<f64>, Infallible> {
        Ok(DVector::zeros(q.len() - 1))
    }
}

/// A projection that drops a component.
struct Truncate;
impl Projection<DVector<f64>> for Truncate {
    fn project(&self, q: &mut DVector<f64>, _v: &mut DVector<f64>) -> Result<(), GeomError> {
        *q = q.rows(0, q.len() - 1).into_owned();
        Ok(())
    }
}

/// Vectors of the wrong length are `IntegrateError::DimensionMismatch`, naming the vector and
/// both lengths, for every method; never a panic.
#[test]
fn mismatched_lengths_are_a_typed_error() {
    let chain = Chain {
        omega2: vec![1.0; 4],
        coupling: 0.5,
        mu: 0.2,
        damping: 0.0,
    };
    let mismatch = |r: Result<_, IntegrateError<Infallible>>| match r {
        Err(IntegrateError::DimensionMismatch {
            t,
            what,
            expected,
            found,
        }) => (t, what, expected, found),
        other => panic!("expected a dimension mismatch, got {other:?}"),
    };
    let (q3, v4) = (DVector::from_element(3, 0.1), DVector::from_element(4, 0.1));
    for (_, method) in methods() {
        let opts = IntegrateOptions::new(method, 1.0);
        let r = integrate_with(&chain, &q3, &v4, &opts, &mut |_| {});
        assert_eq!(mismatch(r), (0.0, "the initial velocity", 3, 4));
    }
    let q4 = DVector::from_element(4, 0.1);
    let opts = IntegrateOptions::new(Method::dopri5(1e-8), 1.0);
    let r = integrate_with(&Short, &q4, &v4, &opts, &mut |_| {});
    assert_eq!(mismatch(r), (0.0, "the system's acceleration", 4, 3));
    let opts = IntegrateOptions::new(Method::rk4(0.1), 1.0).projected_by(&Truncate);
    let r = integrate_with(&chain, &q4, &v4, &opts, &mut |_| {});
    assert_eq!(mismatch(r), (0.0, "the projected position", 4, 3));
    // a constraint whose differential has the wrong shape
    struct Wide;
    impl Holonomic<DVector<f64>> for Wide {
        fn count(&self) -> usize {
            1
        }
        fn jet(&self, q: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
            (
                DVector::zeros(q.len()),
                DMatrix::zeros(q.len(), q.len() + 1),
            )
        }
    }
    let opts = IntegrateOptions::new(Method::rattle(0.1), 1.0).constrained_by(&Wide);
    let r = integrate_with(&chain, &q4, &v4, &opts, &mut |_| {});
    assert_eq!(
        mismatch(r),
        (0.0, "the constraint's differential (columns)", 4, 5)
    );
    let text = IntegrateError::<Infallible>::DimensionMismatch {
        t: 0.5,
        what: "the momentum",
        expected: 4,
        found: 3,
    }
    .to_string();
    assert_eq!(
        text,
        "at t = 0.5: the momentum has 3 components, the state has 4"
    );
}
