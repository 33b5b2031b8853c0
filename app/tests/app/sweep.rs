//! Sweeps: the sample set of a `[sweep]` table, each sample run as `covariant simulate` runs
//! it, typed errors for bad tables, and files that are the same bytes whatever the number of
//! threads and however the samples are split into shards (run as separate processes).

use approx::assert_relative_eq;
use covariant_app::scenario::{PAPER_SCENARIOS, RunOptions, RunOutcome, Scenario, run_with};
use covariant_app::sweep::{Shard, Sweep, SweepError, merge};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Simulation 1 of the paper with a short horizon and a loose tolerance (debug builds are slow)
/// and the given `[sweep]` body.
fn sweep_text(body: &str) -> String {
    format!("{}\n[sweep]\n{body}\n", base_text())
}

fn base_text() -> String {
    PAPER_SCENARIOS[0]
        .1
        .replace("horizon = 10.0", "horizon = 1.5")
        .replace("rtol = 1e-10", "rtol = 1e-7")
}

fn sweep(body: &str) -> Result<Sweep, SweepError> {
    Sweep::from_toml(&sweep_text(body), None)
}

fn temp(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("covariant-sweep-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn covariant(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_covariant"))
        .args(args)
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "covariant {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Lists make a grid, the last parameter (in path order) fastest; each sample's scenario holds
/// its values, element-wise paths included.
#[test]
fn lists_make_a_grid_and_land_at_their_paths() {
    let s =
        sweep("\"controller.k1\" = [100.0, 200.0]\n\"initial.q[1]\" = [0.1, 0.2, 0.3]\n").unwrap();
    assert_eq!(s.len(), 6);
    let paths: Vec<&str> = s.parameters.iter().map(|p| p.path.as_str()).collect();
    assert_eq!(paths, ["controller.k1", "initial.q[1]"]);
    for i in 0..6 {
        let expected = [[100.0, 200.0][i / 3], [0.1, 0.2, 0.3][i % 3]];
        assert_eq!(s.values(i), expected);
        let scenario = s.scenario(i).unwrap();
        assert_eq!(scenario.controller.k1, Some(expected[0]));
        assert_eq!(scenario.initial.q, vec![0.0, expected[1]]);
    }
    // nested keys name the same paths as quoted dotted keys
    let nested = sweep("controller.k1 = [100.0, 200.0]\n").unwrap();
    assert_eq!(nested.parameters[0].path.as_str(), "controller.k1");
    // integer lists stay integers, for integer keys; a missing `[analysis]` table is created
    let grid = sweep("\"analysis.grid\" = [4, 8]\n").unwrap();
    assert_eq!(grid.scenario(1).unwrap().analysis.grid, 8);
    // a key the file leaves at its default is created
    let atol = sweep("\"simulation.atol\" = [1e-12]\n").unwrap();
    assert_eq!(atol.scenario(0).unwrap().simulation.atol, Some(1e-12));
}

/// A sample is the scenario with its values set, run by the same runner: its row equals the
/// run of the scenario edited by hand.
#[test]
fn a_sample_is_the_edited_scenario_run() {
    let s = sweep("\"controller.k1\" = [150.0]\n\"controller.k\" = [25.0]\n").unwrap();
    let row = s.run_sample(0);
    let mut by_hand = Scenario::from_toml(&base_text()).unwrap();
    by_hand.controller.k1 = Some(150.0);
    by_hand.controller.k = 25.0;
    let report = run_with(&by_hand, RunOptions::FULL).unwrap();
    assert_eq!(row.final_error, report.final_error);
    assert_eq!(row.settling_time, report.settling_time);
    assert_eq!(row.outcome, report.outcome(by_hand.simulation.settle_tol));
    assert_eq!(row.saturated_fraction, None);
}

