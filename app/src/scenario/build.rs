//! Building the objects of a scenario: the robot (its chain and tool point, the URDF parsed
//! once), the surface, the regulator, the integrator, the initial state, and the typed
//! closed loop `Setup` that [`run`](super::run()) and [`basins`](super::basins()) share.

use super::error::{ScenarioError, invalid, rejected};
use super::format::{
    AngleKind, ControllerKind, Elbow, Integrator, RealSpec, RobotSpec, RotationSpec, Scenario,
    SimulationSpec, SurfaceSpec,
};
use super::summary::RealReport;
use crate::tool_frame::tool_point;
use covariant_control::hybrid::{HybridOptions, simulate_unilateral};
use covariant_control::{
    Bounds, ConstrainedRegulator, ConstrainedRegulatorOf, ControlError, Ellipsoid, ModelError,
    Orientation, Plane, PoseRegulatorOf, PostureOf, RealLoop, RealPlant, Record, Saturation,
    SensorNoise, SimOptions, SimulationOf, Sphere, Surface, Tool, ToolOf, ToolRegulator,
    ToolRegulatorOf, simulate, simulate_real,
};
use covariant_geom::Real;
use covariant_geom::integrate::{Adaptive, Method};
use covariant_mechanics::charts::{absolute_from_relative, relative_from_absolute};
use covariant_mechanics::model::JointAllocator;
use covariant_mechanics::sample_models::planar_rods;
use covariant_mechanics::{
    Chain, ChainScale, DynamicLagrangian, JointLosses, Lagrangian, MechanicsError, Model,
};
use nalgebra::{
    Const, DefaultAllocator, Dim, Dyn, Matrix3, OVector, Quaternion, Rotation3, SVector, Unit,
    UnitQuaternion, Vector3,
};

/// A built-in surface in `R^D`, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnySurface<const D: usize> {
    /// A plane (line).
    Plane(Plane<D>),
    /// A sphere (circle).
    Sphere(Sphere<D>),
    /// An ellipsoid (ellipse).
    Ellipsoid(Ellipsoid<D>),
}

impl<const D: usize> Surface<D> for AnySurface<D> {
    fn phi<T: Real>(&self, x: &SVector<T, D>) -> T {
        match self {
            AnySurface::Plane(s) => s.phi(x),
            AnySurface::Sphere(s) => s.phi(x),
            AnySurface::Ellipsoid(s) => s.phi(x),
        }
    }
}

/// A list of numbers of a field as a joint-space vector of dimension `dim` (one number per
/// joint).
pub(crate) fn joint_vector<Q: Dim>(
    field: &str,
    x: &[f64],
    dim: Q,
) -> Result<OVector<f64, Q>, ScenarioError>
where
    DefaultAllocator: JointAllocator<Q>,
{
    let n = dim.value();
    if x.len() != n {
        return Err(invalid(
            field,
            format!("expected {n} numbers (one per joint), got {}", x.len()),
        ));
    }
    if !x.iter().all(|v| v.is_finite()) {
        return Err(invalid(field, "numbers must be finite"));
    }
    Ok(OVector::from_column_slice_generic(dim, Const::<1>, x))
}

/// A list of numbers of a field as a `D`-vector.
pub(crate) fn vector<const D: usize>(
    field: &str,
    x: &[f64],
) -> Result<SVector<f64, D>, ScenarioError> {
    if x.len() != D {
        return Err(invalid(
            field,
            format!("expected {D} numbers, got {}", x.len()),
        ));
    }
    if !x.iter().all(|v| v.is_finite()) {
        return Err(invalid(field, "numbers must be finite"));
    }
    Ok(SVector::from_column_slice(x))
}

impl SurfaceSpec {
    /// The surface in `R^D`.
    ///
    /// # Errors
    /// A vector of the wrong length, or a surface the library rejects (a zero normal, a
    /// non-positive radius or semi-axis), naming the field.
    pub fn build<const D: usize>(&self) -> Result<AnySurface<D>, ScenarioError> {
        let center = |c: &Option<Vec<f64>>| match c {
            Some(c) => vector::<D>("surface.center", c),
            None => Ok(SVector::zeros()),
        };
        match self {
            SurfaceSpec::Plane { normal, offset, .. } => {
                Plane::new(vector::<D>("surface.normal", normal)?, *offset)
                    .map(AnySurface::Plane)
                    .map_err(|e| rejected("surface.normal", e))
            }
            SurfaceSpec::Sphere {
                center: c, radius, ..
            } => Sphere::new(center(c)?, *radius)
                .map(AnySurface::Sphere)
                .map_err(|e| rejected("surface.radius", e)),
            SurfaceSpec::Ellipsoid {
                center: c,
                semi_axes,
                ..
            } => Ellipsoid::new(center(c)?, vector::<D>("surface.semi_axes", semi_axes)?)
                .map(AnySurface::Ellipsoid)
                .map_err(|e| rejected("surface.semi_axes", e)),
        }
    }
}

