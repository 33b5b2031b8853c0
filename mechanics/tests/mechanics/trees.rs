//! The kinematic trees of the Pinocchio fixtures (`tests/data/pinocchio-trees/README.md`):
//! `tree15` (two 7-joint arms on a torso yaw joint) and `tree12` (a quadruped, four 3-joint legs,
//! one knee prismatic), every state, against Pinocchio: the URDF import (q order and parent
//! array), `M`, `M⁻¹`, `g`, `C v`, forward dynamics (ABA) and inverse dynamics, the energies,
//! every tip frame's pose and Jacobians (the tips are rotated frames on fixed joints), and for
//! `tree12` the analytic `∂ₖM` and the Christoffel symbols of the first kind assembled from it.
//! Both sizes run: the run-time path (`DynamicLagrangian`) on both robots and the fixed-size
//! path (`Lagrangian::<12>`) on `tree12`.
//!
//! Tolerance: 1e-9 relative to the largest entry of each reference quantity, as for the serial
//! chains; `qdd` too, since the README asks for a tolerance relative to max |qdd|.

use super::{Worst, json_tree, read_tree, rel_err, vec1, vec2, vec3};
use covariant_geom::LeviCivita;
use covariant_mechanics::urdf::UrdfModel;
use covariant_mechanics::{DynamicLagrangian, Lagrangian, LinkState};
use nalgebra::{DMatrix, Matrix3, SVector, Vector3};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn flat2(v: &Value) -> Vec<f64> {
    vec2(v).concat()
}

fn rows(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect()
}

