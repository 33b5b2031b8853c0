//! Loading URDF models and resolving tool points for the subcommands.

use super::CliError;
use super::parse::ToolSpec;
use covariant_mechanics::dynamic::DynamicLagrangian;
use covariant_mechanics::urdf::UrdfModel;
use nalgebra::{DMatrix, Vector3};
use std::path::Path;

/// Reads a URDF file into a model.
///
/// # Errors
/// A one-line [`CliError`] if the file cannot be read or is not a supported serial chain.
pub fn load(path: &Path) -> Result<UrdfModel, CliError> {
    UrdfModel::from_urdf_file(path).map_err(CliError::from)
}

/// A tool point resolved against a model: the chain link carrying it (`None`: the fixed base)
/// and its coordinates in that link's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ToolPoint {
    /// The chain link index, or `None` for a point on the base.
    pub link: Option<usize>,
    /// The point in the frame of `link` (or of the base).
    pub offset: Vector3<f64>,
}

/// Resolves a tool specification; `None` means the origin of the last link's frame (of the
/// base for a chain without joints).
///
/// # Errors
/// A [`CliError`] naming an unknown link and listing the known ones.
pub fn resolve_tool(model: &UrdfModel, tool: Option<&ToolSpec>) -> Result<ToolPoint, CliError> {
    let Some(tool) = tool else {
        let n = model.chain.dof();
        return Ok(ToolPoint {
            link: n.checked_sub(1),
            offset: Vector3::zeros(),
        });
    };
    let frame = model.frame(&tool.link).ok_or_else(|| {
        let known: Vec<&str> = model.frames.iter().map(|f| f.name.as_str()).collect();
        CliError::usage(format!(
            "--tool: unknown link `{}` (the URDF has: {})",
            tool.link,
            known.join(", ")
        ))
    })?;
    Ok(ToolPoint {
        link: frame.link,
        offset: frame.point_in_link(&tool.offset),
    })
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