/// The robot of a scenario, read once: its chain, the tool point (a link and an offset in its
/// frame) and whether it is a planar arm (then `D = 2` and angles are the paper's).
#[derive(Clone, Debug)]
pub(crate) struct Robot {
    pub chain: Chain,
    /// The link carrying the tool, the point in its frame and the tool frame's orientation
    /// there (URDF robots; planar arms use the far end of the last rod).
    pub tool: Option<(usize, Vector3<f64>, Matrix3<f64>)>,
}

impl Robot {
    /// Builds the robot of a scenario (a URDF file is parsed here, once).
    pub(crate) fn from_spec(spec: &RobotSpec) -> Result<Robot, ScenarioError> {
        match spec {
            RobotSpec::Planar {
                masses, lengths, ..
            } => {
                if masses.len() != lengths.len() {
                    return Err(invalid(
                        "robot.lengths",
                        format!("{} lengths for {} masses", lengths.len(), masses.len()),
                    ));
                }
                let chain =
                    planar_rods(masses, lengths).map_err(|e| rejected("robot.masses", e))?;
                Ok(Robot { chain, tool: None })
            }
            RobotSpec::Urdf {
                urdf,
                tool_link,
                tool_offset,
                ..
            } => {
                let model = crate::input::read_urdf(urdf).map_err(|e| rejected("robot.urdf", e))?;
                let offset = Vector3::from_column_slice(tool_offset);
                let point = tool_point(&model, tool_link.as_deref(), &offset)
                    .map_err(|e| rejected("robot.tool_link", e))?;
                let link = point.link.ok_or_else(|| {
                    invalid(
                        "robot.tool_link",
                        format!(
                            "`{}` is fixed to the base: a tool must move",
                            tool_link.as_deref().unwrap_or("the base")
                        ),
                    )
                })?;
                Ok(Robot {
                    chain: model.chain,
                    tool: Some((link, point.offset, point.link_from_tool)),
                })
            }
        }
    }

    fn tool<Q: Dim, const D: usize>(&self) -> Result<ToolOf<Q, D>, ScenarioError>
    where
        DefaultAllocator: JointAllocator<Q, D>,
    {
        match &self.tool {
            None => ToolOf::end_of_planar_arm(&self.chain).map_err(|e| rejected("robot", e)),
            Some((link, offset, link_from_tool)) => ToolOf::new(&self.chain, *link, *offset)
                .and_then(|t| t.with_rotation(*link_from_tool))
                .map_err(|e| rejected("robot.tool_link", e)),
        }
    }
}

pub(crate) fn gravity(s: &Scenario) -> Vector3<f64> {
    match &s.robot {
        RobotSpec::Planar { gravity, .. } | RobotSpec::Urdf { gravity, .. } => {
            Vector3::from_column_slice(gravity)
        }
    }
}

pub(crate) fn is_planar(s: &Scenario) -> bool {
    matches!(s.robot, RobotSpec::Planar { .. })
}

/// Relative joint angles from angles given in the scenario's chart (`initial.angles`).
pub(crate) fn to_relative<Q: Dim>(
    s: &Scenario,
    angles: Option<AngleKind>,
    mut q: OVector<f64, Q>,
) -> OVector<f64, Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    if is_planar(s) && angles != Some(AngleKind::Relative) {
        relative_from_absolute(q.as_mut_slice());
    }
    q
}

/// The reported angles: absolute link angles for planar arms.
pub(crate) fn reported<Q: Dim>(s: &Scenario, q: &OVector<f64, Q>) -> Vec<f64>
where
    DefaultAllocator: JointAllocator<Q>,
{
    let mut out = q.as_slice().to_vec();
    if is_planar(s) {
        absolute_from_relative(&mut out);
    }
    out
}

/// The integration method of `[simulation]`.
pub(crate) fn method(spec: &SimulationSpec) -> Result<Method, ScenarioError> {
    let step = || {
        if spec.step.is_finite() && spec.step > 0.0 {
            Ok(spec.step)
        } else {
            Err(invalid("simulation.step", "must be positive"))
        }
    };
    let stages = || {
        if (1..=3).contains(&spec.stages) {
            Ok(spec.stages)
        } else {
            Err(invalid(
                "simulation.stages",
                format!("Gauss-Legendre has 1, 2 or 3 stages, got {}", spec.stages),
            ))
        }
    };
    match spec.integrator {
        Integrator::Dopri5 => {
            if !(spec.rtol.is_finite() && spec.rtol > 0.0) {
                return Err(invalid("simulation.rtol", "must be positive"));
            }
            Ok(Method::Dopri5(Adaptive {
                rtol: spec.rtol,
                atol: spec.atol.unwrap_or(spec.rtol * 1e-2),
                h0: None,
                h_max: f64::INFINITY,
                h_min: 1e-14,
                max_steps: 50_000_000,
            }))
        }
        Integrator::Rk4 => Ok(Method::Rk4 { step: step()? }),
        Integrator::GaussLegendre => Ok(Method::GaussLegendre {
            step: step()?,
            stages: stages()?,
        }),
        Integrator::ConformalGaussLegendre => Ok(Method::ConformalGaussLegendre {
            step: step()?,
            stages: stages()?,
        }),
        Integrator::Rattle => Ok(Method::Rattle { step: step()? }),
    }
}