/// Uniform, normal and log-uniform draws stay in range and have the law's mean and spread
/// (closed forms; 2 000 draws, bounds of 5 standard errors).
#[test]
fn distributions_have_their_moments() {
    let s = sweep(
        "samples = 2000\nseed = 11\n\
         \"controller.k1\" = { distribution = \"uniform\", low = 100.0, high = 300.0 }\n\
         \"controller.k\" = { distribution = \"normal\", mean = 30.0, std = 3.0 }\n\
         \"simulation.settle_tol\" = { distribution = \"log-uniform\", low = 1e-4, high = 1e-2 }\n",
    )
    .unwrap();
    assert_eq!(s.len(), 2000);
    let n = s.len() as f64;
    // parameters in path order: controller.k, controller.k1, simulation.settle_tol
    let draws: Vec<Vec<f64>> = (0..s.len()).map(|i| s.values(i)).collect();
    let column = |j: usize| draws.iter().map(|v| v[j]).collect::<Vec<f64>>();
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let var = |x: &[f64]| {
        let m = mean(x);
        x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64
    };
    let (k, k1, tol) = (column(0), column(1), column(2));
    assert!(k1.iter().all(|&v| (100.0..300.0).contains(&v)));
    assert!(tol.iter().all(|&v| (1e-4..1e-2).contains(&v)));
    // uniform on [a, b): mean (a+b)/2, variance (b−a)²/12
    let sd = 200.0 / 12f64.sqrt();
    assert!((mean(&k1) - 200.0).abs() < 5.0 * sd / n.sqrt());
    assert_relative_eq!(var(&k1).sqrt(), sd, max_relative = 0.05);
    // normal
    assert!((mean(&k) - 30.0).abs() < 5.0 * 3.0 / n.sqrt());
    assert_relative_eq!(var(&k).sqrt(), 3.0, max_relative = 0.05);
    // log-uniform: ln x uniform on [ln a, ln b)
    let ln: Vec<f64> = tol.iter().map(|v| v.ln()).collect();
    let (la, lb) = (1e-4f64.ln(), 1e-2f64.ln());
    assert!((mean(&ln) - 0.5 * (la + lb)).abs() < 5.0 * (lb - la) / 12f64.sqrt() / n.sqrt());
    // the scenario of a sample holds the drawn value
    assert_eq!(s.scenario(17).unwrap().controller.k, draws[17][0]);
    // another seed, other draws; the same seed, the same draws
    let again = Sweep::from_toml(&sweep_text("seed = 11\nsamples = 3\n\"controller.k\" = { distribution = \"normal\", mean = 30.0, std = 3.0 }"), None).unwrap();
    assert_eq!(again.values(2)[0], draws[2][0]);
}

/// A grid crossed with draws: sample i is grid point i / draws and draw i % draws, and a draw
/// has the same value at every grid point (common random numbers).
#[test]
fn lists_cross_draws() {
    let s = sweep(
        "samples = 4\n\"controller.k1\" = [100.0, 200.0, 300.0]\n\
         \"controller.k\" = { distribution = \"uniform\", low = 10.0, high = 50.0 }\n",
    )
    .unwrap();
    assert_eq!(s.len(), 12);
    for i in 0..12 {
        let v = s.values(i);
        assert_eq!(v[1], [100.0, 200.0, 300.0][i / 4]);
        assert_eq!(v[0], s.values(i % 4)[0]);
    }
}

/// The shards of a sweep are disjoint and cover it.
#[test]
fn shards_partition_the_samples() {
    for total in [0, 1, 7, 30] {
        for n in 1..=5 {
            let mut all: Vec<usize> = (0..n)
                .flat_map(|k| Shard { index: k, count: n }.indices(total))
                .collect();
            all.sort_unstable();
            assert_eq!(all, (0..total).collect::<Vec<_>>());
        }
    }
    for bad in ["3/3", "1", "a/2", "1/0", "-1/2", "1/b"] {
        assert!(
            matches!(Shard::parse(bad), Err(SweepError::BadShard { .. })),
            "{bad}"
        );
    }
}

