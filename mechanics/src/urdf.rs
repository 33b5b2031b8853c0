//! Kinematic trees from URDF robot descriptions (parsed by the `urdf-rs` crate).
//!
//! Supported: a kinematic tree on a fixed base (one root link; a link may have several child
//! joints: two arms on a torso, four legs on a body) with `revolute`, `continuous` (treated as
//! revolute), `prismatic` and `fixed` joints. The moving joints are numbered depth first from
//! the root, the child joints of each link in the order of their names: Pinocchio's (urdfdom's)
//! order, so `q` means the same here as there. A serial chain is the case of one child joint
//! per link. Joint `<origin xyz rpy>`
//! follows URDF (`R = Rz(yaw) Ry(pitch) Rx(roll)`, see [`crate::spatial::rpy`]), and so does each
//! link's `<inertial>` with its own `<origin>`: the centre of mass is the origin's `xyz` and the
//! inertia tensor about it, given in the rotated inertial frame, is turned into link axes as
//! `R I Rᵀ`. Mimic tags and the geometry elements (`visual`, `collision`) are ignored.
//!
//! # Limits and losses
//! A moving joint's `<limit lower upper effort velocity>` becomes its
//! [`JointLimits`] and its `<dynamics damping friction>` its
//! [`JointLosses`]. URDF uses `0` (exporters write it for "unspecified", and
//! `urdf-rs` fills it in for an absent `<limit>`) and, from URDF 1.2, an omitted value (read as
//! infinite) for "no limit"; both are read as no limit: an `effort` or `velocity` of `0` or `∞`,
//! a position range with `lower = upper = 0` or an infinite end, and any position range on a
//! `continuous` joint. Anything else is validated: a NaN, a negative effort, velocity, damping or
//! friction, or `lower > upper` is a [`MechanicsError::InvalidLimit`] naming the joint.
//!
//! # Fixed joints
//! A fixed joint does not add a degree of freedom. Its child link is merged into the link it is
//! rigidly attached to (the nearest moving link towards the root): the masses add, the centre of
//! mass is the mass-weighted mean and the inertia tensors are combined by the parallel-axis
//! theorem, all in the moving link's frame. The fixed placement is composed into the placement of
//! the next moving joint. Links rigidly attached to the root (fixed joints before the first moving
//! joint) are part of the world: their placements compose into the first moving joint's placement
//! and their mass is irrelevant to the dynamics and is dropped.
//!
//! Every URDF link stays addressable by name through [`UrdfModel::frame`], which says on which
//! link of the tree (or on the base) it sits and where, rotation and translation: that is how a
//! tool frame such as `tool0` or `tip`, merged away by a fixed joint, is found again.
//!
//! # Example
//! ```
//! use covariant_mechanics::urdf::UrdfModel;
//! use nalgebra::Vector3;
//! let xml = r#"<robot name="pendulum">
//!   <link name="base"/>
//!   <joint name="hinge" type="continuous">
//!     <parent link="base"/><child link="arm"/>
//!     <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 1 0"/>
//!   </joint>
//!   <link name="arm">
//!     <inertial>
//!       <origin xyz="0 0 -0.5"/><mass value="2"/>
//!       <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/>
//!     </inertial>
//!   </link>
//!   <joint name="tool_mount" type="fixed">
//!     <parent link="arm"/><child link="tool"/><origin xyz="0 0 -1"/>
//!   </joint>
//!   <link name="tool"/>
//! </robot>"#;
//! let model = UrdfModel::from_urdf_str(xml).unwrap();
//! assert_eq!(model.chain.dof(), 1);
//! assert_eq!(model.chain.base, "base");
//! let tool = model.frame("tool").unwrap();
//! assert_eq!(tool.link, Some(0));
//! // the tool's origin in the arm's frame
//! assert_eq!(tool.point_in_link(&Vector3::zeros()), Vector3::new(0.0, 0.0, -1.0));
//! ```

use crate::body::RigidBody;
use crate::chain::Chain;
use crate::error::MechanicsError;
use crate::joint::{Joint, JointKind, JointLimits, JointLosses};
use crate::spatial::rpy;
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// The largest URDF file [`UrdfModel::from_urdf_file`] reads: 64 MiB (a robot of 10⁵ links takes
/// a few MB).
pub const MAX_URDF_BYTES: u64 = 64 << 20;

