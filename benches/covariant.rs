//! Criterion benchmarks of the geometry, mechanics and control hot paths.
//!
//! Run with `cargo bench --bench covariant` (or a group, e.g. `-- forward_dynamics`). Inputs are
//! seeded or taken from the Pinocchio fixtures, cycling over their reference states as the
//! Pinocchio harness in `../shared/bench/pinocchio` does, so ratios against it compare like
//! with like. Figures go to BENCHMARKS.md with the command that produced them.

use covariant::control::{
    ConstrainedRegulator, Ellipsoid, ModelError, RealLoop, RealPlant, Saturation, SensorNoise,
    SimOptions, Tool, ToolRegulator, simulate, simulate_real,
};
use covariant::geom::connection::raise_index;
use covariant::geom::integrate::{
    IntegrateOptions, Method, SecondOrderSystem, integrate, integrate_with,
};
use covariant::geom::{Christoffel, LeviCivita, Metric, Real};
use covariant::geom::{LevelSet, SmoothMap};
use covariant::mechanics::sample_models::{paper_arm, random_spatial};
use covariant::mechanics::urdf::chain_from_urdf_str;
use covariant::mechanics::{Chain, DynamicLagrangian, Lagrangian};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};
use std::hint::black_box;

/// Reference states `(q, v, tau)` of a fixture.
fn fixture_states<const N: usize>(json: &str) -> Vec<[SVector<f64, N>; 3]> {
    let v: serde_json::Value = serde_json::from_str(json).expect("fixture JSON");
    let vec = |x: &serde_json::Value| {
        SVector::<f64, N>::from_iterator(
            x.as_array()
                .expect("array")
                .iter()
                .map(|e| e.as_f64().expect("number")),
        )
    };
    v["states"]
        .as_array()
        .expect("states")
        .iter()
        .map(|s| [vec(&s["q"]), vec(&s["v"]), vec(&s["tau"])])
        .collect()
}

fn seeded_states<const N: usize>(seed: u64, count: usize) -> Vec<[SVector<f64, N>; 3]> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..count)
        .map(|_| {
            [
                SVector::from_fn(|_, _| 3.0 * next()),
                SVector::from_fn(|_, _| 2.0 * next()),
                SVector::from_fn(|_, _| 5.0 * next()),
            ]
        })
        .collect()
}

/// Benchmarks `f` over the states in turn.
fn cycle<const N: usize, R>(
    c: &mut Criterion,
    group: &str,
    id: &str,
    states: &[[SVector<f64, N>; 3]],
    mut f: impl FnMut(&SVector<f64, N>, &SVector<f64, N>, &SVector<f64, N>) -> R,
) {
    c.benchmark_group(group)
        .bench_function(BenchmarkId::from_parameter(id), |b| {
            let mut i = 0;
            b.iter(|| {
                let [q, v, tau] = &states[i % states.len()];
                i += 1;
                f(black_box(q), black_box(v), black_box(tau))
            })
        });
}

/// One `closed_loop_rhs` row: the right-hand side of the closed loop of `controller` on
/// `system` (a tool in `R^D`) at `states` in turn.
fn closed_loop_row<M, C, const N: usize, const D: usize>(
    c: &mut Criterion,
    id: &str,
    system: &M,
    controller: &C,
    states: &[[SVector<f64, N>; 3]],
) where
    M: covariant::control::Plant<Dim = nalgebra::Const<N>>,
    C: covariant::control::Controller<M, D>,
{
    let sys = covariant::control::simulation::ClosedLoop::<_, _, D> { system, controller };
    cycle(c, "closed_loop_rhs", id, states, |q, v, _| {
        sys.acceleration(0.0, q, v)
    });
}