/// Bad `[sweep]` tables are typed errors that name the key.
#[test]
fn bad_tables_are_typed_errors_naming_the_key() {
    let err = |body: &str| sweep(body).unwrap_err();
    let e = err("\"controller.k2\" = [1.0]");
    assert!(
        matches!(&e, SweepError::UnknownKey { path, .. } if path == "controller.k2"),
        "{e}"
    );
    assert!(e.to_string().contains("controller.k2"));
    let e = err("\"control.k1\" = [1.0]");
    assert!(matches!(&e, SweepError::UnknownKey { .. }), "{e}");
    let e = err("\"controller.kind\" = [1.0]");
    assert!(
        matches!(&e, SweepError::WrongType { path, .. } if path == "controller.kind"),
        "{e}"
    );
    assert!(e.to_string().contains("a string"), "{e}");
    let e = err("\"analysis.grid\" = { distribution = \"uniform\", low = 4.0, high = 9.0 }");
    assert!(
        matches!(&e, SweepError::WrongType { path, .. } if path == "analysis.grid"),
        "{e}"
    );
    let e = err("\"initial.q[2]\" = [1.0]");
    assert!(matches!(&e, SweepError::WrongType { .. }), "{e}");
    assert!(e.to_string().contains("2 elements"), "{e}");
    let e = err("\"controller.k1[0]\" = [1.0]");
    assert!(e.to_string().contains("not an array"), "{e}");
    let e = err("\"controller.k1\" = []");
    assert!(matches!(&e, SweepError::BadValues { .. }), "{e}");
    let e = err("\"controller.k1\" = [1.0, \"x\"]");
    assert!(e.to_string().contains("entry 1 is a string"), "{e}");
    let e = err("\"controller.k1\" = 3.0");
    assert!(matches!(&e, SweepError::BadValues { .. }), "{e}");
    for (dist, what) in [
        (
            "{ distribution = \"gamma\", low = 1.0, high = 2.0 }",
            "unknown distribution",
        ),
        (
            "{ distribution = \"normal\", mean = 1.0, std = 0.0 }",
            "`std` must be positive",
        ),
        (
            "{ distribution = \"uniform\", low = 2.0, high = 1.0 }",
            "`low` must be less",
        ),
        (
            "{ distribution = \"log-uniform\", low = 0.0, high = 1.0 }",
            "`low` must be positive",
        ),
        (
            "{ distribution = \"uniform\", low = 1.0 }",
            "missing field `high`",
        ),
        (
            "{ distribution = \"uniform\", low = 1.0, high = 2.0, mean = 3.0 }",
            "unknown field `mean`",
        ),
    ] {
        let e = err(&format!("\"controller.k1\" = {dist}"));
        assert!(
            matches!(&e, SweepError::BadDistribution { path, .. } if path == "controller.k1"),
            "{e}"
        );
        assert!(e.to_string().contains(what), "{dist}: {e}");
    }
    let e = err("\"controller..k1\" = [1.0]");
    assert!(matches!(&e, SweepError::BadPath { .. }), "{e}");
    let e = err("\"../x\" = [1.0]");
    assert!(matches!(&e, SweepError::BadPath { .. }), "{e}");
    let e = err("\"controller.k1\" = [1.0]\ncontroller.k1 = [2.0]");
    assert!(matches!(&e, SweepError::Duplicate { .. }), "{e}");
    let e = err(
        "samples = 0\n\"controller.k1\" = { distribution = \"uniform\", low = 1.0, high = 2.0 }",
    );
    assert!(
        matches!(
            &e,
            SweepError::BadSetting {
                key: "sweep.samples",
                ..
            }
        ),
        "{e}"
    );
    let e = err("samples = 5\n\"controller.k1\" = [1.0]");
    assert!(
        matches!(
            &e,
            SweepError::BadSetting {
                key: "sweep.samples",
                ..
            }
        ),
        "{e}"
    );
    let e = err("seed = 1.5\n\"controller.k1\" = [1.0]");
    assert!(
        matches!(
            &e,
            SweepError::BadSetting {
                key: "sweep.seed",
                ..
            }
        ),
        "{e}"
    );
    assert!(matches!(err(""), SweepError::NoParameters));
    assert!(matches!(
        Sweep::from_toml(PAPER_SCENARIOS[0].1, None),
        Err(SweepError::NoParameters)
    ));
    // the scenario itself is checked, and its name (output files) too
    let bad_name = sweep_text("\"controller.k1\" = [1.0]")
        .replace("name = \"simulation-1\"", "name = \"../up\"");
    assert!(matches!(
        Sweep::from_toml(&bad_name, None),
        Err(SweepError::Scenario(_))
    ));
}

/// A value the library refuses (a negative gain) is a failed row with the error, and its text
/// (with commas) is quoted in the CSV.
#[test]
fn refused_values_are_failed_rows() {
    let s = sweep("\"controller.k1\" = [-5.0]").unwrap();
    let row = s.run_sample(0);
    assert_eq!(row.outcome, RunOutcome::Failed);
    let text = row.error.clone().unwrap();
    assert!(text.contains("k1"), "{text}");
    let csv = covariant_app::sweep::csv(&s.header(), &[row]);
    let line = csv.lines().nth(1).unwrap();
    assert!(line.starts_with("0,-5,failed,,,,"), "{line}");
    if text.contains(',') {
        assert!(line.ends_with('"'), "{line}");
    }
}

const CLI_SWEEP: &str = "samples = 3\nseed = 5\n\"controller.k1\" = [60.0, 200.0]\n\
                         \"controller.k\" = { distribution = \"log-uniform\", low = 2.0, high = 60.0 }\n";

fn sweep_file(dir: &Path) -> PathBuf {
    let p = dir.join("sweep.toml");
    std::fs::write(&p, sweep_text(CLI_SWEEP)).unwrap();
    p
}

/// The same file gives the same bytes on 1 thread and on 2.
#[test]
fn one_thread_or_two_same_bytes() {
    let dir = temp("threads");
    let file = sweep_file(&dir);
    let (a, b) = (dir.join("one"), dir.join("two"));
    for (out, threads) in [(&a, "1"), (&b, "2")] {
        covariant(&[
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            threads,
            "--quiet",
        ]);
    }
    for f in [
        "sweep.json",
        "sweep.csv",
        "success-controller.k1.svg",
        "success-controller.k.svg",
    ] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f}");
    }
    let csv = String::from_utf8(read(&a.join("sweep.csv"))).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6);
    assert!(csv.starts_with("index,controller.k,controller.k1,outcome,final_error,settling_time,saturated_fraction,error\n"));
    let json: serde_json::Value = serde_json::from_slice(&read(&a.join("sweep.json"))).unwrap();
    assert_eq!(json["rows"].as_array().unwrap().len(), 6);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Three shards run as separate processes and merged are byte for byte the single run; merge
