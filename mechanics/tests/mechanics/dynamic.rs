//! The run-time-sized path (`DynamicLagrangian`, what the command line uses) against the
//! Pinocchio fixtures, and against the fixed-size path where the fixture has no Christoffel
//! symbols (spatial20). `check_robot` is shared with the fixture suite's long chains.

use super::{Worst, json, num, read, rel_err, vec1, vec2, vec3};
use covariant_geom::LeviCivita;
use covariant_mechanics::Lagrangian;
use covariant_mechanics::dynamic::DynamicLagrangian;
use covariant_mechanics::urdf::UrdfModel;
use nalgebra::{DMatrix, SVector, Vector3};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn rows(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect()
}

/// The joint-space quantities of one fixture state (serial or tree fixture: the same keys) on
/// the run-time path: `M`, `g`, `C v`, forward and inverse dynamics, both energies.
pub(super) fn check_dynamics(
    sys: &DynamicLagrangian,
    s: &Value,
    check: &mut impl FnMut(&str, &[f64], &[f64]),
) {
    let (q, v, tau) = (vec1(&s["q"]), vec1(&s["v"]), vec1(&s["tau"]));
    check(
        "M",
        &rows(&sys.mass_matrix(&q).unwrap()),
        &vec2(&s["M"]).concat(),
    );
    check(
        "g",
        sys.gravity_torque(&q).unwrap().as_slice(),
        &vec1(&s["g"]),
    );
    check(
        "Cv",
        sys.coriolis_torque(&q, &v).unwrap().as_slice(),
        &vec1(&s["Cv"]),
    );
    check(
        "qdd",
        sys.forward_dynamics(&q, &v, &tau).unwrap().as_slice(),
        &vec1(&s["qdd"]),
    );
    let id = sys.inverse_dynamics(&q, &v, &vec1(&s["qdd"])).unwrap();
    check("tau (inverse dynamics)", id.as_slice(), &tau);
    check(
        "kinetic",
        &[sys.kinetic_energy(&q, &v).unwrap()],
        &[num(&s["kinetic"])],
    );
    check(
        "potential",
        &[sys.potential(&q).unwrap()],
        &[num(&s["potential"])],
    );
}

pub(super) fn check_robot(name: &str) {
    let model = UrdfModel::from_urdf_str(&read(&format!("{name}.urdf"))).unwrap();
    let data = json(&format!("{name}.json"));
    let params = json(&format!("{name}.params.json"));
    let g = vec1(&data["gravity"]);
    let sys = DynamicLagrangian::new(model.chain.clone(), Vector3::new(g[0], g[1], g[2])).unwrap();
    let tip_frame = model.frame("tip").unwrap();
    let tip_link = tip_frame.link.unwrap();
    let tip = tip_frame.point_in_link(&Vector3::zeros());
    assert_eq!(tip.as_slice(), vec1(&params["tip"]["xyz"]).as_slice());
    let mut worst = Worst::default();
    for s in data["states"].as_array().unwrap() {
        let ctx = format!("{name} state `{}` (dynamic)", s["label"].as_str().unwrap());
        let q = vec1(&s["q"]);
        let mut check = |what: &str, got: &[f64], want: &[f64]| {
            worst.check(what, &ctx, rel_err(got, want), TOL)
        };
        check_dynamics(&sys, s, &mut check);
        let (pos, jac) = sys.point_jacobian(&q, tip_link, &tip).unwrap();
        check("tip_pos", pos.as_slice(), &vec1(&s["tip_pos"]));
        check("tip_Jv", &rows(&jac), &vec2(&s["tip_Jv"]).concat());
        let pos = sys
            .point_position(&q, sys.dof() - 1, &Vector3::zeros())
            .unwrap();
        check("ee_pos", pos.as_slice(), &vec1(&s["ee_pos"]));
        if s.get("Gamma2").is_some() {
            let gamma = sys.christoffel(&q).unwrap();
            let (_, dm) = sys.mass_matrix_partials(&q).unwrap();
            let first: Vec<f64> = gamma.first_matrices().iter().flat_map(rows).collect();
            let second: Vec<f64> = gamma.second_matrices().iter().flat_map(rows).collect();
            let dm: Vec<f64> = dm.iter().flat_map(rows).collect();
            check("Gamma1", &first, &vec3(&s["Gamma1"]).concat().concat());
            check("Gamma2", &second, &vec3(&s["Gamma2"]).concat().concat());
            check("dM", &dm, &vec3(&s["dM"]).concat().concat());
        }
    }
    worst.report(&format!("{name} (dynamic)"));
}

#[test]
fn dynamic_path_matches_pinocchio() {
    for name in ["planar2", "planar3", "spatial4p", "spatial6", "spatial20"] {
        check_robot(name);
    }
}