/// The spatial6 fixture chain as a plant (gravity along `−z`), its tool 5 cm along link6's
/// `z` axis, and the fixture's states: the setup of the 6-joint `closed_loop_rhs` rows.
fn spatial6_tool() -> (Lagrangian<6>, Tool<6, 3>, Vec<[SVector<f64, 6>; 3]>) {
    let chain = chain_from_urdf_str(include_str!(
        "../mechanics/tests/data/pinocchio/spatial6.urdf"
    ))
    .expect("fixture URDF");
    let tool = Tool::<6, 3>::new(&chain, 5, Vector3::new(0.0, 0.0, 0.05)).expect("tool");
    let sys = Lagrangian::<6>::new(chain, Vector3::new(0.0, 0.0, -9.81)).expect("chain");
    let states = fixture_states::<6>(include_str!(
        "../mechanics/tests/data/pinocchio/spatial6.json"
    ));
    (sys, tool, states)
}

/// The full Christoffel tensor (both kinds) at `q`, written into `out`, which is then treated as
/// read (`black_box`), so that the whole tensor must be computed; only the status is returned.
fn christoffel_into<G: Metric<N>, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    out: &mut Christoffel<N>,
) -> bool {
    let ok = match &LeviCivita::at(metric, q) {
        Ok(lc) => {
            lc.christoffel_into(out);
            true
        }
        Err(_) => false,
    };
    black_box(&mut *out);
    ok
}

/// Metric, Γ(v, v), Christoffel tensor, mass matrix and forward dynamics of one chain.
fn chain_benches<const N: usize>(
    c: &mut Criterion,
    name: &str,
    chain: Chain,
    gravity: Vector3<f64>,
    states: &[[SVector<f64, N>; 3]],
) {
    let sys = Lagrangian::<N>::new(chain, gravity).expect("valid chain");
    cycle(c, "metric", name, states, |q, _, _| sys.metric().matrix(q));
    cycle(c, "gamma_vv", name, states, |q, v, _| {
        sys.metric().gamma_vv(q, v)
    });
    cycle(c, "gamma_vv_jet", name, states, |q, v, _| {
        LeviCivita::at(sys.metric(), q).map(|lc| lc.gamma_vv(v))
    });
    let mut out = Christoffel::zeros();
    cycle(c, "christoffel", name, states, |q, _, _| {
        christoffel_into(sys.metric(), q, &mut out)
    });
    cycle(c, "forward_dynamics", name, states, |q, v, tau| {
        sys.forward_dynamics(q, v, tau)
    });
}

/// The two-link arm's metric in relative angles, written by hand:
/// G = [[A + C + 2B cos q₂, C + B cos q₂], [C + B cos q₂, C]].
struct TwoLinkClosedForm {
    a: f64,
    b: f64,
    c: f64,
}

impl TwoLinkClosedForm {
    fn paper() -> Self {
        let (m, l) = (1.0, 0.5);
        let j = m * l * l / 12.0;
        TwoLinkClosedForm {
            a: j + 0.25 * m * l * l + m * l * l,
            b: 0.5 * m * l * l,
            c: j + 0.25 * m * l * l,
        }
    }

    /// Hand-derived: the only first-kind symbols are Γ₁,₁₂ = Γ₁,₂₁ = Γ₁,₂₂ = h and Γ₂,₁₁ = −h with
    /// h = −B sin q₂; the second kind is G⁻¹ times the first.
    fn christoffel(&self, q: &Vector2<f64>) -> [Matrix2<f64>; 2] {
        let (s, co) = q[1].sin_cos();
        let h = -self.b * s;
        let g11 = self.a + self.c + 2.0 * self.b * co;
        let g12 = self.c + self.b * co;
        let det = g11 * self.c - g12 * g12;
        let (i11, i12, i22) = (self.c / det, -g12 / det, g11 / det);
        // first kind: Γ₁ = [[0, h], [h, h]], Γ₂ = [[-h, 0], [0, 0]]
        let g1 = Matrix2::new(-i12 * h, i11 * h, i11 * h, i11 * h);
        let g2 = Matrix2::new(-i22 * h, i12 * h, i12 * h, i12 * h);
        [g1, g2]
    }

