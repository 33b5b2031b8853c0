//! The tool point of a URDF robot, resolved once for every caller of the application: the
//! scenario files' `tool_link`/`tool_offset` and the command line's `--tool LINK[@X,Y,Z]`.

use covariant_mechanics::MechanicsError;
use covariant_mechanics::urdf::UrdfModel;
use nalgebra::{Matrix3, Vector3};

/// A tool frame resolved against a model: the link carrying it (`None`: the fixed base), the
/// tool point's coordinates in that link's frame, and the frame's orientation there.
#[derive(Clone, Debug, PartialEq)]
pub struct ToolPoint {
    /// The link index (depth first from the base), or `None` for a point on the base.
    pub link: Option<usize>,
    /// The point in the frame of `link` (or of the base).
    pub offset: Vector3<f64>,
    /// The tool frame's orientation in the frame of `link` (a flange turned on its fixed joint);
    /// the identity for the default tool.
    pub link_from_tool: Matrix3<f64>,
}

/// Resolves a tool frame: `offset` in the frame of the URDF link `link` (a moving link, a link
/// merged into one by fixed joints, or the base), with that frame's orientation, or, for
/// `link = None`, `offset` in the frame of the last moving link (of the base for a chain without
/// joints).
///
/// # Errors
/// [`MechanicsError::UnknownLink`] naming the link and listing the known ones (the library's
/// list: every URDF link).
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
/// let err = tool_point(&model, Some("gripper"), &Vector3::zeros()).unwrap_err();
/// assert!(err.to_string().contains("`flange`"));
/// ```
pub fn tool_point(
    model: &UrdfModel,
    link: Option<&str>,
    offset: &Vector3<f64>,
) -> Result<ToolPoint, MechanicsError> {
    let Some(name) = link else {
        return Ok(ToolPoint {
            link: model.chain.dof().checked_sub(1),
            offset: *offset,
            link_from_tool: Matrix3::identity(),
        });
    };
    let (link, offset) = model.locate(name, offset)?;
    let link_from_tool = model
        .frame(name)
        .map_or(Matrix3::identity(), |f| f.rotation);
    Ok(ToolPoint {
        link,
        offset,
        link_from_tool,
    })
}
