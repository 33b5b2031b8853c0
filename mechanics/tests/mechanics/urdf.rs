//! URDF import: errors naming the offending element, fixed-joint merging (placements composed,
//! inertias combined by the parallel-axis theorem), continuous joints, inertial origins and the
//! frame table.

use super::data_dir;
use approx::assert_abs_diff_eq;
use covariant_geom::Metric;
use covariant_mechanics::spatial::rpy;
use covariant_mechanics::urdf::{UrdfModel, chain_from_urdf_file, chain_from_urdf_str};
use covariant_mechanics::{Chain, JointKind, KineticMetric, MechanicsError};
use nalgebra::{DMatrix, Matrix3, SVector, Vector3};

fn robot(body: &str) -> String {
    format!("<?xml version=\"1.0\"?>\n<robot name=\"test\">\n{body}\n</robot>")
}

fn inertial(mass: f64, xyz: &str, rpy: &str, diag: [f64; 3]) -> String {
    format!(
        "<inertial><origin xyz=\"{xyz}\" rpy=\"{rpy}\"/><mass value=\"{mass}\"/>\
         <inertia ixx=\"{}\" ixy=\"0.001\" ixz=\"0\" iyy=\"{}\" iyz=\"-0.002\" izz=\"{}\"/></inertial>",
        diag[0], diag[1], diag[2]
    )
}

fn link(name: &str, inertial: &str) -> String {
    format!("<link name=\"{name}\">{inertial}</link>")
}

fn joint(
    name: &str,
    kind: &str,
    parent: &str,
    child: &str,
    xyz: &str,
    rpy: &str,
    axis: &str,
) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/>\
         <origin xyz=\"{xyz}\" rpy=\"{rpy}\"/><axis xyz=\"{axis}\"/>\
         <limit lower=\"-3\" upper=\"3\" effort=\"10\" velocity=\"10\"/></joint>"
    )
}

fn body() -> String {
    inertial(1.0, "0.1 0 0", "0 0 0", [0.02, 0.03, 0.04])
}

fn urdf_error(xml: &str) -> String {
    match chain_from_urdf_str(xml) {
        Err(MechanicsError::Urdf(msg)) => msg,
        other => panic!("expected a URDF error, got {other:?}"),
    }
}

/// A branching URDF is a tree: its moving joints are numbered depth first, the child joints of
/// a link by name (Pinocchio's order), whatever their order in the file, and a branch's fixed
/// links merge into that branch. Checked against the same robot with the branch `right` frozen
/// at `q = 0`, written as a fixed joint: at `q_right = 0` the other joints see the same masses.
#[test]
fn branching_tree_is_numbered_depth_first_by_joint_name() {
    let links = [
        link("base", ""),
        link("arm", &body()),
        link("left", &body()),
        link(
            "right",
            &inertial(2.0, "0 0.3 0", "0.1 0 0", [0.04, 0.03, 0.05]),
        ),
        link(
            "left_tip",
            &inertial(0.5, "0 0 0.1", "0 0 0", [0.01, 0.01, 0.01]),
        ),
    ]
    .concat();
    let tree = |right_kind: &str| {
        robot(
            &[
                links.clone(),
                joint("j1", "revolute", "base", "arm", "0 0 0.2", "0 0 0", "0 0 1"),
                // listed first, numbered last: `j_right` > `j_left`
                joint(
                    "j_right", right_kind, "arm", "right", "0 -0.2 0", "0 0.4 0", "1 0 0",
                ),
                joint(
                    "j_left", "revolute", "arm", "left", "0 0.2 0", "0.3 0 0", "0 1 0",
                ),
                joint(
                    "j_tip", "fixed", "left", "left_tip", "0 0 0.25", "0 0 0.5", "0 0 1",
                ),
            ]
            .concat(),
        )
    };
    let model = UrdfModel::from_urdf_str(&tree("revolute")).unwrap();
    let chain = &model.chain;
    let names: Vec<&str> = chain
        .links()
        .iter()
        .map(|l| l.joint.name.as_str())
        .collect();
    assert_eq!(names, ["j1", "j_left", "j_right"]);
    assert_eq!(chain.parents(), vec![None, Some(0), Some(0)]);
    assert!(!chain.is_serial());
    let tip = model.frame("left_tip").unwrap();
    assert_eq!(tip.link, Some(1));
    assert_abs_diff_eq!(tip.rotation, rpy(0.0, 0.0, 0.5), epsilon = 1e-15);
    let frozen = UrdfModel::from_urdf_str(&tree("fixed")).unwrap().chain;
    assert_eq!(frozen.dof(), 2);
    let q = [0.4, -0.7, 0.0];
    let m = chain.mass_matrix_dyn(&q).unwrap();
    let want = frozen.mass_matrix_dyn(&q[..2]).unwrap();
    assert_abs_diff_eq!(m.view((0, 0), (2, 2)).into_owned(), want, epsilon = 1e-14);
    // the branches do not couple
    assert_eq!(m[(1, 2)], 0.0);
    assert!(m[(0, 2)] != 0.0);
}