    fn gamma_vv(&self, q: &Vector2<f64>, v: &Vector2<f64>) -> Vector2<f64> {
        let (s, co) = q[1].sin_cos();
        let h = -self.b * s;
        let g11 = self.a + self.c + 2.0 * self.b * co;
        let g12 = self.c + self.b * co;
        let det = g11 * self.c - g12 * g12;
        let f1 = h * (2.0 * v[0] * v[1] + v[1] * v[1]);
        let f2 = -h * v[0] * v[0];
        Vector2::new((self.c * f1 - g12 * f2) / det, (g11 * f2 - g12 * f1) / det)
    }
}

impl Metric<2> for TwoLinkClosedForm {
    #[inline]
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let co = q[1].cos();
        let g12 = co * self.b + self.c;
        Matrix2::new(
            co * (2.0 * self.b) + self.a + self.c,
            g12,
            g12,
            T::from(self.c),
        )
    }
}

fn two_link_ad_vs_closed_form(c: &mut Criterion) {
    let m = TwoLinkClosedForm::paper();
    let states = seeded_states::<2>(2, 64);
    cycle(c, "two_link_christoffel", "ad", &states, |q, _, _| {
        LeviCivita::at(&m, q).map(|lc| lc.christoffel().second)
    });
    cycle(
        c,
        "two_link_christoffel",
        "closed_form",
        &states,
        |q, _, _| m.christoffel(q),
    );
    // The same AD first jet without the validation of `LeviCivita::at` (finiteness, symmetry,
    // positive-definiteness with a typed error): it separates the cost of AD from the checks.
    cycle(
        c,
        "two_link_christoffel",
        "ad_unvalidated",
        &states,
        |q, _, _| {
            let (g, dg) = m.partials(q);
            let ginv = g.try_inverse().unwrap_or_else(Matrix2::zeros);
            let first: [Matrix2<f64>; 2] = std::array::from_fn(|k| {
                Matrix2::from_fn(|i, j| 0.5 * (dg[i][(j, k)] + dg[j][(i, k)] - dg[k][(i, j)]))
            });
            let second: [Matrix2<f64>; 2] =
                std::array::from_fn(|k| first[0] * ginv[(k, 0)] + first[1] * ginv[(k, 1)]);
            second
        },
    );
    cycle(
        c,
        "two_link_gamma_vv",
        "ad_unvalidated",
        &states,
        |q, v, _| {
            let (g, dg) = m.partials(q);
            let dvg = dg[0] * v[0] + dg[1] * v[1];
            let half_grad = Vector2::new(0.5 * (dg[0] * v).dot(v), 0.5 * (dg[1] * v).dot(v));
            g.try_inverse().unwrap_or_else(Matrix2::zeros) * (dvg * v - half_grad)
        },
    );
    cycle(c, "two_link_gamma_vv", "ad", &states, |q, v, _| {
        LeviCivita::at(&m, q).map(|lc| lc.gamma_vv(v))
    });
    cycle(c, "two_link_gamma_vv", "closed_form", &states, |q, v, _| {
        m.gamma_vv(q, v)
    });
}

