//! Closed-loop simulation: a Lagrangian system, a controller, an initial state and a horizon
//! give a sampled trajectory with the quantities of the paper's figures (tool position, `V`,
//! the closed-loop energy `E = ½|v|²_g + V`, the constraint value `Ψ`, the control size) and
//! summary metrics.

use crate::constrained::ConstrainedRegulator;
use crate::error::ControlError;
use crate::hamiltonian::{HamiltonianForm, rattle_constraint};
use crate::regulator::ToolRegulator;
use crate::surface::{Plane, Surface, ToolConstraint};
use covariant_geom::hamiltonian::HamiltonianSystem;
use covariant_geom::integrate::{
    self, IntegrateError, IntegrateOptions, Method, Projection, SecondOrderSystem,
};
use covariant_geom::{GeomError, LevelSet, Metric, ScalarField, SmoothMap};
use covariant_mechanics::{KineticMetric, Lagrangian};
use nalgebra::SVector;
use std::io::Write;

/// A feedback law `τ(q, v)` for a chain with `N` joints regulating a tool in `R^D`.
pub trait Controller<const N: usize, const D: usize> {
    /// The surface function type of the constraint (unused when there is none).
    type Surface: Surface<D>;

    /// The joint torque.
    ///
    /// # Errors
    /// Whatever makes the law undefined at `(q, v)`.
    fn torque<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError>;

    /// The closed-loop acceleration `q'' = M⁻¹(τ(q, v) − C(q, v) v − dU(q))`.
    ///
    /// The default runs [`Controller::torque`] and the plant's forward dynamics. The built-in
    /// laws override it with the same quantity computed in fewer kinematics passes (their
    /// potential compensation `dU` cancels the plant's exactly); the tests check that both agree.
    ///
    /// # Errors
    /// As [`Controller::torque`] and the forward dynamics.
    fn acceleration<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        let tau = self.torque(system, q, v)?;
        Ok(system.forward_dynamics(q, v, &tau)?)
    }

    /// The tool regulator (tool map, target, potential `V`, gains).
    fn regulator(&self) -> &ToolRegulator<N, D>;

    /// The configuration constraint `Ψ`, if the tool is constrained to a surface.
    fn constraint<'a>(
        &'a self,
        model: &'a KineticMetric<N>,
    ) -> Option<ToolConstraint<'a, N, D, Self::Surface>> {
        let _ = model;
        None
    }

    /// How the closed loop reads in the momenta `p = G v`, for the structure-preserving
    /// methods ([`crate::hamiltonian`]). The default, [`HamiltonianForm::Forced`], is exact for
    /// any law; the tool regulator is [`HamiltonianForm::Mechanical`].
    ///
    /// # Example
    /// ```
    /// use covariant_control::{Controller, HamiltonianForm, Tool, ToolRegulator};
    /// use covariant_mechanics::sample_models::paper_arm;
    /// use nalgebra::Vector2;
    /// let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap();
    /// let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
    /// assert_eq!(Controller::<2, 2>::hamiltonian_form(&reg), HamiltonianForm::Mechanical);
    /// ```
    fn hamiltonian_form(&self) -> HamiltonianForm {
        HamiltonianForm::Forced
    }
}

impl<const N: usize, const D: usize> Controller<N, D> for ToolRegulator<N, D> {
    type Surface = Plane<D>;
    fn torque<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        Ok(ToolRegulator::torque(self, system, q, v))
    }
    /// `q'' = −k v − M⁻¹ (C(q, v) v + dV)`: the gravity compensation cancels the plant's
    /// potential, so one dynamics pass without gravity and the tool Jacobian suffice.
    fn acceleration<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        // The fused fixed-size dynamics kernel (planar when the chain is) and the tool's own
        // kinematics measured faster than sharing one general kinematics pass.
        let (m, cv) = system.mass_factor_and_coriolis(q, v)?;
        let dv = self.potential_differential(system.metric(), q);
        Ok(-(v * self.k) - m.solve(&(cv + dv)))
    }
    fn regulator(&self) -> &ToolRegulator<N, D> {
        self
    }
    fn hamiltonian_form(&self) -> HamiltonianForm {
        HamiltonianForm::Mechanical
    }
}

impl<const N: usize, const D: usize, S: Surface<D>> Controller<N, D>
    for ConstrainedRegulator<N, D, S>
{
    type Surface = S;
    fn torque<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        ConstrainedRegulator::torque(self, system, q, v)
    }
    /// `q'' = u − Γ(v, v)` with `u` of [`ConstrainedRegulator::acceleration`]: the torque
    /// `dU + G u` makes the plant's equation `D q'/dt = u`.
    fn acceleration<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        if !(q.iter().chain(v.iter()).all(|x| x.is_finite())) {
            return Err(covariant_mechanics::MechanicsError::NonFinite { what: "state" }.into());
        }
        let (u, _, lc) = self.acceleration_with_connection(system, q, v)?;
        Ok(u - lc.gamma_vv(v))
    }
    fn regulator(&self) -> &ToolRegulator<N, D> {
        &self.regulator
    }
    fn constraint<'a>(
        &'a self,
        model: &'a KineticMetric<N>,
    ) -> Option<ToolConstraint<'a, N, D, S>> {
        Some(ConstrainedRegulator::constraint(self, model))
    }
}

/// A system in closed loop with a controller, as a second-order system for the integrators.
pub struct ClosedLoop<'a, const N: usize, const D: usize, P, C> {
    /// The plant.
    pub system: &'a Lagrangian<N, P>,
    /// The controller.
    pub controller: &'a C,
}

