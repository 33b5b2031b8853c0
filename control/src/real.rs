//! A real control loop: what stands between the paper's ideal loop and a robot.
//!
//! [`simulate_real`] runs a plant (the true [`Lagrangian`], with its joint losses when
//! [`Lagrangian::with_losses`] is on) under a controller that
//! - computes with its **own model** (a [`Lagrangian`] built, for instance, from the chain
//!   scaled by a [`ModelError`]): gravity compensation and metric are the model's;
//! - drives **saturating actuators**: each joint torque is clamped to `[−effort, effort]`
//!   ([`Saturation`]: the plant chain's URDF effort limits, or given), and the time spent
//!   saturated is reported;
//! - runs **sampled** at a rate `f` with a zero-order hold: at `t_k = k / f` it measures the
//!   state, computes `τ_k`, and holds it until `t_{k+1}`; the integrator restarts at every `t_k`,
//!   so no step straddles a sample instant and the held torque is a constant over each step
//!   (each restart picks its first step by Hairer's initial-step heuristic; the steps the
//!   last period took are no better a guess, being cut short to land on the sample instant);
//! - measures through **noisy, delayed sensors** ([`SensorNoise`]: Gaussian noise on `q` and
//!   `v` from the specified stream of [`crate::noise`], and a delay of whole samples: `τ_k` is
//!   computed from the measurement taken at `t_{k−d}`, the one at `t₀` until then).
//!
//! A run that leaves its [`Bounds`] (a joint speed, default `10³` rad/s, or a budget of
//! integrator steps, default `10⁷`) is stopped there and reported as diverged
//! ([`RealSimulation::diverged`]), so that an unstable loop costs a few of its growth periods,
//! not the integrator's whole budget.
//!
//! Crossings of the plant's position limits are reported with their time and joint, and the
//! plant's energy balance is kept: with `E = ½ vᵀ M v + U` of the plant,
//! `E(T) − E(0) = W_act − W_loss`, the actuator work `W_act = ∫ τ · v dt` and the work
//! `W_loss = ∫ −τ_loss · v dt ≥ 0` dissipated by damping and friction
//! ([`EnergyBalance`]). Over a step, `W_loss` (and `W_act` of a continuous law) is the 3-point
//! Gauss-Legendre quadrature of the power along the integrator's Hermite interpolant; under a
//! zero-order hold `W_act = τ_k · (q(t₁) − q(t₀))` exactly.
//!
//! The ideal loop, [`crate::simulate`], is the special case (exact model, no saturation,
//! continuous control, perfect sensors): with [`RealLoop::default`] and the plant as model,
//! [`simulate_real`] gives its trajectory (the tests check it). Both loops share their
//! machinery: the integrators and the output grid of `covariant_geom::integrate` (one
//! [`Sampler`] over the whole horizon, fed the steps of every restart), the start check and the
//! recording of the samples ([`crate::Record`]). [`crate::simulate`] is one code for chains of
//! either size; the real loop is written for chains of fixed size `N` (its loss torques, energy
//! and limits are those of [`Lagrangian`]).

use crate::error::ControlError;
use crate::noise::Gaussian;
use crate::simulation::{Controller, Record, SimOptions, Simulation, check_start, simulation_of};
use crate::tool::Tool;
use covariant_geom::ScalarField;
use covariant_geom::integrate::{
    self, Adaptive, IntegrateError, IntegrateOptions, Method, Sampler, SecondOrderSystem, Step,
};
use covariant_mechanics::{Bound, ChainScale, Lagrangian};
use nalgebra::SVector;
use std::collections::VecDeque;
use std::fmt;

/// The actuators' torque limits.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Saturation {
    /// Unlimited torque.
    #[default]
    None,
    /// The plant chain's joint effort limits ([`covariant_mechanics::JointLimits::effort`],
    /// from URDF `<limit effort>`); a joint without one is unlimited.
    FromChain,
    /// One effort bound per joint (`f64::INFINITY` for an unlimited joint).
    Given(Vec<f64>),
}

