//! `covariant dynamics`: the dynamics of a URDF robot (a chain or a kinematic tree) at one state,
//! as one JSON object.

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
    /// The robot: a URDF serial chain or kinematic tree on a fixed base (revolute, continuous,
    /// prismatic and fixed joints).
    #[arg(long, value_name = "FILE")]
    pub urdf: PathBuf,
    /// Joint positions, one per moving joint, depth first from the base (Pinocchio's order),
    /// comma-separated (rad or m).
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
    /// The keys to compute and print, comma-separated (`dof`, `q`, `v` and `tau` are always
    /// printed). `all` is every key. Default: every key, except `christoffel` (n³ numbers) for
    /// chains of more than 32 joints; ask for it by name there.
    #[arg(long, value_name = "KEYS", value_enum, value_delimiter = ',')]
    pub keys: Option<Vec<Key>>,
    /// Indent the JSON output.
    #[arg(long)]
    pub pretty: bool,
}

/// The computed keys of `covariant dynamics`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Key {
    /// Every key below.
    #[value(name = "all")]
    All,
    /// `M(q)`, rows.
    #[value(name = "mass_matrix")]
    MassMatrix,
    /// `g(q)`, the torque that holds the arm still.
    #[value(name = "gravity_torque")]
    GravityTorque,
    /// `C(q, v) v`.
    #[value(name = "coriolis_torque")]
    CoriolisTorque,
    /// `M⁻¹ (τ − C v − g)`.
    #[value(name = "forward_dynamics")]
    ForwardDynamics,
    /// `christoffel[k][i][j] = Γᵏᵢⱼ` (second kind): n³ numbers.
    #[value(name = "christoffel")]
    Christoffel,
    /// The tool point in world coordinates.
    #[value(name = "tool_position")]
    ToolPosition,
    /// The `3 × n` translational Jacobian of the tool point.
    #[value(name = "tool_jacobian")]
    ToolJacobian,
}

/// Chains with more joints than this leave `christoffel` out unless it is asked for.
pub const CHRISTOFFEL_DEFAULT_MAX_DOF: usize = 32;

impl Key {
    /// Every computed key, in output order.
    const EVERY: [Key; 7] = [
        Key::MassMatrix,
        Key::GravityTorque,
        Key::CoriolisTorque,
        Key::ForwardDynamics,
        Key::Christoffel,
        Key::ToolPosition,
        Key::ToolJacobian,
    ];
}

/// The keys to compute for a chain of `dof` joints: the requested ones (`all` expanded), or the
/// default of [`DynamicsArgs::keys`].
fn selected(keys: Option<&[Key]>, dof: usize) -> Vec<Key> {
    match keys {
        Some(keys) if keys.contains(&Key::All) => Key::EVERY.to_vec(),
        Some(keys) => Key::EVERY
            .into_iter()
            .filter(|k| keys.contains(k))
            .collect(),
        None => Key::EVERY
            .into_iter()
            .filter(|&k| k != Key::Christoffel || dof <= CHRISTOFFEL_DEFAULT_MAX_DOF)
            .collect(),
    }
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

/// Computes the JSON object of `covariant dynamics`: `dof`, `q`, `v`, `tau`, and the selected
/// keys among `mass_matrix` (rows), `gravity_torque`, `coriolis_torque`, `forward_dynamics`,
/// `christoffel` (`christoffel[k][i][j] = Γᵏᵢⱼ`, second kind), `tool_position` and
/// `tool_jacobian` (3 rows). Only the selected keys are computed.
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
    let mut out = serde_json::Map::new();
    out.insert("dof".into(), json!(n));
    out.insert("q".into(), json!(q));
    out.insert("v".into(), json!(v));
    out.insert("tau".into(), json!(tau));
    let keys = selected(args.keys.as_deref(), n);
    let mut kinematics = None;
    for key in keys {
        let (name, value) = match key {
            Key::MassMatrix => ("mass_matrix", matrix(&system.mass_matrix(q)?)),
            Key::GravityTorque => ("gravity_torque", vector(&system.gravity_torque(q)?)),
            Key::CoriolisTorque => ("coriolis_torque", vector(&system.coriolis_torque(q, v)?)),
            Key::ForwardDynamics => (
                "forward_dynamics",
                vector(&system.forward_dynamics(q, v, tau)?),
            ),
            Key::Christoffel => {
                let gamma = system.christoffel(q)?;
                let c: Vec<Value> = gamma.second_matrices().iter().map(matrix).collect();
                ("christoffel", json!(c))
            }
            Key::ToolPosition | Key::ToolJacobian => {
                if kinematics.is_none() {
                    kinematics = Some(model::tool_kinematics(&system, &tool, q)?);
                }
                let (position, jacobian) = kinematics.as_ref().expect("just computed");
                if key == Key::ToolPosition {
                    ("tool_position", json!(position.as_slice()))
                } else {
                    ("tool_jacobian", matrix(jacobian))
                }
            }
            Key::All => continue,
        };
        out.insert(name.into(), value);
    }
    Ok(Value::Object(out))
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
    say!(
        "{}",
        text.map_err(|e| CliError::failure(format!("cannot write JSON: {e}")))?
    );
    Ok(())
}
