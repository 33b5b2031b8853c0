//! Every robot and state of the Pinocchio fixtures (`tests/data/pinocchio/README.md`) against
//! the fixed-size path: URDF import, `Lagrangian::<N>`, the chain's kinematics and the
//! Levi-Civita connection of the kinetic-energy metric by automatic differentiation.
//!
//! Tolerance: 1e-9 relative to the largest entry of each reference quantity. The fixture's
//! Christoffel symbols and `dM` are analytic (Pinocchio's RNEA derivatives), so the same
//! tolerance applies to them. The potential follows the README's convention
//! `U(q) = −Σ mᵢ gravity · cᵢ(q)` with the base origin at zero, which is also this crate's
//! (`Chain::gravity_potential`): no constant offset is needed (checked at every state).

use super::{Worst, json, num, read, rel_err, vec1, vec2, vec3};
use covariant_geom::LeviCivita;
use covariant_mechanics::sample_models::planar_rods;
use covariant_mechanics::urdf::{UrdfModel, chain_from_urdf_str};
use covariant_mechanics::{Chain, Lagrangian};
use nalgebra::{SMatrix, SVector, Vector3};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn svec<const N: usize>(v: &Value) -> SVector<f64, N> {
    let x = vec1(v);
    assert_eq!(x.len(), N);
    SVector::from_column_slice(&x)
}

fn flat2(v: &Value) -> Vec<f64> {
    vec2(v).concat()
}

fn flat3(v: &Value) -> Vec<f64> {
    vec3(v).concat().concat()
}

/// Row-major entries of a fixed-size matrix.
fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<f64> {
    (0..R)
        .flat_map(|i| (0..C).map(move |j| m[(i, j)]))
        .collect()
}

fn vec3_of(v: &Value) -> Vector3<f64> {
    let x = vec1(v);
    Vector3::new(x[0], x[1], x[2])
}

/// Loads `NAME.urdf` and checks the import against `NAME.params.json`.
fn load(name: &str) -> (UrdfModel, Value) {
    let params = json(&format!("{name}.params.json"));
    let model = UrdfModel::from_urdf_str(&read(&format!("{name}.urdf"))).expect("URDF imports");
    let chain = &model.chain;
    assert_eq!(chain.base, "base_link");
    let joints = params["joints"].as_array().unwrap();
    let links = params["links"].as_array().unwrap();
    assert_eq!(chain.dof(), joints.len());
    for (k, (l, (pj, pl))) in chain
        .links()
        .iter()
        .zip(joints.iter().zip(links))
        .enumerate()
    {
        assert_eq!(l.name, pl["name"].as_str().unwrap(), "link {k}");
        assert_eq!(l.joint.name, pj["name"].as_str().unwrap(), "joint {k}");
        let r = flat2(&pj["origin_R"]);
        let got: Vec<f64> = (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|ij| l.joint.rotation[ij])
            .collect();
        assert!(rel_err(&got, &r) < 1e-15, "joint {k} rotation");
        assert_eq!(
            l.joint.translation,
            vec3_of(&pj["origin_xyz"]),
            "joint {k} translation"
        );
        assert!((l.joint.axis - vec3_of(&pj["axis"]).normalize()).amax() < 1e-15);
        assert_eq!(l.body.mass, num(&pl["mass"]));
        assert_eq!(l.body.com, vec3_of(&pl["com"]));
        let i = flat2(&pl["inertia_com"]);
        assert_eq!(
            l.body.inertia.transpose().as_slice(),
            i.as_slice(),
            "link {k} inertia"
        );
    }
    // the fixed tip frame is merged into the last link, at params.tip.xyz
    let tip = model.frame("tip").expect("tip frame");
    assert_eq!(tip.link, Some(chain.dof() - 1));
    assert_eq!(
        tip.point_in_link(&Vector3::zeros()),
        vec3_of(&params["tip"]["xyz"])
    );
    assert_eq!(
        params["tip"]["parent"].as_str().unwrap(),
        chain.links().last().unwrap().name
    );
    assert_eq!(
        chain,
        &chain_from_urdf_str(&read(&format!("{name}.urdf"))).unwrap()
    );
    (model, params)
}

/// Position and row-major Jacobian of the point `offset` on the last link.
fn point<const N: usize>(
    sys: &Lagrangian<N>,
    q: &SVector<f64, N>,
    offset: &Vector3<f64>,
) -> (Vec<f64>, Vec<f64>) {
    let links = sys.metric().links(q);
    let chain: &Chain = sys.chain();
    let pos = chain.point_position(&links, N - 1, offset);
    let mut jac = vec![0.0; 3 * N];
    chain.point_jacobian(&links, N - 1, offset, &mut jac);
    (pos.as_slice().to_vec(), jac)
}