/// Gaussian sensor noise: standard deviations on `q` and `v` and the seed of the stream.
/// Each sample draws `N` normals for `q`, then `N` for `v`, from [`Gaussian::new`]`(seed)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorNoise {
    /// Standard deviation of the noise on each joint coordinate (rad or m).
    pub q: f64,
    /// Standard deviation of the noise on each joint velocity (rad/s or m/s).
    pub v: f64,
    /// The seed.
    pub seed: u64,
}

/// How a real loop differs from the ideal one. `RealLoop::default()` is the ideal loop
/// (continuous control, no delay, no noise, no saturation) with the default [`SimOptions`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RealLoop {
    /// The integration and output options (`project` must be off: projecting a real plant's
    /// state is not physical).
    pub options: SimOptions,
    /// The control rate `f`, Hz, with a zero-order hold; `None` for continuous-time control.
    pub rate: Option<f64>,
    /// The measurement delay, in samples (needs a rate).
    pub delay: usize,
    /// The sensor noise (needs a rate when non-zero).
    pub noise: SensorNoise,
    /// The actuator limits.
    pub saturation: Saturation,
    /// When the run is declared diverged and stopped ([`Bounds`]).
    pub bounds: Bounds,
}

/// The bounds past which a real loop is declared diverged and stopped, so that an unstable
/// sample of a sweep costs little: the loop ends at the first of
/// - a plant joint speed `max_i |v_i|` reaching [`Bounds::speed`] (located on the integrator's
///   dense output), or
/// - the integrator's steps (accepted and rejected, over all restarts) reaching
///   [`Bounds::steps`],
///
/// and the run reports it in [`RealSimulation::diverged`] with the trajectory up to there.
///
/// The defaults (`10³` rad/s or m/s, `10⁷` steps) are far beyond what a stable loop of a robot
/// arm reaches (Simulation 1 peaks below 10 rad/s and takes about 10³ steps at `rtol = 1e-10`;
/// a 1 kHz loop restarts 10⁴ times in 10 s), while an unstable sampled loop's speed grows
/// geometrically and crosses the speed bound within a few periods of its growth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// The largest joint speed, rad/s for a revolute joint or m/s for a prismatic one (`> 0`;
    /// `f64::INFINITY` for none).
    pub speed: f64,
    /// The most integrator steps over the run (`>= 1`).
    pub steps: usize,
}

impl Bounds {
    /// `10³` rad/s (or m/s) and `10⁷` steps.
    pub const DEFAULT: Bounds = Bounds {
        speed: 1e3,
        steps: 10_000_000,
    };
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds::DEFAULT
    }
}

/// Why a real loop was declared diverged ([`Bounds`]).
#[derive(Clone, Debug, PartialEq)]
pub enum DivergenceReason {
    /// A joint's speed reached the bound.
    Speed {
        /// The joint index from the base.
        joint: usize,
        /// The bound, rad/s or m/s.
        bound: f64,
    },
    /// The integrator's step budget ran out.
    Steps {
        /// The budget.
        bound: usize,
    },
}

/// The point at which a real loop was declared diverged.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// When, s: for a speed, the first time the speed reached the bound (located on the
    /// integrator's interpolant to `1e-12 (1 + t)`); for the step budget, the time reached.
    pub t: f64,
    /// Why.
    pub reason: DivergenceReason,
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.reason {
            DivergenceReason::Speed { joint, bound } => write!(
                f,
                "diverged: the speed of joint {joint} reached the bound {bound:e} at t = {:.6} s",
                self.t
            ),
            DivergenceReason::Steps { bound } => write!(
                f,
                "diverged: the integrator's budget of {bound} steps ran out at t = {:.6} s",
                self.t
            ),
        }
    }
}

/// The true plant: its dynamics and the true tool point (for the reported tool position and
/// error, which a controller with a wrong tool offset does not know).
#[derive(Clone, Copy, Debug)]
pub struct RealPlant<'a, const N: usize, const D: usize, P> {
    /// The plant's dynamics (with its losses if switched on).
    pub system: &'a Lagrangian<N, P>,
    /// The true tool.
    pub tool: Tool<N, D>,
}

