//! Long chains on the run-time-sized path: forward dynamics by the articulated-body algorithm
//! against the composite-rigid-body solve at n = 6, 20, 50, 100, 200, the mass matrix at 200,
//! the kinematic trees `tree12` and `tree15` (forward dynamics and mass matrix, group `tree`),
//! and the dense linear algebra of the mass matrix (SPD factorization + solve, and the `G⁻¹`
//! raise of a Christoffel tensor) by nalgebra and by faer at n = 20, 50, 100, 200.
//!
//! Inputs are the Pinocchio fixtures' robots and states (`tests/data/pinocchio`), cycled call
//! after call as Pinocchio's harness (`../shared/bench/pinocchio`) cycles them, so that the rows
//! compare with its `aba` and `crba` rows. Run: `cargo bench -p covariant-mechanics --bench
//! long_chains`.

use covariant_mechanics::aba::AbaLink;
use covariant_mechanics::sample_models::random_spatial;
use covariant_mechanics::urdf::UrdfModel;
use covariant_mechanics::workspace::Heap;
use covariant_mechanics::{Chain, Lagrangian};
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::linalg::solvers::Solve;
use nalgebra::{DMatrix, DVector, SVector, Vector3};
use serde_json::Value;
use std::hint::black_box;
use std::path::PathBuf;

/// A fixture robot: its chain, gravity and `(q, v, tau)` states.
struct Robot {
    chain: Chain,
    gravity: Vector3<f64>,
    states: Vec<[Vec<f64>; 3]>,
}