fn fixtures(c: &mut Criterion) {
    let planar_g = Vector3::new(0.0, -9.81, 0.0);
    let spatial_g = Vector3::new(0.0, 0.0, -9.81);
    let load = |urdf: &str| chain_from_urdf_str(urdf).expect("fixture URDF");
    let s2 = fixture_states::<2>(include_str!(
        "../mechanics/tests/data/pinocchio/planar2.json"
    ));
    let s6 = fixture_states::<6>(include_str!(
        "../mechanics/tests/data/pinocchio/spatial6.json"
    ));
    let s20 = fixture_states::<20>(include_str!(
        "../mechanics/tests/data/pinocchio/spatial20.json"
    ));
    let sys2 = Lagrangian::<2>::new(
        load(include_str!(
            "../mechanics/tests/data/pinocchio/planar2.urdf"
        )),
        planar_g,
    )
    .expect("chain");
    let sys6 = Lagrangian::<6>::new(
        load(include_str!(
            "../mechanics/tests/data/pinocchio/spatial6.urdf"
        )),
        spatial_g,
    )
    .expect("chain");
    let sys20 = Lagrangian::<20>::new(
        load(include_str!(
            "../mechanics/tests/data/pinocchio/spatial20.urdf"
        )),
        spatial_g,
    )
    .expect("chain");
    cycle(c, "fixture_forward_dynamics", "planar2", &s2, |q, v, t| {
        sys2.forward_dynamics(q, v, t)
    });
    cycle(c, "fixture_forward_dynamics", "spatial6", &s6, |q, v, t| {
        sys6.forward_dynamics(q, v, t)
    });
    cycle(
        c,
        "fixture_forward_dynamics",
        "spatial20",
        &s20,
        |q, v, t| sys20.forward_dynamics(q, v, t),
    );
    cycle(c, "fixture_mass_matrix", "planar2", &s2, |q, _, _| {
        sys2.mass_matrix(q)
    });
    cycle(c, "fixture_mass_matrix", "spatial6", &s6, |q, _, _| {
        sys6.mass_matrix(q)
    });
    cycle(c, "fixture_mass_matrix", "spatial20", &s20, |q, _, _| {
        sys20.mass_matrix(q)
    });
    // Where the Christoffel tensor's time goes: the stages of `fixture_christoffel`.
    let metric20 = sys20.metric();
    cycle(c, "christoffel_stages", "1_partials", &s20, |q, _, _| {
        metric20.partials(q)
    });
    cycle(c, "christoffel_stages", "2_connection", &s20, |q, _, _| {
        LeviCivita::at(metric20, q).is_ok()
    });
    let lc20 = LeviCivita::at(metric20, &s20[0][0]).expect("fixture state");
    let mut first = [SMatrix::<f64, 20, 20>::zeros(); 20];
    cycle(c, "christoffel_stages", "3_first_kind", &s20, |_, _, _| {
        lc20.christoffel_first_into(&mut first);
        black_box(&mut first);
    });
    cycle(c, "christoffel_stages", "4_inverse", &s20, |_, _, _| {
        lc20.factor().inverse()
    });
    let ginv = lc20.factor().inverse();
    let mut second = [SMatrix::<f64, 20, 20>::zeros(); 20];
    cycle(c, "christoffel_stages", "5_raise", &s20, |_, _, _| {
        raise_index(&ginv, &first, &mut second);
        black_box(&mut second);
    });
    let mut out = Christoffel::zeros();
    cycle(c, "fixture_christoffel", "spatial20", &s20, |q, _, _| {
        christoffel_into(sys20.metric(), q, &mut out)
    });
}

/// Scaling over n of the metric, Γ(v, v), the Christoffel tensor and forward dynamics on the
/// random spatial chains of `sample_models::random_spatial`.
fn scaling(c: &mut Criterion) {
    let g = Vector3::new(0.0, 0.0, -9.81);
    chain_benches::<2>(
        c,
        "n02",
        random_spatial(2, 2),
        g,
        &seeded_states::<2>(2, 16),
    );
    chain_benches::<3>(
        c,
        "n03",
        random_spatial(3, 3),
        g,
        &seeded_states::<3>(3, 16),
    );
    chain_benches::<6>(
        c,
        "n06",
        random_spatial(6, 6),
        g,
        &seeded_states::<6>(6, 16),
    );
    chain_benches::<7>(
        c,
        "n07",
        random_spatial(7, 7),
        g,
        &seeded_states::<7>(7, 16),
    );
    chain_benches::<12>(
        c,
        "n12",
        random_spatial(12, 12),
        g,
        &seeded_states::<12>(12, 16),
    );
    chain_benches::<20>(
        c,
        "n20",
        random_spatial(20, 20),
        g,
        &seeded_states::<20>(20, 16),
    );
    // the run-time-sized path, for larger n
    for n in [20usize, 40, 80] {
        let sys = DynamicLagrangian::new(random_spatial(n, n as u64), g).expect("chain");
        let q: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let v: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let tau = vec![0.1; n];
        c.benchmark_group("forward_dynamics_dyn")
            .bench_function(BenchmarkId::from_parameter(n), |b| {
                b.iter(|| sys.forward_dynamics(black_box(&q), black_box(&v), black_box(&tau)))
            });
    }
}

