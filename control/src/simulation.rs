//! Closed-loop simulation: a Lagrangian system, a controller, an initial state and a horizon
//! give a sampled trajectory with the quantities of the paper's figures (tool position, `V`,
//! the closed-loop energy `E = ½|v|²_g + V`, the constraint value `Ψ`, the control size) and
//! summary metrics.
//!
//! Written once for both sizes of chain: the plant is any [`Model`] (a
//! [`Lagrangian`](covariant_mechanics::Lagrangian) of size
//! fixed at compile time, or a [`covariant_mechanics::DynamicLagrangian`] sized at run time),
//! and the state is its joint-space vector (`SVector<f64, N>` or `DVector<f64>`), which the
//! integrators of `covariant-geom` serve through the same code.
//!
//! # Example: a robot chosen at run time
//! ```
//! use covariant_control::{DynTool, DynToolRegulator, SimOptions, simulate};
//! use covariant_mechanics::{DynamicLagrangian, sample_models::planar_rods};
//! use nalgebra::{DVector, Vector2, Vector3};
//! // a planar arm whose number of links is read at run time (here 5 rods of 0.3 m, 1 kg)
//! let n = "5".parse::<usize>().unwrap();
//! let chain = planar_rods(&vec![1.0; n], &vec![0.3; n]).unwrap();
//! let arm = DynamicLagrangian::new(chain, Vector3::new(0.0, -9.81, 0.0)).unwrap();
//! let tool = DynTool::<2>::end_of_planar_arm(arm.chain()).unwrap();
//! let reg = DynToolRegulator::new(tool, Vector2::new(0.6, 0.6), 200.0, 30.0).unwrap();
//! let q0 = DVector::from_fn(n, |i, _| if i == 0 { 0.3 } else { 0.2 });
//! let sim = simulate(&arm, &reg, &q0, &DVector::zeros(n), 10.0, &SimOptions::default()).unwrap();
//! assert!(sim.final_error() < 1e-3);
//! assert!(sim.energy_monotone());
//! ```

use crate::constrained::ConstrainedRegulatorOf;
use crate::error::ControlError;
use crate::hamiltonian::{HamiltonianForm, Plant, StateConstraint, rattle_constraint};
use crate::pose::PoseRegulatorOf;
use crate::regulator::{IntrinsicRegulator, TaskPotential, ToolRegulatorOf};
use crate::surface::{Surfaces, constraint_jets};
use crate::tool::ToolOf;
use covariant_geom::GeomError;
use covariant_geom::hamiltonian::HamiltonianSystem;
use covariant_geom::integrate::{
    self, IntegrateError, IntegrateOptions, Method, Projection, SecondOrderSystem,
};
use covariant_mechanics::Model;
use covariant_mechanics::model::JointAllocator;
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, OVector, SVector};
use std::io::Write;