impl<const N: usize, const D: usize, P, C> SecondOrderSystem<N> for ClosedLoop<'_, N, D, P, C>
where
    P: ScalarField<N>,
    C: Controller<N, D>,
{
    type Error = ControlError;
    fn acceleration(
        &self,
        _t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        self.controller.acceleration(self.system, q, v)
    }
    fn hamiltonian(&self) -> Option<&dyn HamiltonianSystem<N, Error = ControlError>> {
        Some(self)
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
}

impl Default for SimOptions {
    /// Dormand-Prince at `rtol = 1e-10`, samples every 10 ms, no projection, start tolerance
    /// `1e-9`, settling tolerance `1e-3`.
    fn default() -> Self {
        SimOptions {
            method: Method::dopri5(1e-10),
            sample_dt: 0.01,
            project: false,
            start_tol: 1e-9,
            settle_tol: 1e-3,
        }
    }
}

/// One output sample of a closed-loop simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<const N: usize, const D: usize> {
    /// Time, s.
    pub t: f64,
    /// Joint coordinates.
    pub q: SVector<f64, N>,
    /// Joint velocities.
    pub v: SVector<f64, N>,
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

/// A closed-loop trajectory and its summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation<const N: usize, const D: usize> {
    /// The samples.
    pub samples: Vec<Sample<N, D>>,
    /// The target `x_d`.
    pub target: SVector<f64, D>,
    /// Whether the controller was constrained to a surface.
    pub constrained: bool,
    /// Integrator counters.
    pub stats: integrate::Stats,
    settle_tol: f64,
}

impl<const N: usize, const D: usize> Simulation<N, D> {
    /// The last sample.
    pub fn last(&self) -> &Sample<N, D> {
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

    /// Whether `E` never increased between samples by more than `1e-9 (1 + |E₀|)`.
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
        let mut header = vec!["t".to_string()];
        header.extend((1..=N).map(|i| format!("q{i}")));
        header.extend((1..=N).map(|i| format!("v{i}")));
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

/// Simulates `system` under `controller` from `(q0, v0)` over `[0, horizon]`.
///
/// # Errors
/// [`ControlError::InvalidParameter`] for a non-finite initial state, a constrained start off the
/// constraint (`|Ψ(q₀)| > start_tol`) or with a non-tangent velocity (`|dΨ(v₀)| > start_tol`),
/// and [`Method::Rattle`] for a controller without a constraint (`method`) or with `project`
/// (`project`: RATTLE keeps `Ψ` and `dΨ(v)` at round-off itself);
/// [`ControlError::Integration`] when the integration fails (with the time), including a
/// controller that becomes undefined along the way.
pub fn simulate<const N: usize, const D: usize, P, C>(
    system: &Lagrangian<N, P>,
    controller: &C,
    q0: &SVector<f64, N>,
    v0: &SVector<f64, N>,
    horizon: f64,
    options: &SimOptions,
) -> Result<Simulation<N, D>, ControlError>
where
    P: ScalarField<N>,
    C: Controller<N, D>,
{
    if !(q0.iter().chain(v0.iter()).all(|x| x.is_finite())) {
        return Err(ControlError::InvalidParameter {
            name: "initial state",
            reason: "not finite".into(),
        });
    }
    let constraint = controller.constraint(system.metric());
    let level_set = constraint
        .as_ref()
        .map(|c| LevelSet::new(system.metric(), c));
    if let Some(n) = &level_set {
        let psi = n.value(q0)[0];
        if psi.is_nan() || psi.abs() > options.start_tol {
            return Err(ControlError::InvalidParameter {
                name: "initial state",
                reason: format!("the tool starts off the constraint surface: Psi(q0) = {psi:.3e}"),
            });
        }
        let ns = n.normal_space(q0)?;
        let dpsi_v = (ns.differential * v0)[0];
        if dpsi_v.abs() > options.start_tol {
            return Err(ControlError::InvalidParameter {
                name: "initial state",
                reason: format!(
                    "the initial velocity is not tangent to the constraint: dPsi(v0) = {dpsi_v:.3e}"
                ),
            });
        }
    }
    let closed = ClosedLoop::<N, D, P, C> { system, controller };
    let projection: Option<&dyn Projection<N>> = match (&level_set, options.project) {
        (Some(n), true) => Some(n),
        _ => None,
    };
    let mut integrate_options = IntegrateOptions::new(options.method, horizon)
        .sampled_every(options.sample_dt)
        .projection(projection);
    integrate_options.constraint =
        rattle_constraint(&options.method, level_set.as_ref(), options.project)?;
    let traj =
        integrate::integrate(&closed, q0, v0, &integrate_options).map_err(ControlError::from)?;
    let reg = controller.regulator();
    let mut samples = Vec::with_capacity(traj.len());
    for i in 0..traj.len() {
        let (q, v) = (traj.q[i], traj.v[i]);
        let tau = controller.torque(system, &q, &v)?;
        let u = system.sharp(&q, &(tau - system.gravity_torque(&q)))?;
        let potential = reg.potential(system.metric(), &q);
        samples.push(Sample {
            t: traj.t[i],
            q,
            v,
            tool: reg.tool.on(system.metric()).value(&q),
            potential,
            energy: system.kinetic_energy(&q, &v) + potential,
            psi: constraint.as_ref().map_or(0.0, |c| c.value(&q)[0]),
            control: system.metric().norm(&q, &u),
        });
    }
    Ok(Simulation {
        samples,
        target: reg.target,
        constrained: constraint.is_some(),
        stats: traj.stats,
        settle_tol: options.settle_tol,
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