#[test]
fn unsupported_joint_types_are_rejected_naming_the_joint() {
    for kind in ["floating", "planar"] {
        let xml = robot(
            &[
                link("base", ""),
                link("arm", &body()),
                joint("free_joint", kind, "base", "arm", "0 0 0", "0 0 0", "0 0 1"),
            ]
            .concat(),
        );
        let msg = urdf_error(&xml);
        assert!(msg.contains("`free_joint`") && msg.contains(kind), "{msg}");
    }
}

#[test]
fn missing_inertial_is_rejected_naming_the_link() {
    let xml = robot(
        &[
            link("base", ""),
            link("arm", &body()),
            link("forearm", ""),
            joint("j1", "revolute", "base", "arm", "0 0 0", "0 0 0", "0 0 1"),
            joint(
                "j2", "revolute", "arm", "forearm", "0.5 0 0", "0 0 0", "0 0 1",
            ),
        ]
        .concat(),
    );
    let msg = urdf_error(&xml);
    assert!(
        msg.contains("`forearm`") && msg.contains("inertial"),
        "{msg}"
    );
}

#[test]
fn massless_link_is_accepted_when_a_fixed_child_supplies_mass() {
    let xml = robot(
        &[
            link("base", ""),
            link("arm", ""),
            link("payload", &body()),
            joint("j1", "revolute", "base", "arm", "0 0 0", "0 0 0", "0 0 1"),
            joint(
                "mount", "fixed", "arm", "payload", "0.5 0 0", "0 0 0", "1 0 0",
            ),
        ]
        .concat(),
    );
    let chain = chain_from_urdf_str(&xml).unwrap();
    assert_eq!(chain.dof(), 1);
    assert_eq!(chain.links()[0].body.mass, 1.0);
    assert!((chain.links()[0].body.com - Vector3::new(0.6, 0.0, 0.0)).amax() < 1e-15);
}

#[test]
fn malformed_xml_is_rejected() {
    for xml in ["<robot name=\"x\"><link name=\"a\">", "not xml at all", ""] {
        let msg = urdf_error(xml);
        assert!(msg.contains("XML"), "{msg}");
    }
    // a joint without its <child> element
    let xml = robot(
        &[
            link("base", ""),
            "<joint name=\"j1\" type=\"revolute\"><parent link=\"base\"/></joint>".to_string(),
        ]
        .concat(),
    );
    assert!(urdf_error(&xml).contains("XML"));
}

#[test]
fn loops_roots_and_undefined_links_are_rejected() {
    // a -> b -> a: no root
    let xml = robot(
        &[
            link("a", &body()),
            link("b", &body()),
            joint("ab", "revolute", "a", "b", "0 0 0", "0 0 0", "0 0 1"),
            joint("ba", "revolute", "b", "a", "0 0 0", "0 0 0", "0 0 1"),
        ]
        .concat(),
    );
    assert!(urdf_error(&xml).contains("loop"));
    // base -> a -> b -> a: `a` has two parent joints
    let xml = robot(
        &[
            link("base", ""),
            link("a", &body()),
            link("b", &body()),
            joint("j1", "revolute", "base", "a", "0 0 0", "0 0 0", "0 0 1"),
            joint("ab", "revolute", "a", "b", "0 0 0", "0 0 0", "0 0 1"),
            joint("ba", "revolute", "b", "a", "0 0 0", "0 0 0", "0 0 1"),
        ]
        .concat(),
    );
    let msg = urdf_error(&xml);
    assert!(msg.contains("`a`") && msg.contains("two joints"), "{msg}");
    // base -> a plus a separate cycle b -> c -> b
    let xml = robot(
        &[
            link("base", ""),
            link("a", &body()),
            link("b", &body()),
            link("c", &body()),
            joint("j1", "revolute", "base", "a", "0 0 0", "0 0 0", "0 0 1"),
            joint("bc", "revolute", "b", "c", "0 0 0", "0 0 0", "0 0 1"),
            joint("cb", "revolute", "c", "b", "0 0 0", "0 0 0", "0 0 1"),
        ]
        .concat(),
    );
    assert!(urdf_error(&xml).contains("loop"));
    // two roots
    let xml = robot(
        &[
            link("base", ""),
            link("a", &body()),
            link("stray", &body()),
            joint("j1", "revolute", "base", "a", "0 0 0", "0 0 0", "0 0 1"),
        ]
        .concat(),
    );
    let msg = urdf_error(&xml);
    assert!(
        msg.contains("more than one root") && msg.contains("`stray`"),
        "{msg}"
    );
    // undefined child
    let xml = robot(
        &[
            link("base", ""),
            joint("j1", "revolute", "base", "ghost", "0 0 0", "0 0 0", "0 0 1"),
        ]
        .concat(),
    );
    let msg = urdf_error(&xml);
    assert!(msg.contains("`j1`") && msg.contains("`ghost`"), "{msg}");
}

