//! The cost of a sweep around its runs: one sample of `simulation-1-masses` through the sweep
//! (document with overrides, parse, build, run, row) against the same scenario run directly
//! for a summary (tool positions recorded) and in full (torque, energy and control size at
//! each of the 1001 samples too), and against the run with one recorded sample instead of 1001;
//! one sample of `simulation-1-model-error` (the real loop with a wrong model: issue 13's speed
//! target) likewise; and writing the files of 10,000 rows.
//!
//! Run with `cargo bench -p covariant-app --bench sweep`.

use covariant_app::scenario::{RunOptions, run_with};
use covariant_app::sweep::{Sweep, write_sweep};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

fn sweep(c: &mut Criterion) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/scenarios/sweeps/simulation-1-masses.toml");
    let sweep = Sweep::from_file(&file).expect("the shipped sweep reads");
    let scenario = sweep.scenario(0).expect("sample 0 builds");
    let mut coarse = scenario.clone();
    coarse.simulation.sample_dt = coarse.simulation.horizon;
    let mut group = c.benchmark_group("sweep_sample_simulation_1");
    group.sample_size(30);
    group.bench_function("run_sample", |b| {
        b.iter(|| black_box(sweep.run_sample(black_box(0))))
    });
    group.bench_function("run_with_summary", |b| {
        b.iter(|| black_box(run_with(black_box(&scenario), RunOptions::SUMMARY)))
    });
    group.bench_function("run_with_summary_one_sample", |b| {
        b.iter(|| black_box(run_with(black_box(&coarse), RunOptions::SUMMARY)))
    });
    group.bench_function("run_with_full", |b| {
        b.iter(|| black_box(run_with(black_box(&scenario), RunOptions::FULL)))
    });
    group.finish();

    // the speed target of issue 13: Simulation 1 with the controller's model wrong (masses and
    // inertias within ±20 %), through the real loop
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/scenarios/sweeps/simulation-1-model-error.toml");
    let model_error = Sweep::from_file(&file).expect("the shipped sweep reads");
    let scenario = model_error.scenario(0).expect("sample 0 builds");
    let mut group = c.benchmark_group("sweep_sample_model_error");
    group.sample_size(30);
    group.bench_function("run_sample", |b| {
        b.iter(|| black_box(model_error.run_sample(black_box(0))))
    });
    group.bench_function("run_with_summary", |b| {
        b.iter(|| black_box(run_with(black_box(&scenario), RunOptions::SUMMARY)))
    });
    group.bench_function("run_with_full", |b| {
        b.iter(|| black_box(run_with(black_box(&scenario), RunOptions::FULL)))
    });
    group.finish();

    // 10,000 rows like the benchmark's (the values of the first 100 samples, repeated)
    let first: Vec<_> = (0..100).map(|i| sweep.run_sample(i)).collect();
    let rows: Vec<_> = (0..10_000)
        .map(|i| {
            let mut r = first[i % 100].clone();
            r.index = i;
            r.values = sweep.values(i);
            r
        })
        .collect();
    let header = sweep.header();
    let dir = std::env::temp_dir().join(format!("covariant-bench-sweep-{}", std::process::id()));
    let mut group = c.benchmark_group("sweep_files");
    group.sample_size(10);
    group.bench_function("write_sweep_10000_rows", |b| {
        b.iter(|| black_box(write_sweep(&dir, &header, &rows).expect("written")))
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, sweep);
criterion_main!(benches);