/// Checks that the integrator can run the scenario's closed loop: RATTLE integrates a
/// constrained controller under its constraint, and keeps it without the projection.
fn check_integrator(s: &Scenario) -> Result<(), ScenarioError> {
    if s.simulation.integrator != Integrator::Rattle {
        return Ok(());
    }
    if s.controller.kind != ControllerKind::Constrained {
        return Err(invalid(
            "simulation.integrator",
            "\"rattle\" integrates a closed loop under its constraint, and only \
             controller.kind = \"constrained\" has one: choose another integrator",
        ));
    }
    if s.simulation.project {
        return Err(invalid(
            "simulation.project",
            "\"rattle\" keeps the constraint to round-off itself: remove project = true",
        ));
    }
    Ok(())
}

/// The two-link closed-form elbow angle `q₂ = ±acos((|x|² − l₁² − l₂²) / (2 l₁ l₂))`.
fn elbow_angle(lengths: &[f64], x: &[f64], elbow: Elbow) -> Result<f64, ScenarioError> {
    if lengths.len() < 2 || x.len() != 2 {
        return Err(invalid(
            "controller.elbow",
            "needs the two-link arm and its target target.x",
        ));
    }
    let (l1, l2) = (lengths[0], lengths[1]);
    let r2 = x[0] * x[0] + x[1] * x[1];
    let c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if !(-1.0..=1.0).contains(&c) {
        return Err(invalid(
            "target.x",
            format!(
                "outside the workspace {} <= |x| <= {} of the two-link arm",
                (l1 - l2).abs(),
                l1 + l2
            ),
        ));
    }
    let q2 = c.acos();
    Ok(match elbow {
        Elbow::Up => q2,
        Elbow::Down => -q2,
    })
}

/// How far a scenario's unit vector or quaternion may be from unit length (it is then
/// normalized): numbers written to 8 digits pass, a wrong vector does not.
const UNIT_TOL: f64 = 1e-6;

/// A unit 3-vector of the field `field`, normalized within [`UNIT_TOL`].
fn unit_vector(field: &str, x: &[f64]) -> Result<Vector3<f64>, ScenarioError> {
    let v = vector::<3>(field, x)?;
    let n = v.norm();
    if (n - 1.0).abs() > UNIT_TOL {
        return Err(invalid(
            field,
            format!("must be a unit vector, got norm {n}"),
        ));
    }
    Ok(v / n)
}

/// The orientation target of `[target]` (`axis` with `tool_axis`, or `rotation`) with the gain
/// `controller.k_r`, if the scenario has one.
///
/// # Errors
/// [`ScenarioError::Invalid`] naming the key: both `axis` and `rotation`, `tool_axis` without
/// `axis`, a vector or quaternion that is not unit (within 1e-6), a non-finite angle, a missing
/// or non-positive `k_r` (or `k_r` without a target), an orientation target on a planar arm or
/// with a surface.
pub(crate) fn orientation(s: &Scenario) -> Result<Option<Orientation>, ScenarioError> {
    let t = &s.target;
    let k_r = s.controller.k_r;
    if t.axis.is_none() && t.rotation.is_none() {
        if t.tool_axis.is_some() {
            return Err(invalid(
                "target.tool_axis",
                "needs target.axis (the direction to point along)",
            ));
        }
        if k_r.is_some() {
            return Err(invalid(
                "controller.k_r",
                "an orientation gain needs an orientation target (target.axis or target.rotation)",
            ));
        }
        return Ok(None);
    }
    if is_planar(s) {
        return Err(invalid(
            "target",
            "orientation targets need a spatial (URDF) robot",
        ));
    }
    if s.controller.kind == ControllerKind::Constrained || !s.surface.is_empty() {
        return Err(invalid(
            "target",
            "orientation targets are regulated without a surface (no [surface], controller.kind = \"regulator\" or \"lyapunov\")",
        ));
    }
    let k_r = k_r.ok_or_else(|| invalid("controller.k_r", "required by an orientation target"))?;
    let gain = |e: ControlError| rejected("controller.k_r", e);
    match (&t.axis, &t.rotation) {
        (Some(_), Some(_)) => Err(invalid(
            "target.rotation",
            "give target.axis (pointing) or target.rotation (full pose), not both",
        )),
        (Some(axis), None) => {
            let d = unit_vector("target.axis", axis)?;
            let e = match &t.tool_axis {
                Some(e) => unit_vector("target.tool_axis", e)?,
                None => Vector3::z(),
            };
            Orientation::pointing(e, d, k_r).map(Some).map_err(gain)
        }
        (None, Some(r)) => {
            let r_d = rotation_matrix(r)?;
            Orientation::rotation(r_d, k_r).map(Some).map_err(gain)
        }
        (None, None) => Ok(None),
    }
}