#[test]
fn continuous_is_revolute_and_prismatic_is_supported() {
    let make = |kind: &str| {
        robot(
            &[
                link("base", ""),
                link("arm", &body()),
                joint("j1", kind, "base", "arm", "0 0 0.1", "0.1 0.2 0.3", "0 1 1"),
            ]
            .concat(),
        )
    };
    let mut revolute = chain_from_urdf_str(&make("revolute")).unwrap();
    let continuous = chain_from_urdf_str(&make("continuous")).unwrap();
    // the same joint, except that a continuous joint's position range is no limit
    assert_eq!(
        revolute.links()[0].joint.limits.position(),
        Some((-3.0, 3.0))
    );
    let limits = continuous.links()[0].joint.limits;
    assert_eq!(limits.position(), None);
    assert_eq!(limits.effort(), Some(10.0));
    revolute.set_limits(0, limits).unwrap();
    assert_eq!(continuous, revolute);
    assert_eq!(revolute.links()[0].joint.kind, JointKind::Revolute);
    let prismatic = chain_from_urdf_str(&make("prismatic")).unwrap();
    assert_eq!(prismatic.links()[0].joint.kind, JointKind::Prismatic);
    assert!(
        (prismatic.links()[0].joint.axis - Vector3::new(0.0, 1.0, 1.0) / 2f64.sqrt()).amax()
            < 1e-15
    );
}

#[test]
fn inertial_origin_rotates_the_inertia() {
    let xml = robot(&[
        link("base", ""),
        link(
            "arm",
            "<inertial><origin xyz=\"0.1 0.2 0.3\" rpy=\"0 0 1.5707963267948966\"/><mass value=\"2\"/>\
             <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"2\" iyz=\"0\" izz=\"2.5\"/></inertial>",
        ),
        joint("j1", "revolute", "base", "arm", "0 0 0", "0 0 0", "0 0 1"),
    ]
    .concat());
    let chain = chain_from_urdf_str(&xml).unwrap();
    let b = &chain.links()[0].body;
    assert_eq!(b.com, Vector3::new(0.1, 0.2, 0.3));
    // a quarter turn about z swaps the x and y moments
    assert!((b.inertia - Matrix3::from_diagonal(&Vector3::new(2.0, 1.0, 2.5))).amax() < 1e-15);
}