#[test]
fn dynamic_christoffel_matches_fixed_size_on_spatial20() {
    let model = UrdfModel::from_urdf_str(&read("spatial20.urdf")).unwrap();
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let dynamic = DynamicLagrangian::new(model.chain.clone(), gravity).unwrap();
    let fixed = Lagrangian::<20>::new(model.chain, gravity).unwrap();
    let data = json("spatial20.json");
    let mut worst = Worst::default();
    for s in data["states"].as_array().unwrap().iter().take(3) {
        let q = vec1(&s["q"]);
        let gamma = dynamic.christoffel(&q).unwrap().second_matrices();
        let reference = LeviCivita::at(fixed.metric(), &SVector::<f64, 20>::from_column_slice(&q))
            .unwrap()
            .christoffel();
        for (got, second) in gamma.iter().zip(&reference.second) {
            let want: Vec<f64> = (0..20)
                .flat_map(|i| (0..20).map(move |j| (i, j)))
                .map(|ij| second[ij])
                .collect();
            worst.check(
                "Gamma2 (dynamic vs fixed)",
                "spatial20",
                rel_err(&rows(got), &want),
                1e-12,
            );
        }
    }
    worst.report("spatial20 dynamic vs fixed");
}

#[test]
fn dynamic_path_rejects_bad_states() {
    let model = UrdfModel::from_urdf_str(&read("planar2.urdf")).unwrap();
    let sys = DynamicLagrangian::new(model.chain, Vector3::new(0.0, -9.81, 0.0)).unwrap();
    assert!(sys.mass_matrix(&[0.1]).is_err());
    assert!(sys.coriolis_torque(&[0.1, 0.2], &[f64::NAN, 0.0]).is_err());
    assert!(
        sys.forward_dynamics(&[0.1, 0.2], &[0.0, 0.0], &[1.0])
            .is_err()
    );
    assert!(
        sys.point_position(&[0.1, 0.2], 2, &Vector3::zeros())
            .is_err()
    );
    assert!(
        DynamicLagrangian::new(sys.chain().clone(), Vector3::new(f64::INFINITY, 0.0, 0.0)).is_err()
    );
}

/// Both sizes give the same numbers, to round-off, on every fixture with a fixed-size path:
/// `Lagrangian::<N>` (stack workspaces, compact and planar kernels, ABA from N = 7) against
/// `DynamicLagrangian` (vector workspaces): M, g, C(q, v) v, qdd, ∂ₖM and both kinds of
/// Christoffel symbols, at every fixture state. (Each path is checked against Pinocchio's
/// numbers by `check_robot` and the fixture suite.)
fn both_sizes_agree<const N: usize>(name: &str) {
    use covariant_mechanics::derivatives::mass_matrix_partials;
    let model = UrdfModel::from_urdf_str(&read(&format!("{name}.urdf"))).unwrap();
    let data = json(&format!("{name}.json"));
    let g = vec1(&data["gravity"]);
    let gravity = Vector3::new(g[0], g[1], g[2]);
    let dynamic = DynamicLagrangian::new(model.chain.clone(), gravity).unwrap();
    let fixed = Lagrangian::<N>::new(model.chain, gravity).unwrap();
    let mut worst = Worst::default();
    for s in data["states"].as_array().unwrap() {
        let ctx = format!(
            "{name} state `{}` (fixed vs dynamic)",
            s["label"].as_str().unwrap()
        );
        let (q, v, tau) = (vec1(&s["q"]), vec1(&s["v"]), vec1(&s["tau"]));
        let (qs, vs, ts) = (
            SVector::<f64, N>::from_column_slice(&q),
            SVector::<f64, N>::from_column_slice(&v),
            SVector::<f64, N>::from_column_slice(&tau),
        );
        let mut check =
            |what: &str, a: &[f64], b: &[f64]| worst.check(what, &ctx, rel_err(a, b), 1e-12);
        let m = fixed.mass_matrix(&qs);
        check(
            "M",
            dynamic.mass_matrix(&q).unwrap().as_slice(),
            m.as_slice(),
        );
        check(
            "g",
            dynamic.gravity_torque(&q).unwrap().as_slice(),
            fixed.gravity_torque(&qs).as_slice(),
        );
        check(
            "Cv",
            dynamic.coriolis_torque(&q, &v).unwrap().as_slice(),
            fixed.coriolis_torque(&qs, &vs).as_slice(),
        );
        check(
            "qdd",
            dynamic.forward_dynamics(&q, &v, &tau).unwrap().as_slice(),
            fixed.forward_dynamics(&qs, &vs, &ts).unwrap().as_slice(),
        );
        let (_, dm_fixed) = mass_matrix_partials(fixed.chain(), &fixed.metric().links(&qs));
        let (_, dm) = dynamic.mass_matrix_partials(&q).unwrap();
        let gamma = dynamic.christoffel(&q).unwrap();
        let (first, second) = (gamma.first_matrices(), gamma.second_matrices());
        let reference = LeviCivita::at(fixed.metric(), &qs).unwrap().christoffel();
        for k in 0..N {
            check("dM", dm[k].as_slice(), dm_fixed[k].as_slice());
            check("Gamma1", first[k].as_slice(), reference.first[k].as_slice());
            check(
                "Gamma2",
                second[k].as_slice(),
                reference.second[k].as_slice(),
            );
        }
    }
    worst.report(&format!("{name} fixed vs dynamic"));
}