/// refuses a missing, repeated or foreign part.
#[test]
fn three_shards_merged_equal_the_single_run() {
    let dir = temp("shards");
    let file = sweep_file(&dir);
    let single = dir.join("single");
    let parts = dir.join("parts");
    let f = file.to_str().unwrap();
    covariant(&["sweep", f, "--out", single.to_str().unwrap(), "--quiet"]);
    let children: Vec<_> = (0..3)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_covariant"))
                .args([
                    "sweep",
                    f,
                    "--out",
                    parts.to_str().unwrap(),
                    "--shard",
                    &format!("{k}/3"),
                    "--threads",
                    "1",
                    "--quiet",
                ])
                .output()
                .expect("the binary runs")
        })
        .collect();
    for c in &children {
        assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    }
    let shard_dirs: Vec<String> = (0..3)
        .map(|k| {
            parts
                .join(format!("shard-{k}"))
                .to_str()
                .unwrap()
                .to_string()
        })
        .collect();
    let mut args = vec!["sweep", "merge"];
    // in any order
    args.extend([&shard_dirs[2], &shard_dirs[0], &shard_dirs[1]].map(String::as_str));
    covariant(&args);
    for name in [
        "sweep.json",
        "sweep.csv",
        "success-controller.k1.svg",
        "success-controller.k1.png",
    ] {
        assert_eq!(read(&single.join(name)), read(&parts.join(name)), "{name}");
    }
    if single.join("settling-times.svg").exists() {
        assert_eq!(
            read(&single.join("settling-times.svg")),
            read(&parts.join("settling-times.svg"))
        );
    }
    let p = |k: usize| PathBuf::from(&shard_dirs[k]);
    let e = merge(&[p(0), p(1)]).unwrap_err();
    assert!(e.to_string().contains("shard 2/3 is missing"), "{e}");
    let e = merge(&[p(0), p(1), p(1)]).unwrap_err();
    assert!(e.to_string().contains("given twice"), "{e}");
    // a part of another sweep (another seed)
    let other = dir.join("other");
    std::fs::write(
        other.with_extension("toml"),
        sweep_text(&CLI_SWEEP.replace("seed = 5", "seed = 6")),
    )
    .unwrap();
    covariant(&[
        "sweep",
        other.with_extension("toml").to_str().unwrap(),
        "--out",
        other.to_str().unwrap(),
        "--shard",
        "2/3",
        "--quiet",
    ]);
    let e = merge(&[p(0), p(1), other.join("shard-2")]).unwrap_err();
    assert!(e.to_string().contains("another sweep"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Command-line errors: a bad shard spec is a usage error (exit 2), a bad key a failure (exit 1),
/// each one line naming the place.
#[test]
fn cli_errors_name_the_place() {
    let dir = temp("cli-errors");
    let file = sweep_file(&dir);
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_covariant"))
            .args(args)
            .output()
            .expect("the binary runs")
    };
    let out = run(&["sweep", file.to_str().unwrap(), "--shard", "3/3"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--shard") && err.contains("K must be less than N"),
        "{err}"
    );
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, sweep_text("\"controller.k9\" = [1.0]")).unwrap();
    let out = run(&["sweep", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("controller.k9") && err.lines().count() == 1,
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every sweep in `examples/scenarios/sweeps/` reads, is named after its file, and its first sample
/// builds.
#[test]
fn every_shipped_sweep_reads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenarios/sweeps");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Sweep::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                path.file_stem().unwrap().to_str().unwrap(),
                s.name,
                "{path:?}"
            );
            s.scenario(0).unwrap_or_else(|e| panic!("{path:?}: {e}"));
            n += 1;
        }
    }
    assert!(n >= 1);
}

/// `covariant sweep … | head`: a reader that has gone away ends the printing, not the run. The
/// process exits successfully without a panic, and its files are byte for byte those of a run
/// whose report was read.
#[test]
fn a_closed_standard_output_still_writes_every_file() {
    let dir = temp("closed-stdout");
    let file = sweep_file(&dir);
    let f = file.to_str().unwrap();
    let read_run = dir.join("read");
    let closed_run = dir.join("closed");
    covariant(&["sweep", f, "--out", read_run.to_str().unwrap(), "--quiet"]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_covariant"))
        .args(["sweep", f, "--out", closed_run.to_str().unwrap(), "--quiet"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    // close the read end before the run prints anything: every write meets a broken pipe
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("the run ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for name in ["sweep.json", "sweep.csv"] {
        assert_eq!(
            read(&closed_run.join(name)),
            read(&read_run.join(name)),
            "{name}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
