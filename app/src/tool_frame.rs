//! The tool point of a URDF robot, resolved once for every caller of the application: the
//! scenario files' `tool_link`/`tool_offset` and the command line's `--tool LINK[@X,Y,Z]`.

use covariant_mechanics::urdf::UrdfModel;
use nalgebra::Vector3;
use std::fmt;

/// A tool point resolved against a model: the chain link carrying it (`None`: the fixed base)
/// and its coordinates in that link's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ToolPoint {
    /// The chain link index from the base, or `None` for a point on the base.
    pub link: Option<usize>,
    /// The point in the frame of `link` (or of the base).
    pub offset: Vector3<f64>,
}

/// A tool frame that the URDF does not have.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownLink {
    /// The name asked for.
    pub name: String,
    /// The URDF's link names (moving links and links merged into them by fixed joints).
    pub known: Vec<String>,
}

impl fmt::Display for UnknownLink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown link `{}` (the URDF has: {})",
            self.name,
            self.known.join(", ")
        )
    }
}

impl std::error::Error for UnknownLink {}

/// Resolves a tool point: `offset` in the frame of the URDF link `link` (a moving link, a link
/// merged into one by fixed joints, or the base), or, for `link = None`, `offset` in the frame of
/// the last moving link (of the base for a chain without joints).
///
/// # Errors
/// [`UnknownLink`] naming the link and listing the known ones.
///
/// # Example
/// ```
/// use covariant_app::tool_frame::tool_point;
/// use covariant_mechanics::urdf::UrdfModel;
/// use nalgebra::Vector3;
/// let urdf = r#"<robot name="r"><link name="base"/>
///   <link name="arm"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
///   <link name="flange"/>
///   <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
///     <limit effort="1" velocity="1" lower="-3" upper="3"/></joint>
///   <joint name="f" type="fixed"><parent link="arm"/><child link="flange"/><origin xyz="0.5 0 0"/></joint>
/// </robot>"#;
/// let model = UrdfModel::from_urdf_str(urdf).unwrap();
/// // the flange is merged into `arm`, half a metre along its x axis
/// let p = tool_point(&model, Some("flange"), &Vector3::new(0.0, 0.0, 0.1)).unwrap();
/// assert_eq!(p.link, Some(0));
/// assert_eq!(p.offset, Vector3::new(0.5, 0.0, 0.1));
/// assert!(tool_point(&model, Some("gripper"), &Vector3::zeros()).is_err());
/// ```
pub fn tool_point(
    model: &UrdfModel,
    link: Option<&str>,
    offset: &Vector3<f64>,
) -> Result<ToolPoint, UnknownLink> {
    let Some(name) = link else {
        return Ok(ToolPoint {
            link: model.chain.dof().checked_sub(1),
            offset: *offset,
        });
    };
    let (link, offset) = model.locate(name, offset).map_err(|_| UnknownLink {
        name: name.into(),
        known: model.frames.iter().map(|f| f.name.clone()).collect(),
    })?;
    Ok(ToolPoint { link, offset })
}