/// The paper's closed loops on the two-link arm.
fn closed_loop(c: &mut Criterion) {
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).expect("arm");
    let tool = || Tool::<2, 2>::end_of_planar_arm(&paper_arm()).expect("tool");
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).expect("regulator");
    let ellipse = Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).expect("ellipse");
    let ctrl = ConstrainedRegulator::new(reg, ellipse);
    let a = 0.3f64.acos();
    let states: Vec<[Vector2<f64>; 3]> = (0..16)
        .map(|k| {
            let s = k as f64 / 16.0;
            [
                Vector2::new(-a + 0.3 * s, 2.0 * a - 0.2 * s),
                Vector2::new(0.3 - s, 0.1 + 0.2 * s),
                Vector2::zeros(),
            ]
        })
        .collect();
    closed_loop_row::<_, _, 2, 2>(c, "constrained_two_link", &arm, &ctrl, &states);
    let reg1 = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 200.0, 30.0).expect("regulator");
    closed_loop_row::<_, _, 2, 2>(c, "regulator_two_link", &arm, &reg1, &states);
    let sys1 = covariant::control::simulation::ClosedLoop::<_, _, 2> {
        system: &arm,
        controller: &reg1,
    };
    let mut group = c.benchmark_group("simulation_1");
    group.sample_size(20);
    group.bench_function("10s_rtol_1e-10", |b| {
        b.iter(|| {
            let mut end = Vector2::zeros();
            integrate_with(
                &sys1,
                &Vector2::zeros(),
                &Vector2::zeros(),
                &IntegrateOptions::new(Method::dopri5(1e-10), 10.0),
                &mut |s| {
                    end = *s.q1;
                },
            )
            .map(|stats| (stats, end))
        })
    });
    group.finish();
}