/// The factors by which a controller's model differs from the plant: masses, inertias and
/// lengths of the chain ([`ChainScale`]) and the tool offset.
///
/// # Example
/// ```
/// use covariant_control::{ModelError, Tool};
/// use covariant_mechanics::{ChainScale, Lagrangian, sample_models::paper_arm};
/// use nalgebra::{Vector2, Vector3};
/// let plant = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
/// let error = ModelError { chain: ChainScale { mass: 1.2, ..ChainScale::EXACT }, tool: 1.0 };
/// let model = error.model(&plant).unwrap();
/// // 20% more mass, 20% more gravity torque
/// let q = Vector2::new(0.3, 0.4);
/// assert!((model.gravity_torque(&q) - plant.gravity_torque(&q) * 1.2).norm() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelError {
    /// Factors on the chain's masses, inertias and lengths.
    pub chain: ChainScale,
    /// Factor on the tool offset.
    pub tool: f64,
}

impl Default for ModelError {
    fn default() -> Self {
        ModelError::EXACT
    }
}

impl ModelError {
    /// No error.
    pub const EXACT: ModelError = ModelError {
        chain: ChainScale::EXACT,
        tool: 1.0,
    };

    /// The controller's model of `plant`: its chain scaled, under the same gravity, without
    /// losses (the controller does not model them).
    ///
    /// # Errors
    /// [`ControlError::Mechanics`] with [`covariant_mechanics::MechanicsError::InvalidScale`]
    /// for a factor that is not positive and finite.
    pub fn model<const N: usize, P>(
        &self,
        plant: &Lagrangian<N, P>,
    ) -> Result<Lagrangian<N>, ControlError>
    where
        P: ScalarField<N>,
    {
        Ok(Lagrangian::new(
            plant.chain().scaled(&self.chain)?,
            plant.gravity,
        )?)
    }

    /// The controller's idea of the tool: the offset scaled by [`ModelError::tool`].
    ///
    /// # Errors
    /// As [`Tool::with_offset_scaled`].
    pub fn tool<const N: usize, const D: usize>(
        &self,
        tool: &Tool<N, D>,
    ) -> Result<Tool<N, D>, ControlError> {
        tool.with_offset_scaled(self.tool)
    }
}

/// A crossing of a joint's position limit by the plant.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitCrossing {
    /// The time of the crossing, s (located on the integrator's interpolant to `1e-12` of the
    /// step; `0` if the run starts past the limit).
    pub t: f64,
    /// The joint index from the base.
    pub joint: usize,
    /// The joint name.
    pub name: String,
    /// Which limit was crossed.
    pub bound: Bound,
}

/// The plant's energy balance over a run: `E(T) − E(0) = W_act − W_loss`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyBalance {
    /// The plant's energy `½ vᵀ M v + U` at the start.
    pub initial: f64,
    /// At the end.
    pub last: f64,
    /// The actuator work `∫ τ · v dt`. NaN (not computed) for a continuous-time law without
    /// actuator limits recorded with [`Record::Tool`]: its quadrature would cost three torque
    /// evaluations per step that nothing of a tool-only run needs (with limits, the same
    /// evaluations measure the saturated time, and the work comes with them).
    pub actuator_work: f64,
    /// The work dissipated by damping and friction, `∫ −τ_loss · v dt ≥ 0`.
    pub dissipated: f64,
}

impl EnergyBalance {
    /// `E(T) − E(0) − W_act + W_loss`: zero up to integration and quadrature error (NaN where
    /// the actuator work was not computed).
    pub fn residual(&self) -> f64 {
        self.last - self.initial - self.actuator_work + self.dissipated
    }
}

/// A run of a real loop: the trajectory (tool positions from the plant's true tool; `V` and
/// `E = ½|v|²_g + V` the controller's potential at the true state; `u` from the applied
/// torque) and what the real loop adds.
#[derive(Clone, Debug, PartialEq)]
pub struct RealSimulation<const N: usize, const D: usize> {
    /// The sampled trajectory and its summary.
    pub simulation: Simulation<N, D>,
    /// Whether any actuator has a torque limit ([`Saturation`]).
    pub limited: bool,
    /// The fraction of the time run (the horizon, or up to where a diverged run stopped)
    /// during which at least one actuator saturated.
    pub saturated_fraction: f64,
    /// The same, per joint.
    pub joint_saturated_fraction: SVector<f64, N>,
    /// Position-limit crossings, in time order.
    pub crossings: Vec<LimitCrossing>,
    /// The plant's energy balance.
    pub energy: EnergyBalance,
    /// The number of control samples taken (0 for continuous control).
    pub control_samples: usize,
    /// Where the run was stopped for leaving its [`Bounds`]; `None` if it ran to the horizon.
    /// The trajectory, the books and the final state end with the step that crossed the bound.
    pub diverged: Option<Divergence>,
}

