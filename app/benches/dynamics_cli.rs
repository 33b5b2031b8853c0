//! `covariant dynamics` end to end (process start, URDF parse, the selected keys, JSON out) on
//! a generated 200-joint chain: mass matrix and forward dynamics only, against every key but
//! the Christoffel symbols (the default above 32 joints).
//!
//! Run with `cargo bench -p covariant-app --bench dynamics_cli`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::process::Command;

#[path = "../tests/app/long_chain.rs"]
mod long_chain;

fn dynamics(c: &mut Criterion) {
    let n = 200;
    let dir = std::env::temp_dir().join(format!("covariant-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let urdf = dir.join("chain200.urdf");
    std::fs::write(&urdf, long_chain::long_chain_urdf(n)).expect("write the URDF");
    let q: Vec<String> = (0..n)
        .map(|i| format!("{:?}", 0.3 * (i as f64 * 0.7).sin()))
        .collect();
    let q = format!("--q={}", q.join(","));
    let urdf = urdf.to_str().expect("utf-8 path").to_string();
    let run = |keys: Option<&str>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_covariant"));
        cmd.args(["dynamics", "--urdf", &urdf, &q]);
        if let Some(k) = keys {
            cmd.args(["--keys", k]);
        }
        let out = cmd.output().expect("the binary runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        out.stdout.len()
    };
    let mut group = c.benchmark_group("dynamics_cli_200_joints");
    group.sample_size(10);
    group.bench_function("mass_matrix,forward_dynamics", |b| {
        b.iter(|| run(Some("mass_matrix,forward_dynamics")))
    });
    group.bench_function("default_keys", |b| b.iter(|| run(None)));
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, dynamics);
criterion_main!(benches);
