//! The `covariant dynamics` command line against the Pinocchio fixture of spatial6, and its
//! error handling (non-zero exit, one line on stderr).

use crate::fixture_io::{Worst, data_dir, json, rel_err, vec1, vec2, vec3};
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