/// A validated [`RealLoop`] for `N` joints, as the integration loop uses it.
#[derive(Clone, Debug)]
pub(crate) struct RealParts<const N: usize> {
    pub(crate) period: Option<f64>,
    pub(crate) delay: usize,
    pub(crate) noise: SensorNoise,
    /// Per-joint effort bound (`∞`: unlimited); `None` if no joint is limited.
    pub(crate) effort: Option<SVector<f64, N>>,
    pub(crate) bounds: Bounds,
}

impl<const N: usize> RealParts<N> {
    /// `tau` clamped to the efforts; the joints that saturated (`|τᵢ| > effortᵢ`).
    pub(crate) fn saturate(&self, tau: &mut SVector<f64, N>) -> [bool; N] {
        let mut hit = [false; N];
        if let Some(e) = &self.effort {
            for i in 0..N {
                if tau[i].abs() > e[i] {
                    hit[i] = true;
                    tau[i] = tau[i].clamp(-e[i], e[i]);
                }
            }
        }
        hit
    }

    /// The noise stream, if any.
    pub(crate) fn noise_stream(&self) -> Option<Gaussian> {
        (self.noise.q > 0.0 || self.noise.v > 0.0).then(|| Gaussian::new(self.noise.seed))
    }
}

impl RealLoop {
    /// Validates the loop for `plant`.
    pub(crate) fn parts<const N: usize, P>(
        &self,
        plant: &Lagrangian<N, P>,
    ) -> Result<RealParts<N>, ControlError>
    where
        P: ScalarField<N>,
    {
        let bad =
            |name: &'static str, reason: String| ControlError::InvalidParameter { name, reason };
        let period = match self.rate {
            None => None,
            Some(f) if f.is_finite() && f > 0.0 => Some(1.0 / f),
            Some(f) => {
                return Err(bad(
                    "rate",
                    format!("must be positive and finite, got {f} Hz"),
                ));
            }
        };
        for (name, s) in [("noise q", self.noise.q), ("noise v", self.noise.v)] {
            if !(s.is_finite() && s >= 0.0) {
                return Err(bad(
                    name,
                    format!("standard deviation must be finite and non-negative, got {s}"),
                ));
            }
        }
        if period.is_none() && (self.noise.q > 0.0 || self.noise.v > 0.0) {
            return Err(bad(
                "noise",
                "sensor noise needs a sampled controller: set a rate".into(),
            ));
        }
        if period.is_none() && self.delay > 0 {
            return Err(bad(
                "delay",
                format!("a delay of {} samples needs a rate", self.delay),
            ));
        }
        if self.options.project {
            return Err(bad(
                "project",
                "projection onto the constraint is for the ideal loop only".into(),
            ));
        }
        if self.bounds.speed.is_nan() || self.bounds.speed <= 0.0 {
            return Err(bad(
                "bounds speed",
                format!(
                    "the divergence bound on the joint speed must be positive, got {}",
                    self.bounds.speed
                ),
            ));
        }
        if self.bounds.steps == 0 {
            return Err(bad(
                "bounds steps",
                "the step budget must be at least 1".into(),
            ));
        }
        let effort = match &self.saturation {
            Saturation::None => None,
            Saturation::FromChain => {
                let links = plant.chain().links();
                links
                    .iter()
                    .any(|l| l.joint.limits.effort().is_some())
                    .then(|| {
                        SVector::from_fn(|i, _| {
                            links[i].joint.limits.effort().unwrap_or(f64::INFINITY)
                        })
                    })
            }
            Saturation::Given(e) => {
                if e.len() != N {
                    return Err(bad(
                        "saturation",
                        format!("expected {N} effort limits, got {}", e.len()),
                    ));
                }
                if let Some((i, x)) = e.iter().enumerate().find(|(_, x)| x.is_nan() || **x < 0.0) {
                    return Err(bad(
                        "saturation",
                        format!("effort limit of joint {i} must be non-negative, got {x}"),
                    ));
                }
                Some(SVector::from_column_slice(e))
            }
        };
        Ok(RealParts {
            period,
            delay: self.delay,
            noise: self.noise,
            effort,
            bounds: self.bounds,
        })
    }
}

