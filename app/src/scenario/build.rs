//! Building the objects of a scenario: the robot (its chain and tool point, the URDF parsed
//! once), the surface, the regulator, the integrator, the initial state, and the typed
//! closed loop `Setup` that [`run`](super::run()) and [`basins`](super::basins()) share.

use super::error::{ScenarioError, invalid, rejected};
use super::format::{
    AngleKind, ControllerKind, Elbow, Integrator, RobotSpec, Scenario, SimulationSpec, SurfaceSpec,
};
use crate::tool_frame::tool_point;
use covariant_control::{
    ConstrainedRegulator, ControlError, Ellipsoid, Plane, Posture, SimOptions, Simulation, Sphere,
    Surface, Tool, ToolRegulator, simulate,
};
use covariant_geom::integrate::{Adaptive, Method};
use covariant_geom::{Real, SmoothMap, Transition};
use covariant_mechanics::sample_models::planar_rods;
use covariant_mechanics::urdf::UrdfModel;
use covariant_mechanics::{AbsoluteFromRelative, Chain, Lagrangian};
use nalgebra::{SVector, Vector3};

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
            SurfaceSpec::Plane { normal, offset } => {
                Plane::new(vector::<D>("surface.normal", normal)?, *offset)
                    .map(AnySurface::Plane)
                    .map_err(|e| rejected("surface.normal", e))
            }
            SurfaceSpec::Sphere { center: c, radius } => Sphere::new(center(c)?, *radius)
                .map(AnySurface::Sphere)
                .map_err(|e| rejected("surface.radius", e)),
            SurfaceSpec::Ellipsoid {
                center: c,
                semi_axes,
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
    /// The link carrying the tool and the point in its frame (URDF chains; planar arms use
    /// the far end of the last rod).
    pub tool: Option<(usize, Vector3<f64>)>,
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
                let model =
                    UrdfModel::from_urdf_file(urdf).map_err(|e| rejected("robot.urdf", e))?;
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
                    tool: Some((link, point.offset)),
                })
            }
        }
    }

    fn tool<const N: usize, const D: usize>(&self) -> Result<Tool<N, D>, ScenarioError> {
        match &self.tool {
            None => Tool::end_of_planar_arm(&self.chain).map_err(|e| rejected("robot", e)),
            Some((link, offset)) => {
                Tool::new(&self.chain, *link, *offset).map_err(|e| rejected("robot.tool_link", e))
            }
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
pub(crate) fn to_relative<const N: usize>(
    s: &Scenario,
    angles: Option<AngleKind>,
    q: SVector<f64, N>,
) -> SVector<f64, N> {
    if is_planar(s) && angles != Some(AngleKind::Relative) {
        AbsoluteFromRelative::<N>.inverse(&q)
    } else {
        q
    }
}

/// The reported angles: absolute link angles for planar arms.
pub(crate) fn reported<const N: usize>(s: &Scenario, q: &SVector<f64, N>) -> SVector<f64, N> {
    if is_planar(s) {
        AbsoluteFromRelative::<N>.value(q)
    } else {
        *q
    }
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

fn regulator<const N: usize, const D: usize>(
    s: &Scenario,
    tool: Tool<N, D>,
) -> Result<ToolRegulator<N, D>, ScenarioError> {
    let c = &s.controller;
    let target = vector::<D>("target.x", &s.target.x)?;
    let field = |e: ControlError| match &e {
        ControlError::InvalidParameter { name, .. } => {
            let name = format!("controller.{name}");
            rejected(&name, e)
        }
        _ => rejected("controller", e),
    };
    let reg = ToolRegulator::new(tool, target, c.k1, c.k).map_err(field)?;
    if c.kind != ControllerKind::Lyapunov {
        if c.posture_stiffness.is_some() || c.posture_target.is_some() || c.elbow.is_some() {
            return Err(invalid(
                "controller.posture_stiffness",
                "posture terms belong to kind = \"lyapunov\"",
            ));
        }
        return Ok(reg);
    }
    let stiffness = vector::<N>(
        "controller.posture_stiffness",
        c.posture_stiffness
            .as_ref()
            .ok_or_else(|| invalid("controller.posture_stiffness", "required by lyapunov"))?,
    )?;
    let target_q = match (&c.posture_target, c.elbow, &s.robot) {
        (Some(t), None, _) => vector::<N>("controller.posture_target", t)?,
        (None, Some(elbow), RobotSpec::Planar { lengths, .. }) if N == 2 => {
            let mut t = SVector::<f64, N>::zeros();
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
    let posture = Posture::new(stiffness, target_q).map_err(field)?;
    Ok(reg.with_posture(posture))
}

/// The closed loop of a scenario, typed: the plant, the regulator, the surface and constrained
/// controller (constrained runs), the initial state in the library's chart and the options.
pub(crate) struct Setup<const N: usize, const D: usize> {
    pub system: Lagrangian<N>,
    pub reg: ToolRegulator<N, D>,
    pub surface: Option<AnySurface<D>>,
    pub constrained: Option<ConstrainedRegulator<N, D, AnySurface<D>>>,
    pub q0: SVector<f64, N>,
    pub v0: SVector<f64, N>,
    pub horizon: f64,
    pub options: SimOptions,
}

impl<const N: usize, const D: usize> Setup<N, D> {
    /// Builds and checks everything a run needs; nothing is integrated yet.
    pub(crate) fn new(s: &Scenario, robot: &Robot) -> Result<Self, ScenarioError> {
        let system = Lagrangian::<N>::new(robot.chain.clone(), gravity(s))
            .map_err(|e| rejected("robot.gravity", e))?;
        let reg = regulator(s, robot.tool::<N, D>()?)?;
        let q0 = to_relative(s, s.initial.angles, vector::<N>("initial.q", &s.initial.q)?);
        let v0_given = match &s.initial.v {
            Some(v) => vector::<N>("initial.v", v)?,
            None => SVector::zeros(),
        };
        // velocities transform like the angles (the chart change is linear)
        let v0 = to_relative(s, s.initial.angles, v0_given);
        let spec = &s.simulation;
        if !(spec.horizon.is_finite() && spec.horizon > 0.0) {
            return Err(invalid("simulation.horizon", "must be positive"));
        }
        if !(spec.sample_dt.is_finite() && spec.sample_dt > 0.0) {
            return Err(invalid("simulation.sample_dt", "must be positive"));
        }
        check_integrator(s)?;
        let options = SimOptions {
            method: method(spec)?,
            sample_dt: spec.sample_dt,
            project: spec.project,
            start_tol: spec.start_tol,
            settle_tol: spec.settle_tol,
        };
        let (surface, constrained) = match s.controller.kind {
            ControllerKind::Regulator | ControllerKind::Lyapunov => {
                if s.surface.is_some() {
                    return Err(invalid(
                        "surface",
                        "a surface needs controller.kind = \"constrained\"",
                    ));
                }
                (None, None)
            }
            ControllerKind::Constrained => {
                let surface = s
                    .surface
                    .as_ref()
                    .ok_or_else(|| {
                        invalid("surface", "required by controller.kind = \"constrained\"")
                    })?
                    .build::<D>()?;
                let mut ctrl = ConstrainedRegulator::new(reg.clone(), surface);
                if let Some([a, b]) = s.controller.baumgarte {
                    ctrl = ctrl
                        .with_stabilization(a, b)
                        .map_err(|e| rejected("controller.baumgarte", e))?;
                }
                (Some(surface), Some(ctrl))
            }
        };
        Ok(Setup {
            system,
            reg,
            surface,
            constrained,
            q0,
            v0,
            horizon: spec.horizon,
            options,
        })
    }

    /// Integrates the closed loop from `(q0, v0)` (the library's chart).
    pub(crate) fn simulate_from(
        &self,
        q0: &SVector<f64, N>,
        v0: &SVector<f64, N>,
    ) -> Result<Simulation<N, D>, ControlError> {
        match &self.constrained {
            Some(ctrl) => simulate(&self.system, ctrl, q0, v0, self.horizon, &self.options),
            None => simulate(&self.system, &self.reg, q0, v0, self.horizon, &self.options),
        }
    }
}

/// Something to do with the typed closed loop of a scenario, once its sizes are known.
pub(crate) trait WithSetup {
    /// The result.
    type Output;
    /// Does it.
    fn call<const N: usize, const D: usize>(
        self,
        s: &Scenario,
        setup: Setup<N, D>,
    ) -> Result<Self::Output, ScenarioError>;
}

/// Builds the robot once, turns its run-time size into the const sizes of the library's typed
/// closed loop (planar arms of 1 to 4 links in the plane, URDF chains of 1 to 7 joints in
/// space), and hands the [`Setup`] to `job`.
pub(crate) fn with_setup<J: WithSetup>(s: &Scenario, job: J) -> Result<J::Output, ScenarioError> {
    let robot = Robot::from_spec(&s.robot)?;
    let n = robot.chain.dof();
    macro_rules! go {
        ($n:literal, $d:literal) => {
            job.call::<$n, $d>(s, Setup::<$n, $d>::new(s, &robot)?)
        };
    }
    if is_planar(s) {
        match n {
            1 => go!(1, 2),
            2 => go!(2, 2),
            3 => go!(3, 2),
            4 => go!(4, 2),
            n => Err(invalid(
                "robot.masses",
                format!("planar arms of 1 to 4 links are supported, got {n}"),
            )),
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
            n => Err(invalid(
                "robot.urdf",
                format!("chains of 1 to 7 joints are supported, got {n}"),
            )),
        }
    }
}