/// Where a URDF link's frame sits after fixed joints are merged: on which body, and its
/// placement (`body_from_frame`) in that body's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfFrame {
    /// The URDF link name.
    pub name: String,
    /// The chain link (index into [`Chain::links`]) the frame is rigidly attached to, or `None`
    /// for the base (the root link and links fixed to it, which do not move).
    pub link: Option<usize>,
    /// Rotation of the frame in the body's frame.
    pub rotation: Matrix3<f64>,
    /// Origin of the frame in the body's frame, m.
    pub translation: Vector3<f64>,
}

impl UrdfFrame {
    /// The coordinates, in the frame of the body it is attached to (chain link
    /// [`UrdfFrame::link`], or the base), of the point with coordinates `offset` in this frame:
    /// `translation + rotation · offset`. With the chain link index this is what
    /// [`Chain::point_position`] and [`Chain::point_jacobian`] take.
    pub fn point_in_link(&self, offset: &Vector3<f64>) -> Vector3<f64> {
        self.translation + self.rotation * offset
    }
}

/// A chain imported from URDF, with every URDF link's frame (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfModel {
    /// The kinematic tree of the moving joints. [`Chain::base`] is the root link's name and the
    /// tree's links carry the names of the URDF links moved by the joints.
    pub chain: Chain,
    /// Every URDF link's frame, depth first from the root: moving links at the identity of
    /// their own link of the tree, merged links (children of fixed joints) at their composed
    /// placement.
    pub frames: Vec<UrdfFrame>,
}

impl UrdfModel {
    /// Imports a kinematic tree (or chain) from URDF text.
    ///
    /// # Errors
    /// [`MechanicsError::Urdf`], naming the offending element, for malformed XML, a link with
    /// two parent joints or a loop, more than
    /// one root link, a joint referring to an undefined link, an unsupported joint type
    /// (`floating`, `planar`, `spherical`), or a moving link without mass (no `<inertial>` on it
    /// or on links fixed to it). [`MechanicsError::InvalidJoint`] or
    /// [`MechanicsError::InvalidInertia`] / [`MechanicsError::NonPositiveMass`] for a zero
    /// joint axis or a non-physical inertial.
    pub fn from_urdf_str(xml: &str) -> Result<Self, MechanicsError> {
        let robot = urdf_rs::read_from_string(xml)
            .map_err(|e| MechanicsError::Urdf(format!("malformed URDF XML: {e}")))?;
        build(&robot)
    }

    /// Imports a kinematic tree (or chain) from a URDF file.
    ///
    /// # Errors
    /// [`MechanicsError::Urdf`] naming the file if it cannot be read, is not a regular file (a
    /// device such as `/dev/zero`, a folder) or is larger than [`MAX_URDF_BYTES`]; otherwise as
    /// [`UrdfModel::from_urdf_str`], with the file named in URDF errors.
    pub fn from_urdf_file(path: &Path) -> Result<Self, MechanicsError> {
        let cannot =
            |why: String| MechanicsError::Urdf(format!("cannot read `{}`: {why}", path.display()));
        let meta = std::fs::metadata(path).map_err(|e| cannot(e.to_string()))?;
        if !meta.is_file() {
            return Err(cannot("not a regular file".into()));
        }
        if meta.len() > MAX_URDF_BYTES {
            return Err(cannot(format!(
                "{} bytes, more than the {MAX_URDF_BYTES}-byte limit of a URDF file",
                meta.len()
            )));
        }
        let xml = std::fs::read_to_string(path).map_err(|e| cannot(e.to_string()))?;
        UrdfModel::from_urdf_str(&xml).map_err(|e| match e {
            MechanicsError::Urdf(msg) => {
                MechanicsError::Urdf(format!("`{}`: {msg}", path.display()))
            }
            other => other,
        })
    }

    /// The frame of the URDF link called `name` (moving, merged or base).
    pub fn frame(&self, name: &str) -> Option<&UrdfFrame> {
        self.frames.iter().find(|f| f.name == name)
    }