/// A feedback law `τ(q, v)` for the plant model `M`, regulating a tool in `R^D`.
///
/// The built-in laws: [`ToolRegulatorOf`] for any model (either size), and
/// [`ConstrainedRegulatorOf`] likewise.
pub trait Controller<M: Model, const D: usize>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    /// The joint torque.
    ///
    /// # Errors
    /// Whatever makes the law undefined at `(q, v)`.
    fn torque(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError>;

    /// The closed-loop acceleration `q'' = M⁻¹(τ(q, v) − C(q, v) v − dU(q))`.
    ///
    /// The default runs [`Controller::torque`] and the plant's forward dynamics. The built-in
    /// laws override it with the same quantity computed in fewer kinematics passes (their
    /// potential compensation `dU` cancels the plant's exactly); the tests check that both agree.
    ///
    /// # Errors
    /// As [`Controller::torque`] and the forward dynamics.
    fn acceleration(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        let tau = self.torque(system, q, v)?;
        Ok(system.forward_dynamics(q, v, &tau)?)
    }

    /// The tool regulator (tool map, target, potential `V`, gains).
    fn regulator(&self) -> &ToolRegulatorOf<M::Dim, D>;

    /// The artificial potential `V(q)` of the closed loop, whose energy `½ |v|²_g + V` the
    /// samples report: the regulator's by default; a law with more terms (the tool frame's
    /// orientation, [`PoseRegulatorOf`]) overrides it.
    ///
    /// # Errors
    /// If `q` does not fit `system`.
    fn potential(&self, system: &M, q: &OVector<f64, M::Dim>) -> Result<f64, ControlError> {
        self.regulator().potential(system, q)
    }

    /// The constraint value `Ψ(q)` and its rate `dΨ_q(v)`, if the tool is constrained to a
    /// surface (`None` by default); for several constraints, the `Ψₐ` and the `dΨₐ(v)` largest
    /// in absolute value.
    ///
    /// # Errors
    /// If the constraint is undefined at `q`.
    fn constraint_jet(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<Option<(f64, f64)>, ControlError> {
        let _ = (system, q, v);
        Ok(None)
    }

    /// Runs `f` with the controller's configuration constraint `N = Ψ⁻¹(0)`, if it has one
    /// (`None` by default): the projection of `(q, v)` onto `N` and `T N` against drift, and the
    /// holonomic constraint [`Method::Rattle`] integrates under.
    fn with_constraint<R>(
        &self,
        system: &M,
        f: impl FnOnce(Option<&dyn StateConstraint<OVector<f64, M::Dim>>>) -> R,
    ) -> R {
        let _ = system;
        f(None)
    }

    /// How the closed loop reads in the momenta `p = G v`, for the structure-preserving
    /// methods ([`crate::hamiltonian`]). The default, [`HamiltonianForm::Forced`], is exact for
    /// any law; the tool regulator is [`HamiltonianForm::Mechanical`].
    ///
    /// # Example
    /// ```
    /// use covariant_control::{Controller, HamiltonianForm, Tool, ToolRegulator};
    /// use covariant_mechanics::{Lagrangian, sample_models::paper_arm};
    /// use nalgebra::Vector2;
    /// let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap();
    /// let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
    /// assert_eq!(Controller::<Lagrangian<2>, 2>::hamiltonian_form(&reg), HamiltonianForm::Mechanical);
    /// ```
    fn hamiltonian_form(&self) -> HamiltonianForm {
        HamiltonianForm::Forced
    }
}

impl<M: Model, const D: usize> Controller<M, D> for ToolRegulatorOf<M::Dim, D>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    fn torque(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        ToolRegulatorOf::torque(self, system, q, v)
    }
    /// `q'' = −k v − M⁻¹ (C(q, v) v + dV)`: the gravity compensation cancels the plant's
    /// potential, so one dynamics pass without gravity and the tool Jacobian suffice.
    #[inline]
    fn acceleration(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        // The fused fixed-size dynamics kernel (planar when the chain is) and the tool's own
        // kinematics measured faster than sharing one general kinematics pass.
        self.closed_loop_acceleration(system, q, v)
    }
    fn regulator(&self) -> &ToolRegulatorOf<M::Dim, D> {
        self
    }
    fn hamiltonian_form(&self) -> HamiltonianForm {
        HamiltonianForm::Mechanical
    }
}

/// The tool-frame regulator: position and orientation by the same intrinsic law. Its closed loop
/// has no [`HamiltonianForm::Mechanical`] form here (that form carries the point regulator's
/// potential only), so the structure-preserving methods run it in the exact
/// [`HamiltonianForm::Forced`] form.
impl<M: Model, const D: usize> Controller<M, D> for PoseRegulatorOf<M::Dim, D>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    fn torque(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        IntrinsicRegulator::torque(self, system, q, v)
    }
    #[inline]
    fn acceleration(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        self.closed_loop_acceleration(system, q, v)
    }
    fn regulator(&self) -> &ToolRegulatorOf<M::Dim, D> {
        &self.point
    }
    fn potential(&self, system: &M, q: &OVector<f64, M::Dim>) -> Result<f64, ControlError> {
        self.task_potential(system, q)
    }
}