/// Simulation 1 of the paper by Dormand-Prince and by the Gauss-Legendre methods, and the
/// constrained example over 1000 s by RATTLE and by Dormand-Prince with and without the
/// projection. The accuracy of each run (against Dormand-Prince at rtol 1e-13, at every 10 ms
/// sample) and the constraint drift (at every step) are computed once and printed, not timed.
fn structure_preserving(c: &mut Criterion) {
    use covariant::control::simulation::ClosedLoop;
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).expect("arm");
    let tool = || Tool::<2, 2>::end_of_planar_arm(&paper_arm()).expect("tool");
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 200.0, 30.0).expect("regulator");
    let sys = ClosedLoop::<_, _, 2> {
        system: &arm,
        controller: &reg,
    };
    let z = Vector2::zeros();
    let sampled = |m: Method| {
        integrate(
            &sys,
            &z,
            &z,
            &IntegrateOptions::new(m, 10.0).sampled_every(0.01),
        )
        .expect("Simulation 1")
    };
    let reference = sampled(Method::dopri5(1e-13));
    let methods = [
        ("dopri5_rtol_1e-6", Method::dopri5(1e-6)),
        ("dopri5_rtol_1e-7", Method::dopri5(1e-7)),
        ("dopri5_rtol_1e-10", Method::dopri5(1e-10)),
        ("dopri5_rtol_1e-11", Method::dopri5(1e-11)),
        (
            "conformal_gl_h_2.5e-3",
            Method::conformal_gauss_legendre(0.0025),
        ),
        (
            "conformal_gl1_h_1e-3",
            Method::ConformalGaussLegendre {
                step: 0.001,
                stages: 1,
            },
        ),
        ("gauss_legendre_h_5e-3", Method::gauss_legendre(0.005)),
        ("gauss_legendre_h_1e-2", Method::gauss_legendre(0.01)),
    ];
    for (name, m) in methods {
        let traj = sampled(m);
        let err = traj
            .q
            .iter()
            .zip(&traj.v)
            .zip(reference.q.iter().zip(&reference.v))
            .map(|((q, v), (qr, vr))| (q - qr).amax().max((v - vr).amax()))
            .fold(0.0, f64::max);
        eprintln!(
            "simulation_1_methods/{name}: {} steps ({} rejected), {} evaluations, max |(q, v) - ref| = {err:.2e}",
            traj.stats.accepted, traj.stats.rejected, traj.stats.evaluations
        );
    }
    let mut group = c.benchmark_group("simulation_1_methods");
    group.sample_size(10);
    for (name, m) in methods {
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut end = Vector2::zeros();
                integrate_with(&sys, &z, &z, &IntegrateOptions::new(m, 10.0), &mut |s| {
                    end = *s.q1;
                })
                .map(|stats| (stats, end))
            })
        });
    }
    group.finish();

    // the consistent constrained example: ellipse, x_d = (0, 0.6), k1 = 40, k = 30
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).expect("regulator");
    let ellipse = Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).expect("ellipse");
    let ctrl = ConstrainedRegulator::new(reg, ellipse);
    let sys = ClosedLoop::<_, _, 2> {
        system: &arm,
        controller: &ctrl,
    };
    let psi = ctrl.constraint(arm.metric());
    let n = LevelSet::new(arm.metric(), &psi);
    let a = 0.3f64.acos();
    let q0 = Vector2::new(-a, 2.0 * a);
    let horizon = 1000.0;
    let runs: [(&str, IntegrateOptions<'_, nalgebra::Vector2<f64>>); 4] = [
        (
            "rattle_h_1e-2",
            IntegrateOptions::new(Method::rattle(0.01), horizon).constrained_by(&n),
        ),
        (
            "rattle_h_5e-3",
            IntegrateOptions::new(Method::rattle(0.005), horizon).constrained_by(&n),
        ),
        (
            "dopri5_rtol_1e-10_projected",
            IntegrateOptions::new(Method::dopri5(1e-10), horizon).projected_by(&n),
        ),
        (
            "dopri5_rtol_1e-10",
            IntegrateOptions::new(Method::dopri5(1e-10), horizon),
        ),
    ];
    for (name, opts) in &runs {
        let (mut psi_max, mut dpsi_max, mut end) = (0.0f64, 0.0f64, z);
        let stats = integrate_with(&sys, &q0, &z, opts, &mut |s| {
            let (value, jac) = psi.jacobian(s.q1);
            psi_max = psi_max.max(value[0].abs());
            dpsi_max = dpsi_max.max((jac * s.v1)[0].abs());
            end = *s.q1;
        })
        .expect("constrained example");
        let error = (psi.tool.value(&end) - ctrl.regulator.target).norm();
        eprintln!(
            "constrained_1000s/{name}: {} steps, {} evaluations, max |Psi| = {psi_max:.1e}, max |dPsi(v)| = {dpsi_max:.1e}, final |x - x_d| = {error:.1e}",
            stats.accepted, stats.evaluations
        );
    }
    let mut group = c.benchmark_group("constrained_1000s");
    group.sample_size(10);
    for (name, opts) in &runs {
        group.bench_function(*name, |b| {
            b.iter(|| {
                let mut end = Vector2::zeros();
                integrate_with(&sys, &q0, &z, opts, &mut |s| {
                    end = *s.q1;
                })
                .map(|stats| (stats, end))
            })
        });
    }
    group.finish();
}