fn fixture(name: &str) -> PathBuf {
    let dir = if name.starts_with("tree") {
        "tests/data/pinocchio-trees"
    } else {
        "tests/data/pinocchio"
    };
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(dir)
        .join(name)
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn robot(name: &str) -> Robot {
    let urdf = std::fs::read_to_string(fixture(&format!("{name}.urdf"))).expect("fixture URDF");
    let chain = UrdfModel::from_urdf_str(&urdf).expect("URDF imports").chain;
    let data: Value = serde_json::from_str(
        &std::fs::read_to_string(fixture(&format!("{name}.json"))).expect("fixture JSON"),
    )
    .expect("JSON");
    let g = floats(&data["gravity"]);
    let states = data["states"]
        .as_array()
        .expect("states")
        .iter()
        .map(|s| [floats(&s["q"]), floats(&s["v"]), floats(&s["tau"])])
        .collect();
    Robot {
        chain,
        gravity: Vector3::new(g[0], g[1], g[2]),
        states,
    }
}

const ROBOTS: [(&str, usize); 7] = [
    ("planar2", 2),
    ("spatial4p", 4),
    ("spatial6", 6),
    ("spatial20", 20),
    ("spatial50", 50),
    ("spatial100", 100),
    ("spatial200", 200),
];

fn forward_dynamics(c: &mut Criterion) {
    let mut group = c.benchmark_group("forward_dynamics");
    for (name, n) in ROBOTS {
        let r = robot(name);
        let ns = r.states.len();
        aba_row(&mut group, BenchmarkId::new("aba", n), &r);
        // the composite-rigid-body solve: the fused CRBA and Newton-Euler bias kernel on a
        // vector workspace, then nalgebra's dynamic Cholesky factorization and solve
        let mut m = DMatrix::zeros(n, n);
        let mut bias = DVector::zeros(n);
        let mut i = 0;
        group.bench_function(BenchmarkId::new("crba_solve", n), |b| {
            b.iter(|| {
                let [q, v, tau] = &r.states[i % ns];
                i += 1;
                r.chain.dynamics_in::<Heap, f64>(
                    q,
                    v,
                    None,
                    &r.gravity,
                    Some(m.as_mut_slice()),
                    bias.as_mut_slice(),
                );
                let mut rhs = DVector::from_column_slice(tau) - &bias;
                nalgebra::Cholesky::new(m.clone())
                    .expect("SPD")
                    .solve_mut(&mut rhs);
                black_box(rhs)
            })
        });
    }
    group.finish();
}

/// The fixed-size path for comparison: `Lagrangian::<N>::forward_dynamics` (its automatic
/// choice: stack CRBA and `L D Lᵀ` below `ABA_FROM = 7`, ABA from it) against ABA called
/// directly on a stack workspace.
fn fixed_size_pair<const N: usize>(c: &mut Criterion, name: &str) {
    let mut group = c.benchmark_group("fixed_size_forward_dynamics");
    let r = robot(name);
    let ns = r.states.len();
    let sys = Lagrangian::<N>::new(r.chain.clone(), r.gravity).unwrap();
    let states: Vec<[SVector<f64, N>; 3]> = r
        .states
        .iter()
        .map(|s| s.clone().map(|x| SVector::from_column_slice(&x)))
        .collect();
    let mut i = 0;
    group.bench_function(BenchmarkId::new("lagrangian", N), |b| {
        b.iter(|| {
            let [q, v, tau] = &states[i % ns];
            i += 1;
            black_box(sys.forward_dynamics(q, v, tau).unwrap())
        })
    });
    let mut work = [AbaLink::zero(); N];
    let mut qdd = [0.0; N];
    let mut i = 0;
    group.bench_function(BenchmarkId::new("aba", N), |b| {
        b.iter(|| {
            let [q, v, tau] = &states[i % ns];
            i += 1;
            r.chain.aba(
                q.as_slice(),
                v.as_slice(),
                tau.as_slice(),
                &r.gravity,
                &mut work,
                black_box(&mut qdd),
            );
        })
    });
    group.finish();
}

fn fixed_size(c: &mut Criterion) {
    fixed_size_pair::<2>(c, "planar2");
    fixed_size_pair::<6>(c, "spatial6");
    fixed_size_pair::<20>(c, "spatial20");
}

fn mass_matrix(c: &mut Criterion) {
    let mut group = c.benchmark_group("mass_matrix");
    let r = robot("spatial200");
    crba_row(&mut group, BenchmarkId::new("crba", r.chain.dof()), &r);
    group.finish();
}

/// The kinematic trees of the Pinocchio fixtures, against Pinocchio's `aba` and `crba` rows
/// for `tree12` and `tree15`: forward dynamics by the articulated-body algorithm (the run-time
/// path, a reused workspace) and the mass matrix by the composite-rigid-body algorithm.
fn trees(c: &mut Criterion) {
    let mut group = c.benchmark_group("tree");
    for name in ["tree12", "tree15"] {
        let r = robot(name);
        aba_row(&mut group, BenchmarkId::new("aba", name), &r);
        crba_row(&mut group, BenchmarkId::new("crba", name), &r);
    }
    group.finish();
}

/// Forward dynamics of `r` by the articulated-body algorithm on a reused workspace, its states
/// cycled call after call.
fn aba_row(group: &mut BenchmarkGroup<'_, WallTime>, id: BenchmarkId, r: &Robot) {
    let (n, ns) = (r.chain.dof(), r.states.len());
    let mut work = vec![AbaLink::zero(); n];
    let mut qdd = vec![0.0; n];
    let mut i = 0;
    group.bench_function(id, |b| {
        b.iter(|| {
            let [q, v, tau] = &r.states[i % ns];
            i += 1;
            r.chain
                .aba(q, v, tau, &r.gravity, &mut work, black_box(&mut qdd));
        })
    });
}

/// The mass matrix of `r` by the composite-rigid-body algorithm, its states cycled.
fn crba_row(group: &mut BenchmarkGroup<'_, WallTime>, id: BenchmarkId, r: &Robot) {
    let (n, ns) = (r.chain.dof(), r.states.len());
    let mut m = vec![0.0; n * n];
    let mut i = 0;
    group.bench_function(id, |b| {
        b.iter(|| {
            let q = &r.states[i % ns][0];
            i += 1;
            r.chain.mass_matrix_in::<Heap, f64>(q, black_box(&mut m));
        })
    });
}

/// The mass matrices of the fixture robot with `n` joints at its states (of
/// `sample_models::random_spatial(n, n)` at three configurations for a size without a
/// fixture), and a deterministic right-hand side block with `cols` columns.
fn dense_inputs(n: usize, cols: usize) -> (Vec<DMatrix<f64>>, DMatrix<f64>) {
    let (chain, states) = match ROBOTS.iter().find(|r| r.1 == n) {
        Some((name, _)) => {
            let r = robot(name);
            (
                r.chain,
                r.states.into_iter().map(|s| s[0].clone()).collect(),
            )
        }
        None => (
            random_spatial(n, n as u64),
            (0..3)
                .map(|s| (0..n).map(|k| (0.37 * (k + s) as f64).sin()).collect())
                .collect::<Vec<Vec<f64>>>(),
        ),
    };
    let ms = states
        .iter()
        .map(|q| chain.mass_matrix_dyn(q).unwrap())
        .collect();
    let rhs = DMatrix::from_fn(n, cols, |i, j| ((i * 7 + j * 13) % 17) as f64 - 8.0);
    (ms, rhs)
}

/// Factor + solve with nalgebra's dynamic Cholesky.
fn nalgebra_solve(m: &DMatrix<f64>, rhs: &mut DMatrix<f64>) {
    let chol = nalgebra::Cholesky::new(m.clone()).expect("SPD");
    chol.solve_mut(rhs);
}

/// Factor + solve with faer's LLᵀ, converting at the boundary.
fn faer_solve(m: &DMatrix<f64>, rhs: &mut DMatrix<f64>) {
    let (n, k) = rhs.shape();
    let a = faer::MatRef::from_column_major_slice(m.as_slice(), n, n);
    let llt = a.llt(faer::Side::Lower).expect("SPD");
    llt.solve_in_place(faer::MatMut::from_column_major_slice_mut(
        rhs.as_mut_slice(),
        n,
        k,
    ));
}

fn dense(c: &mut Criterion) {
    for (what, cols_of) in [
        ("spd_solve", (|_| 1) as fn(usize) -> usize),
        // the raise Γᵏᵢⱼ = (G⁻¹)ᵏˡ Γₗᵢⱼ over the symmetric pairs i ≤ j
        ("raise", |n| n * (n + 1) / 2),
    ] {
        let mut group = c.benchmark_group(what);
        for n in [6, 12, 20, 35, 50, 75, 100, 200] {
            if what == "raise" && n >= 100 {
                group.sample_size(10);
            }
            let (ms, rhs) = dense_inputs(n, cols_of(n));
            for (lib, f) in [
                (
                    "nalgebra",
                    nalgebra_solve as fn(&DMatrix<f64>, &mut DMatrix<f64>),
                ),
                ("faer", faer_solve),
            ] {
                let mut x = rhs.clone();
                let mut i = 0;
                group.bench_function(BenchmarkId::new(lib, n), |b| {
                    b.iter(|| {
                        x.copy_from(&rhs);
                        f(&ms[i % ms.len()], &mut x);
                        i += 1;
                        black_box(&x);
                    })
                });
            }
        }
        group.finish();
    }
}

/// The raise `X = M⁻¹ B` of the Christoffel tensor (`n(n+1)/2` columns) as the explicit
/// inverse times the block, by nalgebra (`Cholesky::inverse`, `gemm`) and by faer
/// (`Llt::inverse`, `matmul`): the product form of `dense::spd_inverse_times`, against the
/// solve form of the `raise` group.
fn raise_product(c: &mut Criterion) {
    use faer::linalg::solvers::DenseSolveCore;
    let mut group = c.benchmark_group("raise_product");
    for n in [20, 50, 100, 200] {
        if n >= 100 {
            group.sample_size(10);
        }
        let (ms, rhs) = dense_inputs(n, n * (n + 1) / 2);
        let mut out = rhs.clone();
        let mut i = 0;
        group.bench_function(BenchmarkId::new("nalgebra", n), |b| {
            b.iter(|| {
                let m = &ms[i % ms.len()];
                i += 1;
                let inv = nalgebra::Cholesky::new(m.clone()).expect("SPD").inverse();
                out.gemm(1.0, &inv, &rhs, 0.0);
                black_box(&out);
            })
        });
        let cols = rhs.ncols();
        let mut i = 0;
        group.bench_function(BenchmarkId::new("faer", n), |b| {
            b.iter(|| {
                let m = &ms[i % ms.len()];
                i += 1;
                let a = faer::MatRef::from_column_major_slice(m.as_slice(), n, n);
                let inv = a.llt(faer::Side::Lower).expect("SPD").inverse();
                // a compact copy, as `dense::spd_inverse_times` makes: faer's `Mat` leaves its
                // column padding uninitialized, and subnormal garbage there slows the product
                let inv = nalgebra::DMatrix::from_fn(n, n, |i, j| inv[(i, j)]);
                faer::linalg::matmul::matmul(
                    faer::MatMut::from_column_major_slice_mut(out.as_mut_slice(), n, cols),
                    faer::Accum::Replace,
                    faer::MatRef::from_column_major_slice(inv.as_slice(), n, n),
                    faer::MatRef::from_column_major_slice(rhs.as_slice(), n, cols),
                    1.0,
                    faer::Par::Seq,
                );
                black_box(&out);
            })
        });
    }
    group.finish();
}

/// The full Christoffel tensor (both kinds) of `spatial20` and `spatial50` on the run-time
/// path: `DynamicLagrangian::christoffel` (the first kind straight from the spatial quantities,
/// the raise by one product with `M⁻¹`) into a new output (`dynamic`) and
/// `DynamicLagrangian::christoffel_into` into a reused one (`dynamic_into`), cycling over the
/// fixture's states.
fn christoffel(c: &mut Criterion) {
    let mut group = c.benchmark_group("christoffel_run_time");
    for name in ["spatial20", "spatial50"] {
        let r = robot(name);
        let sys = covariant_mechanics::DynamicLagrangian::new(r.chain.clone(), r.gravity).unwrap();
        let ns = r.states.len();
        let mut i = 0;
        group.bench_function(BenchmarkId::new("dynamic", name), |b| {
            b.iter(|| {
                let q = &r.states[i % ns][0];
                i += 1;
                black_box(sys.christoffel(q).unwrap())
            })
        });
        // into a reused output, as the fixed size's `fixture_christoffel` does
        let mut out = covariant_mechanics::dynamic::DynamicChristoffel::zeros(sys.dof());
        group.bench_function(BenchmarkId::new("dynamic_into", name), |b| {
            b.iter(|| {
                let q = &r.states[i % ns][0];
                i += 1;
                sys.christoffel_into(q, &mut out).unwrap();
                black_box(&out);
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    forward_dynamics,
    fixed_size,
    mass_matrix,
    trees,
    dense,
    raise_product,
    christoffel
);
criterion_main!(benches);