/// The rotation matrix of a scenario's `rotation`.
fn rotation_matrix(r: &RotationSpec) -> Result<Matrix3<f64>, ScenarioError> {
    match r {
        RotationSpec::AxisAngle([x, y, z, angle]) => {
            let axis = unit_vector("target.rotation.axis_angle", &[*x, *y, *z])?;
            if !angle.is_finite() {
                return Err(invalid(
                    "target.rotation.axis_angle",
                    "the angle must be finite",
                ));
            }
            Ok(*Rotation3::from_axis_angle(&Unit::new_unchecked(axis), *angle).matrix())
        }
        RotationSpec::Quaternion([w, x, y, z]) => {
            let q = Quaternion::new(*w, *x, *y, *z);
            let n = q.norm();
            if !(q.coords.iter().all(|c| c.is_finite()) && (n - 1.0).abs() <= UNIT_TOL) {
                return Err(invalid(
                    "target.rotation.quaternion",
                    format!("must be a unit quaternion [w, x, y, z], got norm {n}"),
                ));
            }
            Ok(*UnitQuaternion::from_quaternion(q)
                .to_rotation_matrix()
                .matrix())
        }
    }
}

fn regulator<Q: Dim, const D: usize>(
    s: &Scenario,
    tool: ToolOf<Q, D>,
    dim: Q,
) -> Result<ToolRegulatorOf<Q, D>, ScenarioError>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    let c = &s.controller;
    let field = |e: ControlError| match &e {
        ControlError::InvalidParameter { name, .. } => {
            let name = format!("controller.{name}");
            rejected(&name, e)
        }
        _ => rejected("controller", e),
    };
    let pointing_alone = s.target.axis.is_some() && s.target.rotation.is_none();
    let reg = match (s.target.x.is_empty(), c.k1) {
        (false, Some(k1)) => {
            let target = vector::<D>("target.x", &s.target.x)?;
            ToolRegulatorOf::new(tool, target, k1, c.k).map_err(field)?
        }
        (false, None) => {
            return Err(invalid(
                "controller.k1",
                "required by the position target target.x",
            ));
        }
        // pointing alone: V = k_r (1 − d · R e) (+ V_p), the tool point free
        (true, None) if pointing_alone => {
            ToolRegulatorOf::damping_only(tool, c.k).map_err(field)?
        }
        (true, Some(_)) if pointing_alone => {
            return Err(invalid(
                "controller.k1",
                "a pointing target without target.x has no position term: leave k1 out",
            ));
        }
        (true, _) => {
            return Err(invalid(
                "target.x",
                "required (only a pointing target, target.axis, may go without a position)",
            ));
        }
    };
    if c.kind != ControllerKind::Lyapunov {
        if c.posture_stiffness.is_some() || c.posture_target.is_some() || c.elbow.is_some() {
            return Err(invalid(
                "controller.posture_stiffness",
                "posture terms belong to kind = \"lyapunov\"",
            ));
        }
        return Ok(reg);
    }
    let stiffness = joint_vector(
        "controller.posture_stiffness",
        c.posture_stiffness
            .as_ref()
            .ok_or_else(|| invalid("controller.posture_stiffness", "required by lyapunov"))?,
        dim,
    )?;
    let target_q = match (&c.posture_target, c.elbow, &s.robot) {
        (Some(t), None, _) => joint_vector("controller.posture_target", t, dim)?,
        (None, Some(elbow), RobotSpec::Planar { lengths, .. }) if dim.value() == 2 => {
            let mut t = OVector::<f64, Q>::zeros_generic(dim, Const::<1>);
            t[1] = elbow_angle(lengths, &s.target.x, elbow)?;
            t
        }
        (None, Some(_), _) => {
            return Err(invalid(
                "controller.elbow",
                "elbow branches are defined for the two-link planar arm only",
            ));
        }
        _ => {
            return Err(invalid(
                "controller.posture_target",
                "give exactly one of posture_target and elbow",
            ));
        }
    };
    let posture = PostureOf::new(stiffness, target_q).map_err(field)?;
    Ok(reg.with_posture(posture))
}

/// The plant model of a scenario: a [`Lagrangian`] when the chain's size is one the app
/// compiles a fixed-size path for (planar arms of 1 to 4 links, chains of 1 to 7 joints: the
/// fastest kernels), a [`DynamicLagrangian`] for every other size. Everything else — the
/// regulators, the contact force, the closed loop, the equilibrium analysis, the report — is
/// the same code for both, generic over [`Model`]: the fixed sizes are a fast path, not a
/// limit on features.
pub(crate) trait ScenarioPlant: covariant_control::Plant + Sync
where
    DefaultAllocator: JointAllocator<Self::Dim>,
{
    /// The plant of `chain` under `gravity`.
    fn build(chain: Chain, gravity: Vector3<f64>) -> Result<Self, MechanicsError>;

    /// The real loop of the scenario's `[real]` table `spec` for this plant size, built and
    /// checked: the plant chain with its losses, the controller's model and controllers, the
    /// actuators and sensors. `surface` is the constrained controller's surface, if any.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the `real.*` field at fault; for a plant sized at run time,
    /// one naming `real` (the real loop is written for sizes fixed at compile time).
    fn real_loop<const D: usize>(
        s: &Scenario,
        spec: &RealSpec,
        robot: &Robot,
        reg: &ToolRegulatorOf<Self::Dim, D>,
        surface: Option<AnySurface<D>>,
        options: SimOptions,
    ) -> Result<Box<dyn RealRun<Self::Dim, D>>, ScenarioError>
    where
        DefaultAllocator: JointAllocator<Self::Dim, D>;
}