/// `base —fixed→ stand —j1→ arm —fixed→ elbow —j2→ forearm —fixed→ tool`, all placements
/// composed, against the same chain written with the composed placements.
#[test]
fn fixed_joints_compose_placements() {
    let xml = robot(
        &[
            link("base", ""),
            link("stand", ""),
            link("arm", &body()),
            link("elbow", ""),
            link("forearm", &body()),
            link("tool", ""),
            joint(
                "to_stand", "fixed", "base", "stand", "0 0 1", "0 0 0.5", "1 0 0",
            ),
            joint(
                "j1", "revolute", "stand", "arm", "0.1 0 0", "0 0 0.25", "0 0 1",
            ),
            joint(
                "to_elbow", "fixed", "arm", "elbow", "0.5 0 0", "0 0 0.3", "1 0 0",
            ),
            joint(
                "j2", "revolute", "elbow", "forearm", "0.2 0 0", "0 0 0.4", "0 0 1",
            ),
            joint(
                "to_tool",
                "fixed",
                "forearm",
                "tool",
                "0.3 0.1 0",
                "0 0 0",
                "1 0 0",
            ),
        ]
        .concat(),
    );
    let model = UrdfModel::from_urdf_str(&xml).unwrap();
    let c = (0.3f64.cos(), 0.3f64.sin());
    let elbow_j2 = format!("{} {} 0", 0.5 + 0.2 * c.0, 0.2 * c.1);
    let composed = robot(
        &[
            link("base", ""),
            link("arm", &body()),
            link("forearm", &body()),
            joint(
                "j1",
                "revolute",
                "base",
                "arm",
                &format!("{} {} 1", 0.1 * 0.5f64.cos(), 0.1 * 0.5f64.sin()),
                "0 0 0.75",
                "0 0 1",
            ),
            joint(
                "j2", "revolute", "arm", "forearm", &elbow_j2, "0 0 0.7", "0 0 1",
            ),
        ]
        .concat(),
    );
    let reference = chain_from_urdf_str(&composed).unwrap();
    assert_eq!(model.chain.base, "base");
    assert_eq!(model.chain.dof(), 2);
    for (a, b) in model.chain.links().iter().zip(reference.links()) {
        assert_eq!(a.name, b.name);
        assert!(
            (a.joint.rotation - b.joint.rotation).amax() < 1e-15,
            "{}",
            a.joint.name
        );
        assert!(
            (a.joint.translation - b.joint.translation).amax() < 1e-15,
            "{}",
            a.joint.name
        );
        assert_eq!(a.body, b.body);
    }
    // the frame table
    let names: Vec<&str> = model.frames.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["base", "stand", "arm", "elbow", "forearm", "tool"]);
    let stand = model.frame("stand").unwrap();
    assert_eq!(stand.link, None);
    assert!((stand.rotation - rpy(0.0, 0.0, 0.5)).amax() < 1e-15);
    assert_eq!(stand.translation, Vector3::new(0.0, 0.0, 1.0));
    let elbow = model.frame("elbow").unwrap();
    assert_eq!(
        (elbow.link, elbow.translation),
        (Some(0), Vector3::new(0.5, 0.0, 0.0))
    );
    let tool = model.frame("tool").unwrap();
    assert_eq!(tool.link, Some(1));
    assert_eq!(
        tool.point_in_link(&Vector3::new(0.0, 0.0, 0.1)),
        Vector3::new(0.3, 0.1, 0.1)
    );
    assert_eq!(
        model.frame("forearm").unwrap().translation,
        Vector3::zeros()
    );
    assert!(model.frame("nowhere").is_none());
}

/// The mass matrix of a chain whose links carry rigidly attached bodies, summed body by body
/// (`Σ m Jcᵀ Jc + Jωᵀ I Jω`) from the kinematics — independent of the merged inertia.
fn mass_matrix_by_bodies(
    chain: &Chain,
    q: &[f64],
    bodies: &[(usize, f64, Vector3<f64>, Matrix3<f64>)],
) -> DMatrix<f64> {
    let n = chain.dof();
    let mut links = vec![covariant_mechanics::LinkState::zero(); n];
    chain.forward_kinematics(q, &mut links);
    let mut m = DMatrix::zeros(n, n);
    for &(k, mass, com, inertia) in bodies {
        let mut jc = vec![0.0; 3 * n];
        chain.point_jacobian(&links, k, &com, &mut jc);
        let jc = DMatrix::from_row_slice(3, n, &jc);
        let jw = DMatrix::from_fn(
            3,
            n,
            |r, i| if i <= k { links[i].subspace.w[r] } else { 0.0 },
        );
        let r = links[k].rotation;
        let iw = r * inertia * r.transpose();
        let iw = DMatrix::from_fn(3, 3, |i, j| iw[(i, j)]);
        m += jc.transpose() * &jc * mass + jw.transpose() * iw * jw;
    }
    m
}