/// Simulates `plant` under `controller`, which computes with `model`, from `(q0, v0)` over
/// `[0, horizon]` in the real loop `real` (see the [module docs](self)).
///
/// # Errors
/// [`ControlError::InvalidParameter`] for a bad rate, a negative or non-finite noise level,
/// noise or delay without a rate, effort limits of the wrong number or negative, projection
/// asked for, or a bad initial state (as [`crate::simulate`]); [`ControlError::Integration`]
/// when the integration or the controller fails along the way.
///
/// # Example
/// ```
/// use covariant_control::{RealLoop, RealPlant, Saturation, Tool, ToolRegulator, simulate_real};
/// use covariant_mechanics::{Lagrangian, sample_models::paper_arm};
/// use nalgebra::{Vector2, Vector3};
/// let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
/// let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
/// let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
/// // Simulation 1 with the controller at 200 Hz and 20 N m actuators
/// let real = RealLoop { rate: Some(200.0), saturation: Saturation::Given(vec![20.0, 20.0]), ..RealLoop::default() };
/// let plant = RealPlant { system: &arm, tool };
/// let run = simulate_real(&plant, &arm, &reg, &Vector2::zeros(), &Vector2::zeros(), 5.0, &real).unwrap();
/// assert!(run.simulation.final_error() < 1e-3);
/// assert!(run.saturated_fraction > 0.0 && run.saturated_fraction < 1.0);
/// assert!(run.energy.residual().abs() < 1e-6);
/// ```
pub fn simulate_real<const N: usize, const D: usize, P, Q, C>(
    plant: &RealPlant<'_, N, D, P>,
    model: &Lagrangian<N, Q>,
    controller: &C,
    q0: &SVector<f64, N>,
    v0: &SVector<f64, N>,
    horizon: f64,
    real: &RealLoop,
) -> Result<RealSimulation<N, D>, ControlError>
where
    P: ScalarField<N>,
    Q: ScalarField<N>,
    C: Controller<Lagrangian<N, Q>, D>,
{
    let parts = real.parts(plant.system)?;
    Loop {
        plant: plant.system,
        tool: &plant.tool,
        model,
        controller,
        books_torque: real.options.record == Record::Full || parts.effort.is_some(),
        real: &parts,
    }
    .run(q0, v0, horizon, &real.options)
}

/// A plant in a real loop with a controller computing with `model`.
struct Loop<'a, const N: usize, const D: usize, P, Q, C> {
    plant: &'a Lagrangian<N, P>,
    /// The true tool, for the reported tool position.
    tool: &'a Tool<N, D>,
    model: &'a Lagrangian<N, Q>,
    controller: &'a C,
    real: &'a RealParts<N>,
    /// Whether [`Loop::account`] evaluates a continuous law's torque at its quadrature nodes
    /// (for the actuator work and the saturated time): unless the run records the tool only
    /// and no actuator is limited.
    books_torque: bool,
}

/// The right-hand side of one integration segment: a held torque (sampled control), or the
/// continuous law.
struct Segment<'a, 'b, const N: usize, const D: usize, P, Q, C> {
    lp: &'b Loop<'a, N, D, P, Q, C>,
    held: Option<SVector<f64, N>>,
}

impl<const N: usize, const D: usize, P, Q, C> SecondOrderSystem<SVector<f64, N>>
    for Segment<'_, '_, N, D, P, Q, C>