/// Control of a robot chosen at run time against the same robot at a size fixed at compile
/// time: forward dynamics of the spatial20 fixture, and the 7-joint tool regulator's closed-loop
/// right-hand side and 10 s of closed-loop regulation (rtol 1e-10) at both sizes.
fn runtime_control(c: &mut Criterion) {
    use covariant::control::{DynTool, DynToolRegulator, SimOptions, simulate};
    use nalgebra::DVector;
    let spatial_g = Vector3::new(0.0, 0.0, -9.81);
    let chain20 = chain_from_urdf_str(include_str!(
        "../mechanics/tests/data/pinocchio/spatial20.urdf"
    ))
    .expect("fixture URDF");
    let s20 = fixture_states::<20>(include_str!(
        "../mechanics/tests/data/pinocchio/spatial20.json"
    ));
    let dyn20 = DynamicLagrangian::new(chain20, spatial_g).expect("chain");
    let d20: Vec<[Vec<f64>; 3]> = s20
        .iter()
        .map(|[q, v, t]| {
            [
                q.as_slice().to_vec(),
                v.as_slice().to_vec(),
                t.as_slice().to_vec(),
            ]
        })
        .collect();
    let mut k = 0;
    c.benchmark_group("runtime_forward_dynamics")
        .bench_function("spatial20", |b| {
            b.iter(|| {
                let [q, v, t] = &d20[k % d20.len()];
                k += 1;
                dyn20.forward_dynamics(black_box(q), black_box(v), black_box(t))
            })
        });
    // the 7-joint regulator: a target 5-10 cm from the start, so the run converges
    let chain7 = random_spatial(7, 7);
    let fixed = Lagrangian::<7>::new(chain7.clone(), spatial_g).expect("chain");
    let dynamic = DynamicLagrangian::new(chain7.clone(), spatial_g).expect("chain");
    let offset = Vector3::new(0.0, 0.0, 0.1);
    let tool = Tool::<7, 3>::new(&chain7, 6, offset).expect("tool");
    let q0 = SVector::<f64, 7>::from_fn(|i, _| 0.2 * (i as f64 + 1.0).sin());
    let target = tool.position(&fixed, &q0).expect("tool") + Vector3::new(0.05, -0.05, 0.03);
    let reg = ToolRegulator::new(tool, target, 100.0, 20.0).expect("regulator");
    let dyn_reg = DynToolRegulator::new(
        DynTool::<3>::new(&chain7, 6, offset).expect("tool"),
        target,
        100.0,
        20.0,
    )
    .expect("regulator");
    let states = seeded_states::<7>(7, 16);
    let dstates: Vec<[DVector<f64>; 2]> = states
        .iter()
        .map(|[q, v, _]| {
            [
                DVector::from_column_slice(q.as_slice()),
                DVector::from_column_slice(v.as_slice()),
            ]
        })
        .collect();
    let closed = covariant::control::simulation::ClosedLoop::<_, _, 3> {
        system: &fixed,
        controller: &reg,
    };
    let dyn_closed = covariant::control::simulation::ClosedLoop::<_, _, 3> {
        system: &dynamic,
        controller: &dyn_reg,
    };
    cycle(c, "regulator_rhs_n07", "fixed", &states, |q, v, _| {
        closed.acceleration(0.0, q, v)
    });
    let mut k = 0;
    c.benchmark_group("regulator_rhs_n07")
        .bench_function("runtime", |b| {
            b.iter(|| {
                let [q, v] = &dstates[k % dstates.len()];
                k += 1;
                dyn_closed.acceleration(0.0, black_box(q), black_box(v))
            })
        });
    let opts = SimOptions {
        sample_dt: 10.0,
        ..SimOptions::default()
    };
    let dq0 = DVector::from_column_slice(q0.as_slice());
    let mut group = c.benchmark_group("regulation_10s_n07");
    group.sample_size(20);
    group.bench_function("fixed", |b| {
        b.iter(|| simulate(&fixed, &reg, &q0, &SVector::zeros(), 10.0, &opts))
    });
    group.bench_function("runtime", |b| {
        b.iter(|| simulate(&dynamic, &dyn_reg, &dq0, &DVector::zeros(7), 10.0, &opts))
    });
    group.finish();
}