#[test]
fn both_sizes_give_the_same_numbers_on_every_fixture() {
    both_sizes_agree::<2>("planar2");
    both_sizes_agree::<3>("planar3");
    both_sizes_agree::<4>("spatial4p");
    both_sizes_agree::<6>("spatial6");
    both_sizes_agree::<20>("spatial20");
}

/// The run-time Christoffel tensor (first kind straight from the spatial quantities,
/// `derivatives::christoffel_first_kind_packed_into`) against an independent assembly: the
/// stored partials `∂ₖM` of the analytic kernel, geom's packed first-kind formula, and
/// nalgebra's Cholesky solve for the raise; on every fixture up to spatial50 (spatial4p has a
/// prismatic joint) and on random chains of 1 to 9 joints. Also: `christoffel_into` reuses
/// (and resizes) its output and gives the same numbers as `christoffel`.
#[test]
fn run_time_first_kind_matches_the_assembly_from_dm() {
    use covariant_geom::connection::christoffel_first_kind_packed;
    use covariant_mechanics::dynamic::DynamicChristoffel;
    use covariant_mechanics::sample_models::random_spatial;
    let mut systems: Vec<(String, DynamicLagrangian, Vec<Vec<f64>>)> = Vec::new();
    for name in [
        "planar2",
        "planar3",
        "spatial4p",
        "spatial6",
        "spatial20",
        "spatial50",
    ] {
        let model = UrdfModel::from_urdf_str(&read(&format!("{name}.urdf"))).unwrap();
        let data = json(&format!("{name}.json"));
        let states = data["states"]
            .as_array()
            .unwrap()
            .iter()
            .take(3)
            .map(|s| vec1(&s["q"]))
            .collect();
        let sys = DynamicLagrangian::new(model.chain, Vector3::new(0.0, 0.0, -9.81)).unwrap();
        systems.push((name.to_string(), sys, states));
    }
    for n in 1..10 {
        let sys = DynamicLagrangian::new(random_spatial(n, n as u64), Vector3::zeros()).unwrap();
        let states = (0..3)
            .map(|s| {
                (0..n)
                    .map(|k| ((k * 7 + s * 3) as f64 * 0.37).sin() * 2.0)
                    .collect()
            })
            .collect();
        systems.push((format!("random_spatial({n})"), sys, states));
    }
    let mut worst = Worst::default();
    let mut reused = DynamicChristoffel::zeros(0);
    for (name, sys, states) in &systems {
        let n = sys.dof();
        for q in states {
            let gamma = sys.christoffel(q).unwrap();
            let (m, dm) = sys.mass_matrix_partials(q).unwrap();
            let d: Vec<&[f64]> = dm.iter().map(|x| x.as_slice()).collect();
            let mut first = DMatrix::<f64>::zeros(n, n * (n + 1) / 2);
            christoffel_first_kind_packed(&d, first.as_mut_slice());
            let second = m.cholesky().unwrap().solve(&first);
            worst.check(
                "Gamma1 (kernel vs dM assembly)",
                name,
                rel_err(gamma.packed_first().as_slice(), first.as_slice()),
                1e-13,
            );
            worst.check(
                "Gamma2 (kernel vs dM assembly)",
                name,
                rel_err(gamma.packed_second().as_slice(), second.as_slice()),
                1e-11,
            );
            sys.christoffel_into(q, &mut reused).unwrap();
            assert_eq!(
                reused, gamma,
                "{name}: christoffel_into differs from christoffel"
            );
        }
    }
    worst.report("run-time first kind vs the dM assembly");
}

/// `christoffel_into` rejects a state of the wrong length or with a non-finite entry with a
/// typed error, before it touches its output.
#[test]
fn christoffel_into_rejects_bad_states() {
    use covariant_mechanics::MechanicsError;
    use covariant_mechanics::dynamic::DynamicChristoffel;
    use covariant_mechanics::sample_models::random_spatial;
    let sys = DynamicLagrangian::new(random_spatial(5, 3), Vector3::zeros()).unwrap();
    let mut out = DynamicChristoffel::zeros(2);
    match sys.christoffel_into(&[0.1; 4], &mut out) {
        Err(MechanicsError::Dimension {
            what: "q",
            expected: 5,
            found: 4,
        }) => {}
        other => panic!("{other:?}"),
    }
    let mut bad = [0.1; 5];
    bad[3] = f64::INFINITY;
    assert_eq!(
        sys.christoffel_into(&bad, &mut out),
        Err(MechanicsError::NonFinite { what: "q" })
    );
    assert_eq!(out, DynamicChristoffel::zeros(2), "the output is untouched");
    sys.christoffel_into(&[0.1; 5], &mut out).unwrap();
    assert_eq!(out.dim(), 5);
    assert!(out.packed_second().iter().all(|x| x.is_finite()));
}