impl<M: Model, const D: usize, const C: usize, S: Surfaces<D, C>> Controller<M, D>
    for ConstrainedRegulatorOf<M::Dim, D, S, C>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    fn torque(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        ConstrainedRegulatorOf::torque(self, system, q, v)
    }
    /// `q'' = u − Γ(v, v)` with `u` of [`ConstrainedRegulatorOf::acceleration`]: the torque
    /// `dU + G u` makes the plant's equation `D q'/dt = u`.
    #[inline]
    fn acceleration(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        self.closed_loop_acceleration(system, q, v)
    }
    fn regulator(&self) -> &ToolRegulatorOf<M::Dim, D> {
        &self.regulator
    }
    fn constraint_jet(
        &self,
        system: &M,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<Option<(f64, f64)>, ControlError> {
        let tool = self.regulator.tool.jet(system, q, v)?;
        let jets = constraint_jets(&self.surface, &tool, v);
        // several constraints: the one farthest from zero, for each of Ψ and Ψ'
        let largest = |x: &mut f64, y: f64| {
            if y.abs() > x.abs() || y.is_nan() {
                *x = y;
            }
        };
        let (mut psi, mut psi_dot) = (0.0, 0.0);
        for jet in &jets {
            largest(&mut psi, jet.value);
            largest(&mut psi_dot, jet.differential.dot(v));
        }
        Ok(Some((psi, psi_dot)))
    }
    fn with_constraint<R>(
        &self,
        system: &M,
        f: impl FnOnce(Option<&dyn StateConstraint<OVector<f64, M::Dim>>>) -> R,
    ) -> R {
        f(Some(&self.projection(system)))
    }
}

/// A system in closed loop with a controller, as a second-order system for the integrators.
pub struct ClosedLoop<'a, M, C, const D: usize> {
    /// The plant.
    pub system: &'a M,
    /// The controller.
    pub controller: &'a C,
}

impl<M, C, const D: usize> SecondOrderSystem<OVector<f64, M::Dim>> for ClosedLoop<'_, M, C, D>
where
    M: Plant,
    C: Controller<M, D>,
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    type Error = ControlError;
    #[inline]
    fn acceleration(
        &self,
        _t: f64,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        self.controller.acceleration(self.system, q, v)
    }
    fn hamiltonian(
        &self,
    ) -> Option<&dyn HamiltonianSystem<OVector<f64, M::Dim>, Error = ControlError>> {
        M::closed_loop_hamiltonian(self)
    }
}

/// Options of [`simulate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// The integration method. The symplectic methods integrate the closed loop in the momenta
    /// of the mass matrix ([`crate::hamiltonian`]); [`Method::Rattle`] runs a constrained
    /// controller under its constraint `Ψ` (see [`simulate`]).
    pub method: Method,
    /// The output sampling interval, s.
    pub sample_dt: f64,
    /// Project `(q, v)` onto `N` and `T N` after every step (constrained controllers only).
    pub project: bool,
    /// Tolerance on `|Ψ(q₀)|` and `|dΨ(v₀)|` for a valid constrained start.
    pub start_tol: f64,
    /// Tolerance on `|x − x_d|` for the settling time.
    pub settle_tol: f64,
    /// Which quantities each sample records.
    pub record: Record,
}

impl Default for SimOptions {
    /// Dormand-Prince at `rtol = 1e-10`, samples every 10 ms, no projection, start tolerance
    /// `1e-9`, settling tolerance `1e-3`, every quantity recorded.
    fn default() -> Self {
        SimOptions {
            method: Method::dopri5(1e-10),
            sample_dt: 0.01,
            project: false,
            start_tol: 1e-9,
            settle_tol: 1e-3,
            record: Record::Full,
        }
    }
}

/// Which quantities of a [`SampleOf`] a simulation computes at each output sample.
///
/// # Example
/// ```
/// use covariant_control::{Record, SimOptions, Tool, ToolRegulator, simulate};
/// use covariant_mechanics::{Lagrangian, sample_models::paper_arm};
/// use nalgebra::{Vector2, Vector3};
/// let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
/// let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
/// let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
/// let (q0, v0) = (Vector2::zeros(), Vector2::zeros());
/// let full = simulate(&arm, &reg, &q0, &v0, 5.0, &SimOptions::default()).unwrap();
/// let opts = SimOptions { record: Record::Tool, ..SimOptions::default() };
/// let tool_only = simulate(&arm, &reg, &q0, &v0, 5.0, &opts).unwrap();
/// // the same trajectory and summary, without the energy
/// assert_eq!(tool_only.final_error(), full.final_error());
/// assert_eq!(tool_only.settling(), full.settling());
/// assert!(full.energy_recorded() && !tool_only.energy_recorded());
/// assert!(tool_only.last().energy.is_nan());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Record {
    /// Every field: time, state, tool position, `V`, `E`, `Ψ` and `|u|_g` (one torque, one
    /// gravity torque, one sharp map and one kinetic energy per sample).
    #[default]
    Full,
    /// Time, state, tool position and `Ψ` only: what the final error, the settling time and
    /// the constraint drift are computed from (a sweep's row). `potential`, `energy` and
    /// `control` are NaN: not computed.
    Tool,
}