where
    P: ScalarField<N>,
    Q: ScalarField<N>,
    C: Controller<Lagrangian<N, Q>, D>,
{
    type Error = ControlError;
    fn acceleration(
        &self,
        _t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        let tau = match &self.held {
            Some(tau) => *tau,
            None => self.lp.torque(q, v)?.0,
        };
        Ok(self.lp.plant.forward_dynamics(q, v, &tau)?)
    }
}

/// The method of one segment of the loop: for an adaptive one, its step budget cut to the
/// `left` steps of the run's, and whether that cut binds.
fn segment_method(method: Method, left: usize) -> (Method, bool) {
    let cut = |a: Adaptive| {
        let binds = left <= a.max_steps;
        let a = Adaptive {
            max_steps: a.max_steps.min(left),
            ..a
        };
        (a, binds)
    };
    match method {
        Method::Dopri5(a) => {
            let (a, binds) = cut(a);
            (Method::Dopri5(a), binds)
        }
        Method::Dop853(a) => {
            let (a, binds) = cut(a);
            (Method::Dop853(a), binds)
        }
        other => (other, false),
    }
}

/// The 3-point Gauss-Legendre rule on `[0, 1]`: nodes and weights.
const GAUSS3: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];

/// What a real loop accumulates over the steps.
struct Books<const N: usize> {
    actuator_work: f64,
    dissipated: f64,
    saturated: f64,
    joint_saturated: SVector<f64, N>,
    crossings: Vec<LimitCrossing>,
    /// The bound each joint is past at the end of the last step.
    outside: [Option<Bound>; N],
    error: Option<ControlError>,
}

impl<const N: usize> Books<N> {
    /// Adds `dt` to the saturated times of the joints in `hit` (and to the total if any is).
    fn saturation_time(&mut self, hit: &[bool; N], dt: f64) {
        for (i, &h) in hit.iter().enumerate() {
            if h {
                self.joint_saturated[i] += dt;
            }
        }
        if hit.iter().any(|&h| h) {
            self.saturated += dt;
        }
    }
}