    /// Where the point `offset` of the URDF link `name`'s frame sits on the chain: the chain
    /// link carrying it (`None` for the base and links fixed to it) and its coordinates in that
    /// link's frame ([`UrdfFrame::point_in_link`]). The one lookup behind a tool at a named frame.
    ///
    /// # Errors
    /// [`MechanicsError::UnknownLink`] if the URDF has no link of that name.
    pub fn locate(
        &self,
        name: &str,
        offset: &Vector3<f64>,
    ) -> Result<(Option<usize>, Vector3<f64>), MechanicsError> {
        let frame = self
            .frame(name)
            .ok_or_else(|| MechanicsError::UnknownLink {
                name: name.into(),
                known: self.frames.iter().map(|f| f.name.clone()).collect(),
            })?;
        Ok((frame.link, frame.point_in_link(offset)))
    }
}

/// Imports the serial chain of a URDF robot; see [`UrdfModel::from_urdf_str`] (which also keeps
/// the frames of links merged by fixed joints).
///
/// # Errors
/// As [`UrdfModel::from_urdf_str`].
pub fn chain_from_urdf_str(xml: &str) -> Result<Chain, MechanicsError> {
    Ok(UrdfModel::from_urdf_str(xml)?.chain)
}

/// Imports the serial chain of a URDF file; see [`UrdfModel::from_urdf_file`].
///
/// # Errors
/// As [`UrdfModel::from_urdf_file`].
pub fn chain_from_urdf_file(path: &Path) -> Result<Chain, MechanicsError> {
    Ok(UrdfModel::from_urdf_file(path)?.chain)
}

/// The limits of a moving URDF joint, with `0` and `∞` read as "no limit" (see the
/// [module docs](self)).
fn limits_of(joint: &urdf_rs::Joint) -> Result<JointLimits, MechanicsError> {
    let l = &joint.limit;
    // NaN and negative values pass through to the validation, which names them.
    let bound = |x: f64| (x.is_nan() || (x != 0.0 && x != f64::INFINITY)).then_some(x);
    let continuous = matches!(joint.joint_type, urdf_rs::JointType::Continuous);
    let unspecified = (l.lower == 0.0 && l.upper == 0.0)
        || l.lower == f64::NEG_INFINITY
        || l.upper == f64::INFINITY;
    let position = (!continuous && !unspecified).then_some((l.lower, l.upper));
    JointLimits::new(&joint.name, position, bound(l.effort), bound(l.velocity))
}

fn err(msg: String) -> MechanicsError {
    MechanicsError::Urdf(msg)
}

/// Inertial parameters in some body frame: mass, centre of mass, inertia about it.
#[derive(Clone, Copy, Debug)]
struct MassProps {
    mass: f64,
    com: Vector3<f64>,
    inertia: Matrix3<f64>,
}