/// One output sample of a closed-loop simulation, for `Q` joints: see the aliases [`Sample`]
/// and [`DynSample`].
#[derive(Clone, Debug, PartialEq)]
pub struct SampleOf<Q: Dim, const D: usize>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// Time, s.
    pub t: f64,
    /// Joint coordinates.
    pub q: OVector<f64, Q>,
    /// Joint velocities.
    pub v: OVector<f64, Q>,
    /// Tool position `x(q)`.
    pub tool: SVector<f64, D>,
    /// Artificial potential `V(q)`.
    pub potential: f64,
    /// Closed-loop energy `E = ½ |v|²_g + V`.
    pub energy: f64,
    /// Constraint value `Ψ(q)` (0 when unconstrained).
    pub psi: f64,
    /// Size `|u|_g` of the control acceleration beyond gravity compensation,
    /// `u = G⁻¹ (τ − dU)`.
    pub control: f64,
}

/// A sample of a chain whose size `N` is fixed at compile time.
pub type Sample<const N: usize, const D: usize> = SampleOf<Const<N>, D>;
/// A sample of a chain whose size is known at run time.
pub type DynSample<const D: usize> = SampleOf<Dyn, D>;

impl<const N: usize, const D: usize> Copy for SampleOf<Const<N>, D> {}

/// A closed-loop trajectory and its summary, for `Q` joints: see the aliases [`Simulation`] and
/// [`DynSimulation`].
#[derive(Clone, Debug, PartialEq)]
pub struct SimulationOf<Q: Dim, const D: usize>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The samples.
    pub samples: Vec<SampleOf<Q, D>>,
    /// The target `x_d`.
    pub target: SVector<f64, D>,
    /// Whether the controller was constrained to a surface.
    pub constrained: bool,
    /// Integrator counters.
    pub stats: integrate::Stats,
    /// What the samples record.
    pub record: Record,
    pub(crate) settle_tol: f64,
}

/// The simulation of a chain whose size `N` is fixed at compile time.
pub type Simulation<const N: usize, const D: usize> = SimulationOf<Const<N>, D>;
/// The simulation of a chain whose size is known at run time.
pub type DynSimulation<const D: usize> = SimulationOf<Dyn, D>;

impl<Q: Dim, const D: usize> SimulationOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The last sample.
    pub fn last(&self) -> &SampleOf<Q, D> {
        self.samples
            .last()
            .expect("a simulation records its initial state")
    }

    /// `|x − x_d|` at the end of the horizon.
    pub fn final_error(&self) -> f64 {
        (self.last().tool - self.target).norm()
    }

    /// The first sample time after which `|x − x_d|` stays below `tol` (`None` if the last
    /// sample is above it).
    pub fn settling_time(&self, tol: f64) -> Option<f64> {
        let mut t = None;
        for s in self.samples.iter().rev() {
            if (s.tool - self.target).norm() < tol {
                t = Some(s.t);
            } else {
                break;
            }
        }
        t
    }

    /// The settling time at the tolerance of the options.
    pub fn settling(&self) -> Option<f64> {
        self.settling_time(self.settle_tol)
    }

    /// `max |Ψ(q(t))|` over the samples (`None` when unconstrained).
    pub fn max_constraint_drift(&self) -> Option<f64> {
        self.constrained
            .then(|| self.samples.iter().map(|s| s.psi.abs()).fold(0.0, f64::max))
    }

    /// Whether the samples record `E` (see [`Record`]).
    pub fn energy_recorded(&self) -> bool {
        self.record == Record::Full
    }

    /// Whether `E` never increased between samples by more than `1e-9 (1 + |E₀|)`; `false`
    /// when `E` is not recorded ([`SimulationOf::energy_recorded`]): check that first.
    pub fn energy_monotone(&self) -> bool {
        let tol = 1e-9 * (1.0 + self.samples[0].energy.abs());
        self.samples
            .windows(2)
            .all(|w| w[1].energy <= w[0].energy + tol)
    }

    /// Writes the samples as CSV: `t, q1..qN, v1..vN, x1..xD, V, E, psi, u`.
    ///
    /// # Errors
    /// I/O errors of the writer.
    pub fn write_csv<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        let n = self.samples.first().map_or(0, |s| s.q.len());
        let mut header = vec!["t".to_string()];
        header.extend((1..=n).map(|i| format!("q{i}")));
        header.extend((1..=n).map(|i| format!("v{i}")));
        header.extend((1..=D).map(|i| format!("x{i}")));
        header.extend(["V", "E", "psi", "u"].map(String::from));
        writeln!(w, "{}", header.join(","))?;
        for s in &self.samples {
            let mut row = vec![s.t];
            row.extend(s.q.iter());
            row.extend(s.v.iter());
            row.extend(s.tool.iter());
            row.extend([s.potential, s.energy, s.psi, s.control]);
            let cells: Vec<String> = row.iter().map(|x| format!("{x:.12e}")).collect();
            writeln!(w, "{}", cells.join(","))?;
        }
        Ok(())
    }
}

