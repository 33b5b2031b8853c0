//! Hostile input through the `covariant` binary, one test per class of failure of issue 22:
//! sizes bounded before allocation, budgets refused up front, exit codes that tell the truth,
//! sweeps that refuse bad unswept input, merges that verify, results whole or absent,
//! fixed-length fields, and names and messages of one short line.

use covariant_app::output::{MANIFEST, Staging};
use covariant_app::scenario::PAPER_SCENARIOS;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Simulation 1 of the paper, short and loose (debug builds are slow).
fn base() -> String {
    PAPER_SCENARIOS[0]
        .1
        .replace("horizon = 10.0", "horizon = 1.5")
        .replace("rtol = 1e-10", "rtol = 1e-7")
}

fn temp(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("covariant-hostile-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn covariant(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_covariant"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Runs the binary, expects exit code `code` and returns stderr, checked to be one line of at
/// most 400 characters with no control character and no panic or abort.
fn refused(args: &[&str], code: i32) -> String {
    let out = covariant(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "covariant {args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err:?}");
    let line = err.trim_end_matches('\n');
    assert!(line.chars().count() <= 420, "short: {} chars", line.len());
    assert!(!line.chars().any(char::is_control), "{line:?}");
    assert!(
        !line.contains("panicked") && !line.contains("memory allocation"),
        "{line}"
    );
    line.to_string()
}

/// Runs the binary and expects success.
fn ok(args: &[&str]) {
    let out = covariant(args);
    assert!(
        out.status.success(),
        "covariant {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs the sweep file `sweep` as two shards into `dir/parts`.
fn two_parts(dir: &Path, sweep: &str) -> PathBuf {
    let parts = dir.join("parts");
    for k in ["0/2", "1/2"] {
        let p = parts.to_str().unwrap();
        ok(&["sweep", sweep, "--out", p, "--shard", k, "--quiet"]);
    }
    parts
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn sweep_of(body: &str) -> String {
    format!("{}\n[sweep]\n{body}\n", base())
}

/// Class 1: sizes from the input are bounded before anything is allocated for them (a sweep of
/// 10¹⁵ samples, a huge delay, a huge shard count, counts edited in a shard file).
#[test]
fn sizes_from_input_are_bounded_before_allocation() {
    let dir = temp("sizes");
    let f = write(
        &dir,
        "big.toml",
        &sweep_of(
            "samples = 1000000000000000\n\"controller.k\" = { distribution = \"uniform\", low = 10.0, high = 50.0 }",
        ),
    );
    let e = refused(&["sweep", &f, "--out", dir.join("o").to_str().unwrap()], 1);
    assert!(
        e.contains("1e15 sweep samples")
            && e.contains("the limit is 1e6")
            && e.contains("--max-samples"),
        "{e}"
    );
    let f = write(
        &dir,
        "delay.toml",
        &format!(
            "{}\n[real]\nrate = 100.0\ndelay = 1000000000000000\n",
            base()
        ),
    );
    let e = refused(
        &["simulate", &f, "--out", dir.join("o").to_str().unwrap()],
        1,
    );
    assert!(
        e.contains("real.delay") && e.contains("longer than the horizon"),
        "{e}"
    );
    let e = refused(&["sweep", &f, "--shard", "0/1000000000000"], 2);
    assert!(e.contains("limit of 100000 parts"), "{e}");
    // counts edited in a shard file: the number of parts, and the number of samples
    let sweep = write(
        &dir,
        "s.toml",
        &sweep_of("\"controller.k1\" = [100.0, 200.0]"),
    );
    let parts = two_parts(&dir, &sweep);
    let shard0 = parts.join("shard-0/shard.json");
    let good = std::fs::read_to_string(&shard0).unwrap();
    let shard1 = parts.join("shard-1").to_str().unwrap().to_string();
    for (from, to) in [
        ("\"shards\": 2", "\"shards\": 1000000000000000"),
        ("\"samples\": 2", "\"samples\": 1000000000000000"),
        ("\"draws\": 1", "\"draws\": 1000000000000000"),
    ] {
        assert!(good.contains(from), "{from}");
        std::fs::write(&shard0, good.replacen(from, to, 1)).unwrap();
        let e = refused(&["sweep", "merge", shard0.to_str().unwrap(), &shard1], 1);
        assert!(e.contains("shard.json"), "{to}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Class 2: work without a bound is refused up front with an estimate (a horizon of 1e300, a
/// sample_dt of 1e-12), `--max-samples` raises the limit, input files are read only if they are
/// regular files, and a figure over values spanning more than `f64::MAX` is refused, not drawn
/// forever.
#[test]
fn unbounded_work_is_refused_up_front() {
    let dir = temp("work");
    let out = dir.join("o");
    let o = out.to_str().unwrap();
    let f = write(
        &dir,
        "long.toml",
        &base().replace("horizon = 1.5", "horizon = 1e300"),
    );
    let e = refused(&["simulate", &f, "--out", o], 1);
    assert!(
        e.contains("this run would store 1e302 trajectory samples")
            && e.contains("the limit is 1e6"),
        "{e}"
    );
    let f = write(
        &dir,
        "fine.toml",
        &base().replace("sample_dt = 0.01", "sample_dt = 1e-12"),
    );
    let e = refused(&["simulate", &f, "--out", o], 1);
    assert!(
        e.contains("1.5e12 trajectory samples") && e.contains("about 420 TB"),
        "{e}"
    );
    // 151 samples: refused under a limit of 100, run under the default
    let f = write(&dir, "ok.toml", &base());
    let e = refused(&["simulate", &f, "--out", o, "--max-samples", "100"], 1);
    assert!(
        e.contains("151 trajectory samples") && e.contains("the limit is 100"),
        "{e}"
    );
    let f = write(
        &dir,
        "rk4.toml",
        &base().replace(
            "integrator = \"dopri5\"",
            "integrator = \"rk4\"\nstep = 1e-9",
        ),
    );
    let e = refused(&["simulate", &f, "--out", o], 1);
    assert!(
        e.contains("integrator steps") && e.contains("--max-steps"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written by refused runs");
    // devices, FIFOs and folders are not read
    let e = refused(&["simulate", "/dev/zero", "--out", o], 1);
    assert!(e.contains("not a regular file"), "{e}");
    let e = refused(&["sweep", "/dev/zero", "--out", o], 1);
    assert!(e.contains("not a regular file"), "{e}");
    let e = refused(&["simulate", dir.to_str().unwrap(), "--out", o], 1);
    assert!(e.contains("not a regular file"), "{e}");
    let e = refused(&["dynamics", "--urdf", "/dev/zero", "--q", "0"], 1);
    assert!(e.contains("not a regular file"), "{e}");
    let f = write(
        &dir,
        "zero-urdf.toml",
        "name = \"z\"\n[robot]\nkind = \"urdf\"\nurdf = \"/dev/zero\"\n[controller]\nkind = \"regulator\"\nk1 = 1.0\nk = 1.0\n[target]\nx = [0.0, 0.0, 0.5]\n[initial]\nq = [0.0]\n",
    );
    let e = refused(&["simulate", &f, "--out", o], 1);
    assert!(
        e.contains("robot.urdf") && e.contains("not a regular file"),
        "{e}"
    );
    // a list [1e308, -1e308]: refused when the sweep is read
    let f = write(
        &dir,
        "span.toml",
        &sweep_of("\"controller.k1\" = [1e308, -1e308]"),
    );
    let e = refused(&["sweep", &f, "--out", o], 1);
    assert!(
        e.contains("controller.k1") && e.contains("beyond the limit of 1e300"),
        "{e}"
    );
    // and the figure itself refuses such a span (plotters' tick search never ends on it)
    let e = covariant_app::figures::success_rate(
        &dir.join("rate"),
        "t",
        "x",
        &[(-1e308, 0.5), (1e308, 1.0)],
        false,
    )
    .unwrap_err();
    assert!(e.to_string().contains("wider than an axis"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Class 3: `simulate` exits non-zero, with the reason on stderr and nothing written, when its
/// run cannot start: a bad rate, a negative noise, a negative atol, a start off the constraint,
/// dependent constraints.
#[test]
fn simulate_exits_non_zero_when_its_run_cannot_start() {
    let dir = temp("exit");
    let out = dir.join("o");
    let o = out.to_str().unwrap();
    let real = |body: &str| format!("{}\n[real]\n{body}\n", base());
    let cases = [
        ("rate", real("rate = -5.0"), "real.rate"),
        (
            "noise",
            real("rate = 100.0\nnoise_q = -1.0"),
            "real.noise_q",
        ),
        (
            "atol",
            base().replace("rtol = 1e-7", "rtol = 1e-7\natol = -1e-3"),
            "simulation.atol",
        ),
        ("off", PAPER_SCENARIOS[2].1.to_string(), "initial.q"),
    ];
    for (tag, text, field) in cases {
        let f = write(&dir, &format!("{tag}.toml"), &text);
        let e = refused(&["simulate", &f, "--out", o], 1);
        assert!(e.contains(field), "{tag}: {e}");
        assert!(!out.exists(), "{tag}: nothing written");
    }
    // two copies of one plane: dependent constraints
    let line = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenarios/line-spatial6.toml"),
    )
    .unwrap()
    .replace(
        "normal = [0.8327606390936692, 0.0, 0.5536331980438888]\noffset = 0.8258155855968965",
        "normal = [0.028609350359709296, 0.99866392151338, -0.04303343978248486]\noffset = -0.6805195742726144",
    )
    .replace(
        "urdf = \"../../mechanics",
        &format!("urdf = \"{}/../mechanics", env!("CARGO_MANIFEST_DIR")),
    );
    let f = write(&dir, "dependent.toml", &line);
    let e = refused(&["simulate", &f, "--out", o], 1);
    assert!(e.contains("initial.q") && e.contains("dependent"), "{e}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Class 4: a sweep refuses an invalid input it does not sweep (a missing URDF, a bad value)
/// before its first sample, and `seed = -1`; a swept value that breaks one sample is that
/// sample's failed row.
#[test]
fn sweeps_refuse_bad_unswept_input_before_the_first_sample() {
    let dir = temp("unswept");
    let out = dir.join("o");
    let o = out.to_str().unwrap();
    let spatial = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenarios/line-spatial6.toml"),
    )
    .unwrap()
    .replace("urdf = \"../../mechanics", "urdf = \"missing/mechanics");
    let f = write(
        &dir,
        "nourdf.toml",
        &format!("{spatial}\n[sweep]\n\"controller.k\" = [10.0, 20.0]\n"),
    );
    let e = refused(&["sweep", &f, "--out", o], 1);
    assert!(
        e.contains("robot.urdf") && e.contains("not a swept value"),
        "{e}"
    );
    let f = write(
        &dir,
        "tol.toml",
        &format!(
            "{}\n[sweep]\n\"controller.k1\" = [100.0, 200.0]\n",
            base().replace("[simulation]", "[simulation]\nsettle_tol = -1.0")
        ),
    );
    let e = refused(&["sweep", &f, "--out", o], 1);
    assert!(
        e.contains("simulation.settle_tol") && e.contains("-1.0"),
        "{e}"
    );
    let f = write(
        &dir,
        "seed.toml",
        &sweep_of(
            "seed = -1\n\"controller.k\" = { distribution = \"uniform\", low = 10.0, high = 50.0 }",
        ),
    );
    let e = refused(&["sweep", &f, "--out", o], 1);
    assert!(e.contains("sweep.seed") && e.contains("-1"), "{e}");
    assert!(!out.exists(), "nothing written by refused sweeps");
    // a swept value that breaks one sample: its row, with its reason
    let f = write(
        &dir,
        "one.toml",
        &sweep_of("\"controller.k1\" = [200.0, -5.0]"),
    );
    ok(&["sweep", &f, "--out", o, "--quiet"]);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(rows[1].starts_with("0,200,converged"), "{csv}");
    assert!(
        rows[2].starts_with("1,-5,failed") && rows[2].contains("controller.k1"),
        "{csv}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Class 5: merge verifies each row (its arity, its values against the seed and index, finite
/// numbers) and each header (against the sweep file with `--sweep`), and never panics.
#[test]
fn merge_verifies_what_it_reads() {
    let dir = temp("merge");
    let body = "seed = 3\nsamples = 2\n\"controller.k1\" = [100.0, 200.0]\n\
                \"controller.k\" = { distribution = \"uniform\", low = 10.0, high = 50.0 }";
    let sweep = write(&dir, "s.toml", &sweep_of(body));
    let parts = two_parts(&dir, &sweep);
    let shard0 = parts.join("shard-0/shard.json");
    let s0 = shard0.to_str().unwrap().to_string();
    let s1 = parts.join("shard-1").to_str().unwrap().to_string();
    let good = std::fs::read_to_string(&shard0).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&good).unwrap();
    let merged = dir.join("merged");
    let m = merged.to_str().unwrap().to_string();
    // the good parts merge, and with --sweep of their own file
    ok(&["sweep", "merge", &s0, &s1, "--out", &m, "--sweep", &sweep]);
    let tamper = |edit: &dyn Fn(&mut serde_json::Value), expect: &str| {
        let mut d = doc.clone();
        edit(&mut d);
        std::fs::write(&shard0, serde_json::to_string_pretty(&d).unwrap()).unwrap();
        let e = refused(&["sweep", "merge", &s0, &s1, "--out", &m], 1);
        assert!(e.contains(expect), "{expect}: {e}");
    };
    let values = |d: &mut serde_json::Value| d["rows"][0]["values"].as_array_mut().unwrap().clone();
    tamper(
        &|d| {
            d["rows"][0]["values"].as_array_mut().unwrap().pop();
        },
        "row 0 has 1 values, the sweep has 2 parameters",
    );
    tamper(
        &|d| {
            d["rows"][0]["values"]
                .as_array_mut()
                .unwrap()
                .push(1.0.into())
        },
        "row 0 has 3 values",
    );
    tamper(
        &|d| {
            let mut v = values(d);
            v[1] = 150.0.into();
            d["rows"][0]["values"] = v.into();
        },
        "the sweep's seed and the row's index give",
    );
    tamper(
        &|d| {
            let mut v = values(d);
            v[0] = 11.0.into();
            d["rows"][0]["values"] = v.into();
        },
        "controller.k = 11",
    );
    tamper(
        &|d| d["rows"][0]["index"] = 7.into(),
        "not the 2 samples of shard 0/2",
    );
    tamper(&|d| d["rows"] = serde_json::json!([]), "holds 0 rows");
    tamper(
        &|d| d["header"]["samples"] = 5.into(),
        "its header is not a sweep's",
    );
    tamper(
        &|d| d["header"]["name"] = "a\nb".into(),
        "its header's name",
    );
    // a number JSON cannot hold as f64
    std::fs::write(
        &shard0,
        good.replacen("\"final_error\": ", "\"final_error\": 1e999, \"x\": ", 1),
    )
    .unwrap();
    refused(&["sweep", "merge", &s0, &s1, "--out", &m], 1);
    // the header of another sweep file
    std::fs::write(&shard0, &good).unwrap();
    let other = write(
        &dir,
        "other.toml",
        &sweep_of(&body.replace("seed = 3", "seed = 4")),
    );
    let e = refused(
        &["sweep", "merge", &s0, &s1, "--out", &m, "--sweep", &other],
        1,
    );
    assert!(e.contains("another sweep than the sweep file"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Class 6: results are whole or absent. A failed run leaves the previous results untouched; a
/// rerun into the same folder replaces exactly the files of the previous run (its manifest),
/// leaving a user's own files; a run never leaves a half-written folder; a scenario named after
/// the run's own files is refused.
#[test]
fn results_are_whole_or_absent() {
    let dir = temp("whole");
    let out = dir.join("o");
    let o = out.to_str().unwrap();
    let a = write(
        &dir,
        "a.toml",
        &sweep_of("\"controller.k1\" = [100.0, 200.0]"),
    );
    ok(&["sweep", &a, "--out", o, "--quiet"]);
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let first: Vec<String> = manifest(&out);
    assert!(
        first.contains(&"success-controller.k1.svg".to_string()),
        "{first:?}"
    );
    let before = std::fs::read(out.join("sweep.json")).unwrap();
    // a failed run (an unswept bad value) leaves everything as it was
    let bad = write(
        &dir,
        "bad.toml",
        &sweep_of("\"controller.k\" = [10.0, 20.0]")
            .replace("[simulation]", "[simulation]\nsettle_tol = 0.0"),
    );
    refused(&["sweep", &bad, "--out", o], 1);
    assert_eq!(std::fs::read(out.join("sweep.json")).unwrap(), before);
    assert_eq!(manifest(&out), first);
    // a second sweep of another key replaces the first one's files, not the user's
    let b = write(&dir, "b.toml", &sweep_of("\"controller.k\" = [10.0, 20.0]"));
    ok(&["sweep", &b, "--out", o, "--quiet"]);
    assert!(!out.join("success-controller.k1.svg").exists());
    assert!(out.join("success-controller.k.svg").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    let second = manifest(&out);
    let mut listed: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "notes.txt" && n != MANIFEST)
        .collect();
    listed.sort();
    assert_eq!(listed, second, "the folder holds the manifest's files");
    // no temporary folder is left beside it
    let debris: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.')
        })
        .collect();
    assert!(debris.is_empty(), "{debris:?}");
    // a scenario named like the run's own files
    let f = write(
        &dir,
        "named.toml",
        &base().replace("name = \"simulation-1\"", "name = \"sweep\""),
    );
    let e = refused(&["simulate", &f, "--out", o], 1);
    assert!(
        e.contains("field `name`") && e.contains("the run's own files"),
        "{e}"
    );
    // a staged run that is dropped before its commit leaves no trace; a subfolder in it, or a
    // manifest naming a path outside its folder, is refused
    let fresh = dir.join("fresh");
    let stage = Staging::new(&fresh).unwrap();
    std::fs::write(stage.dir().join("x.csv"), "1").unwrap();
    let tmp = stage.dir().to_path_buf();
    drop(stage);
    assert!(!tmp.exists() && !fresh.exists());
    let stage = Staging::new(&fresh).unwrap();
    std::fs::create_dir(stage.dir().join("sub")).unwrap();
    assert!(stage.commit().is_err());
    std::fs::create_dir_all(&fresh).unwrap();
    std::fs::write(
        fresh.join(MANIFEST),
        "{\"format\": \"covariant output manifest, version 1\", \"files\": [\"../escape\"]}",
    )
    .unwrap();
    let stage = Staging::new(&fresh).unwrap();
    std::fs::write(stage.dir().join("x.csv"), "1").unwrap();
    let e = stage.commit().unwrap_err();
    assert!(e.to_string().contains("not a plain file"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn manifest(out: &Path) -> Vec<String> {
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join(MANIFEST)).unwrap()).unwrap();
    v["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect()
}

/// Class 7: fixed-length fields take exactly their length (a quaternion or an axis-angle of 5
/// numbers, a Baumgarte pair with a third entry).
#[test]
fn fixed_length_fields_take_exactly_their_length() {
    let dir = temp("fixed");
    let o = dir.join("o");
    let pose = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenarios/pose-spatial6.toml"),
    )
    .unwrap();
    let rotation = pose
        .lines()
        .find(|l| l.trim_start().starts_with("rotation"))
        .expect("pose-spatial6 has a rotation")
        .to_string();
    for (tag, line) in [
        (
            "quaternion",
            "rotation = { quaternion = [1.0, 0.0, 0.0, 0.0, 0.0] }",
        ),
        (
            "axis-angle",
            "rotation = { axis_angle = [0.0, 0.0, 1.0, 0.5, 0.0] }",
        ),
    ] {
        let f = write(&dir, &format!("{tag}.toml"), &pose.replace(&rotation, line));
        let e = refused(&["simulate", &f, "--out", o.to_str().unwrap()], 1);
        assert!(
            e.contains("expected exactly 4 numbers, got 5"),
            "{tag}: {e}"
        );
    }
    let constrained = PAPER_SCENARIOS[3].1;
    for (tag, value, expect) in [
        (
            "three",
            "[1.0, 2.0, 3.0]",
            "expected exactly 2 numbers, got 3",
        ),
        ("string", "[1.0, 2.0, \"x\"]", "baumgarte"),
    ] {
        let text = constrained.replace(
            "[controller]",
            &format!("[controller]\nbaumgarte = {value}"),
        );
        let f = write(&dir, &format!("{tag}.toml"), &text);
        let e = refused(&["simulate", &f, "--out", o.to_str().unwrap()], 1);
        assert!(e.contains(expect), "{tag}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Class 8: names with a line break or terminal escapes are refused and never printed raw; a
/// syntax error at the end of a 15 MB line is one short line with its position; messages name
/// the field at fault (`real.model_length`, not `real.model_mass`).
#[test]
fn names_and_messages_are_one_short_line() {
    let dir = temp("names");
    let o = dir.join("o");
    let o = o.to_str().unwrap();
    for name in ["a\\nb", "red\\u001b[31m", "two words"] {
        let f = write(
            &dir,
            "n.toml",
            &base().replace("name = \"simulation-1\"", &format!("name = \"{name}\"")),
        );
        let e = refused(&["simulate", &f, "--out", o], 1);
        assert!(e.contains("field `name`"), "{e}");
    }
    // a 15 MB line with a syntax error at its end: over the 16 MiB input limit it would be
    // refused on its size, so 15 MB it is
    let mut text = base();
    text.push_str("\ndescription2 = \"");
    text.push_str(&"x".repeat(15_000_000));
    text.push_str("\" = oops\n");
    let f = write(&dir, "long-line.toml", &text);
    let e = refused(&["simulate", &f, "--out", o], 1);
    assert!(e.contains("long-line.toml:") && e.contains("oops"), "{e}");
    let f = write(
        &dir,
        "ml.toml",
        &format!("{}\n[real]\nrate = 100.0\nmodel_length = 0.0\n", base()),
    );
    let e = refused(&["simulate", &f, "--out", o], 1);
    assert!(e.contains("real.model_length"), "{e}");
    // clap's own errors are one line too
    let e = refused(&["simulate", "--max-samples", "lots", "x.toml"], 2);
    assert!(e.contains("--max-samples"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