fn check_robot<const N: usize>(name: &str) -> Worst {
    let (model, params) = load(name);
    let data = json(&format!("{name}.json"));
    assert_eq!(data["n"].as_u64().unwrap() as usize, N);
    let gravity = vec3_of(&data["gravity"]);
    assert_eq!(gravity, vec3_of(&params["gravity"]));
    let sys = Lagrangian::<N>::new(model.chain.clone(), gravity).unwrap();
    let tip = vec3_of(&params["tip"]["xyz"]);
    let mut worst = Worst::default();
    let states = data["states"].as_array().unwrap();
    assert!(!states.is_empty());
    for s in states {
        let ctx = format!("{name} state `{}`", s["label"].as_str().unwrap());
        let (q, v, tau) = (svec::<N>(&s["q"]), svec::<N>(&s["v"]), svec::<N>(&s["tau"]));
        let mut check = |what: &str, got: &[f64], want: &[f64]| {
            worst.check(what, &ctx, rel_err(got, want), TOL)
        };
        let m = sys.mass_matrix(&q);
        check("M", &rows(&m), &flat2(&s["M"]));
        check("Minv", &rows(&m.try_inverse().unwrap()), &flat2(&s["Minv"]));
        check("g", sys.gravity_torque(&q).as_slice(), &vec1(&s["g"]));
        check(
            "Cv",
            sys.coriolis_torque(&q, &v).as_slice(),
            &vec1(&s["Cv"]),
        );
        check(
            "C_chr",
            &rows(&sys.coriolis_matrix(&q, &v).unwrap()),
            &flat2(&s["C_chr"]),
        );
        let qdd = sys.forward_dynamics(&q, &v, &tau).unwrap();
        check("qdd", qdd.as_slice(), &vec1(&s["qdd"]));
        let qdd_ref = svec::<N>(&s["qdd"]);
        check(
            "tau (inverse dynamics)",
            sys.inverse_dynamics(&q, &v, &qdd_ref).as_slice(),
            tau.as_slice(),
        );
        check(
            "kinetic",
            &[sys.kinetic_energy(&q, &v)],
            &[num(&s["kinetic"])],
        );
        check("potential", &[sys.potential(&q)], &[num(&s["potential"])]);
        let (pos, jac) = point(&sys, &q, &Vector3::zeros());
        check("ee_pos", &pos, &vec1(&s["ee_pos"]));
        check("ee_Jv", &jac, &flat2(&s["ee_Jv"]));
        let links = sys.metric().links(&q);
        let r = links[N - 1].rotation;
        check("ee_R", &rows(&r), &flat2(&s["ee_R"]));
        let (pos, jac) = point(&sys, &q, &tip);
        check("tip_pos", &pos, &vec1(&s["tip_pos"]));
        check("tip_Jv", &jac, &flat2(&s["tip_Jv"]));
        if s.get("Gamma2").is_some() {
            let lc = LeviCivita::at(sys.metric(), &q).unwrap();
            let gamma = lc.christoffel();
            // Gamma1[i][j][k] = first[i][(j, k)], Gamma2[i][j][k] = second[i][(j, k)]
            let first: Vec<f64> = gamma.first.iter().flat_map(rows).collect();
            let second: Vec<f64> = gamma.second.iter().flat_map(rows).collect();
            let dm: Vec<f64> = lc.partials().iter().flat_map(rows).collect();
            check("Gamma1", &first, &flat3(&s["Gamma1"]));
            check("Gamma2", &second, &flat3(&s["Gamma2"]));
            check("dM", &dm, &flat3(&s["dM"]));
        }
    }
    worst.report(name);
    worst
}

#[test]
fn planar2_matches_pinocchio() {
    check_robot::<2>("planar2");
}

#[test]
fn planar3_matches_pinocchio() {
    check_robot::<3>("planar3");
}

#[test]
fn spatial4p_matches_pinocchio() {
    check_robot::<4>("spatial4p");
}

#[test]
fn spatial6_matches_pinocchio() {
    check_robot::<6>("spatial6");
}

#[test]
fn spatial20_matches_pinocchio() {
    let worst = check_robot::<20>("spatial20");
    // dM and the Christoffel symbols are omitted from this fixture (file size)
    assert!(worst.0.iter().all(|(w, _)| !w.starts_with("Gamma")));
}