/// A scenario's real loop, built and checked, for a plant of joint space `Q`.
pub(crate) trait RealRun<Q: Dim, const D: usize>: Send + Sync
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// Runs the real loop from `(q0, v0)` over `[0, horizon]`, its samples recording what
    /// `record` asks for: the trajectory and what the real loop adds.
    fn run(
        &self,
        q0: &OVector<f64, Q>,
        v0: &OVector<f64, Q>,
        horizon: f64,
        record: Record,
    ) -> Result<(SimulationOf<Q, D>, RealReport), ControlError>;
}

impl<const N: usize> ScenarioPlant for Lagrangian<N> {
    fn build(chain: Chain, gravity: Vector3<f64>) -> Result<Self, MechanicsError> {
        Lagrangian::<N>::new(chain, gravity)
    }
    fn real_loop<const D: usize>(
        s: &Scenario,
        spec: &RealSpec,
        robot: &Robot,
        reg: &ToolRegulator<N, D>,
        surface: Option<AnySurface<D>>,
        options: SimOptions,
    ) -> Result<Box<dyn RealRun<Const<N>, D>>, ScenarioError> {
        Ok(Box::new(RealSetup::new(
            s, spec, robot, reg, surface, options,
        )?))
    }
}

impl ScenarioPlant for DynamicLagrangian {
    fn build(chain: Chain, gravity: Vector3<f64>) -> Result<Self, MechanicsError> {
        DynamicLagrangian::new(chain, gravity)
    }
    fn real_loop<const D: usize>(
        _s: &Scenario,
        _spec: &RealSpec,
        robot: &Robot,
        _reg: &ToolRegulatorOf<Dyn, D>,
        _surface: Option<AnySurface<D>>,
        _options: SimOptions,
    ) -> Result<Box<dyn RealRun<Dyn, D>>, ScenarioError> {
        Err(invalid(
            "real",
            format!(
                "the real loop runs chains of 1 to 4 planar links or 1 to 7 joints; this chain \
                 has {} joints",
                robot.chain.dof()
            ),
        ))
    }
}

/// The distance from the target to the workspace when the preimage search finds the target
/// unreachable (`None` when it is reachable, or the search could not decide), for a plant of
/// either size, on the chain's configuration space `Tʳ × Rᵖ` (prismatic joints searched on their
/// limits or the default range).
pub(crate) fn unreachable<M: ScenarioPlant, const D: usize>(setup: &Setup<M, D>) -> Option<f64>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    use covariant_control::{PreimageOptions, preimage_on};
    let options = PreimageOptions::default();
    match preimage_on(&setup.reg.tool, &setup.system, &setup.reg.target, &options) {
        Err(ControlError::OutsideWorkspace { distance, .. }) => Some(distance),
        _ => None,
    }
}

/// The closed loop of a scenario, typed: the plant, the regulator, the surface and constrained
/// controller (constrained runs), the initial state in the library's chart and the options.
pub(crate) struct Setup<M: Model, const D: usize>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    pub system: M,
    pub reg: ToolRegulatorOf<M::Dim, D>,
    /// The tool-frame regulator (position and orientation), for a scenario with an orientation
    /// target.
    pub pose: Option<PoseRegulatorOf<M::Dim, D>>,
    /// The one constraint surface of a constrained run (the equilibrium analysis uses it).
    pub surface: Option<AnySurface<D>>,
    pub constrained: Option<ConstrainedRegulatorOf<M::Dim, D, AnySurface<D>>>,
    /// A constrained run on two surfaces (a line or a circle in space).
    pub constrained2: Option<ConstrainedRegulatorOf<M::Dim, D, [AnySurface<D>; 2], 2>>,
    /// The one-sided surface of a regulator run with contact.
    pub unilateral: Option<AnySurface<D>>,
    pub q0: OVector<f64, M::Dim>,
    pub v0: OVector<f64, M::Dim>,
    pub horizon: f64,
    pub options: SimOptions,
    /// The real loop of `[real]`, if any (it has its own plant, with its losses).
    pub real: Option<Box<dyn RealRun<M::Dim, D>>>,
}

/// The real loop of a scenario: the controller's model and its controllers (the regulator with
/// the model's tool offset, and the constrained controller built on it), the true plant and
/// tool, and the loop's options.
pub(crate) struct RealSetup<const N: usize, const D: usize> {
    /// The true plant, with its losses when `real.losses` is on.
    pub plant: Lagrangian<N>,
    pub model: Lagrangian<N>,
    pub reg: ToolRegulator<N, D>,
    pub constrained: Option<ConstrainedRegulator<N, D, AnySurface<D>>>,
    pub tool: Tool<N, D>,
    pub real: RealLoop,
}

