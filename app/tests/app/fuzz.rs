//! Fuzzing of every parser from mutated valid files, on stable Rust with proptest: scenario
//! files (parsed, then checked as a run checks them before starting), sweep files (read, then
//! their unswept input checked), shard files (merged), URDF files (imported) and command
//! lines (run as the binary). A mutation replaces, deletes or repeats a slice of the text, or
//! puts a hostile token (a huge or non-finite number, a bracket, a quote, a line break, an
//! escape) in it. The property is that nothing panics, aborts or hangs: every input gives a
//! value or a typed error, and the binary exits with 0, 1 or 2.
//!
//! The case count per parser is `COVARIANT_FUZZ_CASES` (default 24: the five tests take 0.3 s
//! in a debug build). A long run, e.g. `COVARIANT_FUZZ_CASES=50000 cargo test -p covariant-app
//! --test app fuzz -- --nocapture`, prints what the cases reached; the one recorded is in
//! `docs/limits.md`.

use covariant_app::input::Budget;
use covariant_app::scenario::{PAPER_SCENARIOS, Scenario, validate};
use covariant_app::sweep::{Sweep, merge_with};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::path::{Path, PathBuf};

/// A small budget, so that a mutated size is refused rather than run.
const SMALL: Budget = Budget {
    samples: 20_000,
    steps: 1_000_000,
};

fn cases() -> u32 {
    std::env::var("COVARIANT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24)
}

/// Counts of what the cases reached, printed at the end of each test (`--nocapture`): how many
/// mutated inputs were accepted by the parser and by the checks after it.
#[derive(Default)]
struct Tally {
    cases: std::sync::atomic::AtomicUsize,
    parsed: std::sync::atomic::AtomicUsize,
    checked: std::sync::atomic::AtomicUsize,
}

impl Tally {
    fn add(&self, parsed: bool, checked: bool) {
        use std::sync::atomic::Ordering::Relaxed;
        self.cases.fetch_add(1, Relaxed);
        self.parsed.fetch_add(usize::from(parsed), Relaxed);
        self.checked.fetch_add(usize::from(checked), Relaxed);
    }

    fn report(&self, what: &str, start: std::time::Instant) {
        use std::sync::atomic::Ordering::Relaxed;
        eprintln!(
            "fuzz {what}: {} cases, {} parsed, {} passed the checks after parsing, {:.1} s, no panic",
            self.cases.load(Relaxed),
            self.parsed.load(Relaxed),
            self.checked.load(Relaxed),
            start.elapsed().as_secs_f64()
        );
    }
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

const TOKENS: [&str; 24] = [
    "1e308",
    "-1e308",
    "1e-320",
    "-1",
    "0",
    "-0.0",
    "nan",
    "inf",
    "-inf",
    "18446744073709551616",
    "9223372036854775807",
    "1000000000000000",
    "[",
    "]",
    "[[",
    "{",
    "}",
    "\"",
    "=",
    "\n",
    ",",
    "\u{1b}[31m",
    "true",
    "[1.0, 2.0, 3.0, 4.0, 5.0]",
];

/// One edit of a text: `(kind, position, length, token)`, positions as fractions of the text.
#[derive(Clone, Debug)]
struct Edit(u8, f64, f64, usize);

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    proptest::collection::vec(
        (0u8..4, 0.0..1.0f64, 0.0..1.0f64, 0..TOKENS.len())
            .prop_map(|(k, p, l, t)| Edit(k, p, l, t)),
        1..4,
    )
}

/// Applies the edits to `text` on character boundaries.
fn mutate(text: &str, edits: &[Edit]) -> String {
    let mut s = text.to_string();
    for Edit(kind, pos, len, token) in edits {
        let chars: Vec<char> = s.chars().collect();
        let n = chars.len();
        let at = ((pos * n as f64) as usize).min(n);
        let span = ((len * 12.0) as usize).min(n - at);
        let (head, rest) = chars.split_at(at);
        let (mid, tail) = rest.split_at(span);
        let head: String = head.iter().collect();
        let mid: String = mid.iter().collect();
        let tail: String = tail.iter().collect();
        s = match kind {
            0 => format!("{head}{}{tail}", TOKENS[*token]),
            1 => format!("{head}{tail}"),
            2 => format!("{head}{mid}{mid}{tail}"),
            _ => format!("{head}{}{mid}{tail}", TOKENS[*token]),
        };
    }
    s
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The valid scenario files: the paper's and the examples' (URDF paths made absolute, so that
/// the mutated text still finds its robot).
fn scenario_texts() -> Vec<String> {
    let mut out: Vec<String> = PAPER_SCENARIOS.iter().map(|(_, t)| t.to_string()).collect();
    let dir = repo().join("examples/scenarios");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let t = std::fs::read_to_string(&p).unwrap();
            out.push(t.replace("urdf = \"", &format!("urdf = \"{}/", dir.display())));
        }
    }
    out
}

/// Scenario files: parsed, then checked as `covariant simulate` checks them (fields, size,
/// robot, controller, surfaces, start), never run.
#[test]
fn fuzz_scenario_files() {
    let texts = scenario_texts();
    let (tally, start) = (Tally::default(), std::time::Instant::now());
    runner()
        .run(&(0..texts.len(), edits()), |(i, e)| {
            let text = mutate(&texts[i], &e);
            match Scenario::from_toml(&text) {
                Ok(s) => tally.add(true, validate::check(&s, SMALL).is_ok()),
                Err(_) => tally.add(false, false),
            }
            Ok(())
        })
        .unwrap();
    tally.report("scenario files", start);
}

/// Sweep files: read with a small budget, then their unswept input checked.
#[test]
fn fuzz_sweep_files() {
    let dir = repo().join("examples/scenarios/sweeps");
    let mut texts = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let t = std::fs::read_to_string(&p).unwrap();
            texts.push(t.replace("urdf = \"", &format!("urdf = \"{}/", dir.display())));
        }
    }
    let (tally, start) = (Tally::default(), std::time::Instant::now());
    runner()
        .run(&(0..texts.len(), edits()), |(i, e)| {
            let text = mutate(&texts[i], &e);
            match Sweep::from_toml_with(&text, None, SMALL) {
                Ok(s) => {
                    let _ = s.values(s.len() - 1);
                    tally.add(true, s.check_unswept().is_ok());
                }
                Err(_) => tally.add(false, false),
            }
            Ok(())
        })
        .unwrap();
    tally.report("sweep files", start);
}