/// Simulates `system` under `controller` from `(q0, v0)` over `[0, horizon]`, for a plant of
/// either size.
///
/// # Errors
/// [`ControlError::InvalidParameter`] for a non-finite initial state or one that does not fit
/// the plant, a constrained start off the constraint (`|Ψ(q₀)| > start_tol`) or with a
/// non-tangent velocity (`|dΨ(v₀)| > start_tol`), and [`Method::Rattle`] for a controller
/// without a constraint (`method`) or with `project` (`project`: RATTLE keeps `Ψ` and `dΨ(v)` at
/// round-off itself); [`ControlError::Integration`] when the integration fails (with the time),
/// including a controller that becomes undefined along the way.
pub fn simulate<M, C, const D: usize>(
    system: &M,
    controller: &C,
    q0: &OVector<f64, M::Dim>,
    v0: &OVector<f64, M::Dim>,
    horizon: f64,
    options: &SimOptions,
) -> Result<SimulationOf<M::Dim, D>, ControlError>
where
    M: Plant,
    C: Controller<M, D>,
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    let jet = check_start(system, controller, q0, v0, options)?;
    // a law undefined at the start (a vanishing constraint gradient, a singular mass matrix)
    // is reported as itself, not as an integration failure at t = 0
    controller.acceleration(system, q0, v0)?;
    let closed = ClosedLoop::<M, C, D> { system, controller };
    let traj = controller.with_constraint(system, |constraint| {
        let projection: Option<&dyn Projection<_>> = match constraint {
            Some(c) if options.project => Some(c),
            _ => None,
        };
        let mut integrate_options = IntegrateOptions::new(options.method, horizon)
            .sampled_every(options.sample_dt)
            .projection(projection);
        integrate_options.constraint =
            rattle_constraint(&options.method, constraint, options.project)?;
        integrate::integrate(&closed, q0, v0, &integrate_options).map_err(ControlError::from)
    })?;
    let tool = &controller.regulator().tool;
    simulation_of(
        system,
        system,
        controller,
        tool,
        &traj,
        |_, q, v| controller.torque(system, q, v),
        jet.is_some(),
        options,
    )
}

/// The simulation of the sampled trajectory `traj` of `plant` under `controller`, which
/// computes with `model` (the plant itself in the ideal loop): at each sample, the tool
/// position of `tool`, `Ψ` of the controller, and what `options.record` asks for besides, with
/// `torque(i, q, v)` the torque applied at sample `i`. The one recording of [`simulate`] and
/// [`crate::simulate_real`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn simulation_of<M, K, C, const D: usize>(
    plant: &M,
    model: &K,
    controller: &C,
    tool: &ToolOf<M::Dim, D>,
    traj: &integrate::Trajectory<OVector<f64, M::Dim>>,
    mut torque: impl FnMut(
        usize,
        &OVector<f64, M::Dim>,
        &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError>,
    constrained: bool,
    options: &SimOptions,
) -> Result<SimulationOf<M::Dim, D>, ControlError>
where
    M: Model,
    K: Model<Dim = M::Dim>,
    C: Controller<K, D>,
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    let reg = controller.regulator();
    let mut samples = Vec::with_capacity(traj.len());
    for i in 0..traj.len() {
        let (t, q, v) = (traj.t[i], &traj.q[i], &traj.v[i]);
        let psi = if constrained {
            controller
                .constraint_jet(model, q, v)?
                .map_or(0.0, |(psi, _)| psi)
        } else {
            0.0
        };
        let sample = match options.record {
            Record::Full => {
                let tau = torque(i, q, v)?;
                let potential = controller.potential(model, q)?;
                sample_at(plant, potential, tool, t, q, v, &tau, psi)?
            }
            Record::Tool => SampleOf {
                t,
                q: q.clone(),
                v: v.clone(),
                tool: tool.position(plant, q)?,
                potential: f64::NAN,
                energy: f64::NAN,
                psi,
                control: f64::NAN,
            },
        };
        samples.push(sample);
    }
    Ok(SimulationOf {
        samples,
        target: reg.target,
        constrained,
        stats: traj.stats,
        record: options.record,
        settle_tol: options.settle_tol,
    })
}

