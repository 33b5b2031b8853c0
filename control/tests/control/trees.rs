//! Tools on kinematic trees: the tip frames of Pinocchio's `tree15` fixture (two Panda-like arms
//! on a torso, each tip on a fixed joint turned by `rpy = (0, 0, −0.7854)` on its seventh link, the
//! rotated flange of a Panda) through `Tool::at_frame`, against Pinocchio's frame placement `oMf`
//! and its frame Jacobians (`LOCAL_WORLD_ALIGNED`) at every fixture state.

use covariant_control::DynTool;
use covariant_mechanics::DynamicLagrangian;
use covariant_mechanics::urdf::UrdfModel;
use nalgebra::{DVector, Matrix3, Vector3};
use serde_json::Value;

const URDF: &str = include_str!("../../../mechanics/tests/data/pinocchio-trees/tree15.urdf");
const DATA: &str = include_str!("../../../mechanics/tests/data/pinocchio-trees/tree15.json");

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .flat_map(|x| match x.as_array() {
            Some(row) => row.iter().map(|y| y.as_f64().unwrap()).collect(),
            None => vec![x.as_f64().unwrap()],
        })
        .collect()
}

#[test]
fn rotated_tip_frames_match_pinocchios_placement() {
    let model = UrdfModel::from_urdf_str(URDF).unwrap();
    let data: Value = serde_json::from_str(DATA).unwrap();
    let sys = DynamicLagrangian::new(model.chain.clone(), Vector3::zeros()).unwrap();
    let n = sys.dof();
    for name in ["left_tip", "right_tip"] {
        let tool = DynTool::<3>::at_frame(&model, name, Vector3::zeros()).unwrap();
        // the tip's own turn, not its link's: the bug this guards against dropped it
        assert!((tool.link_from_tool() - Matrix3::identity()).amax() > 0.5);
        for s in data["states"].as_array().unwrap() {
            let q = DVector::from_vec(numbers(&s["q"]));
            let frame = tool.frame(&sys, &q).unwrap();
            let want = &s["tips"][name];
            let close = |got: &[f64], want: &[f64], what: &str| {
                let err = got
                    .iter()
                    .zip(want)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(err < 1e-13, "{name} {what}: {err:e}");
            };
            close(
                frame.position.as_slice(),
                &numbers(&want["pos"]),
                "position",
            );
            close(
                frame.rotation.transpose().as_slice(),
                &numbers(&want["R"]),
                "rotation",
            );
            let rows = |m: &nalgebra::DMatrix<f64>| m.transpose().as_slice().to_vec();
            let jv = nalgebra::DMatrix::from_column_slice(3, n, frame.jacobian.as_slice());
            let jw = nalgebra::DMatrix::from_column_slice(3, n, frame.angular_jacobian.as_slice());
            close(&rows(&jv), &numbers(&want["Jv"]), "Jv");
            close(&rows(&jw), &numbers(&want["Jw"]), "Jw");
            let r = tool.rotation(&sys, &q).unwrap();
            assert_eq!(r, frame.rotation);
        }
    }
}