/// URDF files: imported from mutated fixtures.
#[test]
fn fuzz_urdf_files() {
    let data = repo().join("mechanics/tests/data/pinocchio");
    let texts: Vec<String> = ["planar2.urdf", "planar3.urdf", "spatial6.urdf"]
        .iter()
        .map(|f| std::fs::read_to_string(data.join(f)).unwrap())
        .collect();
    let (tally, start) = (Tally::default(), std::time::Instant::now());
    runner()
        .run(&(0..texts.len(), edits()), |(i, e)| {
            let text = mutate(&texts[i], &e);
            let ok = covariant_mechanics::urdf::UrdfModel::from_urdf_str(&text).is_ok();
            tally.add(ok, ok);
            Ok(())
        })
        .unwrap();
    tally.report("URDF files", start);
}

/// Shard files: two parts of a small sweep, one of them mutated, merged.
#[test]
fn fuzz_shard_files() {
    let dir = std::env::temp_dir().join(format!("covariant-fuzz-shards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let text = format!(
        "{}\n[sweep]\nseed = 2\nsamples = 2\n\"controller.k1\" = [100.0, 200.0]\n\
         \"controller.k\" = {{ distribution = \"uniform\", low = 10.0, high = 50.0 }}\n",
        PAPER_SCENARIOS[0].1
    );
    let sweep = Sweep::from_toml(&text, None).unwrap();
    let header = sweep.header();
    // rows made by hand (the merge checks their values, not how they were computed)
    let parts: Vec<PathBuf> = (0..2)
        .map(|k| {
            let shard = covariant_app::sweep::Shard { index: k, count: 2 };
            let rows: Vec<covariant_app::sweep::SweepRow> = shard
                .indices(sweep.len())
                .into_iter()
                .map(|i| covariant_app::sweep::SweepRow {
                    index: i,
                    values: sweep.values(i),
                    outcome: covariant_app::scenario::RunOutcome::Converged,
                    final_error: Some(1e-4),
                    settling_time: Some(1.0),
                    saturated_fraction: None,
                    error: None,
                })
                .collect();
            let d = dir.join(format!("shard-{k}"));
            covariant_app::sweep::write_shard(&d, &header, shard, &rows).unwrap()
        })
        .collect();
    assert!(merge_with(&parts, Some(&header), SMALL).is_ok());
    let good = std::fs::read_to_string(&parts[0]).unwrap();
    let bad = dir.join("bad.json");
    let (tally, start) = (Tally::default(), std::time::Instant::now());
    runner()
        .run(&edits(), |e| {
            std::fs::write(&bad, mutate(&good, &e)).unwrap();
            let ok = merge_with(&[bad.clone(), parts[1].clone()], None, SMALL).is_ok();
            tally.add(ok, ok);
            Ok(())
        })
        .unwrap();
    tally.report("shard files", start);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Command lines: valid ones with an argument replaced, dropped, repeated or inserted, run as
/// the binary (commands that finish at once: dynamics, merge, refused simulations); the exit
/// code is 0, 1 or 2, within 60 s, with no panic.
#[test]
fn fuzz_command_lines() {
    let urdf = repo().join("mechanics/tests/data/pinocchio/spatial6.urdf");
    let u = urdf.to_str().unwrap().to_string();
    let lines: Vec<Vec<String>> = [
        vec![
            "dynamics",
            "--urdf",
            &u,
            "--q",
            "0.1,0.2,0.3,0.4,0.5,0.6",
            "--v",
            "0,0,0,0,0,0",
            "--tool",
            "link6@0,0,0.05",
            "--gravity",
            "0,0,-9.81",
        ],
        vec![
            "sweep",
            "merge",
            "/nonexistent/shard-0",
            "/nonexistent/shard-1",
            "--max-samples",
            "10",
        ],
        vec![
            "simulate",
            "/nonexistent/run.toml",
            "--out",
            "/nonexistent/out",
            "--max-steps",
            "5",
        ],
        vec![
            "sweep",
            "/nonexistent/s.toml",
            "--shard",
            "1/3",
            "--threads",
            "2",
            "--quiet",
        ],
    ]
    .iter()
    .map(|l| l.iter().map(|s| s.to_string()).collect())
    .collect();
    let tokens = [
        "-1", "0", "1e308", "nan", "--out", "--shard", "3/3", "0/0", "", "\u{1b}", "--help",
    ];
    let (tally, start) = (Tally::default(), std::time::Instant::now());
    runner()
        .run(
            &(0..lines.len(), 0u8..4, 0.0..1.0f64, 0..tokens.len()),
            |(i, kind, pos, t)| {
                let mut args = lines[i].clone();
                let at = ((pos * args.len() as f64) as usize).min(args.len() - 1);
                match kind {
                    0 => args[at] = tokens[t].to_string(),
                    1 => {
                        args.remove(at);
                    }
                    2 => args.insert(at, args[at].clone()),
                    _ => args.insert(at, tokens[t].to_string()),
                }
                // a mutation that turns the command into `reproduce` or a real sweep could run for
                // minutes: only the commands above, which end at once, are fuzzed
                let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_covariant"))
                    .args(&args)
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap();
                let start = std::time::Instant::now();
                let status = loop {
                    if let Some(s) = child.try_wait().unwrap() {
                        break s;
                    }
                    if start.elapsed() > std::time::Duration::from_secs(60) {
                        let _ = child.kill();
                        panic!("covariant {args:?} still running after 60 s");
                    }
                    std::thread::sleep(std::time::Duration::from_millis(5));
                };
                let mut err = String::new();
                use std::io::Read;
                let _ = child.stderr.take().unwrap().read_to_string(&mut err);
                prop_assert!(
                    matches!(status.code(), Some(0..=2)),
                    "covariant {:?}: {:?} {}",
                    args,
                    status,
                    err
                );
                prop_assert!(!err.contains("panicked"), "covariant {:?}: {}", args, err);
                tally.add(status.success(), status.success());
                Ok(())
            },
        )
        .unwrap();
    tally.report("command lines", start);
}