fn rows3(m: &Matrix3<f64>) -> Vec<f64> {
    (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect()
}

/// Imports `NAME.urdf` and checks the topology against `NAME.json`.
fn load(name: &str) -> (UrdfModel, Value) {
    let data = json_tree(&format!("{name}.json"));
    let model =
        UrdfModel::from_urdf_str(&read_tree(&format!("{name}.urdf"))).expect("URDF imports");
    let chain = &model.chain;
    assert_eq!(chain.base, "base_link");
    assert!(!chain.is_serial() && !chain.is_planar());
    let names: Vec<&str> = chain
        .links()
        .iter()
        .map(|l| l.joint.name.as_str())
        .collect();
    let want: Vec<&str> = data["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(names, want, "{name}: q order");
    let parents: Vec<Option<usize>> = data["parents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| usize::try_from(p.as_i64().unwrap()).ok())
        .collect();
    assert_eq!(chain.parents(), parents, "{name}: parent array");
    (model, data)
}

/// Checks every state of `name` on the run-time path, and returns the worst errors.
#[allow(clippy::needless_range_loop)] // index loops that read as the formulas they check
fn check_tree(name: &str) -> Worst {
    let (model, data) = load(name);
    let gravity = Vector3::from_column_slice(&vec1(&data["gravity"]));
    let sys = DynamicLagrangian::new(model.chain.clone(), gravity).unwrap();
    let chain = sys.chain();
    let n = chain.dof();
    let tips: Vec<&str> = data["tip_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    let mut worst = Worst::default();
    for s in data["states"].as_array().unwrap() {
        let ctx = format!("{name} state `{}`", s["label"].as_str().unwrap());
        let (q, v, tau) = (vec1(&s["q"]), vec1(&s["v"]), vec1(&s["tau"]));
        let mut check = |what: &str, got: &[f64], want: &[f64]| {
            worst.check(what, &ctx, rel_err(got, want), TOL)
        };
        super::dynamic::check_dynamics(&sys, s, &mut check);
        let m = sys.mass_matrix(&q).unwrap();
        check("Minv", &rows(&m.try_inverse().unwrap()), &flat2(&s["Minv"]));
        let aba = chain.forward_dynamics_aba(&q, &v, &tau, &gravity).unwrap();
        check("qdd (ABA)", aba.as_slice(), &vec1(&s["qdd"]));
        let mut links = vec![LinkState::zero(); n];
        chain.forward_kinematics(&q, &mut links);
        for tip in &tips {
            // the tip is a rotated frame on a fixed joint: its whole placement on its link
            let frame = model.frame(tip).expect("tip frame");
            let link = frame.link.expect("a tip moves");
            let pos = chain.point_position(&links, link, &frame.translation);
            let rot = links[link].rotation * frame.rotation;
            let (mut jv, mut jw) = (vec![0.0; 3 * n], vec![0.0; 3 * n]);
            chain.point_jacobian(&links, link, &frame.translation, &mut jv);
            chain.angular_jacobian(&links, link, &mut jw);
            let t = &s["tips"][*tip];
            check("tip pos", pos.as_slice(), &vec1(&t["pos"]));
            check("tip R", &rows3(&rot), &flat2(&t["R"]));
            check("tip Jv", &jv, &flat2(&t["Jv"]));
            check("tip Jw", &jw, &flat2(&t["Jw"]));
        }
        // The Christoffel symbols of the first kind: C(q, v) v = Σ Γₖᵢⱼ vᵢ vⱼ (Pinocchio's Cv),
        // and, where the fixture has the analytic ∂ₖM, each symbol from it.
        let gamma = sys.christoffel(&q).unwrap();
        let cv: Vec<f64> = (0..n)
            .map(|k| {
                let mut c = 0.0;
                for i in 0..n {
                    for j in 0..n {
                        c += gamma.first(k, i, j) * v[i] * v[j];
                    }
                }
                c
            })
            .collect();
        check("Gamma1 v v", &cv, &vec1(&s["Cv"]));
        if let Some(dm) = s.get("dM") {
            let dm = vec3(dm);
            let (dm_got_m, dm_got) = sys.mass_matrix_partials(&q).unwrap();
            check("M (partials pass)", &rows(&dm_got_m), &flat2(&s["M"]));
            let got: Vec<f64> = dm_got.iter().flat_map(rows).collect();
            check("dM", &got, &dm.concat().concat());
            // Γₖᵢⱼ = ½ (∂ᵢ Mⱼₖ + ∂ⱼ Mᵢₖ − ∂ₖ Mᵢⱼ), independently from Pinocchio's ∂M
            let mut want = Vec::new();
            let mut got = Vec::new();
            for k in 0..n {
                for i in 0..n {
                    for j in 0..n {
                        want.push(0.5 * (dm[i][j][k] + dm[j][i][k] - dm[k][i][j]));
                        got.push(gamma.first(k, i, j));
                    }
                }
            }
            check("Gamma1 (from dM)", &got, &want);
        }
    }
    worst.report(name);
    worst
}

#[test]
fn tree15_matches_pinocchio() {
    check_tree("tree15");
}

#[test]
fn tree12_matches_pinocchio() {
    check_tree("tree12");
}

/// The fixed-size path runs the same recursions on a tree: `Lagrangian::<12>` (register-sized
/// factorization, analytic `∂ₖM`, the Levi-Civita connection by automatic differentiation)
/// against the same fixture.
#[test]
fn tree12_fixed_size_matches_pinocchio() {
    let (model, data) = load("tree12");
    let gravity = Vector3::from_column_slice(&vec1(&data["gravity"]));
    let sys = Lagrangian::<12>::new(model.chain.clone(), gravity).unwrap();
    let sv = |x: &Value| SVector::<f64, 12>::from_column_slice(&vec1(x));
    for s in data["states"].as_array().unwrap() {
        let ctx = s["label"].as_str().unwrap();
        let (q, v, tau) = (sv(&s["q"]), sv(&s["v"]), sv(&s["tau"]));
        let m = DMatrix::from_column_slice(12, 12, sys.mass_matrix(&q).as_slice());
        assert!(rel_err(&rows(&m), &flat2(&s["M"])) < TOL, "{ctx}: M");
        let qdd = sys.forward_dynamics(&q, &v, &tau).unwrap();
        assert!(
            rel_err(qdd.as_slice(), &vec1(&s["qdd"])) < TOL,
            "{ctx}: qdd"
        );
        let cv = sys.coriolis_torque(&q, &v);
        assert!(rel_err(cv.as_slice(), &vec1(&s["Cv"])) < TOL, "{ctx}: Cv");
        let lc = LeviCivita::at(sys.metric(), &q).unwrap();
        let dm: Vec<f64> = lc
            .partials()
            .iter()
            .flat_map(|d| {
                DMatrix::from_column_slice(12, 12, d.as_slice())
                    .transpose()
                    .as_slice()
                    .to_vec()
            })
            .collect();
        let want: Vec<f64> = vec3(&s["dM"]).concat().concat();
        assert!(rel_err(&dm, &want) < TOL, "{ctx}: dM");
    }
}

/// The structure a tree implies, exactly: `Mᵢⱼ = 0` for joints on different branches, and a
/// tip Jacobian's column is zero for every joint off the tip's path.
#[test]
fn tree_structure_is_exact() {
    let (model, data) = load("tree15");
    let chain = &model.chain;
    let sys = DynamicLagrangian::new(chain.clone(), Vector3::zeros()).unwrap();
    let q = vec1(&data["states"][3]["q"]);
    let m = sys.mass_matrix(&q).unwrap();
    let n = chain.dof();
    for i in 0..n {
        for j in 0..n {
            let related = chain.supports(i, j) || chain.supports(j, i);
            assert_eq!(m[(i, j)] == 0.0, !related, "M[{i}][{j}]");
        }
    }
    // the left arm (joints 1..=7) and the right arm (8..=14) share only the torso joint 0
    assert!((1..=7).all(|i| chain.supports(0, i) && !chain.supports(8, i)));
    let gamma = sys.christoffel(&q).unwrap();
    for k in 0..n {
        for i in 0..n {
            for j in 0..n {
                if !(chain.supports(i, j) || chain.supports(j, i)) {
                    assert_eq!(gamma.first(k, i, j), 0.0, "Γ_{k}{i}{j}");
                }
            }
        }
    }
}