/// The plant chain of `[real]`: the robot's, with the losses replaced where given.
fn plant_chain(chain: &Chain, spec: &RealSpec) -> Result<Chain, ScenarioError> {
    let mut chain = chain.clone();
    let n = chain.dof();
    for (field, given) in [
        ("real.damping", &spec.damping),
        ("real.friction", &spec.friction),
    ] {
        if let Some(x) = given
            && x.len() != n
        {
            return Err(invalid(
                field,
                format!("expected {n} numbers, got {}", x.len()),
            ));
        }
    }
    for i in 0..n {
        let joint = &chain.links()[i].joint;
        let old = joint.losses;
        let damping = spec.damping.as_ref().map_or(old.damping(), |d| d[i]);
        let friction = spec.friction.as_ref().map_or(old.friction(), |f| f[i]);
        let field = if spec.damping.is_some() {
            "real.damping"
        } else {
            "real.friction"
        };
        let losses = JointLosses::new(&joint.name, damping, friction)
            .and_then(|l| l.with_smoothing(&joint.name, old.smoothing()))
            .map_err(|e| rejected(field, e))?;
        chain
            .set_losses(i, losses)
            .map_err(|e| rejected(field, e))?;
    }
    Ok(chain)
}

impl<const N: usize, const D: usize> RealSetup<N, D> {
    /// Builds the real loop of `[real]` (`spec`) of scenario `s` around the ideal regulator
    /// `reg` (and, for constrained runs, its `surface`).
    fn new(
        s: &Scenario,
        r: &RealSpec,
        robot: &Robot,
        reg: &ToolRegulator<N, D>,
        surface: Option<AnySurface<D>>,
        options: SimOptions,
    ) -> Result<Self, ScenarioError> {
        let plant = Lagrangian::<N>::new(plant_chain(&robot.chain, r)?, gravity(s))
            .map_err(|e| rejected("robot.gravity", e))?
            .with_losses(r.losses);
        let error = ModelError {
            chain: ChainScale {
                mass: r.model_mass,
                inertia: r.model_inertia,
                length: r.model_length,
            },
            tool: r.model_tool,
        };
        let model = error.model(&plant).map_err(|e| {
            // the factor the library refused names the field
            let field = match &e {
                ControlError::Mechanics(MechanicsError::InvalidScale { what, .. }) => {
                    format!("real.model_{what}")
                }
                _ => "real.model_mass".to_string(),
            };
            rejected(&field, e)
        })?;
        let model_reg = ToolRegulator {
            tool: error
                .tool(&reg.tool)
                .map_err(|e| rejected("real.model_tool", e))?,
            ..reg.clone()
        };
        let model_constrained = match surface {
            Some(surface) => {
                let mut ctrl = ConstrainedRegulator::new(model_reg.clone(), surface);
                if let Some([a, b]) = s.controller.baumgarte {
                    ctrl = ctrl
                        .with_stabilization(a, b)
                        .map_err(|e| rejected("controller.baumgarte", e))?;
                }
                Some(ctrl)
            }
            None => None,
        };
        let saturation = match (&r.effort, &s.robot) {
            (Some(e), _) => Saturation::Given(e.clone()),
            (None, RobotSpec::Urdf { .. }) => Saturation::FromChain,
            (None, RobotSpec::Planar { .. }) => Saturation::None,
        };
        let real = RealLoop {
            options,
            rate: r.rate,
            delay: r.delay,
            noise: SensorNoise {
                q: r.noise_q,
                v: r.noise_v,
                seed: r.seed,
            },
            saturation,
            bounds: Bounds {
                speed: r.max_speed,
                steps: r.max_steps,
            },
        };
        Ok(RealSetup {
            plant,
            model,
            reg: model_reg,
            constrained: model_constrained,
            tool: reg.tool,
            real,
        })
    }
}

impl<const N: usize, const D: usize> RealRun<Const<N>, D> for RealSetup<N, D> {
    fn run(
        &self,
        q0: &SVector<f64, N>,
        v0: &SVector<f64, N>,
        horizon: f64,
        record: Record,
    ) -> Result<(SimulationOf<Const<N>, D>, RealReport), ControlError> {
        let plant = RealPlant {
            system: &self.plant,
            tool: self.tool,
        };
        let recorded;
        let real = if record == self.real.options.record {
            &self.real
        } else {
            recorded = RealLoop {
                options: SimOptions {
                    record,
                    ..self.real.options
                },
                ..self.real.clone()
            };
            &recorded
        };
        let run = match &self.constrained {
            Some(ctrl) => simulate_real(&plant, &self.model, ctrl, q0, v0, horizon, real),
            None => simulate_real(&plant, &self.model, &self.reg, q0, v0, horizon, real),
        }?;
        let report = RealReport::of(&run);
        Ok((run.simulation, report))
    }
}