/// The planar URDFs are the sample models' uniform-rod arms.
fn planar_matches_sample_model<const N: usize>(name: &str) {
    let (model, params) = load(name);
    let links = params["links"].as_array().unwrap();
    let masses: Vec<f64> = links.iter().map(|l| num(&l["mass"])).collect();
    let lengths: Vec<f64> = links.iter().map(|l| num(&l["length"])).collect();
    let gravity = vec3_of(&params["gravity"]);
    let rods = Lagrangian::<N>::new(planar_rods(&masses, &lengths).unwrap(), gravity).unwrap();
    let urdf = Lagrangian::<N>::new(model.chain, gravity).unwrap();
    let data = json(&format!("{name}.json"));
    let mut worst = Worst::default();
    for s in data["states"].as_array().unwrap() {
        let ctx = format!("{name} state `{}`", s["label"].as_str().unwrap());
        let (q, v) = (svec::<N>(&s["q"]), svec::<N>(&s["v"]));
        // the rods' Ixx (1e-6 J) differs from the URDF's (1e-6): irrelevant in the plane
        worst.check(
            "M",
            &ctx,
            rel_err(&rows(&rods.mass_matrix(&q)), &rows(&urdf.mass_matrix(&q))),
            1e-12,
        );
        worst.check(
            "M (fixture)",
            &ctx,
            rel_err(&rows(&rods.mass_matrix(&q)), &flat2(&s["M"])),
            TOL,
        );
        let (a, b) = (rods.gravity_torque(&q), urdf.gravity_torque(&q));
        worst.check("g", &ctx, rel_err(a.as_slice(), b.as_slice()), 1e-12);
        let (a, b) = (rods.coriolis_torque(&q, &v), urdf.coriolis_torque(&q, &v));
        worst.check("Cv", &ctx, rel_err(a.as_slice(), b.as_slice()), 1e-12);
    }
    worst.report(&format!("{name} vs planar_rods"));
}

#[test]
fn planar2_urdf_is_the_sample_rod_arm() {
    planar_matches_sample_model::<2>("planar2");
}

#[test]
fn planar3_urdf_is_the_sample_rod_arm() {
    planar_matches_sample_model::<3>("planar3");
}

/// A long chain (no Christoffel symbols, `C_pin`, `C_chr` or `Minv` in its fixture): the URDF
/// import against its parameters, then M, g, C(q, v) v, qdd, inverse dynamics, the energies,
/// the last link's origin and the tool point with its Jacobian through the run-time-sized path
/// (`DynamicLagrangian`, `Chain::mass_matrix_dyn`), and qdd through the articulated-body
/// algorithm.
fn check_long_chain(name: &str, states: usize) {
    let (model, _) = load(name);
    let data = json(&format!("{name}.json"));
    let n = data["n"].as_u64().unwrap() as usize;
    assert_eq!(model.chain.dof(), n);
    let list = data["states"].as_array().unwrap();
    assert_eq!(list.len(), states, "{name}: states in the fixture");
    super::dynamic::check_robot(name);
    let gravity = vec3_of(&data["gravity"]);
    let mut worst = Worst::default();
    for s in list {
        let ctx = format!("{name} state `{}`", s["label"].as_str().unwrap());
        let (q, v, tau) = (vec1(&s["q"]), vec1(&s["v"]), vec1(&s["tau"]));
        let m = model.chain.mass_matrix_dyn(&q).unwrap();
        let m_rows: Vec<f64> = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|ij| m[ij])
            .collect();
        worst.check(
            "M (mass_matrix_dyn)",
            &ctx,
            rel_err(&m_rows, &flat2(&s["M"])),
            TOL,
        );
        let qdd = model
            .chain
            .forward_dynamics_aba(&q, &v, &tau, &gravity)
            .unwrap();
        worst.check(
            "qdd (ABA)",
            &ctx,
            rel_err(qdd.as_slice(), &vec1(&s["qdd"])),
            TOL,
        );
    }
    worst.report(name);
}

#[test]
fn spatial50_matches_pinocchio_at_run_time() {
    check_long_chain("spatial50", 4);
}

#[test]
fn spatial100_matches_pinocchio_at_run_time() {
    check_long_chain("spatial100", 3);
}

#[test]
fn spatial200_matches_pinocchio_at_run_time() {
    check_long_chain("spatial200", 2);
}