impl MassProps {
    /// No mass at all.
    const EMPTY: MassProps = MassProps {
        mass: 0.0,
        com: Vector3::new(0.0, 0.0, 0.0),
        inertia: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// The link's own `<inertial>` in its link frame.
    fn of_link(link: &urdf_rs::Link) -> MassProps {
        let i = &link.inertial;
        let t = &i.inertia;
        let local = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        let (o, r) = (&i.origin.xyz, &i.origin.rpy);
        let rot = rpy(r[0], r[1], r[2]);
        let inertia = if rot == Matrix3::identity() {
            local
        } else {
            rot * local * rot.transpose()
        };
        MassProps {
            mass: i.mass.value,
            com: Vector3::new(o[0], o[1], o[2]),
            inertia,
        }
    }

    /// The same body seen from a frame in which this one is placed at `(rot, trans)`.
    fn transformed(&self, rot: &Matrix3<f64>, trans: &Vector3<f64>) -> MassProps {
        MassProps {
            mass: self.mass,
            com: trans + rot * self.com,
            inertia: rot * self.inertia * rot.transpose(),
        }
    }

    fn is_empty(&self) -> bool {
        self.mass == 0.0 && self.inertia == Matrix3::zeros()
    }

    /// The composite body (parallel-axis theorem about the combined centre of mass).
    fn merged(&self, o: &MassProps) -> MassProps {
        if o.is_empty() {
            return *self;
        }
        if self.is_empty() {
            return *o;
        }
        let mass = self.mass + o.mass;
        let com = if mass != 0.0 {
            (self.com * self.mass + o.com * o.mass) / mass
        } else {
            self.com
        };
        let shift =
            |m: f64, d: Vector3<f64>| (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * m;
        let inertia = self.inertia
            + shift(self.mass, self.com - com)
            + o.inertia
            + shift(o.mass, o.com - com);
        MassProps { mass, com, inertia }
    }
}

fn build(robot: &urdf_rs::Robot) -> Result<UrdfModel, MechanicsError> {
    let mut link_index = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(err(format!("link `{}` is defined twice", l.name)));
        }
    }
    if robot.links.is_empty() {
        return Err(err(format!("robot `{}` has no <link>", robot.name)));
    }
    let mut joint_names = HashMap::new();
    // parent_joint[link]: index into robot.joints; children[link]: its child joints.
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (j, joint) in robot.joints.iter().enumerate() {
        if joint_names.insert(joint.name.as_str(), j).is_some() {
            return Err(err(format!("joint `{}` is defined twice", joint.name)));
        }
        let find = |role: &str, name: &str| {
            link_index.get(name).copied().ok_or_else(|| {
                err(format!(
                    "joint `{}`: {role} link `{name}` is not defined",
                    joint.name
                ))
            })
        };
        let parent = find("parent", &joint.parent.link)?;
        let child = find("child", &joint.child.link)?;
        if parent == child {
            return Err(err(format!(
                "joint `{}` connects link `{}` to itself (a loop)",
                joint.name, joint.parent.link
            )));
        }
        if let Some(other) = parent_joint[child] {
            return Err(err(format!(
                "link `{}` is the child of two joints, `{}` and `{}` (a loop or closed chain)",
                joint.child.link, robot.joints[other].name, joint.name
            )));
        }
        parent_joint[child] = Some(j);
        children[parent].push(j);
    }
    // Pinocchio's (urdfdom's) order: the child joints of a link by name.
    for c in &mut children {
        c.sort_by(|&a, &b| robot.joints[a].name.cmp(&robot.joints[b].name));
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(err(format!(
                "robot `{}` has no root link: the joints form a loop",
                robot.name
            )));
        }
        many => {
            let names: Vec<String> = many
                .iter()
                .map(|&l| format!("`{}`", robot.links[l].name))
                .collect();
            return Err(err(format!(
                "robot `{}` has more than one root link: {}",
                robot.name,
                names.join(", ")
            )));
        }
    };

    // Depth first from the root (an explicit stack: no recursion depth from the input), each
    // link's child joints in name order. A link reached through a moving joint becomes the next
    // body of the tree, in the order it is reached; a link reached through a fixed joint is
    // merged into the body it hangs from, at its placement there.
    struct Body {
        name: String,
        joint_name: String,
        joint: Joint,
        parent: Option<usize>,
        props: MassProps,
    }
    let mut bodies: Vec<Body> = Vec::new();
    let mut frames = Vec::with_capacity(robot.links.len());
    let mut visited = vec![false; robot.links.len()];
    // (URDF link, the joint it hangs from, the body that joint's parent link is on and the
    // parent link's placement in that body)
    type Visit = (
        usize,
        Option<usize>,
        Option<usize>,
        Matrix3<f64>,
        Vector3<f64>,
    );
    let mut stack: Vec<Visit> = vec![(root, None, None, Matrix3::identity(), Vector3::zeros())];
    while let Some((current, via, on, rot, trans)) = stack.pop() {
        visited[current] = true;
        let link = &robot.links[current];
        // the placement of this link's frame (for a moving joint: of the joint frame) in `on`
        let (attached, rot, trans) = match via {
            None => (None, rot, trans),
            Some(j) => {
                let joint = &robot.joints[j];
                let (x, r) = (&joint.origin.xyz, &joint.origin.rpy);
                let new_rot = rot * rpy(r[0], r[1], r[2]);
                let new_trans = trans + rot * Vector3::new(x[0], x[1], x[2]);
                match joint_kind(joint)? {
                    None => (on, new_rot, new_trans),
                    Some(kind) => {
                        let a = &joint.axis.xyz;
                        let mut jt = Joint::new(
                            &joint.name,
                            kind,
                            new_rot,
                            new_trans,
                            Vector3::new(a[0], a[1], a[2]),
                        )?;
                        jt.limits = limits_of(joint)?;
                        if let Some(d) = &joint.dynamics {
                            jt.losses = JointLosses::new(&joint.name, d.damping, d.friction)?;
                        }
                        bodies.push(Body {
                            name: link.name.clone(),
                            joint_name: joint.name.clone(),
                            joint: jt,
                            parent: on,
                            props: MassProps::EMPTY,
                        });
                        (
                            Some(bodies.len() - 1),
                            Matrix3::identity(),
                            Vector3::zeros(),
                        )
                    }
                }
            }
        };
        // the links fixed to the base are part of the world: their mass is irrelevant
        if let Some(b) = attached {
            let props = MassProps::of_link(link).transformed(&rot, &trans);
            bodies[b].props = bodies[b].props.merged(&props);
        }
        frames.push(UrdfFrame {
            name: link.name.clone(),
            link: attached,
            rotation: rot,
            translation: trans,
        });
        for &j in children[current].iter().rev() {
            let child = link_index[robot.joints[j].child.link.as_str()];
            stack.push((child, Some(j), attached, rot, trans));
        }
    }
    if let Some(l) = visited.iter().position(|v| !v) {
        return Err(err(format!(
            "link `{}` is not connected to the root `{}` (its joints form a loop)",
            robot.links[l].name, robot.links[root].name
        )));
    }
    let mut chain = Chain::new(&robot.links[root].name);
    for b in bodies {
        if b.props.mass == 0.0 {
            return Err(err(format!(
                "link `{}` (moved by joint `{}`) has no mass: it has no <inertial> and no link \
                 fixed to it supplies one",
                b.name, b.joint_name
            )));
        }
        let body = RigidBody::new(&b.name, b.props.mass, b.props.com, b.props.inertia)?;
        chain.push_child(b.parent, &b.name, b.joint, body)?;
    }
    Ok(UrdfModel { chain, frames })
}

