//! `covariant dynamics`: the dynamics of a URDF chain at one state, as one JSON object.

use super::parse::{self, Numbers, ToolSpec};
use super::{CliError, model};
use clap::Args;
use covariant_mechanics::dynamic::DynamicLagrangian;
use nalgebra::{DMatrix, DVector, Vector3};
use serde_json::{Value, json};
use std::path::PathBuf;

/// Arguments of `covariant dynamics`.
#[derive(Debug, Args)]
pub struct DynamicsArgs {
    /// The robot: a URDF serial chain (revolute, continuous, prismatic and fixed joints).
    #[arg(long, value_name = "FILE")]
    pub urdf: PathBuf,
    /// Joint positions, one per moving joint from the base, comma-separated (rad or m).
    #[arg(long, value_name = "Q", value_parser = parse::number_list, allow_hyphen_values = true)]
    pub q: Numbers,
    /// Joint velocities, comma-separated [default: zero].
    #[arg(long, value_name = "V", value_parser = parse::number_list, allow_hyphen_values = true)]
    pub v: Option<Numbers>,
    /// Joint torques and forces for the forward dynamics, comma-separated [default: zero].
    #[arg(long, value_name = "T", value_parser = parse::number_list, allow_hyphen_values = true)]
    pub tau: Option<Numbers>,
    /// Gravity in world coordinates, m/s².
    #[arg(
        long,
        value_name = "GX,GY,GZ",
        value_parser = parse::vector3,
        allow_hyphen_values = true,
        default_value = "0,0,-9.81"
    )]
    pub gravity: Vector3<f64>,
    /// The tool point: a URDF link name (links merged by fixed joints too) and an optional
    /// offset in its frame [default: the origin of the last moving link].
    #[arg(long, value_name = "LINK[@X,Y,Z]", value_parser = parse::tool)]
    pub tool: Option<ToolSpec>,
    /// Indent the JSON output.
    #[arg(long)]
    pub pretty: bool,
}

fn vector(v: &DVector<f64>) -> Value {
    json!(v.as_slice())
}

fn matrix(m: &DMatrix<f64>) -> Value {
    let rows: Vec<Vec<f64>> = (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect();
    json!(rows)
}

/// Computes the JSON object of `covariant dynamics`: `dof`, `q`, `v`, `tau`, `mass_matrix`
/// (rows), `gravity_torque`, `coriolis_torque`, `forward_dynamics`, `christoffel`
/// (`christoffel[k][i][j] = Γᵏᵢⱼ`, second kind), `tool_position` and `tool_jacobian` (3 rows).
///
/// # Errors
/// A [`CliError`] for an unreadable or unsupported URDF, a state of the wrong length, an unknown
/// tool link, or a mass matrix that is not positive definite.
pub fn evaluate(args: &DynamicsArgs) -> Result<Value, CliError> {
    let urdf = model::load(&args.urdf)?;
    let tool = model::resolve_tool(&urdf, args.tool.as_ref())?;
    let system = DynamicLagrangian::new(urdf.chain, args.gravity)?;
    let n = system.dof();
    let zeros = vec![0.0; n];
    let q = args.q.0.as_slice();
    let v = args.v.as_ref().map_or(zeros.as_slice(), |v| v.0.as_slice());
    let tau = args
        .tau
        .as_ref()
        .map_or(zeros.as_slice(), |t| t.0.as_slice());
    for (option, x) in [("--q", q), ("--v", v), ("--tau", tau)] {
        parse::check_len(option, x, n).map_err(CliError::usage)?;
    }
    let mass = system.mass_matrix(q)?;
    let gravity = system.gravity_torque(q)?;
    let coriolis = system.coriolis_torque(q, v)?;
    let qdd = system.forward_dynamics(q, v, tau)?;
    let gamma = system.christoffel(q)?;
    let (position, jacobian) = model::tool_kinematics(&system, &tool, q)?;
    let christoffel: Vec<Value> = gamma.second.iter().map(matrix).collect();
    Ok(json!({
        "dof": n,
        "q": q,
        "v": v,
        "tau": tau,
        "mass_matrix": matrix(&mass),
        "gravity_torque": vector(&gravity),
        "coriolis_torque": vector(&coriolis),
        "forward_dynamics": vector(&qdd),
        "christoffel": christoffel,
        "tool_position": position.as_slice(),
        "tool_jacobian": matrix(&jacobian),
    }))
}

/// Runs `covariant dynamics`: prints the object of [`evaluate`] on one line (or indented with
/// `--pretty`).
///
/// # Errors
/// As [`evaluate`].
pub fn run(args: &DynamicsArgs) -> Result<(), CliError> {
    let out = evaluate(args)?;
    let text = if args.pretty {
        serde_json::to_string_pretty(&out)
    } else {
        serde_json::to_string(&out)
    };
    println!(
        "{}",
        text.map_err(|e| CliError::failure(format!("cannot write JSON: {e}")))?
    );
    Ok(())
}