/// Simulation 1 (10 s) as a sweep runs it: the ideal loop through `simulate`, and real loops
/// through `simulate_real` (a model with 20% mass error, sampled at 1 kHz and 100 Hz, with
/// 15 and 8 N m actuators and sensor noise).
fn real_loop(c: &mut Criterion) {
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).expect("arm");
    let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).expect("tool");
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).expect("regulator");
    let opts = SimOptions::default();
    let (q0, v0) = (Vector2::zeros(), Vector2::zeros());
    let error = ModelError {
        chain: covariant::mechanics::ChainScale {
            mass: 1.2,
            inertia: 1.2,
            length: 1.0,
        },
        tool: 1.0,
    };
    let model = error.model(&arm).expect("model");
    let plant = RealPlant { system: &arm, tool };
    let mut group = c.benchmark_group("real_loop");
    group.sample_size(20);
    group.bench_function("ideal_simulate", |b| {
        b.iter(|| simulate(&arm, &reg, &q0, &v0, 10.0, &opts).map(|s| s.final_error()))
    });
    for rate in [None, Some(1000.0), Some(100.0)] {
        let real = RealLoop {
            options: opts,
            rate,
            noise: SensorNoise {
                q: if rate.is_some() { 1e-4 } else { 0.0 },
                v: if rate.is_some() { 1e-3 } else { 0.0 },
                seed: 1,
            },
            saturation: Saturation::Given(vec![15.0, 8.0]),
            ..RealLoop::default()
        };
        let id = rate.map_or("mass_error_continuous".into(), |f| {
            format!("mass_error_{f}hz")
        });
        group.bench_function(id, |b| {
            b.iter(|| {
                simulate_real(&plant, &model, &reg, &q0, &v0, 10.0, &real)
                    .map(|s| s.simulation.final_error())
            })
        });
    }
    group.finish();
}

/// The line-constrained 6-joint regulator (Theorem 3.4 in codimension 2: the tool of the
/// spatial6 fixture on a line in space, two planes) against the same regulator on one plane
/// through that line, and the chain's forward dynamics, at the fixture's states.
fn codimension(c: &mut Criterion) {
    let (sys, tool, states) = spatial6_tool();
    let q0 = SVector::<f64, 6>::from_column_slice(&[0.1, -0.4, 0.5, 0.2, -0.3, 0.1]);
    let x0 = tool.position(&sys, &q0).expect("tool");
    let d = Vector3::new(1.0, -0.5, 0.3);
    let line = covariant::control::line_in_space(x0, d).expect("line");
    let reg = ToolRegulator::new(tool, x0 + d.normalize() * 0.05, 100.0, 10.0).expect("regulator");
    let on_line = ConstrainedRegulator::new(reg.clone(), line);
    let on_plane = ConstrainedRegulator::new(reg, line[0]);
    closed_loop_row::<_, _, 6, 3>(c, "line_spatial6", &sys, &on_line, &states);
    closed_loop_row::<_, _, 6, 3>(c, "plane_spatial6", &sys, &on_plane, &states);
}

/// The closed-loop right-hand side of the full-pose regulator on the 6-joint fixture chain
/// (position and trace-form orientation, one law), with the point regulator of the same chain
/// and tool as its peer in the same sitting.
fn pose_control(c: &mut Criterion) {
    use covariant::control::pose::{Orientation, PoseRegulator};
    let (arm, tool, _) = spatial6_tool();
    let q1 = SVector::<f64, 6>::from_column_slice(&[-0.49, 0.42, -0.50, -1.18, 0.69, 0.04]);
    let frame = tool.frame(&arm, &q1).expect("frame");
    let point = ToolRegulator::new(tool, frame.position, 200.0, 8.0).expect("regulator");
    let pose = PoseRegulator::new(
        point.clone(),
        Orientation::rotation(frame.rotation, 5.0).expect("rotation"),
    );
    let states = seeded_states::<6>(6, 16);
    closed_loop_row::<_, _, 6, 3>(c, "pose_spatial6", &arm, &pose, &states);
    closed_loop_row::<_, _, 6, 3>(c, "point_spatial6", &arm, &point, &states);
}

criterion_group!(
    benches,
    two_link_ad_vs_closed_form,
    fixtures,
    closed_loop,
    scaling,
    structure_preserving,
    runtime_control,
    real_loop,
    codimension,
    pose_control
);
criterion_main!(benches);