impl<M: ScenarioPlant, const D: usize> Setup<M, D>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    /// Builds and checks everything a run needs; nothing is integrated yet.
    pub(crate) fn new(s: &Scenario, robot: &Robot) -> Result<Self, ScenarioError> {
        let system =
            M::build(robot.chain.clone(), gravity(s)).map_err(|e| rejected("robot.gravity", e))?;
        let dim = system.dim();
        let reg = regulator(s, robot.tool::<M::Dim, D>()?, dim)?;
        let pose = orientation(s)?.map(|o| PoseRegulatorOf::new(reg.clone(), o));
        let q0 = to_relative(
            s,
            s.initial.angles,
            joint_vector("initial.q", &s.initial.q, dim)?,
        );
        let v0_given = match &s.initial.v {
            Some(v) => joint_vector("initial.v", v, dim)?,
            None => OVector::zeros_generic(dim, Const::<1>),
        };
        // velocities transform like the angles (the chart change is linear)
        let v0 = to_relative(s, s.initial.angles, v0_given);
        let spec = &s.simulation;
        check_integrator(s)?;
        let options = SimOptions {
            method: method(spec)?,
            sample_dt: spec.sample_dt,
            project: spec.project,
            start_tol: spec.start_tol,
            settle_tol: spec.settle_tol,
            record: Record::Full,
        };
        let mut surfaces = Vec::with_capacity(s.surface.len());
        for spec in &s.surface {
            surfaces.push(spec.build::<D>()?);
        }
        let one_sided = s.surface.iter().filter(|x| x.unilateral()).count();
        let (mut surface, mut constrained, mut constrained2, mut unilateral) =
            (None, None, None, None);
        match s.controller.kind {
            ControllerKind::Regulator | ControllerKind::Lyapunov => match surfaces.as_slice() {
                [] => {}
                [one] if one_sided == 1 => unilateral = Some(*one),
                _ => {
                    return Err(invalid(
                        "surface",
                        "a regulator takes one surface with unilateral = true (a one-sided \
                         contact); surfaces to hold the tool on need controller.kind = \
                         \"constrained\"",
                    ));
                }
            },
            ControllerKind::Constrained => {
                if one_sided > 0 {
                    return Err(invalid(
                        "surface",
                        "controller.kind = \"constrained\" holds the tool on its surfaces: a \
                         one-sided (unilateral) surface needs controller.kind = \"regulator\" \
                         or \"lyapunov\"",
                    ));
                }
                // the Baumgarte terms, for a regulator on one or on two surfaces
                macro_rules! stabilized {
                    ($c:expr) => {
                        match s.controller.baumgarte {
                            Some([a, b]) => $c
                                .with_stabilization(a, b)
                                .map_err(|e| rejected("controller.baumgarte", e)),
                            None => Ok($c),
                        }
                    };
                }
                match surfaces.as_slice() {
                    [] => {
                        return Err(invalid(
                            "surface",
                            "required by controller.kind = \"constrained\"",
                        ));
                    }
                    [one] => {
                        surface = Some(*one);
                        constrained =
                            Some(stabilized!(ConstrainedRegulatorOf::new(reg.clone(), *one))?);
                    }
                    [a, b] => {
                        constrained2 = Some(stabilized!(ConstrainedRegulatorOf::new(
                            reg.clone(),
                            [*a, *b],
                        ))?);
                    }
                    more => {
                        return Err(invalid(
                            "surface",
                            format!(
                                "at most two constraints are supported, got {}: three or more \
                                 surfaces leave a tool in 3-D isolated points",
                                more.len()
                            ),
                        ));
                    }
                }
            }
        }
        if s.real.is_some() && (constrained2.is_some() || unilateral.is_some() || pose.is_some()) {
            return Err(invalid(
                "real",
                "the real loop runs the regulator and the constrained regulator on one \
                 two-sided surface; not two surfaces, a one-sided one or a pose regulator",
            ));
        }
        let real = match &s.real {
            None => None,
            Some(r) => Some(M::real_loop(s, r, robot, &reg, surface, options)?),
        };
        let setup = Setup {
            system,
            reg,
            pose,
            surface,
            constrained,
            constrained2,
            unilateral,
            q0,
            v0,
            horizon: spec.horizon,
            options,
            real,
        };
        Ok(setup)
    }

    /// Integrates the closed loop from `(q0, v0)` (the library's chart): the ideal loop, or
    /// the real loop of `[real]`.
    pub(crate) fn simulate_from(
        &self,
        q0: &OVector<f64, M::Dim>,
        v0: &OVector<f64, M::Dim>,
    ) -> Result<SimulationOf<M::Dim, D>, ControlError> {
        Ok(self.run_from(q0, v0)?.0)
    }

    /// Integrates the closed loop from `(q0, v0)`: the real loop of `[real]` with what it
    /// adds, or the ideal loop with its contact events.
    #[allow(clippy::type_complexity)]
    pub(crate) fn run_from(
        &self,
        q0: &OVector<f64, M::Dim>,
        v0: &OVector<f64, M::Dim>,
    ) -> Result<
        (
            SimulationOf<M::Dim, D>,
            Option<RealReport>,
            Option<ContactEvents>,
        ),
        ControlError,
    > {
        if let Some(r) = &self.real {
            let (sim, report) = r.run(q0, v0, self.horizon, self.options.record)?;
            return Ok((sim, Some(report), None));
        }
        let (sim, contact) = self.simulate_with_contact(q0, v0)?;
        Ok((sim, None, contact))
    }

    /// [`Setup::simulate_from`], with the contact events of a one-sided surface.
    pub(crate) fn simulate_with_contact(
        &self,
        q0: &OVector<f64, M::Dim>,
        v0: &OVector<f64, M::Dim>,
    ) -> Result<(SimulationOf<M::Dim, D>, Option<ContactEvents>), ControlError> {
        if let Some(ctrl) = &self.constrained {
            return Ok((
                simulate(&self.system, ctrl, q0, v0, self.horizon, &self.options)?,
                None,
            ));
        }
        if let Some(ctrl) = &self.constrained2 {
            return Ok((
                simulate(&self.system, ctrl, q0, v0, self.horizon, &self.options)?,
                None,
            ));
        }
        if let Some(pose) = &self.pose {
            return Ok((
                simulate(&self.system, pose, q0, v0, self.horizon, &self.options)?,
                None,
            ));
        }
        let Some(surface) = &self.unilateral else {
            return Ok((
                simulate(&self.system, &self.reg, q0, v0, self.horizon, &self.options)?,
                None,
            ));
        };
        let options = HybridOptions {
            method: self.options.method,
            sample_dt: self.options.sample_dt,
            start_tol: self.options.start_tol,
            ..HybridOptions::default()
        };
        let run = simulate_unilateral(
            &self.system,
            &self.reg,
            surface,
            q0,
            v0,
            self.horizon,
            &options,
        )?;
        let events = ContactEvents {
            liftoff_times: run.liftoffs.clone(),
            touchdown_times: run.touchdowns(),
            energy_lost: run.energy_lost(),
            normal_force: run.samples.iter().map(|s| s.normal_force).collect(),
            liftoff_intervals: run.liftoff_intervals(),
        };
        Ok((run.simulation(self.options.settle_tol), Some(events)))
    }
}

