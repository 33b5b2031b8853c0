//! Criterion benchmarks of the geometry and mechanics hot paths.
//!
//! Run with `cargo bench --bench covariant`. Inputs are seeded; figures go to BENCHMARKS.md with
//! the command that produced them.

use covariant::geom::{LeviCivita, Metric};
use covariant::mechanics::sample_models::{paper_arm, random_spatial};
use covariant::mechanics::{Chain, Lagrangian};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{SVector, Vector3};
use std::hint::black_box;

fn state<const N: usize>(seed: u64) -> (SVector<f64, N>, SVector<f64, N>, SVector<f64, N>) {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let q = SVector::from_fn(|_, _| 3.0 * next());
    let v = SVector::from_fn(|_, _| 2.0 * next());
    let tau = SVector::from_fn(|_, _| 5.0 * next());
    (q, v, tau)
}

fn bench_chain<const N: usize>(c: &mut Criterion, name: &str, chain: Chain, gravity: Vector3<f64>) {
    let sys = Lagrangian::<N>::new(chain, gravity).expect("valid chain");
    let (q, v, tau) = state::<N>(42);
    c.benchmark_group("metric")
        .bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| sys.metric().matrix(black_box(&q)))
        });
    c.benchmark_group("gamma_vv")
        .bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| {
                LeviCivita::at(sys.metric(), black_box(&q)).map(|lc| lc.gamma_vv(black_box(&v)))
            })
        });
    c.benchmark_group("christoffel")
        .bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| LeviCivita::at(sys.metric(), black_box(&q)).map(|lc| lc.christoffel()))
        });
    c.benchmark_group("forward_dynamics")
        .bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| sys.forward_dynamics(black_box(&q), black_box(&v), black_box(&tau)))
        });
}

fn chains(c: &mut Criterion) {
    let planar_g = Vector3::new(0.0, -9.81, 0.0);
    let spatial_g = Vector3::new(0.0, 0.0, -9.81);
    bench_chain::<2>(c, "planar2", paper_arm(), planar_g);
    bench_chain::<3>(c, "spatial3", random_spatial(3, 3), spatial_g);
    bench_chain::<7>(c, "spatial7", random_spatial(7, 7), spatial_g);
    bench_chain::<20>(c, "spatial20", random_spatial(20, 20), spatial_g);
}

criterion_group!(benches, chains);
criterion_main!(benches);
