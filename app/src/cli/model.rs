//! Loading URDF models and resolving tool points for the subcommands.

use super::CliError;
use super::parse::ToolSpec;
use covariant_app::tool_frame::{ToolPoint, tool_point};
use covariant_mechanics::dynamic::DynamicLagrangian;
use covariant_mechanics::urdf::UrdfModel;
use nalgebra::{DMatrix, Vector3};
use std::path::Path;

/// Reads a URDF file into a model (a regular file of at most
/// [`MAX_INPUT_BYTES`](covariant_app::input::MAX_INPUT_BYTES)).
///
/// # Errors
/// A one-line [`CliError`] if the file cannot be read or is not a supported robot.
pub fn load(path: &Path) -> Result<UrdfModel, CliError> {
    covariant_app::input::read_urdf(path).map_err(CliError::from)
}

/// Resolves a tool specification with [`tool_point`]; `None` means the origin of the last
/// link's frame (of the base for a chain without joints).
///
/// # Errors
/// A [`CliError`] naming an unknown link and listing the known ones.
pub fn resolve_tool(model: &UrdfModel, tool: Option<&ToolSpec>) -> Result<ToolPoint, CliError> {
    let (link, offset) = match tool {
        Some(t) => (Some(t.link.as_str()), t.offset),
        None => (None, Vector3::zeros()),
    };
    tool_point(model, link, &offset).map_err(|e| CliError::usage(format!("--tool: {e}")))
}

/// The world position and the `3 × dof` translational Jacobian of a tool point at `q`.
///
/// # Errors
/// If `q` is not a valid state of the chain.
pub fn tool_kinematics(
    system: &DynamicLagrangian,
    tool: &ToolPoint,
    q: &[f64],
) -> Result<(Vector3<f64>, DMatrix<f64>), CliError> {
    match tool.link {
        Some(link) => Ok(system.point_jacobian(q, link, &tool.offset)?),
        None => Ok((tool.offset, DMatrix::zeros(3, system.dof()))),
    }
}