/// The kind of a URDF joint: `Some` for a moving joint, `None` for a fixed one.
///
/// # Errors
/// [`MechanicsError::Urdf`] for an unsupported joint type.
fn joint_kind(joint: &urdf_rs::Joint) -> Result<Option<JointKind>, MechanicsError> {
    match joint.joint_type {
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
            Ok(Some(JointKind::Revolute))
        }
        urdf_rs::JointType::Prismatic => Ok(Some(JointKind::Prismatic)),
        urdf_rs::JointType::Fixed => Ok(None),
        ref other => Err(err(format!(
            "joint `{}` has unsupported type `{}` (supported: revolute, continuous, prismatic, \
             fixed)",
            joint.name,
            format!("{other:?}").to_lowercase()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merging_uses_the_parallel_axis_theorem() {
        let a = MassProps {
            mass: 1.0,
            com: Vector3::new(1.0, 0.0, 0.0),
            inertia: Matrix3::identity(),
        };
        let b = MassProps {
            mass: 3.0,
            com: Vector3::new(-1.0, 0.0, 0.0),
            inertia: Matrix3::identity() * 2.0,
        };
        let c = a.merged(&b);
        assert_eq!(c.mass, 4.0);
        assert_eq!(c.com, Vector3::new(-0.5, 0.0, 0.0));
        // offsets 1.5 and 0.5 along x: m d² = 2.25 + 0.75 about y and z
        let want = Matrix3::from_diagonal(&Vector3::new(3.0, 6.0, 6.0));
        assert!((c.inertia - want).amax() < 1e-15);
        let empty = MassProps {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        };
        assert_eq!(a.merged(&empty).com, a.com);
        assert_eq!(empty.merged(&a).inertia, a.inertia);
    }

    #[test]
    fn transforming_rotates_and_shifts() {
        let a = MassProps {
            mass: 2.0,
            com: Vector3::new(1.0, 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0)),
        };
        let r = rpy(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let b = a.transformed(&r, &Vector3::new(0.0, 0.0, 1.0));
        assert!((b.com - Vector3::new(0.0, 1.0, 1.0)).amax() < 1e-15);
        assert!((b.inertia - Matrix3::from_diagonal(&Vector3::new(2.0, 1.0, 3.0))).amax() < 1e-15);
    }
}