/// What a one-sided contact did during a run: the event times, the energy lost at each impact,
/// and the normal force at each sample (for the contact-force figure).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContactEvents {
    /// Lift-off times, s.
    pub liftoff_times: Vec<f64>,
    /// Touchdown times, s.
    pub touchdown_times: Vec<f64>,
    /// Kinetic energy lost at each touchdown's plastic impact, J.
    pub energy_lost: Vec<f64>,
    /// The normal contact force at each sample, N (0 in free flight).
    pub normal_force: Vec<f64>,
    /// The free-flight intervals after each lift-off, s.
    pub liftoff_intervals: Vec<(f64, f64)>,
}

/// Something to do with the typed closed loop of a scenario, once its plant is built.
pub(crate) trait WithSetup {
    /// The result.
    type Output;
    /// Does it.
    fn call<M: ScenarioPlant, const D: usize>(
        self,
        s: &Scenario,
        setup: Setup<M, D>,
    ) -> Result<Self::Output, ScenarioError>
    where
        DefaultAllocator: JointAllocator<M::Dim, D>,
        OVector<f64, M::Dim>: Send + Sync;
}

/// Checks the scenario's fields ([`check_fields`](super::validate::check_fields)), builds the
/// robot once, checks the run's size against `budget`
/// ([`check_size`](super::validate::check_size)) and hands the [`Setup`] (whose start is
/// checked) to `job`: with a plant of size fixed at compile time for planar arms of 1 to 4
/// links and chains of 1 to 7 joints (the fastest kernels), and sized at run time for any
/// other chain. Both run the same library code, equilibrium analysis included.
pub(crate) fn with_setup<J: WithSetup>(
    s: &Scenario,
    budget: crate::input::Budget,
    job: J,
) -> Result<J::Output, ScenarioError> {
    super::validate::check_fields(s)?;
    let robot = Robot::from_spec(&s.robot)?;
    let n = robot.chain.dof();
    super::validate::check_size(s, n, if is_planar(s) { 2 } else { 3 }, budget)?;
    macro_rules! go {
        ($n:literal, $d:literal) => {
            job.call::<Lagrangian<$n>, $d>(s, Setup::new(s, &robot)?)
        };
    }
    if is_planar(s) {
        match n {
            1 => go!(1, 2),
            2 => go!(2, 2),
            3 => go!(3, 2),
            4 => go!(4, 2),
            _ => job.call::<DynamicLagrangian, 2>(s, Setup::new(s, &robot)?),
        }
    } else {
        match n {
            1 => go!(1, 3),
            2 => go!(2, 3),
            3 => go!(3, 3),
            4 => go!(4, 3),
            5 => go!(5, 3),
            6 => go!(6, 3),
            7 => go!(7, 3),
            _ => job.call::<DynamicLagrangian, 3>(s, Setup::new(s, &robot)?),
        }
    }
}