impl<const N: usize, const D: usize, P, Q, C> Loop<'_, N, D, P, Q, C>
where
    P: ScalarField<N>,
    Q: ScalarField<N>,
    C: Controller<Lagrangian<N, Q>, D>,
{
    /// The torque of the continuous law at `(q, v)`, computed with the model and saturated,
    /// and the joints that saturated.
    fn torque(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, [bool; N]), ControlError> {
        let mut tau = self.controller.torque(self.model, q, v)?;
        let hit = self.real.saturate(&mut tau);
        Ok((tau, hit))
    }

    /// The losses, work and saturation over one accepted step.
    fn account(
        &self,
        books: &mut Books<N>,
        step: &Step<'_, SVector<f64, N>>,
        held: Option<&SVector<f64, N>>,
    ) {
        let h = step.t1 - step.t0;
        let lossy = self.plant.has_losses();
        if let Some(tau) = held {
            books.actuator_work += tau.dot(&(step.q1 - step.q0));
        }
        let continuous = held.is_none() && self.books_torque;
        if lossy || continuous {
            for (s, w) in GAUSS3 {
                let (q, v) = step.interpolate(step.t0 + s * h);
                if lossy {
                    books.dissipated += w * h * self.plant.loss_torque(&v).1;
                }
                if continuous {
                    match self.torque(&q, &v) {
                        Ok((tau, hit)) => {
                            books.actuator_work += w * h * tau.dot(&v);
                            books.saturation_time(&hit, w * h);
                        }
                        Err(e) => {
                            books.error.get_or_insert(e);
                        }
                    }
                }
            }
        }
        self.check_limits(books, step);
    }

    /// Records the position limits `step` crosses.
    fn check_limits(&self, books: &mut Books<N>, step: &Step<'_, SVector<f64, N>>) {
        for (i, link) in self.plant.chain().links().iter().enumerate() {
            let limits = &link.joint.limits;
            let Some((lower, upper)) = limits.position() else {
                continue;
            };
            let now = limits.crossed(step.q1[i]);
            if let Some(bound) = now
                && now != books.outside[i]
            {
                let level = if bound == Bound::Lower { lower } else { upper };
                // bisection on the interpolant for q_i(t) = level
                let past = |t: f64| {
                    let x = step.interpolate(t).0[i];
                    if bound == Bound::Lower {
                        x < level
                    } else {
                        x > level
                    }
                };
                let (mut a, mut b) = (step.t0, step.t1);
                while b - a > 1e-12 * (step.t1 - step.t0) {
                    let m = 0.5 * (a + b);
                    if past(m) { b = m } else { a = m }
                }
                books.crossings.push(LimitCrossing {
                    t: b,
                    joint: i,
                    name: link.joint.name.clone(),
                    bound,
                });
            }
            books.outside[i] = now;
        }
    }

    /// The measurement the controller sees at a sample: the true state plus noise.
    fn measure(
        &self,
        noise: &mut Option<Gaussian>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> (SVector<f64, N>, SVector<f64, N>) {
        match noise.as_mut() {
            Some(g) => {
                let (sq, sv) = (self.real.noise.q, self.real.noise.v);
                let mq = SVector::<f64, N>::from_fn(|i, _| q[i] + sq * g.sample());
                let mv = SVector::<f64, N>::from_fn(|i, _| v[i] + sv * g.sample());
                (mq, mv)
            }
            None => (*q, *v),
        }
    }

    /// Runs the loop from `(q0, v0)` over `[0, horizon]`.
    fn run(
        &self,
        q0: &SVector<f64, N>,
        v0: &SVector<f64, N>,
        horizon: f64,
        options: &SimOptions,
    ) -> Result<RealSimulation<N, D>, ControlError> {
        let (plant, controller) = (self.plant, self.controller);
        if !(horizon.is_finite() && horizon > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "horizon",
                reason: format!("must be positive and finite, got {horizon}"),
            });
        }
        let jet = check_start(self.model, controller, q0, v0, options)?;
        // one sampler over the whole horizon, fed the steps of every restart: the grid
        // 0, dt, 2 dt, … of the ideal loop across the sample instants
        let whole = IntegrateOptions::new(options.method, horizon).sampled_every(options.sample_dt);
        let mut sampler = Sampler::new::<ControlError>(&whole).map_err(ControlError::from)?;
        // the torque held over each output sample (sampled control)
        let mut held_at: Vec<Option<SVector<f64, N>>> = Vec::new();
        let mut books = Books {
            // a continuous law's work is a quadrature at the nodes of each step (see `account`)
            actuator_work: if self.real.period.is_none() && !self.books_torque {
                f64::NAN
            } else {
                0.0
            },
            dissipated: 0.0,
            saturated: 0.0,
            joint_saturated: SVector::zeros(),
            crossings: Vec::new(),
            outside: [None; N],
            error: None,
        };
        for (i, link) in plant.chain().links().iter().enumerate() {
            books.outside[i] = link.joint.limits.crossed(q0[i]);
            if let Some(bound) = books.outside[i] {
                books.crossings.push(LimitCrossing {
                    t: 0.0,
                    joint: i,
                    name: link.joint.name.clone(),
                    bound,
                });
            }
        }
        let period = self.real.period;
        let mut noise = self.real.noise_stream();
        let delay = self.real.delay;
        let mut measurements = VecDeque::with_capacity(delay + 1);
        let mut stats = integrate::Stats::default();
        let (mut q, mut v) = (*q0, *v0);
        let mut k = 0usize;
        let mut control_samples = 0;
        let bounds = self.real.bounds;
        let speed = |v: &SVector<f64, N>| v.amax();
        if speed(v0) >= bounds.speed {
            return Err(ControlError::InvalidParameter {
                name: "v0",
                reason: format!(
                    "the initial joint speed {:e} is already at the divergence bound {:e}",
                    speed(v0),
                    bounds.speed
                ),
            });
        }
        let mut diverged = None;
        // where the run ends: the horizon, or the end of the step that crossed a bound
        let mut t_end = horizon;
        // the actuators the held torque saturates (none for continuous control)
        let mut seg_hit = [false; N];
        loop {
            let (a, b) = match period {
                None => (0.0, horizon),
                Some(p) => {
                    let b = (k + 1) as f64 * p;
                    // a last segment shorter than 1e-9 of a period is merged into this one
                    (
                        k as f64 * p,
                        if b >= horizon - 1e-9 * p { horizon } else { b },
                    )
                }
            };
            let held = match period {
                Some(_) => {
                    measurements.push_back(self.measure(&mut noise, &q, &v));
                    if measurements.len() > delay + 1 {
                        measurements.pop_front();
                    }
                    let (mq, mv) = measurements.front().copied().unwrap_or((q, v));
                    let mut tau = controller.torque(self.model, &mq, &mv)?;
                    seg_hit = self.real.saturate(&mut tau);
                    books.saturation_time(&seg_hit, b - a);
                    control_samples += 1;
                    Some(tau)
                }
                None => None,
            };
            let segment = Segment { lp: self, held };
            let used = stats.accepted + stats.rejected;
            let left = bounds.steps.saturating_sub(used);
            let (method, budget_binds) = segment_method(options.method, left);
            let opts = IntegrateOptions::new(method, b).starting_at(a);
            let mut end = (q, v);
            let mut end_t = a;
            let result = integrate::integrate_until(
                &segment,
                &q,
                &v,
                &opts,
                &mut |_t, _q, v| Ok(bounds.speed - speed(v)),
                &mut |step| {
                    sampler.record(&step, 0);
                    held_at.resize(sampler.len(), held);
                    self.account(&mut books, &step, held.as_ref());
                    end = (*step.q1, *step.v1);
                    end_t = step.t1;
                },
            );
            if let Some(e) = books.error.take() {
                return Err(ControlError::Integration(format!(
                    "the controller failed in [{a}, {b}]: {e}"
                )));
            }
            (q, v) = end;
            let stop = match result {
                Ok((s, crossing)) => {
                    stats.accepted += s.accepted;
                    stats.rejected += s.rejected;
                    stats.evaluations += s.evaluations;
                    match crossing {
                        Some(c) => Some(Divergence {
                            t: c.t,
                            reason: DivergenceReason::Speed {
                                joint: c.v.iamax(),
                                bound: bounds.speed,
                            },
                        }),
                        // a fixed-step method's segment cannot stop mid-way for the budget:
                        // it is checked between segments
                        None if b < horizon && stats.accepted + stats.rejected >= bounds.steps => {
                            Some(Divergence {
                                t: b,
                                reason: DivergenceReason::Steps {
                                    bound: bounds.steps,
                                },
                            })
                        }
                        None => None,
                    }
                }
                // (the stats count the segments completed before this one)
                Err(IntegrateError::TooManySteps { t, .. }) if budget_binds => Some(Divergence {
                    t,
                    reason: DivergenceReason::Steps {
                        bound: bounds.steps,
                    },
                }),
                Err(e) => return Err(ControlError::from(e)),
            };
            if let Some(d) = stop {
                // the held torque's saturated time was booked for the whole period
                books.saturation_time(&seg_hit, end_t - b);
                t_end = end_t;
                diverged = Some(d);
                break;
            }
            if b >= horizon {
                break;
            }
            k += 1;
        }
        let traj = sampler.finish::<ControlError>(stats)?;
        let simulation: Simulation<N, D> = simulation_of(
            plant,
            self.model,
            controller,
            self.tool,
            &traj,
            |i, q, v| match held_at[i] {
                Some(tau) => Ok(tau),
                None => Ok(self.torque(q, v)?.0),
            },
            jet.is_some(),
            options,
        )?;
        let energy = EnergyBalance {
            initial: plant.total_energy(q0, v0),
            last: plant.total_energy(&q, &v),
            actuator_work: books.actuator_work,
            dissipated: books.dissipated,
        };
        Ok(RealSimulation {
            simulation,
            limited: self
                .real
                .effort
                .is_some_and(|e| e.iter().any(|x| x.is_finite())),
            // sums of step lengths: at most the time run, but their round-off can pass it by
            // an ulp (1 + 2e-16 for a run saturated throughout), so the fraction is clamped to 1
            saturated_fraction: (books.saturated / t_end).min(1.0),
            joint_saturated_fraction: (books.joint_saturated / t_end).map(|f| f.min(1.0)),
            crossings: books.crossings,
            energy,
            control_samples,
            diverged,
        })
    }
}