/// Checks an initial state for `system` and, for a constrained controller, that it starts on
/// the constraint (`|Ψ(q₀)|, |dΨ(v₀)| ≤ start_tol`); returns the constraint's jet there
/// (`(Ψ(q₀), dΨ(v₀))`, `None` without a constraint). The one start check of [`simulate`] and
/// [`crate::simulate_real`], public so that an application can refuse a start before it runs
/// anything.
///
/// # Errors
/// [`ControlError::InvalidParameter`] (`initial state`) for a non-finite state or one that does
/// not fit the plant, or a start off the constraint or with a non-tangent velocity.
pub fn check_start<M, C, const D: usize>(
    system: &M,
    controller: &C,
    q0: &OVector<f64, M::Dim>,
    v0: &OVector<f64, M::Dim>,
    options: &SimOptions,
) -> Result<Option<(f64, f64)>, ControlError>
where
    M: Model,
    C: Controller<M, D>,
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    for (what, x) in [("q0", q0), ("v0", v0)] {
        system
            .check_vector(what, x)
            .map_err(|e| ControlError::InvalidParameter {
                name: "initial state",
                reason: e.to_string(),
            })?;
    }
    let jet = controller.constraint_jet(system, q0, v0)?;
    if let Some((psi, dpsi_v)) = jet {
        if psi.is_nan() || psi.abs() > options.start_tol {
            return Err(ControlError::InvalidParameter {
                name: "initial state",
                reason: format!("the tool starts off the constraint surface: Psi(q0) = {psi:.3e}"),
            });
        }
        if dpsi_v.abs() > options.start_tol {
            return Err(ControlError::InvalidParameter {
                name: "initial state",
                reason: format!(
                    "the initial velocity is not tangent to the constraint: dPsi(v0) = {dpsi_v:.3e}"
                ),
            });
        }
    }
    Ok(jet)
}

/// One output sample at `(t, q, v)` of `system` under the torque `tau`: the tool position of
/// `tool`, the controller's potential `V` (`potential`), `E = ½ vᵀ M v + V`, the constraint value `psi`, and
/// `|u|_g` with `u = G⁻¹ (τ − dU)`. The one sample of [`simulation_of`] and of the hybrid runs
/// ([`crate::hybrid::simulate_unilateral`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn sample_at<M, const D: usize>(
    system: &M,
    potential: f64,
    tool: &ToolOf<M::Dim, D>,
    t: f64,
    q: &OVector<f64, M::Dim>,
    v: &OVector<f64, M::Dim>,
    tau: &OVector<f64, M::Dim>,
    psi: f64,
) -> Result<SampleOf<M::Dim, D>, ControlError>
where
    M: Model,
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    let w = tau - system.gravity_torque(q)?;
    let u = system.sharp(q, &w)?;
    Ok(SampleOf {
        t,
        q: q.clone(),
        v: v.clone(),
        tool: tool.position(system, q)?,
        potential,
        energy: system.kinetic_energy(q, v)? + potential,
        psi,
        control: w.dot(&u).max(0.0).sqrt(),
    })
}

impl From<IntegrateError<ControlError>> for ControlError {
    fn from(e: IntegrateError<ControlError>) -> Self {
        ControlError::Integration(e.to_string())
    }
}

impl From<IntegrateError<GeomError>> for ControlError {
    fn from(e: IntegrateError<GeomError>) -> Self {
        ControlError::Integration(e.to_string())
    }
}