#[test]
fn fixed_children_merge_by_the_parallel_axis_theorem() {
    let arm = inertial(1.5, "0.2 0.01 -0.02", "0.3 -0.2 0.1", [0.02, 0.03, 0.04]);
    let weight = inertial(
        0.7,
        "0.05 -0.03 0.02",
        "-0.4 0.5 1.1",
        [0.004, 0.005, 0.006],
    );
    let forearm = inertial(0.9, "0.1 0 0.03", "0 0 0", [0.01, 0.012, 0.015]);
    let tool = inertial(0.3, "0 0.02 0.01", "0.2 0 0", [0.001, 0.0012, 0.0015]);
    let xml = robot(
        &[
            link("base", ""),
            link("arm", &arm),
            link("weight", &weight),
            link("forearm", &forearm),
            link("tool", &tool),
            joint(
                "j1", "revolute", "base", "arm", "0 0 0.1", "0.1 0 0", "0 0.3 1",
            ),
            joint(
                "fix_weight",
                "fixed",
                "arm",
                "weight",
                "0.3 0.05 0",
                "0.2 -0.6 0.9",
                "1 0 0",
            ),
            joint(
                "j2",
                "revolute",
                "weight",
                "forearm",
                "0.1 0 0.05",
                "0 0.3 0",
                "1 0 0.2",
            ),
            joint(
                "fix_tool", "fixed", "forearm", "tool", "0.25 0 0", "0 0 0.4", "1 0 0",
            ),
        ]
        .concat(),
    );
    let model = UrdfModel::from_urdf_str(&xml).unwrap();
    let chain = &model.chain;
    assert_eq!(chain.dof(), 2);
    assert_abs_diff_eq!(chain.links()[0].body.mass, 2.2, epsilon = 1e-15);
    assert_abs_diff_eq!(chain.links()[1].body.mass, 1.2, epsilon = 1e-15);
    // each URDF body in its chain link's frame, from the frame table
    let part = |name: &str, mass: f64, xyz: [f64; 3], r: [f64; 3], diag: [f64; 3]| {
        let f = model.frame(name).unwrap();
        let local = Matrix3::new(
            diag[0], 0.001, 0.0, 0.001, diag[1], -0.002, 0.0, -0.002, diag[2],
        );
        let ri = f.rotation * rpy(r[0], r[1], r[2]);
        (
            f.link.unwrap(),
            mass,
            f.point_in_link(&Vector3::from(xyz)),
            ri * local * ri.transpose(),
        )
    };
    let bodies = [
        part(
            "arm",
            1.5,
            [0.2, 0.01, -0.02],
            [0.3, -0.2, 0.1],
            [0.02, 0.03, 0.04],
        ),
        part(
            "weight",
            0.7,
            [0.05, -0.03, 0.02],
            [-0.4, 0.5, 1.1],
            [0.004, 0.005, 0.006],
        ),
        part(
            "forearm",
            0.9,
            [0.1, 0.0, 0.03],
            [0.0, 0.0, 0.0],
            [0.01, 0.012, 0.015],
        ),
        part(
            "tool",
            0.3,
            [0.0, 0.02, 0.01],
            [0.2, 0.0, 0.0],
            [0.001, 0.0012, 0.0015],
        ),
    ];
    // the merged centre of mass is the mass-weighted mean
    let c0 = (bodies[0].2 * 1.5 + bodies[1].2 * 0.7) / 2.2;
    assert!((chain.links()[0].body.com - c0).amax() < 1e-15);
    let metric = KineticMetric::<2>::new(chain.clone()).unwrap();
    for q in [[0.0, 0.0], [0.4, -1.3], [2.0, 0.7]] {
        let want = mass_matrix_by_bodies(chain, &q, &bodies);
        let got = metric.matrix(&SVector::<f64, 2>::from(q));
        let err = (0..2)
            .flat_map(|i| (0..2).map(move |j| (i, j)))
            .map(|ij| (got[ij] - want[ij]).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-14 * want.amax(), "q = {q:?}: {got} vs {want}");
    }
}

#[test]
fn fixed_joints_on_the_base_drop_their_mass() {
    let xml = robot(
        &[
            link("world", ""),
            link("pedestal", &body()),
            link("arm", &body()),
            joint(
                "bolt", "fixed", "world", "pedestal", "0 0 0.5", "0 0 0", "1 0 0",
            ),
            joint(
                "j1", "revolute", "pedestal", "arm", "0 0 0.2", "0 0 0", "0 0 1",
            ),
        ]
        .concat(),
    );
    let chain = chain_from_urdf_str(&xml).unwrap();
    assert_eq!(chain.base, "world");
    assert_eq!(chain.dof(), 1);
    assert_eq!(chain.links()[0].body.mass, 1.0);
    assert_eq!(
        chain.links()[0].joint.translation,
        Vector3::new(0.0, 0.0, 0.7)
    );
}

#[test]
fn urdf_files_are_read_and_missing_files_named() {
    let path = data_dir().join("spatial6.urdf");
    let chain = chain_from_urdf_file(&path).unwrap();
    assert_eq!(chain.dof(), 6);
    let missing = data_dir().join("no_such_robot.urdf");
    match chain_from_urdf_file(&missing) {
        Err(MechanicsError::Urdf(msg)) => assert!(msg.contains("no_such_robot.urdf"), "{msg}"),
        other => panic!("expected a URDF error, got {other:?}"),
    }
}

/// A URDF path that is not a regular file (a device that never ends, a folder) is refused
/// before anything is read.
#[test]
fn urdf_files_must_be_regular_files() {
    for path in ["/dev/zero", "/"] {
        match UrdfModel::from_urdf_file(path.as_ref()) {
            Err(MechanicsError::Urdf(msg)) => {
                assert!(
                    msg.contains("not a regular file") && msg.contains(path),
                    "{msg}"
                )
            }
            other => panic!("{path}: expected a URDF error, got {other:?}"),
        }
    }
}
