//! The `covariant dynamics` command line against the Pinocchio fixture of spatial6, and its
//! error handling (non-zero exit, one line on stderr).

use crate::fixture_io::{Worst, data_dir, json, json_tree, rel_err, tree_dir, vec1, vec2, vec3};
use crate::long_chain::long_chain_urdf;
use serde_json::Value;
use std::process::{Command, Output};

const TOL: f64 = 1e-9;

fn covariant(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_covariant"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn csv(x: &[f64]) -> String {
    x.iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(",")
}

fn flat2(v: &Value) -> Vec<f64> {
    vec2(v).concat()
}

#[test]
fn dynamics_matches_pinocchio_on_spatial6() {
    let data = json("spatial6.json");
    let params = json("spatial6.params.json");
    let urdf = data_dir().join("spatial6.urdf");
    let tip = format!("link6@{}", csv(&vec1(&params["tip"]["xyz"])));
    let mut worst = Worst::default();
    for s in data["states"].as_array().unwrap().iter().take(3) {
        let ctx = format!("spatial6 state `{}` (cli)", s["label"].as_str().unwrap());
        let (q, v, tau) = (
            csv(&vec1(&s["q"])),
            csv(&vec1(&s["v"])),
            csv(&vec1(&s["tau"])),
        );
        let out = covariant(&[
            "dynamics",
            "--urdf",
            urdf.to_str().unwrap(),
            &format!("--q={q}"),
            "--v",
            &v,
            "--tau",
            &tau,
            "--gravity",
            "0,0,-9.81",
            "--tool",
            &tip,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8(out.stdout).unwrap();
        assert_eq!(
            stdout.trim().lines().count(),
            1,
            "one JSON object on one line"
        );
        let got: Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(got["dof"], 6);
        assert_eq!(vec1(&got["q"]), vec1(&s["q"]));
        let mut check =
            |what: &str, a: &[f64], b: &[f64]| worst.check(what, &ctx, rel_err(a, b), TOL);
        check("M", &flat2(&got["mass_matrix"]), &flat2(&s["M"]));
        check("g", &vec1(&got["gravity_torque"]), &vec1(&s["g"]));
        check("Cv", &vec1(&got["coriolis_torque"]), &vec1(&s["Cv"]));
        check("qdd", &vec1(&got["forward_dynamics"]), &vec1(&s["qdd"]));
        check(
            "tip_pos",
            &vec1(&got["tool_position"]),
            &vec1(&s["tip_pos"]),
        );
        check(
            "tip_Jv",
            &flat2(&got["tool_jacobian"]),
            &flat2(&s["tip_Jv"]),
        );
        // christoffel[k][i][j] = Γᵏᵢⱼ = Gamma2[k][i][j]
        check(
            "Gamma2",
            &vec3(&got["christoffel"]).concat().concat(),
            &vec3(&s["Gamma2"]).concat().concat(),
        );
    }
    worst.report("spatial6 (cli)");
}

#[test]
fn dynamics_defaults_and_merged_tool_frames() {
    let data = json("spatial6.json");
    let s = &data["states"][1];
    let urdf = data_dir().join("spatial6.urdf");
    let q = format!("--q={}", csv(&vec1(&s["q"])));
    let run = |extra: &[&str]| -> Value {
        let mut args = vec!["dynamics", "--urdf", urdf.to_str().unwrap(), &q];
        args.extend_from_slice(extra);
        let out = covariant(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    // defaults: v = tau = 0, gravity (0, 0, −9.81), tool at the last link's origin
    let got = run(&[]);
    assert_eq!(vec1(&got["v"]), vec![0.0; 6]);
    assert_eq!(vec1(&got["tau"]), vec![0.0; 6]);
    assert!(rel_err(&vec1(&got["gravity_torque"]), &vec1(&s["g"])) < TOL);
    assert!(rel_err(&vec1(&got["coriolis_torque"]), &[0.0; 6]) < 1e-15);
    assert!(rel_err(&vec1(&got["tool_position"]), &vec1(&s["ee_pos"])) < TOL);
    assert!(rel_err(&flat2(&got["tool_jacobian"]), &flat2(&s["ee_Jv"])) < TOL);
    // the `tip` link, merged into link6 by its fixed joint, is still addressable
    let tip = run(&["--tool", "tip"]);
    assert!(rel_err(&vec1(&tip["tool_position"]), &vec1(&s["tip_pos"])) < TOL);
    assert!(rel_err(&flat2(&tip["tool_jacobian"]), &flat2(&s["tip_Jv"])) < TOL);
    // a point on the base does not move
    let base = run(&["--tool", "base_link@1,2,3"]);
    assert_eq!(vec1(&base["tool_position"]), vec![1.0, 2.0, 3.0]);
    assert_eq!(flat2(&base["tool_jacobian"]), vec![0.0; 18]);
    // zero gravity
    let free = run(&["--gravity", "0,0,0"]);
    assert_eq!(vec1(&free["gravity_torque"]), vec![0.0; 6]);
}

/// `covariant dynamics` on a kinematic tree: Pinocchio's `tree15` (two arms on a torso) at every
/// fixture state, with the tool at each rotated tip frame.
#[test]
fn dynamics_of_a_tree_matches_pinocchio() {
    let data = json_tree("tree15.json");
    let urdf = tree_dir().join("tree15.urdf");
    for s in data["states"].as_array().unwrap() {
        for tip in ["left_tip", "right_tip"] {
            let (q, v, tau) = (
                csv(&vec1(&s["q"])),
                csv(&vec1(&s["v"])),
                csv(&vec1(&s["tau"])),
            );
            let args = [
                "dynamics",
                "--urdf",
                urdf.to_str().unwrap(),
                &format!("--q={q}"),
                &format!("--v={v}"),
                &format!("--tau={tau}"),
                "--tool",
                tip,
            ];
            let out = covariant(&args);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let got: Value = serde_json::from_slice(&out.stdout).unwrap();
            let t = &s["tips"][tip];
            assert!(rel_err(&flat2(&got["mass_matrix"]), &flat2(&s["M"])) < TOL);
            assert!(rel_err(&vec1(&got["gravity_torque"]), &vec1(&s["g"])) < TOL);
            assert!(rel_err(&vec1(&got["coriolis_torque"]), &vec1(&s["Cv"])) < TOL);
            assert!(rel_err(&vec1(&got["forward_dynamics"]), &vec1(&s["qdd"])) < TOL);
            assert!(rel_err(&vec1(&got["tool_position"]), &vec1(&t["pos"])) < TOL);
            assert!(rel_err(&flat2(&got["tool_jacobian"]), &flat2(&t["Jv"])) < TOL);
        }
    }
}

#[test]
fn dynamics_errors_are_one_line_with_nonzero_exit() {
    let urdf = data_dir().join("spatial6.urdf");
    let urdf = urdf.to_str().unwrap();
    let bad_file = data_dir().join("README.md");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["dynamics", "--urdf", urdf, "--q", "0,0,0"],
            "expected 6",
        ),
        (
            vec!["dynamics", "--urdf", urdf, "--q", "0,0,0,0,0,x"],
            "`x`",
        ),
        (
            vec![
                "dynamics",
                "--urdf",
                urdf,
                "--q",
                "0,0,0,0,0,0",
                "--v",
                "1,2",
            ],
            "--v",
        ),
        (
            vec![
                "dynamics",
                "--urdf",
                urdf,
                "--q",
                "0,0,0,0,0,0",
                "--tau",
                "1,2,3,4,5,6,7",
            ],
            "--tau",
        ),
        (
            vec![
                "dynamics",
                "--urdf",
                urdf,
                "--q",
                "0,0,0,0,0,0",
                "--gravity",
                "0,-9.81",
            ],
            "3",
        ),
        (
            vec![
                "dynamics",
                "--urdf",
                urdf,
                "--q",
                "0,0,0,0,0,0",
                "--tool",
                "gripper",
            ],
            "`gripper`",
        ),
        (
            vec![
                "dynamics",
                "--urdf",
                urdf,
                "--q",
                "0,0,0,0,0,0",
                "--tool",
                "tip@1,2",
            ],
            "tool",
        ),
        (
            vec!["dynamics", "--urdf", "/nonexistent/robot.urdf", "--q", "0"],
            "/nonexistent/robot.urdf",
        ),
        (
            vec!["dynamics", "--urdf", bad_file.to_str().unwrap(), "--q", "0"],
            "XML",
        ),
        (vec!["dynamics", "--q", "0"], "--urdf"),
        (vec!["dynamics", "--urdf", urdf], "--q"),
        (vec!["no-such-command"], "no-such-command"),
    ];
    for (args, needle) in cases {
        let out = covariant(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(out.stdout.is_empty(), "{args:?} printed to stdout");
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.contains(needle),
            "{args:?}: `{needle}` not in {stderr}"
        );
    }
}

fn keys_of(v: &Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

fn sorted(keys: &[&str]) -> Vec<String> {
    let mut k: Vec<String> = keys.iter().map(|s| s.to_string()).collect();
    k.sort();
    k
}

/// `--keys` prints only the keys asked for, with the values of the full output (here against
/// Pinocchio's on the largest fixture chain, 20 joints).
#[test]
fn dynamics_keys_select_the_output() {
    let data = json("spatial20.json");
    let s = &data["states"][1];
    let urdf = data_dir().join("spatial20.urdf");
    let (q, v, tau) = (
        csv(&vec1(&s["q"])),
        csv(&vec1(&s["v"])),
        csv(&vec1(&s["tau"])),
    );
    let out = covariant(&[
        "dynamics",
        "--urdf",
        urdf.to_str().unwrap(),
        &format!("--q={q}"),
        &format!("--v={v}"),
        &format!("--tau={tau}"),
        "--keys",
        "mass_matrix,forward_dynamics",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        keys_of(&got),
        sorted(&["dof", "q", "v", "tau", "mass_matrix", "forward_dynamics"])
    );
    assert!(rel_err(&flat2(&got["mass_matrix"]), &flat2(&s["M"])) < TOL);
    assert!(rel_err(&vec1(&got["forward_dynamics"]), &vec1(&s["qdd"])) < TOL);
    // 20 joints: the default is every key, Christoffel symbols included
    let out = covariant(&[
        "dynamics",
        "--urdf",
        urdf.to_str().unwrap(),
        &format!("--q={q}"),
    ]);
    let all: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(vec3(&all["christoffel"]).len(), 20);
    assert_eq!(keys_of(&all).len(), 11);
}

/// On a chain above 32 joints the default leaves out the n³ Christoffel numbers; naming them
/// brings them back. The selected keys still satisfy M q̈ + C v + g = τ (forward dynamics
/// against CRBA and RNEA).
#[test]
fn dynamics_long_chain_default_keys_and_identity() {
    let n = 40;
    let dir = std::env::temp_dir().join(format!("covariant-cli-long-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = dir.join("long40.urdf");
    std::fs::write(&urdf, long_chain_urdf(n)).unwrap();
    let urdf = urdf.to_str().unwrap();
    let q: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 0.7).sin()).collect();
    let v: Vec<f64> = (0..n).map(|i| 0.2 * ((i as f64) * 1.3).cos()).collect();
    let tau: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64 % 5.0 - 2.0)).collect();
    let (qs, vs, ts) = (
        format!("--q={}", csv(&q)),
        format!("--v={}", csv(&v)),
        format!("--tau={}", csv(&tau)),
    );
    let run = |extra: &[&str]| -> Value {
        let mut args = vec!["dynamics", "--urdf", urdf, &qs, &vs, &ts];
        args.extend_from_slice(extra);
        let out = covariant(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let default = run(&[]);
    assert!(default.get("christoffel").is_none());
    assert_eq!(keys_of(&default).len(), 10);
    let m = vec2(&default["mass_matrix"]);
    let (qdd, cv, g) = (
        vec1(&default["forward_dynamics"]),
        vec1(&default["coriolis_torque"]),
        vec1(&default["gravity_torque"]),
    );
    let lhs: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| m[i][j] * qdd[j]).sum::<f64>() + cv[i] + g[i])
        .collect();
    assert!(rel_err(&lhs, &tau) < 1e-9, "{}", rel_err(&lhs, &tau));
    let gamma = run(&["--keys", "christoffel"]);
    assert_eq!(
        keys_of(&gamma),
        sorted(&["dof", "q", "v", "tau", "christoffel"])
    );
    let c = vec3(&gamma["christoffel"]);
    assert_eq!((c.len(), c[0].len(), c[0][0].len()), (n, n, n));
    let all = run(&["--keys", "all"]);
    assert_eq!(keys_of(&all).len(), 11);
    // an unknown key is a usage error listing the known ones
    let out = covariant(&[
        "dynamics",
        "--urdf",
        urdf,
        &qs,
        "--keys",
        "mass,christoffel",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("mass") && stderr.contains("mass_matrix"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
