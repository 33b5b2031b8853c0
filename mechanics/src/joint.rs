//! Joints: their kind, placement in the parent link and axis.

use crate::error::MechanicsError;
use crate::spatial::skew;
use nalgebra::{Matrix3, Vector3};

/// The kind of a one-degree-of-freedom joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation by `q` about the axis (an angle coordinate).
    Revolute,
    /// Translation by `q` along the axis.
    Prismatic,
}

/// A joint: `parent_from_joint` placement (rotation and translation of the joint frame in the
/// parent link's frame) and a unit axis in the joint frame. The child link's frame is the joint
/// frame moved by the joint: `parent_from_child = parent_from_joint · Rot(axis, q)` (or
/// `· Trans(axis q)`), as in URDF.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name (used in errors and output).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Rotation of the joint frame in the parent frame.
    pub rotation: Matrix3<f64>,
    /// Origin of the joint frame in the parent frame, m.
    pub translation: Vector3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    pub(crate) axis_skew: Matrix3<f64>,
    pub(crate) axis_skew2: Matrix3<f64>,
}

impl Joint {
    /// A validated joint; the axis is normalized.
    ///
    /// # Errors
    /// [`MechanicsError::InvalidJoint`] for a zero or non-finite axis, a non-finite placement,
    /// or a rotation that is not orthonormal.
    pub fn new(
        name: &str,
        kind: JointKind,
        rotation: Matrix3<f64>,
        translation: Vector3<f64>,
        axis: Vector3<f64>,
    ) -> Result<Self, MechanicsError> {
        let bad = |reason: &str| MechanicsError::InvalidJoint {
            joint: name.into(),
            reason: reason.into(),
        };
        if !(rotation
            .iter()
            .chain(translation.iter())
            .all(|x| x.is_finite()))
        {
            return Err(bad("placement is not finite"));
        }
        if (rotation.transpose() * rotation - Matrix3::identity()).amax() > 1e-9
            || rotation.determinant() < 0.0
        {
            return Err(bad("placement rotation is not a rotation matrix"));
        }
        let n = axis.norm();
        if !(n.is_finite() && n > 1e-12) {
            return Err(bad("axis must be a non-zero finite vector"));
        }
        let axis = axis / n;
        let k = skew(&axis);
        Ok(Joint {
            name: name.into(),
            kind,
            rotation,
            translation,
            axis,
            axis_skew: k,
            axis_skew2: k * k,
        })
    }

    /// A revolute joint about the `z` axis of its frame, placed at `translation` with no rotation
    /// (the joints of a planar arm in the x-y plane).
    pub fn revolute_z(name: &str, translation: Vector3<f64>) -> Self {
        Joint::new(
            name,
            JointKind::Revolute,
            Matrix3::identity(),
            translation,
            Vector3::z(),
        )
        .expect("a z-axis joint at a finite translation is valid")
    }
}
